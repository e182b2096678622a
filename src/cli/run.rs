//! `granlab run [PROCEDURE] [--set key=value ...] [-o FILE]`: runs a procedure against the
//! twins in simulation time and records it. With no arguments: the uniaxial compression of
//! a Z column on the small rig (a few minutes on two cores), recorded under `recordings/`.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use clap::Args;

use crate::lab::setup::InstrumentFiles;
use crate::procedure::params::{self, Value};
use crate::procedure::{self, runner, Procedure, RunOptions};

use super::Failure;

/// Arguments of `granlab run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// A shipped procedure (compression, column, bending, vibration, pull) or a .rhai file.
    #[arg(default_value = runner::DEFAULT)]
    pub procedure: String,
    /// Sets a parameter: `--set eps0=0.05` (repeatable; `--list` shows them).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The recording to write (default: recordings/<procedure>-seed<seed>-<UTC time>.mcap).
    /// With trials > 1, `-trial<k>` is added before the extension.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// DEM worker threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// DEM snapshots per second of simulation time (0: only those the procedure takes).
    #[arg(long, default_value_t = 10.0)]
    pub snapshot_rate: f64,
    /// Engine statistics per second of simulation time (0: none).
    #[arg(long, default_value_t = 100.0)]
    pub stats_rate: f64,
    /// Replaces a built-in instrument definition (repeatable).
    #[arg(long = "instrument", value_name = "FILE")]
    pub instruments: Vec<PathBuf>,
    /// No progress bar and no log on stderr.
    #[arg(short, long)]
    pub quiet: bool,
    /// Lists the shipped procedures and the parameters of this one, and exits.
    #[arg(long)]
    pub list: bool,
    /// The most script operations the procedure may take (a runaway `loop {}` ends with an
    /// error at its line).
    #[arg(long, value_name = "N", default_value_t = runner::MAX_OPERATIONS)]
    pub max_operations: u64,
    /// The most wall-clock time a run may take (e.g. "2 h", "90 s"; "0 s": no limit).
    #[arg(long, value_name = "TIME", default_value = "24 h")]
    pub max_wall: String,
}

/// `YYYYmmdd-HHMMSS` of the current UTC time.
fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

fn list(p: &Procedure, specs: &[params::ParamSpec]) {
    crate::outln!("shipped procedures:");
    for (name, file, _) in runner::BUILTIN {
        crate::outln!("  {name:<12} {file}");
    }
    crate::outln!();
    crate::outln!("parameters of {} ({}):", p.name, p.file);
    for s in specs {
        crate::outln!(
            "  {:<12} default {:<8} {}{}",
            s.name,
            s.default.to_string(),
            s.allowed(),
            if s.doc.is_empty() {
                String::new()
            } else {
                format!(": {}", s.doc)
            }
        );
    }
}

/// Adds `-trial<k>` before the extension.
fn trial_path(path: &std::path::Path, k: i64) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    path.with_file_name(format!("{stem}-trial{k}{ext}"))
}

