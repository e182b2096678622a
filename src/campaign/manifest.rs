//! What became of each run: the result one attempt writes (`results/ID.json`), the state of
//! a run found in the folder, and the manifest that gathers them (`manifest.json`).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::layout::{write_atomic, Layout};
use super::plan::{Plan, RunSpec};
use crate::record::{self, RecordError};

/// How a run ended (or where it stands).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// `result=ok` (exit 0).
    Ok,
    /// The specimen failed: the column did not stand, a fixture lost contact (exit 4). A
    /// result of the physics: kept, not run again.
    SpecimenFailed,
    /// A blow-up guard of the DEM stopped it (exit 5). A result of the physics: kept.
    Guard,
    /// The procedure failed (a script error, exit 1). Run again by the next campaign.
    Error,
    /// `granlab run` refused its input (exit 2).
    Input,
    /// An I/O error (exit 3), or the run could not be started.
    Io,
    /// Killed (a signal, a cancelled or timed-out Slurm task, a node that failed): its
    /// recording is recovered and the run is run again.
    Killed,
    /// Stopped by the user (Ctrl-C): run again by the next campaign.
    Stopped,
    /// A recording without a result: the run was killed, or is still running elsewhere.
    Truncated,
    /// Running now (its log is locked).
    Running,
    /// Waiting in the Slurm queue.
    Pending,
    /// Not run yet.
    Missing,
}

impl Status {
    /// Whether the run is done: its result is the physics' answer, and a campaign run
    /// again keeps it.
    pub fn is_done(self) -> bool {
        matches!(self, Status::Ok | Status::SpecimenFailed | Status::Guard)
    }

    /// The word the manifest and the progress lines use.
    pub fn word(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::SpecimenFailed => "specimen-failed",
            Status::Guard => "guard",
            Status::Error => "error",
            Status::Input => "input",
            Status::Io => "io",
            Status::Killed => "killed",
            Status::Stopped => "stopped",
            Status::Truncated => "truncated",
            Status::Running => "running",
            Status::Pending => "pending",
            Status::Missing => "missing",
        }
    }

    /// The status of `granlab run`'s exit code.
    pub fn of_exit(code: i32) -> Status {
        match code {
            0 => Status::Ok,
            4 => Status::SpecimenFailed,
            5 => Status::Guard,
            2 => Status::Input,
            3 => Status::Io,
            _ => Status::Error,
        }
    }
}

/// How one attempt at a run ended: `results/ID.json`, written by that attempt alone.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct RunResult {
    /// The run.
    pub id: String,
    /// How it ended.
    pub status: Option<Status>,
    /// Why, when it did not end `ok`: the run's own `reason`, its last error line, or what
    /// Slurm said.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// `granlab run`'s exit code (none when killed by a signal).
    #[serde(default)]
    pub exit_code: Option<i32>,
    /// Wall time of the attempt [s].
    #[serde(default)]
    pub wall_s: f64,
    /// Simulated time [s] (from the run's last line).
    #[serde(default)]
    pub sim_s: Option<f64>,
    /// DEM steps (from the run's last line).
    #[serde(default)]
    pub steps: Option<u64>,
    /// The DEM state's hash at the end, 16 hex digits (from the run's last line).
    #[serde(default)]
    pub state_hash: Option<String>,
    /// The recording, relative to the campaign folder.
    pub recording: String,
    /// Its size [bytes], when whole.
    #[serde(default)]
    pub recording_bytes: Option<u64>,
    /// Its FNV-1a 64 hash, 16 hex digits, when whole.
    #[serde(default)]
    pub recording_hash: Option<String>,
    /// Attempts so far (this one included).
    #[serde(default)]
    pub attempt: u32,
    /// Where it ran (`local`, or `slurm <job>_<task>`) and on which host.
    #[serde(default)]
    pub engine: String,
    /// Host name.
    #[serde(default)]
    pub host: String,
    /// What earlier attempts' killed recordings lost (`granlab recover`'s report).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lost: Vec<String>,
}

impl RunResult {
    /// Reads `results/ID.json` (none when absent or unreadable).
    pub fn read(layout: &Layout, id: &str) -> Option<RunResult> {
        let text = std::fs::read_to_string(layout.result(id)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Writes `results/ID.json`.
    pub fn write(&self, layout: &Layout) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).expect("a result serializes");
        write_atomic(&layout.result(&self.id), text.as_bytes())
    }
}

