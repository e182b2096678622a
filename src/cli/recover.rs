//! `granlab recover INPUT OUTPUT`: rewrites a damaged or truncated recording (a killed run)
//! into a valid one with every record that survived, and says what was kept and what was
//! lost. Exit code 0 when nothing was lost, 1 when the output misses data, 2 when the input
//! cannot be read as a recording at all.

use std::path::PathBuf;

use clap::Args;

use super::Failure;
use crate::record::{self, RecordError};

/// Arguments of `granlab recover`.
#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged recording.
    pub input: PathBuf,
    /// Where to write the recovered one (never the input).
    pub output: PathBuf,
}

/// Runs `granlab recover`.
pub fn run(args: &RecoverArgs) -> Result<(), Failure> {
    let report = record::recover(&args.input, &args.output).map_err(|e| match e {
        RecordError::Io { .. } => Failure::Io(e.to_string()),
        other => Failure::Input(other.to_string()),
    })?;
    crate::outln!("{report}");
    if report.lossless() {
        Ok(())
    } else {
        Err(Failure::Run(format!(
            "{} was written, but data was lost (see above)",
            args.output.display()
        )))
    }
}
