//! `granlab sim [SCENE.toml] [-o DIR] [--threads N]`: runs a scene file and writes the CSV
//! outputs it asks for under `DIR` (default `out/<scene-stem>/`).
//!
//! Without a scene it runs the built-in default, `scenes/mould-pour.toml` (embedded in the
//! binary). A bad scene file exits with code 2 and a message that names the file, the line,
//! the key and what is allowed; a run that stops (a blow-up, a packing that does not settle)
//! exits with code 1 after flushing the outputs written so far. The last lines printed are a
//! summary: steps, simulated time, wall time, sphere-steps per second, contacts, and where
//! the outputs went.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::Args;

use super::Failure;
use crate::dem::{EngineStats, World};
use crate::scene::build::{build, BuildOptions};
use crate::scene::file::{self, ReadError};
use crate::scene::output::CsvOutputs;
use crate::scene::run::{Event, RunError, Sink};

/// The default scene, as shipped in `scenes/mould-pour.toml`.
pub const DEFAULT_SCENE: &str = include_str!("../../scenes/mould-pour.toml");

/// How messages name the default scene.
pub const DEFAULT_SCENE_NAME: &str = "scenes/mould-pour.toml (built in)";

/// Seconds of wall time between two progress lines.
const PROGRESS_EVERY: Duration = Duration::from_secs(10);

/// Arguments of `granlab sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Scene file (TOML). Default: the built-in scenes/mould-pour.toml.
    pub scene: Option<PathBuf>,
    /// Output folder. Default: out/<scene-stem>/.
    #[arg(short = 'o', long = "out", value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads, 0 = one per core. Default: the scene's simulation.threads.
    #[arg(long)]
    pub threads: Option<usize>,
}

/// The output folder when none is given: `out/<stem>/`.
pub fn default_out_dir(scene: Option<&Path>) -> PathBuf {
    let stem = scene
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "mould-pour".to_string());
    Path::new("out").join(stem)
}

/// Passes samples to the CSV writers and prints progress.
struct Progress {
    out: CsvOutputs,
    started: Instant,
    last: Instant,
}

impl Sink for Progress {
    fn sample(&mut self, world: &World, stats: &EngineStats) -> std::io::Result<()> {
        self.out.sample(world, stats)
    }

    fn event(&mut self, world: &World, event: &Event) {
        let t = world.time;
        match event {
            Event::Placed {
                index,
                count,
                shape,
            } => {
                crate::outln!("t = {t:.4} s: pour[{index}] placed {count} '{shape}' particles")
            }
            Event::Settled { index, time } => {
                crate::outln!("t = {t:.4} s: pour[{index}] settled after {time:.4} s")
            }
            Event::MainPhase { duration, .. } => {
                crate::outln!("t = {t:.4} s: main phase, {duration} s")
            }
            Event::Wall { name, what } => crate::outln!("t = {t:.4} s: wall '{name}' {what}"),
        }
    }

    fn progress(&mut self, world: &World) {
        if self.last.elapsed() >= PROGRESS_EVERY {
            self.last = Instant::now();
            let n = world.bodies.len().max(1) as f64;
            crate::outln!(
                "  t = {:.4} s, step {}, kinetic energy {:.3e} J per body, {} contacts ({:.0} s wall)",
                world.time,
                world.step,
                world.kinetic_energy() / n,
                world.contacts.touching + world.contacts.wall_touching,
                self.started.elapsed().as_secs_f64()
            );
        }
    }

    fn finish(&mut self, world: &World) -> std::io::Result<()> {
        self.out.finish(world)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Runs `granlab sim`.
pub fn run(args: &SimArgs) -> Result<(), Failure> {
    let parsed = match &args.scene {
        Some(path) => file::read(path).map_err(|e| match e {
            ReadError::Io { .. } => Failure::Io(format!("sim: {e}")),
            ReadError::Scene(e) => Failure::Input(e.to_string()),
        })?,
        None => file::parse(DEFAULT_SCENE_NAME, DEFAULT_SCENE)
            .map_err(|e| Failure::Input(e.to_string()))?,
    };
    let mut scene = build(
        &parsed,
        &BuildOptions {
            threads: args.threads,
        },
    )
    .map_err(|e| Failure::Input(e.to_string()))?;
    for w in &scene.warnings {
        eprintln!("granlab: warning: {w}");
    }
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(args.scene.as_deref()));
    let out = CsvOutputs::create(&dir, &scene)
        .map_err(|e| Failure::Io(format!("sim: creating outputs in {}: {e}", dir.display())))?;
    crate::outln!(
        "scene {}{}",
        scene.file,
        scene
            .title
            .as_deref()
            .map(|t| format!(": {t}"))
            .unwrap_or_default()
    );
    crate::outln!(
        "{} bodies placed, {} to pour; dt = {:.3e} s ({:.3} Rayleigh times); main phase {} s; {} threads",
        scene.world.bodies.len(),
        scene.pours.iter().map(|p| p.params.count).sum::<usize>(),
        scene.dt(),
        scene.dt() / scene.rayleigh_time,
        scene.duration,
        scene.pipeline.threads()
    );
    let files: Vec<String> = out
        .files()
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let started = Instant::now();
    let mut sink = Progress {
        out,
        started,
        last: started,
    };
    let result = scene.run(&mut sink);
    let wall = started.elapsed().as_secs_f64();
    let summary = match result {
        Ok(s) => s,
        Err(RunError::Io(e)) => {
            return Err(Failure::Io(format!(
                "sim: writing outputs in {}: {e}",
                dir.display()
            )))
        }
        Err(e @ RunError::Pour { .. }) => {
            return Err(Failure::Input(format!("{}: {e}", scene.file)))
        }
        Err(e) => {
            return Err(Failure::Run(format!(
                "{}: {e}\n(outputs up to the last sample are in {})",
                scene.file,
                dir.display()
            )))
        }
    };
    crate::outln!(
        "steps={} simulated_s={:.6} main_phase_from_s={:.6} wall_s={:.2} sphere_steps_per_s={:.3e}",
        summary.steps,
        summary.time,
        summary.main_start,
        wall,
        summary.sphere_steps as f64 / wall.max(1e-9)
    );
    crate::outln!(
        "bodies={} spheres={} contacts={} wall_contacts={} rebuilds={} samples={}",
        summary.bodies,
        summary.spheres,
        summary.pair_contacts,
        summary.wall_contacts,
        summary.rebuilds,
        summary.samples
    );
    crate::outln!("outputs: {}", files.join(" "));
    Ok(())
}
