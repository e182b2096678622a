//! One run of a campaign, as both engines run it: the local engine on one of its worker
//! threads, a Slurm task through `granlab campaign task DIR --ids FILE --index N`.
//!
//! An attempt takes the run's log (`logs/ID.log`) and locks it: the lock is what says
//! "running", and since `granlab run` writes its output to that same open file, the lock
//! lasts as long as the run does, even if whoever started it is gone. Then it salvages what
//! an earlier, killed attempt left (its truncated recording is recovered into `logs/` with
//! [`crate::record::recover`] and the loss written down), runs
//! `granlab run PROCEDURE --set ... --threads N -o recordings/ID.mcap` as a child process,
//! and writes `results/ID.json` from its exit code and its last line
//! (`... state_hash=H result=R reason="..."`). A stop (Ctrl-C) is passed on to the child
//! as SIGINT, which makes `granlab run` finish its recording (a Slurm task's child gets
//! `scancel`'s signal from Slurm itself).

use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::layout::{file_hash, Layout};
use super::manifest::{whole, RunResult, Status};
use super::plan::RunSpec;
use super::CampaignError;

/// How an attempt is made.
#[derive(Clone, Debug)]
pub struct TaskOptions {
    /// The `granlab` binary to run.
    pub exe: std::path::PathBuf,
    /// Where it runs, for the result: `local`, `slurm 12_3`.
    pub engine: String,
    /// Pass a stop on to the run (SIGINT). Not under Slurm: `scancel` signals every
    /// process of the task itself, and a second signal would make `granlab run` exit
    /// without finishing its recording.
    pub forward_stop: bool,
}

/// The host's name (from `/proc`, `HOSTNAME`, else empty).
pub fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .or_else(|_| std::env::var("HOSTNAME"))
        .unwrap_or_default()
}

/// Reads `runs/ID.json`.
pub fn read_spec(layout: &Layout, id: &str) -> Result<RunSpec, CampaignError> {
    let path = layout.spec(id);
    let text = std::fs::read_to_string(&path).map_err(|e| CampaignError::io(&path, e))?;
    serde_json::from_str(&text).map_err(|e| CampaignError::Folder {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Recovers a truncated recording an earlier attempt left into `logs/ID.recovered-N.mcap`,
/// writes what was lost to `logs/ID.loss.txt` (appended) and removes it; returns the loss
/// report's lines. Nothing when there is no recording or a whole one.
pub fn salvage(layout: &Layout, id: &str) -> Vec<String> {
    let path = layout.recording(id);
    if !path.exists() || whole(&path).is_ok() {
        return Vec::new();
    }
    let out = layout.recovered(id);
    let text = match crate::record::recover(&path, &out) {
        Ok(report) => format!("{report}"),
        Err(e) => format!("{} could not be recovered: {e}", path.display()),
    };
    // The summary lines (what was kept up to when, what was lost); the messages kept per
    // topic are in the loss file.
    let mut lines: Vec<String> = text
        .lines()
        .map(|l| l.trim().to_string())
        .filter(|l| !l.is_empty() && !l.starts_with('/'))
        .collect();
    if lines.is_empty() {
        lines.push(format!("{} recovered", path.display()));
    }
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(layout.loss(id))
    {
        let _ = writeln!(f, "{}", text.trim_end());
    }
    let _ = std::fs::remove_file(&path);
    lines
}

/// The fields of `granlab run`'s result line (`key=value` pairs, `reason="..."` last).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ResultLine {
    /// `result=`.
    pub result: Option<String>,
    /// `reason=`, unquoted.
    pub reason: Option<String>,
    /// `state_hash=`.
    pub state_hash: Option<String>,
    /// `sim_s=`.
    pub sim_s: Option<f64>,
    /// `steps=`.
    pub steps: Option<u64>,
}

/// Reads a `procedure=... result=...` line.
pub fn parse_result_line(line: &str) -> Option<ResultLine> {
    if !line.starts_with("procedure=") {
        return None;
    }
    let (head, reason) = match line.find(" reason=") {
        Some(i) => (&line[..i], Some(&line[i + 8..])),
        None => (line, None),
    };
    let mut r = ResultLine {
        reason: reason.map(|q| {
            serde_json::from_str::<String>(q).unwrap_or_else(|_| q.trim_matches('"').to_string())
        }),
        ..ResultLine::default()
    };
    for field in head.split(' ') {
        let Some((k, v)) = field.split_once('=') else {
            continue;
        };
        match k {
            "result" => r.result = Some(v.to_string()),
            "state_hash" => r.state_hash = Some(v.to_string()),
            "sim_s" => r.sim_s = v.parse().ok(),
            "steps" => r.steps = v.parse().ok(),
            _ => {}
        }
    }
    Some(r)
}

/// The last `bytes` of a file as text.
pub fn tail(path: &Path, bytes: u64) -> String {
    let Ok(mut f) = std::fs::File::open(path) else {
        return String::new();
    };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(bytes)));
    let mut buf = Vec::new();
    let _ = f.read_to_end(&mut buf);
    String::from_utf8_lossy(&buf).into_owned()
}

