//! `granlab info FILE`: what a recording holds: channels with their schema, message count
//! and time span, the metadata records (parameters, seed, version), the attachments, and the
//! duration in simulation time. A truncated file (a killed run) is reported as such, with
//! the `granlab recover` command that rescues it (exit code 2).

use std::path::PathBuf;

use clap::Args;

use super::Failure;
use crate::record::{self, RecordError};

/// Arguments of `granlab info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The recording (MCAP).
    pub file: PathBuf,
}

fn seconds(ns: Option<u64>) -> String {
    ns.map(|t| format!("{:.6}", t as f64 * 1e-9))
        .unwrap_or_else(|| "-".into())
}

/// Runs `granlab info`.
pub fn run(args: &InfoArgs) -> Result<(), Failure> {
    let info = record::info(&args.file).map_err(|e| match e {
        RecordError::Io { .. } => Failure::Io(e.to_string()),
        other => Failure::Input(other.to_string()),
    })?;
    crate::outln!("file:     {}", info.path.display());
    crate::outln!("size:     {} bytes, {} chunks", info.bytes, info.chunks);
    crate::outln!(
        "time:     {} s to {} s of simulation time ({:.6} s)",
        seconds(info.start_ns),
        seconds(info.end_ns),
        info.duration
    );
    crate::outln!(
        "messages: {}{}",
        info.messages,
        if info.finished {
            ""
        } else {
            " (no recording_end record: the run did not finish normally)"
        }
    );
    crate::outln!(
        "\n{:<28} {:<34} {:>9} {:>14} {:>14}",
        "topic",
        "schema",
        "messages",
        "first [s]",
        "last [s]"
    );
    for c in &info.channels {
        crate::outln!(
            "{:<28} {:<34} {:>9} {:>14} {:>14}",
            c.topic,
            c.schema,
            c.messages,
            seconds(c.first_log_time_ns),
            seconds(c.last_log_time_ns)
        );
    }
    if !info.metadata.is_empty() {
        crate::outln!("\nmetadata:");
        for (name, map) in &info.metadata {
            let fields: Vec<String> = map.iter().map(|(k, v)| format!("{k}={v}")).collect();
            crate::outln!("  {name}: {}", fields.join(" "));
        }
    }
    if !info.attachments.is_empty() {
        crate::outln!("\nattachments:");
        for a in &info.attachments {
            crate::outln!("  {} ({}, {} bytes)", a.name, a.media_type, a.size);
        }
    }
    Ok(())
}
