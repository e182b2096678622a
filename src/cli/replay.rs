//! `granlab replay FILE`: a recording's telemetry and replies re-served on the twins' TCP
//! ports at the recorded timing.
//!
//! ```text
//! granlab replay FILE.mcap [--rate R] [--start T] [--topics T1,T2,...] [--loop]
//!                [--host 127.0.0.1] [--instron-port 5025] [--shaker-port 5026]
//!                [--clamshell-port 5027] [--telemetry-offset 10]
//! ```
//!
//! Prints one line per instrument of the recording, `<twin> replaying on <addr> (telemetry
//! on <addr>)` (stdout; instron, shaker, clamshell first, then any other instrument of the
//! recording on free ports), then replays until the recording's end, or over and over with
//! `--loop` until Ctrl-C (or SIGTERM, SIGHUP). The ports are those of `granlab serve`; a port of 0 picks a free
//! one. `--rate 10` replays ten times faster, `--start 12` from 12 s of simulation time on,
//! `--topics /instron/telemetry,/shaker/reply` only those topics. What the ports answer is
//! described in [`crate::lab::replay`].

use std::path::PathBuf;

use clap::Args;

use super::Failure;
use crate::lab::replay::{Replay, ReplayError, ReplayOptions};
use crate::record::{ns_to_seconds, RecordError};

/// Arguments of `granlab replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording (MCAP) to replay.
    pub file: PathBuf,
    /// Replay speed: 1 = the recorded timing, 10 = ten times faster, 0.5 = half speed.
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Simulation time to start from (e.g. "12", "12 s", "500 ms"; default: the start of
    /// the recording).
    #[arg(long, value_name = "TIME", allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Topics to re-serve, comma-separated or repeated (default: every telemetry and reply
    /// topic), e.g. /instron/telemetry,/shaker/reply.
    #[arg(long, value_name = "TOPIC", value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Start over at the end, until Ctrl-C.
    #[arg(long = "loop")]
    pub looping: bool,
    /// Where the twins' ports are re-served.
    #[command(flatten)]
    pub ports: super::serve::PortArgs,
}

/// `--start`: a bare number of seconds, or a time with its unit.
fn parse_start(text: &str) -> Result<f64, Failure> {
    match text.trim().parse::<f64>() {
        Ok(t) => Ok(t),
        Err(_) => crate::units::parse(text, crate::units::Dimension::Time)
            .map_err(|e| Failure::Input(format!("--start: {e}"))),
    }
}

/// How a replay error is reported: the flag it is about, and its exit code.
fn failure(error: ReplayError) -> Failure {
    match error {
        ReplayError::Record(RecordError::Io { .. }) | ReplayError::Bind { .. } => {
            Failure::Io(error.to_string())
        }
        ReplayError::BadRate { .. } => Failure::Input(format!("--rate: {error}")),
        ReplayError::StartOutside { .. } | ReplayError::EmptyLoop { .. } => {
            Failure::Input(format!("--start: {error}"))
        }
        ReplayError::UnknownTopic { .. } | ReplayError::NotReplayable { .. } => {
            Failure::Input(format!("--topics: {error}"))
        }
        ReplayError::Reader(_) => Failure::Run(error.to_string()),
        other => Failure::Input(other.to_string()),
    }
}

/// Runs `granlab replay`.
pub fn run(args: &ReplayArgs) -> Result<(), Failure> {
    let options = ReplayOptions {
        rate: args.rate,
        start: args.start.as_deref().map(parse_start).transpose()?,
        topics: args
            .topics
            .iter()
            .map(|t| t.trim().to_string())
            .filter(|t| !t.is_empty())
            .collect(),
        looping: args.looping,
    };
    let mut replay = Replay::open(&args.file, &options).map_err(failure)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("granlab-replay")
        .enable_all()
        .build()
        .map_err(|e| Failure::Io(format!("cannot start the network runtime: {e}")))?;
    let known = args.ports.named();
    let mut order: Vec<(String, u16)> = Vec::new();
    for (name, port) in known {
        if replay.instruments().contains(&name) {
            order.push((name.to_string(), port));
        }
    }
    for name in replay.instruments() {
        if !known.iter().any(|(k, _)| *k == name) {
            order.push((name.to_string(), 0));
        }
    }
    let clock = replay.clock();
    let (start, end) = (replay.start(), replay.end());
    runtime.block_on(async move {
        for (name, port) in &order {
            let e = replay
                .listen(name, args.ports.command(*port), args.ports.telemetry(*port))
                .await
                .map_err(failure)?;
            crate::outln!(
                "{} replaying on {} (telemetry on {})",
                e.name,
                e.command,
                e.telemetry
            );
        }
        {
            use std::io::Write;
            let _ = std::io::stdout().flush();
        }
        eprintln!(
            "replaying t = {start:.3} s to {end:.3} s of the recording at {}x{}",
            args.rate,
            if args.looping { ", looping" } else { "" }
        );
        tokio::select! {
            summary = replay.run() => {
                let s = summary.map_err(failure)?;
                eprintln!(
                    "replayed to t = {:.3} s: {} telemetry lines, {} command lines",
                    s.time, s.samples, s.lines
                );
            }
            // A signal that cannot be watched disables its branch; it does not stop the replay.
            signal = super::end_signal() => {
                let now = clock.at(tokio::time::Instant::now());
                eprintln!("{signal}: stopped at t = {:.3} s of the recording", ns_to_seconds(now));
            }
        }
        Ok::<(), Failure>(())
    })?;
    runtime.shutdown_timeout(std::time::Duration::from_millis(200));
    Ok(())
}