/// Runs `granlab run`.
pub fn run(args: &RunArgs) -> Result<(), Failure> {
    let input = |e: procedure::ProcedureError| Failure::Input(e.to_string());
    let p = Procedure::load(&args.procedure).map_err(input)?;
    let compiled = procedure::compile(&p).map_err(input)?;
    if args.list {
        list(&p, &compiled.params);
        return Ok(());
    }
    let values = params::resolve(&compiled.params, &p.name, &args.set).map_err(Failure::Input)?;
    if !(args.snapshot_rate >= 0.0 && args.stats_rate >= 0.0) {
        return Err(Failure::Input(
            "--snapshot-rate and --stats-rate must be >= 0".into(),
        ));
    }
    if args.threads == 0 {
        return Err(Failure::Input("--threads must be at least 1".into()));
    }
    let instruments =
        InstrumentFiles::read(&args.instruments).map_err(|e| Failure::Input(e.to_string()))?;
    let trials = match values.get("trials") {
        Some(Value::Int(n)) => *n,
        _ => 1,
    };
    let seed = match values.get("seed") {
        Some(Value::Int(s)) => Some(*s),
        _ => None,
    };
    let output = args.output.clone().unwrap_or_else(|| {
        let seed = seed.map(|s| format!("-seed{s}")).unwrap_or_default();
        PathBuf::from("recordings").join(format!("{}{seed}-{}.mcap", p.name, utc_stamp()))
    });
    if trials < 1 {
        return Err(Failure::Input(format!("trials = {trials}: at least 1")));
    }
    let max_wall = crate::units::parse(&args.max_wall, crate::units::Dimension::Time)
        .ok()
        .filter(|t| t.is_finite() && *t >= 0.0)
        .ok_or_else(|| {
            Failure::Input(format!(
                "--max-wall {}: expected a time of at least 0, such as \"2 h\" or \"90 s\"",
                args.max_wall
            ))
        })?;
    let max_wall = (max_wall > 0.0).then(|| std::time::Duration::from_secs_f64(max_wall));
    let stop = super::stop_on_ctrl_c();
    let mut failed = None;
    for k in 0..trials {
        let mut values = values.clone();
        if let (Some(s), true) = (seed, trials > 1) {
            let Some(seed) = s.checked_add(k) else {
                return Err(Failure::Input(format!("seed {s} + trial {k} overflows")));
            };
            values.insert("seed".into(), Value::Int(seed));
        }
        let path = if trials > 1 {
            trial_path(&output, k + 1)
        } else {
            output.clone()
        };
        let mut options = RunOptions::new(&path);
        options.threads = args.threads;
        options.snapshot_rate = args.snapshot_rate;
        options.stats_rate = args.stats_rate;
        options.progress = !args.quiet;
        options.echo = !args.quiet;
        options.instruments = instruments.clone();
        options.stop = stop.clone();
        options.max_operations = args.max_operations;
        options.max_wall = max_wall;
        if trials > 1 && !args.quiet {
            eprintln!("trial {} of {trials}", k + 1);
        }
        let outcome = procedure::run(&p, &compiled, &values, &options).map_err(|e| {
            if e.is_input() {
                Failure::Input(e.to_string())
            } else {
                Failure::Run(e.to_string())
            }
        })?;
        let rtf = if outcome.wall_s > 0.0 {
            outcome.sim_time / outcome.wall_s
        } else {
            0.0
        };
        let (result, why) = match (&outcome.error, &outcome.specimen) {
            (Some(procedure::ProcedureError::Guard(e)), _) => ("guard", Some(e.clone())),
            (Some(e), _) => ("error", Some(e.to_string())),
            (None, Some(reason)) => ("specimen-failed", Some(reason.clone())),
            (None, None) => ("ok", None),
        };
        crate::outln!(
            "procedure={} recording={} sim_s={:.4} wall_s={:.1} rtf={:.4} steps={} rested={} messages={} state_hash={:016x} result={result}{}",
            p.name,
            path.display(),
            outcome.sim_time,
            outcome.wall_s,
            rtf,
            outcome.steps,
            outcome.skipped,
            outcome.recording.total_messages,
            outcome.state_hash,
            why.as_ref()
                .map(|w| format!(" reason={:?}", w.lines().next().unwrap_or_default()))
                .unwrap_or_default()
        );
        let held = |e: String| {
            format!(
                "{e}\n(the recording {} holds everything up to here)",
                path.display()
            )
        };
        match (outcome.error, outcome.specimen) {
            (Some(procedure::ProcedureError::Guard(e)), _) => {
                failed = Some(Failure::Guard(held(e)));
                break;
            }
            (Some(e), _) => {
                failed = Some(Failure::Run(held(e.to_string())));
                break;
            }
            (None, Some(reason)) => {
                // The next trial may stand: go on, and report the failure at the end.
                failed = Some(Failure::Specimen(format!(
                    "the specimen failed: {reason} ({})",
                    path.display()
                )));
            }
            (None, None) => {}
        }
        if stop.load(Ordering::Relaxed) {
            break;
        }
    }
    match failed {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
