//! `granlab campaign --engine slurm` on a Slurm cluster (`scripts/slurm-local.sh start`
//! makes a one-node one here), against `--engine local`.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use granlab::procedure::rerun;

use super::{campaign, manifest, write, TempDir, SMALL};

/// Whether a Slurm cluster answers (`sinfo` lists a node that takes jobs); else why not.
fn cluster() -> Result<(), String> {
    let out = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .map_err(|e| format!("sinfo could not be run ({e})"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!(
            "sinfo failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    if !text.lines().any(|l| {
        ["idle", "mixed", "allocated"]
            .iter()
            .any(|s| l.starts_with(s))
    }) {
        return Err(format!("no node takes jobs (sinfo: {})", text.trim()));
    }
    Ok(())
}

/// `true` when the test may go on; panics when a cluster is required and missing.
fn need_cluster() -> bool {
    match cluster() {
        Ok(()) => true,
        Err(why) if std::env::var_os("GRANLAB_REQUIRE_SLURM").is_some() => {
            panic!("GRANLAB_REQUIRE_SLURM is set but there is no Slurm cluster: {why} (scripts/slurm-local.sh start)")
        }
        Err(why) => {
            eprintln!("skipped: no Slurm cluster: {why} (scripts/slurm-local.sh start makes one)");
            false
        }
    }
}

#[test]
fn slurm_and_local_campaigns_agree() {
    if !need_cluster() {
        return;
    }
    let dir = TempDir::new("campaign-slurm");
    let file = write(&dir, "small.toml", SMALL);
    let (local, slurm) = (dir.file("local"), dir.file("slurm"));
    let (code, stdout, err) = campaign(&[
        file.to_str().unwrap(),
        "-o",
        local.to_str().unwrap(),
        "--threads",
        "1",
        "--no-reports",
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    // Other threads on the cluster: 2 per run.
    let (code, stdout, err) = campaign(&[
        file.to_str().unwrap(),
        "-o",
        slurm.to_str().unwrap(),
        "--engine",
        "slurm",
        "--threads",
        "2",
        "--cpus",
        "1",
        "--time",
        "5 min",
        "--poll",
        "0.5",
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(err.contains("submitted job array"), "{err}");
    assert!(stdout.contains("runs=4 ran=4 kept=0 ok=4"), "{stdout}");
    let script = std::fs::read_to_string(slurm.join("slurm/array-1.sh")).unwrap();
    assert!(
        script.contains("#SBATCH --array=0-3\n") && script.contains("#SBATCH --time=5\n"),
        "{script}"
    );
    assert_eq!(manifest(&slurm)["reports"]["shapes"], "ok");
    let (a, b) = (manifest(&local), manifest(&slurm));
    let (ra, rb) = (a["runs"].as_array().unwrap(), b["runs"].as_array().unwrap());
    assert_eq!(ra.len(), 4);
    assert_eq!(ra.len(), rb.len());
    for (x, y) in ra.iter().zip(rb) {
        for key in ["id", "study", "procedure", "params", "status"] {
            assert_eq!(x[key], y[key], "{key}: {x} against {y}");
        }
        assert_eq!(x["status"], "ok");
        assert_eq!(
            x["result"]["state_hash"], y["result"]["state_hash"],
            "{x} against {y}"
        );
        assert_eq!(
            x["result"]["steps"], y["result"]["steps"],
            "{x} against {y}"
        );
        assert_eq!(x["result"]["engine"], "local");
        assert!(
            y["result"]["engine"]
                .as_str()
                .unwrap()
                .starts_with("slurm "),
            "{y}"
        );
        // The same telemetry, topic by topic.
        let rec = |dir: &std::path::Path, r: &serde_json::Value| {
            dir.join(r["result"]["recording"].as_str().unwrap())
        };
        let diffs = rerun::compare(&rec(&local, x), &rec(&slurm, y)).unwrap();
        assert!(diffs.len() > 10, "{diffs:?}");
        for d in &diffs {
            assert_eq!(d.first_difference, None, "{}: {}", x["id"], d.topic);
        }
    }
    // Done is done: nothing is submitted again.
    let (code, stdout, err) = campaign(&[
        file.to_str().unwrap(),
        "-o",
        slurm.to_str().unwrap(),
        "--engine",
        "slurm",
        "--no-reports",
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(stdout.contains("ran=0 kept=4"), "{stdout}");
    assert!(!slurm.join("slurm/array-2.sh").exists());
}

#[test]
fn a_cancelled_task_is_recovered_and_made_again() {
    if !need_cluster() {
        return;
    }
    let dir = TempDir::new("campaign-scancel");
    let text = format!(
        "[[study]]\nname = \"long\"\nprocedure = \"{}\"\nset = {{ seconds = 60 }}\n",
        super::steady()
    );
    let file = write(&dir, "long.toml", &text);
    let out = dir.file("out");
    let args = [
        file.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--engine",
        "slurm",
        "--poll",
        "0.5",
    ];
    let mut child = Command::new(super::granlab())
        .arg("campaign")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Once the task has flushed its recording: scancel.
    let start = Instant::now();
    loop {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the task did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
        let rec = std::fs::read_dir(out.join("recordings"))
            .ok()
            .and_then(|mut d| d.next())
            .and_then(|e| e.ok())
            .map(|e| e.path());
        if rec.is_some_and(|p| std::fs::metadata(p).is_ok_and(|m| m.len() > 4096)) {
            break;
        }
    }
    let jobs = std::fs::read_to_string(out.join("slurm/jobs.txt")).unwrap();
    let job = jobs.split_whitespace().next().unwrap();
    assert!(Command::new("scancel").arg(job).status().unwrap().success());
    assert_eq!(child.wait().unwrap().code(), Some(1));
    let m = manifest(&out);
    let r = &m["runs"][0];
    // Stopped: `granlab run` takes scancel's SIGTERM as a stop and finishes its recording
    // (killed, should Slurm's SIGKILL come first).
    assert!(
        ["killed", "stopped"].contains(&r["status"].as_str().unwrap()),
        "{m}"
    );
    if r["status"] == "killed" {
        assert!(
            r["result"]["reason"]
                .as_str()
                .unwrap()
                .contains("CANCELLED"),
            "{m}"
        );
        assert!(!r["result"]["lost"].as_array().unwrap().is_empty(), "{m}");
    }
    let (code, stdout, err) = campaign(&args);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(stdout.contains("ran=1 kept=0 ok=1"), "{stdout}");
    assert_eq!(manifest(&out)["runs"][0]["result"]["attempt"], 2);
}
