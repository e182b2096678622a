//! `granlab serve`: the three twins on TCP until Ctrl-C (SIGINT), SIGTERM or SIGHUP.
//!
//! ```text
//! granlab serve [--host 127.0.0.1] [--instron-port 5025] [--shaker-port 5026]
//!               [--clamshell-port 5027] [--telemetry-offset 10] [--rig full|small]
//!               [--instrument FILE]... [--pace realtime|free|<factor>] [--threads 2]
//!               [--stop-after TIME] [--record FILE.mcap]
//! ```
//!
//! Prints one line per twin, `<twin> listening on <addr>` (stdout, in the order instron,
//! shaker, clamshell), then serves until Ctrl-C. Each twin's telemetry stream is on its
//! command port plus the telemetry offset (5035, 5036, 5037 by default), announced on stderr
//! as `<twin> telemetry on <addr>`. A port of 0 picks a free one (the printed line says
//! which). `--instrument FILE` replaces a twin's built-in definition with a file of the same
//! schema (its `twin = ...` key says which twin). While simulation time falls behind the wall
//! clock the real-time factor is reported on stderr. With `--record`, everything the twins
//! exchange and stream is written to one MCAP file (see [`crate::record`]), finished on
//! Ctrl-C, SIGTERM or SIGHUP.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

use clap::Args;

use super::Failure;
use crate::lab::server::{Lab, LabOptions, Pace, ServeError};
use crate::lab::setup::{standard_bench, InstrumentFiles};
use crate::lab::{BenchParams, RigParams};
use crate::record::RecordOptions;

/// The twins' addresses, shared by `serve` and `replay`.
#[derive(Debug, Args)]
pub struct PortArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Command port of the Instron 5800 twin.
    #[arg(long, default_value_t = 5025)]
    pub instron_port: u16,
    /// Command port of the VG-100 shaker twin.
    #[arg(long, default_value_t = 5026)]
    pub shaker_port: u16,
    /// Command port of the clamshell mould twin.
    #[arg(long, default_value_t = 5027)]
    pub clamshell_port: u16,
    /// Telemetry port = command port + this (with port 0, telemetry gets a free port too).
    #[arg(long, default_value_t = 10)]
    pub telemetry_offset: u16,
}

impl PortArgs {
    /// The command ports by twin name.
    pub fn named(&self) -> [(&'static str, u16); 3] {
        [
            ("instron", self.instron_port),
            ("shaker", self.shaker_port),
            ("clamshell", self.clamshell_port),
        ]
    }

    /// The command address on `port`.
    pub fn command(&self, port: u16) -> SocketAddr {
        SocketAddr::new(self.host, port)
    }

    /// The telemetry address that goes with the command port `port` (a free port for 0).
    pub fn telemetry(&self, port: u16) -> SocketAddr {
        let port = if port == 0 {
            0
        } else {
            port.saturating_add(self.telemetry_offset)
        };
        SocketAddr::new(self.host, port)
    }
}

/// Arguments of `granlab serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Where the twins listen.
    #[command(flatten)]
    pub ports: PortArgs,
    /// Rig size: full (50 mm x 100 mm mould) or small (30 mm x 60 mm).
    #[arg(long, default_value = "full", value_parser = ["full", "small"])]
    pub rig: String,
    /// An instrument definition file replacing a built-in one (repeatable).
    #[arg(long = "instrument", value_name = "FILE")]
    pub instruments: Vec<PathBuf>,
    /// Pacing: realtime, free (as fast as the DEM goes) or a factor (2 = twice real time).
    #[arg(long, default_value = "realtime")]
    pub pace: String,
    /// DEM worker threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Stop after this much simulated time (e.g. "10 s"); default: run until Ctrl-C.
    #[arg(long, value_name = "TIME")]
    pub stop_after: Option<String>,
    /// Record every command, reply, telemetry sample and event to this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
}

fn parse_pace(text: &str) -> Result<Pace, Failure> {
    match text {
        "realtime" => Ok(Pace::RealTime),
        "free" => Ok(Pace::Free),
        other => match other.parse::<f64>() {
            Ok(f) if f > 0.0 && f.is_finite() => Ok(Pace::Factor(f)),
            _ => Err(Failure::Input(format!(
                "--pace {other}: expected realtime, free or a positive factor such as 2"
            ))),
        },
    }
}

/// Runs `granlab serve`.
pub fn run(args: &ServeArgs) -> Result<(), Failure> {
    let pace = parse_pace(&args.pace)?;
    let stop_after = match &args.stop_after {
        Some(t) => Some(
            crate::units::parse(t, crate::units::Dimension::Time)
                .map_err(|e| Failure::Input(format!("--stop-after: {e}")))?,
        ),
        None => None,
    };
    let rig = if args.rig == "small" {
        RigParams::small()
    } else {
        RigParams::default()
    };
    let files =
        InstrumentFiles::read(&args.instruments).map_err(|e| Failure::Input(e.to_string()))?;
    let bench = standard_bench(
        &rig,
        BenchParams {
            threads: args.threads.max(1),
            ..BenchParams::default()
        },
        &files,
    )
    .map_err(|e| Failure::Input(e.to_string()))?;
    let lab = Lab::start(
        bench,
        LabOptions {
            pace,
            report_every: Duration::from_secs(5),
            stop_after,
            record: args.record.clone().map(RecordOptions::new),
            ..LabOptions::default()
        },
    )
    .map_err(|e| Failure::Io(e.to_string()))?;
    let mut endpoints = Vec::new();
    for (name, port) in args.ports.named() {
        let endpoint = lab
            .listen(name, args.ports.command(port), args.ports.telemetry(port))
            .map_err(|e| Failure::Io(e.to_string()))?;
        endpoints.push(endpoint);
    }
    for e in &endpoints {
        crate::outln!("{} listening on {}", e.name, e.command);
    }
    for e in &endpoints {
        eprintln!("{} telemetry on {}", e.name, e.telemetry);
    }
    {
        use std::io::Write;
        let _ = std::io::stdout().flush();
    }
    let stop = lab.stop_flag();
    // SIGINT, SIGTERM or SIGHUP sets the flag; the bench stops at its next tick and
    // finishes the recording.
    lab.runtime().spawn(async move {
        let signal = super::end_signal().await;
        eprintln!("granlab serve: {signal}: stopping");
        stop.store(true, Ordering::Relaxed);
    });
    let ports = lab.health();
    let (_, summary) = lab.wait().map_err(|e| match e {
        ServeError::BlowUp(b) => Failure::Run(b.to_string()),
        other => Failure::Io(other.to_string()),
    })?;
    eprintln!(
        "stopped at t = {:.3} s simulated after {:.1} s; {} lines answered; {} interlocks",
        summary.time, summary.wall, summary.lines, summary.interlocks
    );
    for (name, health) in ports {
        eprintln!("{name}: {health}");
    }
    Ok(())
}
