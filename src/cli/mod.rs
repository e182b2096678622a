//! The `granlab` command line: clap argument types and one file per subcommand.
//!
//! Exit codes (mapped here, in one place): 0 success; 1 the run failed (a blow-up, a
//! settling that did not settle, a recording that fails validation); 2 bad input
//! (arguments, scene file, a recording that is not whole); 3 I/O error; 4 the specimen
//! failed; 5 a blow-up guard stopped the run; 130 a second SIGINT, SIGTERM or SIGHUP
//! (the first finishes the recording, see [`stop_on_ctrl_c`]); 141 standard output was
//! closed under the command ([`out`]).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub mod bench;
pub mod campaign;
pub mod info;
pub mod instruments;
pub mod out;
pub mod recover;
pub mod replay;
pub mod report;
pub mod rerun;
pub mod run;
pub mod serve;
pub mod sim;
pub mod validate;

/// granlab: a virtual materials-testing lab for granular matter.
#[derive(Debug, Parser)]
#[command(name = "granlab", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a procedure (default: uniaxial compression of a Z column) and record it.
    Run(run::RunArgs),
    /// Run a recorded procedure again and say whether it matches the recording.
    Rerun(rerun::RerunArgs),
    /// Time the DEM core on a built-in benchmark scene.
    Bench(bench::BenchArgs),
    /// Run a scene file (default: the built-in mould pour) and write its CSV outputs.
    Sim(sim::SimArgs),
    /// Put the three instrument twins on TCP (SCPI command ports, telemetry streams).
    Serve(serve::ServeArgs),
    /// Print the twins' command reference (Markdown) from their definition files.
    Instruments(instruments::InstrumentsArgs),
    /// Say what a recording (MCAP) holds: channels, counts, duration, parameters.
    Info(info::InfoArgs),
    /// Rewrite a damaged or truncated recording into a valid one and say what was lost.
    Recover(recover::RecoverArgs),
    /// Check a recording's protocol timing: rates, jitter, latencies, schedule, frequency,
    /// end-of-test criteria.
    Validate(validate::ValidateArgs),
    /// Re-serve a recording's telemetry and replies on the twins' TCP ports at the recorded
    /// timing (or faster or slower, from an offset, filtered by topic).
    Replay(replay::ReplayArgs),
    /// Analyse recordings of `granlab run` and write CSV, SVG and PNG figures, and an HTML
    /// page (trials averaged per shape and pre-strain).
    Report(report::ReportArgs),
    /// Run a campaign file (a grid of runs) on this machine or on a Slurm cluster, resume
    /// it, or say where it stands (`granlab campaign status DIR`).
    Campaign(campaign::CampaignArgs),
}

/// How a subcommand failed, which decides the exit code.
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// The user's input is wrong.
    #[error("{0}")]
    Input(String),
    /// The simulation stopped.
    #[error("{0}")]
    Run(String),
    /// Reading or writing a file failed.
    #[error("{0}")]
    Io(String),
    /// The procedure ran to its end, but its specimen failed (a column that collapsed, a
    /// fixture that lost contact): the test has no result.
    #[error("{0}")]
    Specimen(String),
    /// A blow-up guard of the DEM stopped the simulation.
    #[error("{0}")]
    Guard(String),
}

impl Failure {
    fn exit_code(&self) -> u8 {
        match self {
            Failure::Run(_) => 1,
            Failure::Input(_) => 2,
            Failure::Io(_) => 3,
            Failure::Specimen(_) => 4,
            Failure::Guard(_) => 5,
        }
    }
}

/// Waits for the first signal that asks the process to end: SIGINT (Ctrl-C), SIGTERM (what
/// `kill`, `timeout`, `systemd`, `docker stop` and Slurm send) or SIGHUP (the terminal went
/// away). Returns its name. A signal that cannot be watched (no handler could be installed)
/// is left out; with none at all, this never returns.
pub(crate) async fn end_signal() -> &'static str {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let watch = |kind| signal(kind).ok();
        let (mut int, mut term, mut hup) = (
            watch(SignalKind::interrupt()),
            watch(SignalKind::terminate()),
            watch(SignalKind::hangup()),
        );
        async fn next(s: &mut Option<tokio::signal::unix::Signal>) {
            match s {
                Some(s) => {
                    s.recv().await;
                }
                None => std::future::pending::<()>().await,
            }
        }
        tokio::select! {
            () = next(&mut int) => "SIGINT",
            () = next(&mut term) => "SIGTERM",
            () = next(&mut hup) => "SIGHUP",
        }
    }
    #[cfg(not(unix))]
    {
        match tokio::signal::ctrl_c().await {
            Ok(()) => "Ctrl-C",
            Err(_) => std::future::pending().await,
        }
    }
}

/// A flag set by the first SIGINT, SIGTERM or SIGHUP ([`end_signal`]): a run then stops and
/// finishes its recording. A second one exits at once with code 130.
pub(crate) fn stop_on_ctrl_c() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        else {
            return;
        };
        rt.block_on(async {
            let first = end_signal().await;
            eprintln!("granlab: {first}: stopping (a second signal ends it at once)");
            flag.store(true, Ordering::Relaxed);
            let again = end_signal().await;
            eprintln!("granlab: {again} again; exiting without finishing");
            std::process::exit(130);
        });
    });
    stop
}

/// Parses the process arguments and runs the subcommand.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Rerun(args) => rerun::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Sim(args) => sim::run(&args),
        Command::Serve(args) => serve::run(&args),
        Command::Instruments(args) => instruments::run(&args),
        Command::Info(args) => info::run(&args),
        Command::Recover(args) => recover::run(&args),
        Command::Validate(args) => validate::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Campaign(args) => campaign::run(&args),
    };
    match result {
        Ok(()) if out::closed() => ExitCode::from(out::CLOSED_EXIT),
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("granlab: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
