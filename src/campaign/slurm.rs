//! `--engine slurm`: the runs as one Slurm job array, with Slurm's own tools and no
//! scheduler of ours.
//!
//! The runs to make are listed in `slurm/array-N.ids` (one id a line) and a job script
//! `slurm/array-N.sh` asks for one array task per line, each with the resources of one run
//! (`--cpus-per-task`, `--mem`, `--time`, `--partition`); task k runs
//! `granlab campaign task DIR --ids slurm/array-N.ids --index k`, which makes that run
//! exactly as the local engine does ([`super::task`]). `sbatch --parsable` submits it; the
//! job id goes into `slurm/jobs.txt`. The job is followed with `squeue` (every task, in
//! every state, while Slurm remembers it) until no task is pending or running, then `sacct`
//! where accounting is on. A task that ended without writing its result (cancelled, out of
//! time or memory, a node that failed) is recorded as killed with Slurm's word for it, and
//! its truncated recording recovered; the next campaign runs it again.
//!
//! The campaign folder and the `granlab` binary must be at the same paths on the nodes (a
//! shared file system): `--task-exe` names the binary as the nodes see it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::layout::{write_atomic, Layout};
use super::manifest::{busy, RunResult, Status};
use super::plan::RunResources;
use super::task;
use super::CampaignError;

/// How jobs are submitted and followed.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// The `granlab` binary as the nodes see it.
    pub exe: PathBuf,
    /// Seconds between two `squeue` (default 5).
    pub poll: Duration,
    /// At most this many tasks at once (`--array=...%N`).
    pub max_parallel: Option<usize>,
    /// More `sbatch` arguments (`--account=...`, `--qos=...`).
    pub sbatch_args: Vec<String>,
}

/// Runs a Slurm command; its stdout, or an error naming the command and its stderr.
fn slurm(program: &str, args: &[String]) -> Result<String, CampaignError> {
    let out = Command::new(program).args(args).output().map_err(|e| {
        CampaignError::Slurm(format!(
            "{program} could not be run ({e}): --engine slurm needs Slurm's client commands (sbatch, squeue, sacct, scancel) on the PATH"
        ))
    })?;
    if !out.status.success() {
        return Err(CampaignError::Slurm(format!(
            "{program} {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Quotes a word for `sh`.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// An absolute path.
fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    })
}

/// The job script of an array over `count` runs listed in `ids`.
pub fn job_script(
    name: &str,
    root: &Path,
    ids: &Path,
    count: usize,
    resources: &RunResources,
    options: &SlurmOptions,
) -> String {
    let out = ids.with_extension("");
    let mut s = String::from(
        "#!/bin/sh\n# Written by `granlab campaign --engine slurm`: one array task per run.\n",
    );
    s += &format!("#SBATCH --job-name=granlab-{name}\n");
    s += &format!(
        "#SBATCH --array=0-{}{}\n",
        count - 1,
        options
            .max_parallel
            .map(|m| format!("%{m}"))
            .unwrap_or_default()
    );
    s += &format!("#SBATCH --output={}-%a.out\n", out.display());
    s += &format!("#SBATCH --chdir={}\n", root.display());
    s += &format!("#SBATCH --cpus-per-task={}\n", resources.cpus);
    if let Some(m) = resources.memory_mib {
        s += &format!("#SBATCH --mem={m}M\n");
    }
    if let Some(t) = resources.time_min {
        s += &format!("#SBATCH --time={t}\n");
    }
    if let Some(p) = &resources.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    s += &format!(
        "exec {} campaign task {} --ids {} --index \"$SLURM_ARRAY_TASK_ID\"\n",
        quote(&options.exe.display().to_string()),
        quote(&root.display().to_string()),
        quote(&ids.display().to_string())
    );
    s
}

/// A submitted array: its job id and its runs, in task order.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// Slurm's job id.
    pub id: String,
    /// The runs, task k being `ids[k]`.
    pub ids: Vec<String>,
}

/// Writes the run list and job script for `ids` and submits it with `sbatch`.
pub fn submit(
    layout: &Layout,
    name: &str,
    ids: &[String],
    resources: &RunResources,
    options: &SlurmOptions,
) -> Result<Job, CampaignError> {
    let dir = layout.slurm();
    std::fs::create_dir_all(&dir).map_err(|e| CampaignError::io(&dir, e))?;
    let root = absolute(&layout.root);
    let n = (1..)
        .find(|n| !dir.join(format!("array-{n}.ids")).exists())
        .expect("some number is free");
    let ids_file = absolute(&dir).join(format!("array-{n}.ids"));
    let mut list = ids.join("\n");
    list.push('\n');
    write_atomic(&ids_file, list.as_bytes()).map_err(|e| CampaignError::io(&ids_file, e))?;
    let script = ids_file.with_extension("sh");
    let text = job_script(name, &root, &ids_file, ids.len(), resources, options);
    std::fs::write(&script, text).map_err(|e| CampaignError::io(&script, e))?;
    let mut args = vec!["--parsable".to_string()];
    args.extend(options.sbatch_args.iter().cloned());
    args.push(script.display().to_string());
    let out = slurm("sbatch", &args)?;
    let id = out
        .trim()
        .split(';')
        .next()
        .unwrap_or_default()
        .trim()
        .to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(CampaignError::Slurm(format!(
            "sbatch said `{}`, not a job id",
            out.trim()
        )));
    }
    let jobs = dir.join("jobs.txt");
    let mut all = std::fs::read_to_string(&jobs).unwrap_or_default();
    all += &format!("{id} {}\n", ids_file.display());
    write_atomic(&jobs, all.as_bytes()).map_err(|e| CampaignError::io(&jobs, e))?;
    Ok(Job {
        id,
        ids: ids.to_vec(),
    })
}

