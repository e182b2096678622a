//! Helpers for the unit tests of this module: a scratch folder and a small recording.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

use super::{
    InstrumentInfo, LogLevel, ParticleSnapshot, RecordOptions, RecordSummary, Recorder, RunInfo,
};

/// A folder under the system temp dir, removed on drop.
pub(crate) struct TempDir(PathBuf);

impl TempDir {
    pub(crate) fn new(name: &str) -> TempDir {
        static N: AtomicU32 = AtomicU32::new(0);
        let dir = std::env::temp_dir().join(format!(
            "granlab-record-unit-{name}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    pub(crate) fn file(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Two instruments: `press` (time, load [N]) and `door` (state).
pub(crate) fn instruments() -> Vec<InstrumentInfo> {
    vec![
        InstrumentInfo {
            name: "press".into(),
            channels: vec![("time".into(), "s".into()), ("load".into(), "N".into())],
            rate: 100.0,
        },
        InstrumentInfo {
            name: "door".into(),
            channels: vec![("state".into(), "1".into())],
            rate: 10.0,
        },
    ]
}

/// Writes `samples` press samples at 100 Hz plus a command, a reply, a log line and a
/// snapshot, and finishes.
pub(crate) fn write_small(path: &Path, compression: bool, samples: u64) -> RecordSummary {
    let mut options = RecordOptions::new(path);
    options.compression = compression;
    let rec = Recorder::create(options, RunInfo::default(), &instruments()).unwrap();
    rec.command(0, 1, 7, 0.0, "*IDN?");
    rec.reply(0, 1, 0.0, 0.001, Some("granlab,press"));
    for k in 0..samples {
        let t = k as f64 * 0.01;
        rec.sample(0, k, t, &[t, 2.0 * t]);
    }
    rec.log(0.5, LogLevel::Info, "proc", "half way", "p.rhai", 3);
    rec.snapshot(
        0.5,
        &ParticleSnapshot {
            positions: vec![[0.0, 0.0, 0.001]],
            radii: vec![0.001],
            body: vec![0],
            body_positions: vec![[0.0, 0.0, 0.001]],
            body_orientations: vec![[0.0, 0.0, 0.0, 1.0]],
            ..ParticleSnapshot::default()
        },
    );
    rec.finish().unwrap()
}
