//! `granlab validate FILE`: checks a recording's protocol timing from the recording alone
//! (sample rates and jitter, missed samples, reply latencies, the shaker's schedule and
//! frequency, pre-strain, the end-of-test criterion, a time-compressed protocol; see
//! [`crate::validate`]). Prints one aligned row per check and a summary line (`--json`: the
//! report as JSON). Exit code 0 when no check failed, 1 when one did, 2 when the file is not
//! a whole recording (a truncated one points at `granlab recover`), 3 when it cannot be read.

use std::path::PathBuf;

use clap::Args;

use super::Failure;
use crate::record::RecordError;
use crate::validate;

/// Arguments of `granlab validate`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// The recording (MCAP).
    pub file: PathBuf,
    /// Print the report as JSON (`{file, checks: [{name, subject, status, measured,
    /// expected, reason}]}`) instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `granlab validate`.
pub fn run(args: &ValidateArgs) -> Result<(), Failure> {
    let report = validate::validate_recording(&args.file).map_err(|e| match e {
        RecordError::Io { .. } => Failure::Io(e.to_string()),
        other => Failure::Input(other.to_string()),
    })?;
    if args.json {
        let text = serde_json::to_string_pretty(&report)
            .map_err(|e| Failure::Io(format!("{}: {e}", args.file.display())))?;
        crate::outln!("{text}");
    } else {
        crate::outln!("{report}");
    }
    let failed = report.count(validate::Status::Fail);
    if failed == 0 {
        Ok(())
    } else {
        let names: Vec<String> = report
            .failures()
            .map(|c| format!("{} on {}", c.name, c.subject))
            .collect();
        Err(Failure::Run(format!(
            "{}: {failed} check{} failed: {}",
            args.file.display(),
            if failed == 1 { "" } else { "s" },
            names.join(", ")
        )))
    }
}
