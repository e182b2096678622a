//! `granlab instruments [--instrument FILE]...`: prints the command reference of the twins
//! (Markdown) from their definitions: the built-in ones, or the given replacement files.
//! `instruments/README.md` is its output for the shipped files.

use std::path::PathBuf;

use clap::Args;

use super::Failure;
use crate::lab::setup::{definitions, InstrumentFiles};
use crate::twin::reference;

/// Arguments of `granlab instruments`.
#[derive(Debug, Args)]
pub struct InstrumentsArgs {
    /// An instrument definition file replacing a built-in one (repeatable).
    #[arg(long = "instrument", value_name = "FILE")]
    pub instruments: Vec<PathBuf>,
}

/// Runs `granlab instruments`.
pub fn run(args: &InstrumentsArgs) -> Result<(), Failure> {
    let files =
        InstrumentFiles::read(&args.instruments).map_err(|e| Failure::Input(e.to_string()))?;
    let defs = definitions(&files).map_err(|e| Failure::Input(e.to_string()))?;
    let refs: Vec<_> = defs.iter().collect();
    crate::out!("{}", reference::document(&refs));
    Ok(())
}
