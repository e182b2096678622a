//! `granlab campaign --engine local`: runs, resumes, failures, kills, bad files.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::{campaign, granlab, manifest, steady, write, TempDir, SMALL};

#[test]
fn a_campaign_runs_resumes_and_reports() {
    let dir = TempDir::new("campaign-local");
    let file = write(&dir, "small.toml", SMALL);
    let out = dir.file("out");
    let (code, stdout, err) = campaign(&[file.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(stdout.contains("runs=4 ran=4 kept=0 ok=4"), "{stdout}");
    let m = manifest(&out);
    let runs = m["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    for r in runs {
        let id = r["id"].as_str().unwrap();
        assert_eq!(r["status"], "ok", "{r}");
        assert_eq!(r["result"]["state_hash"].as_str().unwrap().len(), 16, "{r}");
        assert!(r["result"]["wall_s"].as_f64().unwrap() > 0.0, "{r}");
        let rec = out.join(r["result"]["recording"].as_str().unwrap());
        assert_eq!(rec, out.join(format!("recordings/{id}.mcap")));
        // The recording's last mark holds the same hash as the manifest.
        let fin = granlab::record::messages(&rec, Some(&["/procedure/mark"]))
            .unwrap()
            .map(|m| m.unwrap().data)
            .last()
            .unwrap();
        assert_eq!(fin["name"], "final", "{fin}");
        assert_eq!(
            fin["values"]["state_hash"], r["result"]["state_hash"],
            "{fin}"
        );
        assert!(out.join(format!("logs/{id}.log")).is_file());
    }
    assert_eq!(m["reports"]["shapes"], "ok", "{m}");
    assert!(out.join("reports/shapes/index.html").is_file());
    // Again: everything is kept, nothing is made again, the report is unchanged.
    let (code, stdout, err) = campaign(&[file.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(stdout.contains("runs=4 ran=0 kept=4 ok=4"), "{stdout}");
    assert_eq!(manifest(&out)["reports"]["shapes"], "unchanged");
    let (code, status, _) = campaign(&["status", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(status.contains("4 runs: 4 ok"), "{status}");
    // One more seed: only the new runs are made.
    let more = SMALL.replace("to = 2", "to = 3");
    let file = write(&dir, "small.toml", &more);
    let (code, stdout, err) = campaign(&[
        file.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--no-reports",
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(stdout.contains("runs=6 ran=2 kept=4 ok=6"), "{stdout}");
}

#[test]
fn a_failed_run_is_recorded_with_its_reason_and_the_campaign_goes_on() {
    let dir = TempDir::new("campaign-fail");
    let text = format!(
        "[[study]]\nname = \"s\"\nprocedure = \"{}\"\nset = {{ seconds = 0.2 }}\ngrid = {{ fail = [true, false] }}\n",
        steady()
    );
    let file = write(&dir, "fail.toml", &text);
    let out = dir.file("out");
    let (code, stdout, err) = campaign(&[file.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(code, 1, "{stdout}{err}");
    assert!(
        err.contains("1 of 2 runs did not finish (s-failtrue-"),
        "{err}"
    );
    let m = manifest(&out);
    let runs = m["runs"].as_array().unwrap();
    assert_eq!(runs[0]["status"], "error", "{m}");
    assert_eq!(runs[0]["result"]["exit_code"], 1, "{m}");
    assert!(
        runs[0]["result"]["reason"]
            .as_str()
            .unwrap()
            .ends_with("steady.rhai:13:5: asked to fail"),
        "{m}"
    );
    assert_eq!(runs[1]["status"], "ok", "{m}");
    let (code, status, _) = campaign(&["status", out.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(status.contains("2 runs: 1 error, 1 ok"), "{status}");
}

/// The processes whose command line holds `needle` (Linux: /proc).
fn processes_with(needle: &str) -> Vec<u32> {
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(needle) && cmd.contains(" run ") {
            pids.push(pid);
        }
    }
    pids
}

#[test]
fn a_run_killed_mid_way_is_recovered_and_made_again() {
    let dir = TempDir::new("campaign-kill");
    let text = format!(
        "[[study]]\nname = \"long\"\nprocedure = \"{}\"\nset = {{ seconds = 60 }}\n",
        steady()
    );
    let file = write(&dir, "kill.toml", &text);
    let out = dir.file("out");
    let mut child = Command::new(granlab())
        .arg("campaign")
        .arg(&file)
        .arg("-o")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the run has flushed its recording at least once.
    let start = Instant::now();
    let recordings = out.join("recordings");
    let rec = loop {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
        let found = std::fs::read_dir(&recordings)
            .ok()
            .and_then(|mut d| d.next())
            .and_then(|e| e.ok())
            .map(|e| e.path());
        if let Some(p) = found {
            if start.elapsed() > Duration::from_secs(2)
                && std::fs::metadata(&p).is_ok_and(|m| m.len() > 4096)
            {
                break p;
            }
        }
    };
    // The campaign and its run die at once (a node that fails, a kill -9).
    child.kill().unwrap();
    child.wait().unwrap();
    let runs = processes_with(out.to_str().unwrap());
    assert_eq!(runs.len(), 1, "{runs:?}");
    Command::new("kill")
        .args(["-KILL", &runs[0].to_string()])
        .status()
        .unwrap();
    // Its files are closed once it is gone: the log's lock with them.
    let t = Instant::now();
    let status = loop {
        let (code, status, _) = campaign(&["status", out.to_str().unwrap()]);
        assert_eq!(code, 1, "{status}");
        if !status.contains("running") || t.elapsed() > Duration::from_secs(20) {
            break status;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(status.contains("1 runs: 1 truncated"), "{status}");
    assert!(
        granlab::record::info(&rec).is_err(),
        "the recording should be truncated"
    );
    // The next start recovers what was recorded, says what was lost, and makes the run again.
    let (code, stdout, err) = campaign(&[file.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(stdout.contains("ran=1 kept=0 ok=1"), "{stdout}");
    let m = manifest(&out);
    let r = &m["runs"][0];
    assert_eq!(r["status"], "ok", "{m}");
    let lost = r["result"]["lost"].as_array().unwrap();
    let lost: Vec<&str> = lost.iter().map(|l| l.as_str().unwrap()).collect();
    assert!(lost.iter().any(|l| l.starts_with("recovered ")), "{lost:?}");
    assert!(
        lost.iter().any(|l| l.contains("complete up to log time")),
        "{lost:?}"
    );
    let id = r["id"].as_str().unwrap();
    let recovered = out.join(format!("logs/{id}.recovered-1.mcap"));
    let info = granlab::record::info(&recovered).unwrap();
    assert!(info.messages > 10, "{info:?}");
    assert!(out.join(format!("logs/{id}.loss.txt")).is_file());
    assert!(granlab::record::info(&rec).unwrap().finished);
}

#[test]
fn a_bad_campaign_file_is_refused_with_file_line_and_key() {
    let dir = TempDir::new("campaign-bad");
    let file = write(
        &dir,
        "bad.toml",
        "[[study]]\nprocedure = \"pull\"\ngrid = { eps0 = [0.01, 2] }\n",
    );
    let (code, _, err) = campaign(&[
        file.to_str().unwrap(),
        "-o",
        dir.file("out").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    let name = file.display().to_string();
    let msg = err.trim();
    assert!(
        msg.starts_with(&format!(
            "granlab: {name}:3:17: study[0].grid.eps0 = [0.01, 2]: "
        )),
        "{msg}"
    );
    assert!(
        msg.ends_with("pull has no parameter `eps0`; its parameters are: count, cover, drop, friction, hook, layers, lift, particles, pour, rate, rig, seed, settle, shape, speed, tilt, trials, wire, young, young_build"),
        "{msg}"
    );
    let file = write(
        &dir,
        "bad2.toml",
        "[[study]]\nprocedure = \"pull\"\ngrid = { lift = [10, 5000] }\n",
    );
    let (code, _, err) = campaign(&[file.to_str().unwrap(), "--dry-run"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.trim().ends_with("bad2.toml:3:17: study[0].grid.lift = [10, 5000]: 5000: 5000 is out of range: a number from 1 to 500 (`lift` is a number from 1 to 500; default 30)"),
        "{err}"
    );
}