/// The jobs this campaign submitted (`slurm/jobs.txt`), oldest first.
pub fn jobs(layout: &Layout) -> Vec<Job> {
    let text = std::fs::read_to_string(layout.slurm().join("jobs.txt")).unwrap_or_default();
    text.lines()
        .filter_map(|l| {
            let (id, file) = l.split_once(' ')?;
            let ids = std::fs::read_to_string(file).ok()?;
            Some(Job {
                id: id.to_string(),
                ids: ids.lines().map(str::to_string).collect(),
            })
        })
        .collect()
}

/// Whether a Slurm state is one a task does not leave.
pub fn terminal(state: &str) -> bool {
    matches!(
        state,
        "COMPLETED"
            | "FAILED"
            | "CANCELLED"
            | "TIMEOUT"
            | "OUT_OF_MEMORY"
            | "NODE_FAIL"
            | "PREEMPTED"
            | "BOOT_FAIL"
            | "DEADLINE"
    )
}

/// The states of a job's tasks by task index, from `squeue` (`None`: Slurm no longer
/// knows the job, or squeue failed).
pub fn queue_states(job: &str) -> Option<BTreeMap<usize, String>> {
    let out = slurm(
        "squeue",
        &["-h", "-r", "-t", "all", "-j", job, "-o", "%K|%T"].map(String::from),
    )
    .ok()?;
    let states: BTreeMap<usize, String> = out
        .lines()
        .filter_map(|l| {
            let (k, st) = l.trim().split_once('|')?;
            Some((k.parse().ok()?, st.trim().to_string()))
        })
        .collect();
    (!states.is_empty()).then_some(states)
}

/// The states of a job's tasks from `sacct` (empty where accounting is off).
pub fn accounting_states(job: &str) -> BTreeMap<usize, String> {
    let Ok(out) = slurm(
        "sacct",
        &["-n", "-P", "-X", "-j", job, "-o", "JobID,State"].map(String::from),
    ) else {
        return BTreeMap::new();
    };
    out.lines()
        .filter_map(|l| {
            let (jid, st) = l.trim().split_once('|')?;
            let (_, k) = jid.split_once('_')?;
            // `CANCELLED by 0` -> `CANCELLED`.
            Some((k.parse().ok()?, st.split(' ').next()?.to_string()))
        })
        .collect()
}

/// Follows `job` until none of its tasks is pending or running; `changed` is called with
/// (task, state) as a task's state changes. A stop cancels the job (`scancel`): its tasks
/// get SIGTERM, which their runs take as a stop. Returns the last state seen of each task.
pub fn follow(
    job: &Job,
    poll: Duration,
    stop: &AtomicBool,
    mut changed: impl FnMut(usize, &str),
) -> BTreeMap<usize, String> {
    let mut seen: BTreeMap<usize, String> = BTreeMap::new();
    let mut cancelled = false;
    let mut misses = 0;
    loop {
        if stop.load(Ordering::Relaxed) && !cancelled {
            cancelled = true;
            let _ = slurm("scancel", std::slice::from_ref(&job.id));
        }
        match queue_states(&job.id) {
            Some(states) => {
                misses = 0;
                for (k, st) in &states {
                    if seen.get(k) != Some(st) {
                        changed(*k, st);
                        seen.insert(*k, st.clone());
                    }
                }
                if states.values().all(|s| terminal(s)) {
                    break;
                }
            }
            // Gone from the queue (or squeue failed): give it a few polls.
            None => {
                misses += 1;
                if misses >= 3 || !seen.is_empty() && seen.values().all(|s| terminal(s)) {
                    break;
                }
            }
        }
        std::thread::sleep(poll);
    }
    for (k, st) in accounting_states(&job.id) {
        if seen.get(&k) != Some(&st) {
            changed(k, &st);
            seen.insert(k, st);
        }
    }
    seen
}

