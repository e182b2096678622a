//! `granlab rerun FILE [-o OUT]`: runs the procedure a recording holds again, from its own
//! script, library, parameters and instrument definitions, and says whether the new
//! recording matches the old one message for message.

use std::path::PathBuf;

use clap::Args;

use crate::procedure::{self, params, rerun, RunOptions};

use super::Failure;

/// Arguments of `granlab rerun`.
#[derive(Debug, Args)]
pub struct RerunArgs {
    /// The recording of a `granlab run`.
    pub file: PathBuf,
    /// Where to write the new recording (default: beside FILE, with `-rerun` added).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// DEM worker threads (default: those of the recorded run; the result is the same).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar and no log on stderr.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Runs `granlab rerun`.
pub fn run(args: &RerunArgs) -> Result<(), Failure> {
    let recorded = rerun::from_recording(&args.file).map_err(|e| Failure::Input(e.to_string()))?;
    let p = &recorded.procedure;
    let compiled = procedure::compile(p).map_err(|e| Failure::Input(e.to_string()))?;
    let failure = |e: procedure::ProcedureError| {
        if e.is_input() {
            Failure::Input(e.to_string())
        } else {
            Failure::Run(e.to_string())
        }
    };
    let values = params::resolve(&compiled.params, &p.name, &recorded.sets).map_err(|e| {
        Failure::Input(format!(
            "{}: the recorded parameters: {e}",
            args.file.display()
        ))
    })?;
    let output = args.output.clone().unwrap_or_else(|| {
        let stem = args
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        args.file.with_file_name(format!("{stem}-rerun.mcap"))
    });
    if output == args.file {
        return Err(Failure::Input(format!(
            "-o {}: that is the recording being rerun",
            output.display()
        )));
    }
    let mut options = RunOptions::new(&output);
    options.threads = args.threads.unwrap_or(recorded.threads).max(1);
    options.instruments = recorded.instruments.clone();
    options.progress = !args.quiet;
    options.echo = false;
    options.stop = super::stop_on_ctrl_c();
    options.stats_rate = recorded.stats_rate;
    options.snapshot_rate = recorded.snapshot_rate;
    let outcome = procedure::run(p, &compiled, &values, &options).map_err(failure)?;
    let diffs = rerun::compare(&args.file, &output).map_err(|e| Failure::Io(e.to_string()))?;
    let mut differ = 0;
    for d in &diffs {
        match &d.first_difference {
            None => crate::outln!("same    {:<28} {} messages", d.topic, d.counts.0),
            Some((k, t, what)) => {
                differ += 1;
                crate::outln!(
                    "DIFFERS {:<28} {} against {} messages; first at message {k} (t = {t:.6} s): {what}",
                    d.topic, d.counts.0, d.counts.1
                );
            }
        }
    }
    if let Some(e) = &outcome.error {
        crate::outln!("the rerun ended with: {e}");
    }
    crate::outln!(
        "rerun={} topics={} differing={differ} result={}",
        output.display(),
        diffs.len(),
        if differ == 0 { "match" } else { "mismatch" }
    );
    if differ == 0 {
        Ok(())
    } else {
        Err(Failure::Run(format!(
            "the rerun differs from {} on {differ} topics",
            args.file.display()
        )))
    }
}
