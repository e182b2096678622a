//! `granlab campaign FILE [--engine local|slurm] [-o DIR]`: runs a campaign file (a grid of
//! runs, see [`crate::campaign`]) on this machine or as a Slurm job array, and resumes it
//! when run again; `granlab campaign status DIR` says where it stands.
//!
//! Exit codes: 0 when every run is done (`ok`, `specimen-failed` or `guard`: the physics'
//! answers); 1 when some are not (an error, killed, stopped: the same command again runs
//! them); 2 a bad campaign file or flag; 3 a folder that cannot be written. `status`: 0
//! when every run is done, 1 when some are not.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, Subcommand};

use super::Failure;
use crate::campaign::{
    self, plan::ResourceFlags, slurm::SlurmOptions, CampaignError, Engine, Layout,
};

/// Arguments of `granlab campaign`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct CampaignArgs {
    /// `status DIR` (or the hidden `task`, which a Slurm array task runs).
    #[command(subcommand)]
    pub action: Option<Action>,
    /// The campaign file (TOML; `campaigns/` has examples).
    #[arg(required = true)]
    pub file: Option<PathBuf>,
    /// The campaign folder (default: the file's `[campaign] output`, else
    /// `recordings/<name>`).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Where the runs are made: this machine, or a Slurm cluster (one job array).
    #[arg(long, value_enum, default_value = "local")]
    pub engine: Engine,
    /// Runs at once on this machine (default: cores / threads).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// DEM threads of each run (default: the file's `threads`, else `cpus`, else 1).
    #[arg(long)]
    pub threads: Option<usize>,
    /// CPUs of each Slurm task (`--cpus-per-task`; default: the file's, else threads).
    #[arg(long)]
    pub cpus: Option<usize>,
    /// Memory of each Slurm task, e.g. `4GB` (`--mem`).
    #[arg(long)]
    pub memory: Option<String>,
    /// Time limit of each Slurm task, e.g. `"2 h"` (`--time`).
    #[arg(long)]
    pub time: Option<String>,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// At most this many Slurm tasks at once (`--array=...%N`).
    #[arg(long)]
    pub max_tasks: Option<usize>,
    /// One more `sbatch` argument, e.g. `--sbatch-arg=--account=lab` (repeatable).
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// Seconds between two looks at the Slurm queue.
    #[arg(long, default_value_t = 5.0)]
    pub poll: f64,
    /// The granlab binary as the cluster's nodes see it (default: this one).
    #[arg(long)]
    pub task_exe: Option<PathBuf>,
    /// Make no reports at the end.
    #[arg(long)]
    pub no_reports: bool,
    /// Print the runs the file expands into (id and --set values) and exit.
    #[arg(long)]
    pub dry_run: bool,
}

/// `granlab campaign status DIR`, and the task a Slurm array runs.
#[derive(Debug, Subcommand)]
pub enum Action {
    /// Say where a campaign stands: each run's status, wall time, state hash and reason.
    Status {
        /// The campaign folder.
        dir: PathBuf,
    },
    /// Make run INDEX of an id list (what a Slurm array task runs).
    #[command(hide = true)]
    Task {
        /// The campaign folder.
        dir: PathBuf,
        /// The list of run ids (`slurm/array-N.ids`).
        #[arg(long)]
        ids: PathBuf,
        /// The index into it (`$SLURM_ARRAY_TASK_ID`).
        #[arg(long)]
        index: usize,
    },
}

fn failure(e: CampaignError) -> Failure {
    match e {
        e if e.is_input() => Failure::Input(e.to_string()),
        e @ CampaignError::Io { .. } => Failure::Io(e.to_string()),
        e => Failure::Run(e.to_string()),
    }
}

fn exe() -> Result<PathBuf, Failure> {
    std::env::current_exe().map_err(|e| Failure::Io(format!("the granlab binary's path: {e}")))
}

