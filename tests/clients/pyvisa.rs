//! PyVISA drives the Instron twin over TCP (`TCPIP::127.0.0.1::PORT::SOCKET`): `*IDN?`, a
//! compression move of a column the clamshell twin poured, the load read back, a bad command
//! and the `-113` it left in the error queue (the script is `pyvisa_instron.py` beside this
//! file). The server runs in this process on free ports, unpaced (simulation time runs as
//! fast as the DEM), so the client's waits (`*OPC?`) end as soon as the simulated operation
//! is done. The session is recorded: the recording holds every command, and it passes the
//! official Python `mcap` reader.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use granlab::lab::server::{Lab, LabOptions, Pace};
use granlab::lab::setup::{standard_bench, InstrumentFiles};
use granlab::lab::{BenchParams, RigParams};
use granlab::record::RecordOptions;

/// A Python with pyvisa and pyvisa-py, or why there is none.
pub(super) fn python() -> Result<PathBuf, String> {
    let candidates: Vec<PathBuf> = match std::env::var_os("GRANLAB_PYTHON") {
        Some(p) => vec![PathBuf::from(p)],
        None => vec![PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python")],
    };
    for p in &candidates {
        let ok = Command::new(p)
            .args(["-c", "import pyvisa, pyvisa_py"])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Ok(p.clone());
        }
    }
    Err(format!(
        "no Python with pyvisa and pyvisa-py (tried {candidates:?}); create one with \
         `python3 -m venv .venv && .venv/bin/pip install pyvisa pyvisa-py`"
    ))
}

#[test]
fn pyvisa_drives_the_instron_twin_over_tcp() {
    let python = match python() {
        Ok(p) => p,
        Err(why) if std::env::var_os("GRANLAB_REQUIRE_CLIENTS").is_some() => panic!("{why}"),
        Err(why) => {
            eprintln!("skipped: {why}");
            return;
        }
    };
    // The small rig with the platen parked low (30 mm), so that the jog down is short; the
    // pour's hopper (25 mm high) stays below it.
    let rig = RigParams {
        platen_start: 0.03,
        ..RigParams::small()
    };
    let bench = standard_bench(&rig, BenchParams::default(), &InstrumentFiles::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("granlab-pyvisa-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let recording = dir.join("pyvisa.mcap");
    let lab = Lab::start(
        bench,
        LabOptions {
            pace: Pace::Free,
            report_every: Duration::from_secs(3600),
            stop_after: Some(120.0),
            record: Some(RecordOptions::new(&recording)),
            ..LabOptions::default()
        },
    )
    .unwrap();
    let any = SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 0);
    let port = |name: &str| {
        lab.listen(name, any, any)
            .unwrap()
            .command
            .port()
            .to_string()
    };
    let (instron, clamshell) = (port("instron"), port("clamshell"));
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/clients/pyvisa_instron.py");
    let output = Command::new(&python)
        .arg(&script)
        .arg(instron)
        .arg(clamshell)
        .output()
        .unwrap();
    let (_, summary) = lab.stop().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "the PyVISA client failed:\nstdout: {stdout}\nstderr: {stderr}"
    );
    eprintln!("pyvisa client read: {stdout}");
    assert!(summary.lines >= 20, "{summary:?}");

    // The session's recording: every line the client sent is in it, and it passes the
    // official Python reader with CRC validation.
    let info = granlab::record::info(&recording).unwrap();
    let commands = info.channel("/instron/command").unwrap().messages;
    assert!(commands >= 15, "{commands} Instron commands recorded");
    assert!(info.channel("/instron/telemetry").unwrap().messages > 0);
    assert!(info.channel("/clamshell/command").unwrap().messages >= 3);
    let check = Command::new(&python)
        .arg(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/clients/check_mcap.py"))
        .arg(&recording)
        .output()
        .unwrap();
    let has_mcap = Command::new(&python)
        .args(["-c", "import mcap"])
        .output()
        .is_ok_and(|o| o.status.success());
    if has_mcap {
        assert!(
            check.status.success(),
            "check_mcap.py: {}{}",
            String::from_utf8_lossy(&check.stdout),
            String::from_utf8_lossy(&check.stderr)
        );
    } else {
        assert!(
            std::env::var_os("GRANLAB_REQUIRE_CLIENTS").is_none(),
            "no mcap module"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