/// Whether a recording is whole: it opens with its summary and its `recording_end` record.
/// `Err` with why not.
pub fn whole(path: &Path) -> Result<u64, String> {
    match record::info(path) {
        Ok(info) if info.finished => Ok(info.bytes),
        Ok(_) => Err("the recording has no `recording_end` record (a recovered file)".into()),
        Err(RecordError::Incomplete { .. }) => Err("the recording is truncated".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// Whether a run is done, judged from its files: a result that is the physics' answer
/// and, beside it, the whole recording it names (of the size it had).
pub fn done(layout: &Layout, id: &str) -> Option<RunResult> {
    let r = RunResult::read(layout, id)?;
    if !r.status.is_some_and(Status::is_done) {
        return None;
    }
    let bytes = whole(&layout.recording(id)).ok()?;
    (r.recording_bytes == Some(bytes)).then_some(r)
}

/// Whether another process runs `id` now: its log is locked (the lock goes with the
/// process that holds the log open, `granlab run` included, so an orphaned run still
/// counts).
pub fn busy(layout: &Layout, id: &str) -> bool {
    let Ok(f) = std::fs::OpenOptions::new()
        .append(true)
        .open(layout.log(id))
    else {
        return false;
    };
    matches!(f.try_lock(), Err(std::fs::TryLockError::WouldBlock))
}

/// Where a run stands, from its files alone.
pub fn state(layout: &Layout, id: &str) -> (Status, Option<RunResult>) {
    if busy(layout, id) {
        return (Status::Running, RunResult::read(layout, id));
    }
    if let Some(r) = done(layout, id) {
        return (r.status.unwrap_or(Status::Ok), Some(r));
    }
    match RunResult::read(layout, id) {
        Some(r) if !r.status.is_some_and(Status::is_done) => {
            (r.status.unwrap_or(Status::Error), Some(r))
        }
        // A result of the physics whose recording is not whole any more.
        Some(r) => (Status::Truncated, Some(r)),
        None if layout.recording(id).exists() => (Status::Truncated, None),
        None => (Status::Missing, None),
    }
}

/// One run in the manifest.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ManifestRun {
    /// The run's id.
    pub id: String,
    /// Its study.
    pub study: String,
    /// Its procedure.
    pub procedure: String,
    /// Its `--set` values.
    pub params: BTreeMap<String, String>,
    /// Where it stands.
    pub status: Status,
    /// The last attempt's result (absent before the first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<RunResult>,
}

/// `manifest.json`: every run of the plan and where it stands.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    /// The campaign.
    pub campaign: String,
    /// The campaign file.
    pub file: String,
    /// The granlab version that wrote it.
    pub granlab: String,
    /// Runs per status word.
    pub counts: BTreeMap<String, usize>,
    /// Every run, in plan order.
    pub runs: Vec<ManifestRun>,
    /// The reports made: name -> `ok` or why not.
    #[serde(default)]
    pub reports: BTreeMap<String, String>,
}

impl Manifest {
    /// The manifest of `plan` from the folder's files.
    pub fn gather(layout: &Layout, plan: &Plan) -> Manifest {
        let runs: Vec<ManifestRun> = plan
            .runs
            .iter()
            .map(|spec| {
                let (status, result) = state(layout, &spec.id);
                entry(spec, status, result)
            })
            .collect();
        Manifest::of(plan, runs)
    }

    /// A manifest of these runs.
    pub fn of(plan: &Plan, runs: Vec<ManifestRun>) -> Manifest {
        let mut counts = BTreeMap::new();
        for r in &runs {
            *counts.entry(r.status.word().to_string()).or_insert(0) += 1;
        }
        Manifest {
            campaign: plan.name.clone(),
            file: plan.file.clone(),
            granlab: env!("CARGO_PKG_VERSION").to_string(),
            counts,
            runs,
            reports: BTreeMap::new(),
        }
    }

    /// Reads `manifest.json`.
    pub fn read(layout: &Layout) -> Option<Manifest> {
        serde_json::from_str(&std::fs::read_to_string(layout.manifest()).ok()?).ok()
    }

    /// Writes `manifest.json`.
    pub fn write(&self, layout: &Layout) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).expect("a manifest serializes");
        write_atomic(&layout.manifest(), text.as_bytes())
    }

    /// `12 runs: 10 ok, 1 specimen-failed, 1 missing`.
    pub fn summary(&self) -> String {
        let parts: Vec<String> = self
            .counts
            .iter()
            .map(|(k, n)| format!("{n} {k}"))
            .collect();
        format!("{} runs: {}", self.runs.len(), parts.join(", "))
    }
}

/// A manifest entry.
pub fn entry(spec: &RunSpec, status: Status, result: Option<RunResult>) -> ManifestRun {
    ManifestRun {
        id: spec.id.clone(),
        study: spec.study.clone(),
        procedure: spec.procedure.clone(),
        params: spec.params(),
        status,
        result,
    }
}
