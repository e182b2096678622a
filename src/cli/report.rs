//! `granlab report FILE... [-o DIR]`: reads recordings of `granlab run`, analyses them
//! (packing, lost particles, orientations, contact fabric and forces, the test's own results;
//! trials averaged per shape and pre-strain) and writes CSV for every quantity, every figure
//! as SVG and PNG, and one HTML page that shows them all. Exit code 2 when a file is not a
//! readable recording of a procedure run, 3 when the report cannot be written.

use std::path::PathBuf;

use clap::Args;

use super::Failure;
use crate::report::{self, LoadError, ReportError};

/// Arguments of `granlab report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Recordings (MCAP) made by `granlab run`; several trials or shapes are compared and
    /// averaged.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Folder to write the report into (default: `reports/<first file's name>`).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// Runs `granlab report`.
pub fn run(args: &ReportArgs) -> Result<(), Failure> {
    let dir = args.output.clone().unwrap_or_else(|| {
        let stem = args.files[0]
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "report".into());
        PathBuf::from("reports").join(stem)
    });
    let summary = report::write_report(&args.files, &dir).map_err(|e| match e {
        ReportError::Load(LoadError::Record(crate::record::RecordError::Io { .. }))
        | ReportError::Io { .. }
        | ReportError::Figure { .. } => Failure::Io(e.to_string()),
        other => Failure::Input(other.to_string()),
    })?;
    for n in &summary.notes {
        eprintln!("note: {n}");
    }
    crate::outln!(
        "report on {} run{}: {} files in {}; open {}",
        summary.runs,
        if summary.runs == 1 { "" } else { "s" },
        summary.files.len(),
        summary.dir.display(),
        summary.index.display()
    );
    Ok(())
}
