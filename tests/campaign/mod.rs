//! Campaigns: `granlab campaign` run as a user runs it, on small campaigns of runs of a few
//! seconds each.
//!
//! - [`local`]: a campaign on this machine; one whose run fails goes on and records why; a
//!   run killed mid-way leaves a truncated recording that the next start detects, recovers
//!   and makes again; a bad campaign file is refused with the file, line and key.
//! - [`slurm`]: the same small campaign through `--engine slurm` and `--engine local`
//!   (with other thread counts): both finish, their manifests agree, and each run's state
//!   hash and recorded telemetry are the same. It needs a Slurm cluster
//!   (`scripts/slurm-local.sh start` makes one on this machine); when
//!   `GRANLAB_REQUIRE_SLURM` is set (as `.ci/run` sets it), a missing cluster is a
//!   failure, otherwise the test says it was skipped.

mod local;
mod slurm;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub use crate::procedure::granlab;
pub use crate::record::TempDir;

/// The steady fixture procedure (no particles; `seconds` of talking to the Instron, or
/// `fail = true`), as an absolute path.
pub fn steady() -> String {
    format!(
        "{}/tests/fixtures/campaign/steady.rhai",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// The small campaign both engines run: the pull test on the small rig, two shapes x two
/// seeds (2 to 3 s a run).
pub const SMALL: &str = r#"
[campaign]
name = "small"

[set]
rig = "small"

[[study]]
name = "pull"
procedure = "pull"
set = { pour = "cloud", count = 15, layers = 1, cover = 5, lift = 5 }
grid = { shape = ["Z", "U"], seed = { from = 1, to = 2 } }

[[report]]
name = "shapes"
"#;

/// `granlab campaign ARGS...`: exit code, stdout, stderr.
pub fn campaign(args: &[&str]) -> (i32, String, String) {
    let out: Output = Command::new(granlab())
        .arg("campaign")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The manifest of a campaign folder.
pub fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

/// Writes a campaign file into `dir`.
pub fn write(dir: &TempDir, name: &str, text: &str) -> PathBuf {
    let path = dir.file(name);
    std::fs::write(&path, text).unwrap();
    path
}
