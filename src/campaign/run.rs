//! A campaign from start to end: the file read and expanded, the folder written (the plan
//! and one spec per run), the runs that are not done handed to an engine, the manifest
//! gathered and the reports made.
//!
//! Resuming is the same command again: a run whose result is the physics' answer (`ok`,
//! `specimen-failed`, `guard`) and whose recording is whole is kept; every other run (not
//! made, an error, killed, stopped, a truncated recording) is made again. A run that some
//! other process is making now (its log is locked) is left to it.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use super::layout::{write_atomic, Layout};
use super::manifest::{self, Manifest, RunResult, Status};
use super::plan::{self, Plan, ResourceFlags};
use super::slurm::{self, SlurmOptions};
use super::task::TaskOptions;
use super::{file, local, report, CampaignError};

/// Which engine makes the runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// This machine, several runs at once.
    Local,
    /// A Slurm cluster: one job array.
    Slurm,
}

/// How a campaign is run.
#[derive(Clone, Debug)]
pub struct CampaignOptions {
    /// The campaign file.
    pub file: PathBuf,
    /// The folder (default: the file's `[campaign] output`, else `recordings/<name>`).
    pub output: Option<PathBuf>,
    /// The engine.
    pub engine: Engine,
    /// Runs at once (local; default: cores / threads).
    pub jobs: Option<usize>,
    /// Resources replacing the file's.
    pub resources: ResourceFlags,
    /// The `granlab` binary that makes runs and reports here.
    pub exe: PathBuf,
    /// Slurm's options.
    pub slurm: SlurmOptions,
    /// Make the reports at the end (default: true).
    pub reports: bool,
}

/// What a campaign did.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The folder.
    pub dir: PathBuf,
    /// The manifest at the end.
    pub manifest: Manifest,
    /// Runs made now.
    pub ran: usize,
    /// Runs kept from before.
    pub kept: usize,
    /// Whether it was stopped.
    pub stopped: bool,
}

/// Reads and expands the campaign file; returns the folder's layout and the plan.
pub fn prepare(options: &CampaignOptions) -> Result<(Layout, Plan, String), CampaignError> {
    let name = options.file.display().to_string();
    let text =
        std::fs::read_to_string(&options.file).map_err(|e| CampaignError::io(&options.file, e))?;
    let parsed = file::parse(&name, &text)?;
    let plan = plan::expand(&parsed, &options.file, &options.resources)?;
    let dir = options
        .output
        .clone()
        .or_else(|| plan.output.clone().map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("recordings").join(&plan.name));
    Ok((Layout::new(dir), plan, text))
}

/// Writes the plan into the folder: `campaign.toml`, `plan.json`, `runs/ID.json`.
pub fn write_plan(layout: &Layout, plan: &Plan, text: &str) -> Result<(), CampaignError> {
    layout
        .create()
        .map_err(|e| CampaignError::io(&layout.root, e))?;
    let io = |p: PathBuf| move |e| CampaignError::io(&p, e);
    write_atomic(&layout.campaign_file(), text.as_bytes()).map_err(io(layout.campaign_file()))?;
    let json = serde_json::to_string_pretty(plan).expect("a plan serializes");
    write_atomic(&layout.plan(), json.as_bytes()).map_err(io(layout.plan()))?;
    for spec in &plan.runs {
        let json = serde_json::to_string_pretty(spec).expect("a run serializes");
        let path = layout.spec(&spec.id);
        if std::fs::read_to_string(&path).ok().as_deref() != Some(json.as_str()) {
            write_atomic(&path, json.as_bytes()).map_err(io(path.clone()))?;
        }
    }
    Ok(())
}