/// Sends `signal` (e.g. `INT`) to a process with the system's `kill`.
pub fn signal(pid: u32, signal: &str) {
    let _ = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(pid.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}

/// Makes one attempt at `spec` in `layout`: see the [module docs](self). `on_start` is
/// called with the child's process id once it runs. Returns the result written, or
/// [`CampaignError::Busy`] when another process runs it now.
pub fn execute(
    layout: &Layout,
    spec: &RunSpec,
    options: &TaskOptions,
    stop: &AtomicBool,
) -> Result<RunResult, CampaignError> {
    let log_path = layout.log(&spec.id);
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| CampaignError::io(&log_path, e))?;
    match log.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            return Err(CampaignError::Busy {
                id: spec.id.clone(),
            })
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(CampaignError::io(&log_path, e)),
    }
    let previous = RunResult::read(layout, &spec.id);
    let attempt = previous.as_ref().map_or(0, |r| r.attempt) + 1;
    let mut lost = previous.map(|r| r.lost).unwrap_or_default();
    lost.extend(salvage(layout, &spec.id));
    let recording = layout.recording(&spec.id);
    if recording.exists() {
        // A whole recording of an attempt that did not count (an error, a stop).
        let _ = std::fs::remove_file(&recording);
    }
    let mut cmd = Command::new(&options.exe);
    cmd.arg("run").arg(&spec.procedure);
    for s in &spec.sets {
        cmd.arg("--set").arg(s);
    }
    cmd.arg("--threads")
        .arg(spec.threads.to_string())
        .arg("-o")
        .arg(&recording);
    let _ = writeln!(
        log,
        "# granlab campaign: run {} attempt {attempt} ({}, {}): granlab run {} {} --threads {} -o {}",
        spec.id,
        options.engine,
        host(),
        spec.procedure,
        spec.sets.iter().map(|s| format!("--set {s}")).collect::<Vec<_>>().join(" "),
        spec.threads,
        recording.display()
    );
    let out = log
        .try_clone()
        .map_err(|e| CampaignError::io(&log_path, e))?;
    let err = log
        .try_clone()
        .map_err(|e| CampaignError::io(&log_path, e))?;
    cmd.stdin(Stdio::null()).stdout(out).stderr(err);
    // Its own process group: a Ctrl-C on the terminal reaches the campaign alone, which
    // passes on one stop (a second SIGINT would make `granlab run` exit unfinished).
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let started = Instant::now();
    let mut result = RunResult {
        id: spec.id.clone(),
        recording: Layout::recording_rel(&spec.id),
        attempt,
        engine: options.engine.clone(),
        host: host(),
        lost,
        ..RunResult::default()
    };
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => {
            result.status = Some(Status::Io);
            result.reason = Some(format!(
                "{} could not be started: {e}",
                options.exe.display()
            ));
            result
                .write(layout)
                .map_err(|e| CampaignError::io(&layout.result(&spec.id), e))?;
            return Ok(result);
        }
    };
    let mut stopped = false;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) => {}
            Err(_) => break None,
        }
        if stop.load(Ordering::Relaxed) && !stopped {
            stopped = true;
            if options.forward_stop {
                signal(child.id(), "INT");
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    result.wall_s = started.elapsed().as_secs_f64();
    let text = tail(&log_path, 64 * 1024);
    let line = text.lines().rev().find_map(parse_result_line);
    let code = status.and_then(|s| s.code());
    result.exit_code = code;
    if let Some(l) = &line {
        result.state_hash = l.state_hash.clone();
        result.sim_s = l.sim_s;
        result.steps = l.steps;
    }
    // The last error line `granlab run` wrote, for a failure without a result line.
    let last_error = || {
        text.lines()
            .rev()
            .find_map(|l| l.strip_prefix("granlab: "))
            .map(|s| s.to_string())
    };
    let (st, reason) = match code {
        _ if stopped => (
            Status::Stopped,
            Some("stopped by the user (the campaign was stopped)".to_string()),
        ),
        Some(0) => (Status::Ok, None),
        // A signal (scancel's SIGTERM, a Ctrl-C) stopped the run, which finished its
        // recording: not the procedure's failure; the next campaign makes it again.
        Some(_)
            if line
                .as_ref()
                .and_then(|l| l.reason.as_deref())
                .is_some_and(|r| r.starts_with("stopped by the user")) =>
        {
            (
                Status::Stopped,
                line.as_ref().and_then(|l| l.reason.clone()),
            )
        }
        Some(c) => (
            Status::of_exit(c),
            line.as_ref()
                .and_then(|l| l.reason.clone())
                .or_else(last_error)
                .or_else(|| Some(format!("granlab run exited {c}"))),
        ),
        None => {
            use std::os::unix::process::ExitStatusExt;
            let sig = status.and_then(|s| s.signal());
            (
                Status::Killed,
                Some(match sig {
                    Some(s) => format!("killed by signal {s}"),
                    None => "the run could not be waited for".to_string(),
                }),
            )
        }
    };
    result.status = Some(st);
    result.reason = reason;
    match whole(&recording) {
        Ok(bytes) => {
            result.recording_bytes = Some(bytes);
            result.recording_hash = file_hash(&recording).ok().map(|h| format!("{h:016x}"));
        }
        Err(why) if recording.exists() => {
            result.lost.extend(salvage(layout, &spec.id));
            if st.is_done() {
                result.status = Some(Status::Truncated);
                result.reason = Some(why);
            }
        }
        Err(_) => {}
    }
    let _ = writeln!(
        log,
        "# granlab campaign: run {} attempt {attempt} ended {} after {:.1} s{}",
        spec.id,
        result.status.map_or("?", Status::word),
        result.wall_s,
        result
            .reason
            .as_ref()
            .map(|r| format!(": {r}"))
            .unwrap_or_default()
    );
    result
        .write(layout)
        .map_err(|e| CampaignError::io(&layout.result(&spec.id), e))?;
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_result_line_is_read() {
        let l = parse_result_line(
            "procedure=pull recording=a b.mcap sim_s=0.8820 wall_s=1.9 rtf=0.46 steps=176400 rested=0 messages=2170 state_hash=00ff00ff00ff00ff result=guard reason=\"the simulation stopped: \\\"x\\\"\"",
        )
        .unwrap();
        assert_eq!(l.result.as_deref(), Some("guard"));
        assert_eq!(l.state_hash.as_deref(), Some("00ff00ff00ff00ff"));
        assert_eq!(l.steps, Some(176400));
        assert_eq!(l.reason.as_deref(), Some("the simulation stopped: \"x\""));
        assert_eq!(parse_result_line("[t = 1 s] info: x"), None);
    }
}