/// Runs `granlab campaign`.
pub fn run(args: &CampaignArgs) -> Result<(), Failure> {
    match &args.action {
        Some(Action::Status { dir }) => {
            let layout = Layout::new(dir);
            let m = campaign::status::status(&layout).map_err(failure)?;
            crate::out!("{}", campaign::status::render(&layout, &m));
            return if m.runs.iter().all(|r| r.status.is_done()) {
                Ok(())
            } else {
                Err(Failure::Run(format!("not done: {}", m.summary())))
            };
        }
        Some(Action::Task { dir, ids, index }) => {
            let stop = super::stop_on_ctrl_c();
            let r = campaign::slurm::run_task(&Layout::new(dir), ids, *index, exe()?, &stop)
                .map_err(failure)?;
            let status = r.status.unwrap_or(campaign::Status::Error);
            crate::outln!(
                "run {} {} in {:.1} s{}",
                r.id,
                status.word(),
                r.wall_s,
                r.reason.map(|w| format!(": {w}")).unwrap_or_default()
            );
            return if status.is_done() {
                Ok(())
            } else {
                Err(Failure::Run(format!("run {} did not finish", r.id)))
            };
        }
        None => {}
    }
    let Some(file) = &args.file else {
        return Err(Failure::Input("a campaign file is needed".into()));
    };
    if !(args.poll > 0.0 && args.poll <= 3600.0) {
        return Err(Failure::Input(format!(
            "--poll {}: seconds from above 0 to 3600",
            args.poll
        )));
    }
    for (flag, v) in [
        ("--jobs", args.jobs),
        ("--threads", args.threads),
        ("--cpus", args.cpus),
        ("--max-tasks", args.max_tasks),
    ] {
        if v == Some(0) {
            return Err(Failure::Input(format!("{flag} must be at least 1")));
        }
    }
    let exe = exe()?;
    let options = campaign::CampaignOptions {
        file: file.clone(),
        output: args.output.clone(),
        engine: args.engine,
        jobs: args.jobs,
        resources: ResourceFlags {
            threads: args.threads,
            cpus: args.cpus,
            memory: args.memory.clone(),
            time: args.time.clone(),
            partition: args.partition.clone(),
        },
        exe: exe.clone(),
        slurm: SlurmOptions {
            exe: args.task_exe.clone().unwrap_or(exe),
            poll: Duration::from_secs_f64(args.poll),
            max_parallel: args.max_tasks,
            sbatch_args: args.sbatch_args.clone(),
        },
        reports: !args.no_reports,
    };
    if args.dry_run {
        let (layout, plan, _) = campaign::run::prepare(&options).map_err(failure)?;
        crate::outln!(
            "campaign {}: {} runs into {} ({} DEM thread(s) a run)",
            plan.name,
            plan.runs.len(),
            layout.root.display(),
            plan.resources.threads
        );
        for r in &plan.runs {
            crate::outln!("  {}  {} {}", r.id, r.procedure, r.sets.join(" "));
        }
        for r in &plan.reports {
            crate::outln!("  report {}: {} runs", r.name, r.runs.len());
        }
        return Ok(());
    }
    let stop = super::stop_on_ctrl_c();
    let outcome = campaign::run::run(&options, &stop).map_err(failure)?;
    let m = &outcome.manifest;
    crate::outln!(
        "campaign={} dir={} runs={} ran={} kept={} {} manifest={}",
        m.campaign,
        outcome.dir.display(),
        m.runs.len(),
        outcome.ran,
        outcome.kept,
        m.counts
            .iter()
            .map(|(k, n)| format!("{k}={n}"))
            .collect::<Vec<_>>()
            .join(" "),
        outcome.dir.join("manifest.json").display()
    );
    if outcome.stopped {
        return Err(Failure::Run(format!(
            "stopped by the user: {}; run the campaign again to go on",
            m.summary()
        )));
    }
    let not_done: Vec<&campaign::manifest::ManifestRun> =
        m.runs.iter().filter(|r| !r.status.is_done()).collect();
    if !not_done.is_empty() {
        return Err(Failure::Run(format!(
            "{} of {} runs did not finish ({}); run the campaign again to run them again; `granlab campaign status {}` lists them",
            not_done.len(),
            m.runs.len(),
            not_done
                .iter()
                .map(|r| format!("{} {}", r.id, r.status.word()))
                .collect::<Vec<_>>()
                .join(", "),
            outcome.dir.display()
        )));
    }
    Ok(())
}