/// Reads `plan.json` of a campaign folder.
pub fn read_plan(layout: &Layout) -> Result<Plan, CampaignError> {
    let path = layout.plan();
    let text = std::fs::read_to_string(&path).map_err(|e| CampaignError::Folder {
        path: path.display().to_string(),
        message: format!("not a campaign folder ({e})"),
    })?;
    serde_json::from_str(&text).map_err(|e| CampaignError::Folder {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Runs a campaign: see the [module docs](self). `stop` (Ctrl-C) stops it: the running
/// runs finish their recordings, the manifest is written.
pub fn run(options: &CampaignOptions, stop: &Arc<AtomicBool>) -> Result<Outcome, CampaignError> {
    let (layout, plan, text) = prepare(options)?;
    write_plan(&layout, &plan, &text)?;
    let write_manifest = |m: &Manifest| {
        let _ = m.write(&layout);
    };
    let mut todo: Vec<usize> = Vec::new();
    let mut kept = 0;
    let mut elsewhere = 0;
    for (k, spec) in plan.runs.iter().enumerate() {
        match manifest::state(&layout, &spec.id).0 {
            s if s.is_done() => kept += 1,
            Status::Running => elsewhere += 1,
            _ => todo.push(k),
        }
    }
    eprintln!(
        "campaign {}: {} runs in {}: {kept} done before, {} to run{} ({} engine, {} DEM thread{} a run)",
        plan.name,
        plan.runs.len(),
        layout.root.display(),
        todo.len(),
        if elsewhere > 0 {
            format!(", {elsewhere} running in another process")
        } else {
            String::new()
        },
        match options.engine {
            Engine::Local => "local",
            Engine::Slurm => "slurm",
        },
        plan.resources.threads,
        if plan.resources.threads == 1 { "" } else { "s" },
    );
    write_manifest(&Manifest::gather(&layout, &plan));
    let mut ran = 0;
    match options.engine {
        Engine::Local => {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            let jobs = local::share(cores, options.jobs, plan.resources.threads);
            let task = TaskOptions {
                exe: options.exe.clone(),
                engine: "local".into(),
                forward_stop: true,
            };
            let results = local::run(&layout, &plan.runs, &todo, jobs, &task, stop, |_, _| {
                write_manifest(&Manifest::gather(&layout, &plan));
            });
            ran = results.iter().filter(|r| matches!(r, Some(Ok(_)))).count();
        }
        Engine::Slurm => {
            // Jobs of an earlier start that Slurm still runs: followed, not submitted again.
            for job in slurm::jobs(&layout) {
                let active = slurm::queue_states(&job.id)
                    .is_some_and(|s| s.values().any(|st| !slurm::terminal(st)));
                if active {
                    eprintln!("campaign: job {} of an earlier start is still queued or running: following it", job.id);
                    let states = follow(&job, options, stop);
                    slurm::collect(&layout, &job, &states);
                }
            }
            let todo: Vec<String> = todo
                .iter()
                .map(|&k| plan.runs[k].id.clone())
                .filter(|id| {
                    let s = manifest::state(&layout, id).0;
                    !s.is_done() && s != Status::Running
                })
                .collect();
            if !todo.is_empty() && !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let job =
                    slurm::submit(&layout, &plan.name, &todo, &plan.resources, &options.slurm)?;
                eprintln!(
                    "campaign: submitted job array {} ({} tasks) with sbatch; slurm/array-*.sh is its script",
                    job.id,
                    todo.len()
                );
                let states = follow(&job, options, stop);
                ran = slurm::collect(&layout, &job, &states).len();
            }
        }
    }
    let mut manifest = Manifest::gather(&layout, &plan);
    let stopped = stop.load(std::sync::atomic::Ordering::Relaxed);
    if options.reports && !stopped {
        manifest.reports = report::make(&layout, &plan, &manifest, &options.exe);
        for (name, word) in &manifest.reports {
            eprintln!("campaign: report {name}: {word}");
        }
    }
    write_manifest(&manifest);
    Ok(Outcome {
        dir: layout.root.clone(),
        manifest,
        ran,
        kept,
        stopped,
    })
}

/// Follows a Slurm job, with a line as each task changes state.
fn follow(
    job: &slurm::Job,
    options: &CampaignOptions,
    stop: &AtomicBool,
) -> std::collections::BTreeMap<usize, String> {
    let total = job.ids.len();
    let mut ended = 0;
    slurm::follow(job, options.slurm.poll, stop, |k, state| {
        if slurm::terminal(state) {
            ended += 1;
        }
        let id = job.ids.get(k).map_or("?", String::as_str);
        eprintln!(
            "campaign: {id} {state} (job {}_{k}; {ended} of {total} tasks ended)",
            job.id
        );
    })
}

/// A run's line in a summary: `ID status wall reason`.
pub fn run_line(id: &str, status: Status, result: Option<&RunResult>) -> String {
    let wall = result.map_or(String::new(), |r| format!("{:.1} s", r.wall_s));
    let hash = result
        .and_then(|r| r.state_hash.clone())
        .unwrap_or_default();
    let why = result
        .and_then(|r| r.reason.clone())
        .filter(|_| status != Status::Ok)
        .unwrap_or_default();
    format!(
        "{id:<44} {:<16} {wall:>9}  {hash:<16}  {why}",
        status.word()
    )
}
