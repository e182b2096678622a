//! The campaign folder: where each file of a campaign is. Every run has its own files,
//! named by its id, so two runs never write the same file:
//!
//! ```text
//! DIR/
//!   campaign.toml        the campaign file, as last run
//!   plan.json            the expanded runs, reports and resources (rewritten by each start)
//!   manifest.json        per run: id, parameters, status, reason, wall time, state hash,
//!                        recording hash (rewritten as runs finish)
//!   runs/ID.json         what one run is: procedure, --set values, threads
//!   results/ID.json      how its last attempt ended (written by that attempt alone)
//!   recordings/ID.mcap   its recording
//!   logs/ID.log          its output, every attempt appended (locked while it runs)
//!   logs/ID.loss.txt     what was lost of a killed attempt's recording
//!   logs/ID.recovered-N.mcap   that recording, recovered (`granlab recover`)
//!   slurm/               job scripts, their run lists and Slurm's output (--engine slurm)
//!   reports/NAME/        `granlab report` over the runs a [[report]] selects
//! ```

use std::path::{Path, PathBuf};

/// The files of a campaign folder.
#[derive(Clone, Debug)]
pub struct Layout {
    /// The folder.
    pub root: PathBuf,
}

impl Layout {
    /// The layout under `root`.
    pub fn new(root: impl Into<PathBuf>) -> Layout {
        Layout { root: root.into() }
    }

    /// Creates the folders.
    pub fn create(&self) -> std::io::Result<()> {
        for d in ["runs", "results", "recordings", "logs", "reports"] {
            std::fs::create_dir_all(self.root.join(d))?;
        }
        Ok(())
    }

    /// `campaign.toml`.
    pub fn campaign_file(&self) -> PathBuf {
        self.root.join("campaign.toml")
    }
    /// `plan.json`.
    pub fn plan(&self) -> PathBuf {
        self.root.join("plan.json")
    }
    /// `manifest.json`.
    pub fn manifest(&self) -> PathBuf {
        self.root.join("manifest.json")
    }
    /// `runs/ID.json`.
    pub fn spec(&self, id: &str) -> PathBuf {
        self.root.join("runs").join(format!("{id}.json"))
    }
    /// `results/ID.json`.
    pub fn result(&self, id: &str) -> PathBuf {
        self.root.join("results").join(format!("{id}.json"))
    }
    /// `recordings/ID.mcap`.
    pub fn recording(&self, id: &str) -> PathBuf {
        self.root.join("recordings").join(format!("{id}.mcap"))
    }
    /// `recordings/ID.mcap`, relative to the folder (as the manifest names it).
    pub fn recording_rel(id: &str) -> String {
        format!("recordings/{id}.mcap")
    }
    /// `logs/ID.log`.
    pub fn log(&self, id: &str) -> PathBuf {
        self.root.join("logs").join(format!("{id}.log"))
    }
    /// `logs/ID.loss.txt`.
    pub fn loss(&self, id: &str) -> PathBuf {
        self.root.join("logs").join(format!("{id}.loss.txt"))
    }
    /// `logs/ID.recovered-N.mcap`: the first N not taken.
    pub fn recovered(&self, id: &str) -> PathBuf {
        (1..)
            .map(|n| {
                self.root
                    .join("logs")
                    .join(format!("{id}.recovered-{n}.mcap"))
            })
            .find(|p| !p.exists())
            .expect("some number is free")
    }
    /// `slurm/`.
    pub fn slurm(&self) -> PathBuf {
        self.root.join("slurm")
    }
    /// `reports/NAME`.
    pub fn report(&self, name: &str) -> PathBuf {
        self.root.join("reports").join(name)
    }
    /// `logs/report-NAME.log`.
    pub fn report_log(&self, name: &str) -> PathBuf {
        self.root.join("logs").join(format!("report-{name}.log"))
    }
}

/// Writes `bytes` to `path` through a temporary file beside it and a rename, so a reader
/// (or a kill) never sees half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// FNV-1a 64 of a file's bytes: the recording hash of the manifest (whether a file is the
/// one a run wrote; two runs' files differ in their chunking by wall time, so compare
/// state hashes and telemetry, not this).
pub fn file_hash(path: &Path) -> std::io::Result<u64> {
    use std::io::Read;
    let mut f = std::fs::File::open(path)?;
    let mut buf = vec![0u8; 1 << 16];
    let mut h = FNV_OFFSET;
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            return Ok(h);
        }
        h = fnv1a(h, &buf[..n]);
    }
}

/// FNV-1a 64's starting value.
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a 64 of `bytes`, continuing from `h`.
pub fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