/// The engine word a task of `job` writes into its result.
pub fn engine_word(job: &str, task: usize) -> String {
    format!("slurm {job}_{task}")
}

/// After `job` ended: each run's result, written by its task, or for a task that ended
/// without one, a result saying it was killed with Slurm's state, its truncated
/// recording recovered.
pub fn collect(layout: &Layout, job: &Job, states: &BTreeMap<usize, String>) -> Vec<RunResult> {
    let mut out = Vec::new();
    for (k, id) in job.ids.iter().enumerate() {
        let word = engine_word(&job.id, k);
        match RunResult::read(layout, id) {
            Some(r) if r.engine == word => out.push(r),
            previous => {
                // Made meanwhile by another start (or running there now): left as it is.
                if busy(layout, id) {
                    continue;
                }
                if let Some(r) = super::manifest::done(layout, id) {
                    out.push(r);
                    continue;
                }
                let state = states.get(&k).map_or("unknown to Slurm", String::as_str);
                let mut lost = previous
                    .as_ref()
                    .map(|r| r.lost.clone())
                    .unwrap_or_default();
                lost.extend(task::salvage(layout, id));
                let r = RunResult {
                    id: id.clone(),
                    status: Some(Status::Killed),
                    reason: Some(format!("the Slurm task ended {state} without a result")),
                    recording: Layout::recording_rel(id),
                    attempt: previous.map_or(0, |r| r.attempt) + 1,
                    engine: word,
                    lost,
                    ..RunResult::default()
                };
                let _ = r.write(layout);
                out.push(r);
            }
        }
    }
    out
}

/// The task's side: `granlab campaign task DIR --ids FILE --index K`: makes run `K` of the
/// list as [`task::execute`] does.
pub fn run_task(
    layout: &Layout,
    ids: &Path,
    index: usize,
    exe: PathBuf,
    stop: &AtomicBool,
) -> Result<RunResult, CampaignError> {
    let text = std::fs::read_to_string(ids).map_err(|e| CampaignError::io(ids, e))?;
    let Some(id) = text.lines().nth(index) else {
        return Err(CampaignError::Folder {
            path: ids.display().to_string(),
            message: format!("no run at index {index} ({} listed)", text.lines().count()),
        });
    };
    let spec = task::read_spec(layout, id)?;
    let job = std::env::var("SLURM_ARRAY_JOB_ID").unwrap_or_else(|_| "?".into());
    let options = task::TaskOptions {
        exe,
        engine: engine_word(&job, index),
        forward_stop: false,
    };
    task::execute(layout, &spec, &options, stop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_job_script_asks_for_one_run_per_task() {
        let r = RunResources {
            threads: 2,
            cpus: 2,
            memory_mib: Some(2048),
            time_min: Some(30),
            partition: Some("batch".into()),
        };
        let o = SlurmOptions {
            exe: "/opt/granlab's/granlab".into(),
            poll: Duration::from_secs(5),
            max_parallel: Some(4),
            sbatch_args: vec![],
        };
        let s = job_script(
            "c",
            Path::new("/data/c"),
            Path::new("/data/c/slurm/array-1.ids"),
            3,
            &r,
            &o,
        );
        assert!(s.contains("#SBATCH --array=0-2%4\n"), "{s}");
        assert!(s.contains("#SBATCH --cpus-per-task=2\n#SBATCH --mem=2048M\n#SBATCH --time=30\n#SBATCH --partition=batch\n"), "{s}");
        assert!(
            s.contains("#SBATCH --output=/data/c/slurm/array-1-%a.out\n"),
            "{s}"
        );
        assert!(s.ends_with("exec '/opt/granlab'\\''s/granlab' campaign task '/data/c' --ids '/data/c/slurm/array-1.ids' --index \"$SLURM_ARRAY_TASK_ID\"\n"), "{s}");
    }
}
