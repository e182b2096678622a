//! `granlab bench --scene NAME [--threads N] [--steps N]`: times the stepping of a settled
//! benchmark scene and prints, as its last line,
//! `scene=NAME spheres=N steps=N wall_s=X sphere_steps_per_s=Y state_hash=H`.
//!
//! The settled bed is prepared first (untimed) and cached under the user's cache directory
//! (`$XDG_CACHE_HOME/granlab` or `~/.cache/granlab`; `--no-cache` skips it), so repeated
//! benches start from the identical state. A snapshot restores the state bit for bit, so the
//! state hash does not depend on whether the cache was used.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::Failure;
use crate::dem::Pipeline;
use crate::scene::bench::{container_world, prepare, BenchScene};
use crate::scene::{lammps, snapshot};

/// Bumped whenever the physics or the scene definitions change, so that stale cached beds
/// are not reused.
const CACHE_VERSION: u32 = 8;

/// Arguments of `granlab bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Scene: spheres-20k or z-1000.
    #[arg(long, default_value = "spheres-20k")]
    pub scene: String,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Steps to time.
    #[arg(long, default_value_t = 20_000)]
    pub steps: u64,
    /// Seed of the initial configuration.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the settled bed as a LAMMPS data file here before timing.
    #[arg(long)]
    pub export_lammps: Option<PathBuf>,
    /// Prepare the settled bed from scratch and do not cache it.
    #[arg(long)]
    pub no_cache: bool,
    /// Also print the wall time per part of the step, in ns per sphere-step (before the
    /// last line).
    #[arg(long)]
    pub profile: bool,
}

fn cache_path(scene: BenchScene, seed: u64) -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    Some(base.join("granlab").join(format!(
        "{}-seed{}-v{}.snap",
        scene.name(),
        seed,
        CACHE_VERSION
    )))
}

/// Runs the bench.
pub fn run(args: &BenchArgs) -> Result<(), Failure> {
    let scene = BenchScene::from_name(&args.scene).ok_or_else(|| {
        let names: Vec<_> = BenchScene::ALL.iter().map(|s| s.name()).collect();
        Failure::Input(format!(
            "bench: unknown scene '{}'; allowed: {}",
            args.scene,
            names.join(", ")
        ))
    })?;
    let mut pipeline = Pipeline::new(args.threads);
    let cache = if args.no_cache {
        None
    } else {
        cache_path(scene, args.seed)
    };
    let mut world = None;
    if let Some(path) = &cache {
        if let Ok(bytes) = std::fs::read(path) {
            let mut w = container_world();
            crate::scene::bench::add_templates(&mut w, scene);
            match snapshot::restore(&mut w, &bytes) {
                Ok(()) => {
                    println!("settled bed read from {}", path.display());
                    world = Some(w);
                }
                Err(e) => eprintln!("granlab: ignoring cached bed {}: {e}", path.display()),
            }
        }
    }
    let mut world = match world {
        Some(w) => w,
        None => {
            println!(
                "preparing {} (seed {}): pour and settle, not timed",
                scene.name(),
                args.seed
            );
            let t0 = Instant::now();
            let w = prepare(scene, args.seed, &mut pipeline)
                .map_err(|e| Failure::Run(format!("bench: preparing {}: {e}", scene.name())))?;
            println!(
                "prepared in {:.1} s wall, {:.3} s simulated, {} steps",
                t0.elapsed().as_secs_f64(),
                w.time,
                w.step
            );
            if let Some(path) = &cache {
                let written = path
                    .parent()
                    .map(std::fs::create_dir_all)
                    .transpose()
                    .and_then(|_| std::fs::write(path, snapshot::to_bytes(&w)));
                if let Err(e) = written {
                    eprintln!(
                        "granlab: could not cache the bed at {}: {e}",
                        path.display()
                    );
                }
            }
            w
        }
    };
    if let Some(path) = &args.export_lammps {
        let text = lammps::data_file(&world, scene.name(), 1e-3);
        std::fs::write(path, text)
            .map_err(|e| Failure::Io(format!("bench: writing {}: {e}", path.display())))?;
        println!("LAMMPS data file written to {}", path.display());
    }
    let n = world.spheres.len();
    let rebuilds0 = pipeline.stats.rebuilds;
    pipeline.profile = args.profile;
    pipeline.stats.phases = Default::default();
    let t0 = Instant::now();
    pipeline
        .run(&mut world, args.steps)
        .map_err(|e| Failure::Run(format!("bench: {}: {e}", scene.name())))?;
    let wall = t0.elapsed().as_secs_f64();
    let rate = (n as f64 * args.steps as f64) / wall;
    println!(
        "threads={} dt={:.3e} rebuilds={} kinetic_energy={:.4e}",
        pipeline.threads(),
        world.dt(),
        pipeline.stats.rebuilds - rebuilds0,
        world.kinetic_energy()
    );
    if args.profile {
        let p = pipeline.stats.phases;
        let per = |d: std::time::Duration| d.as_secs_f64() * 1e9 / (n as f64 * args.steps as f64);
        let timed = p.kick_drift + p.rebuild + p.contacts + p.bodies;
        println!(
            "ns_per_sphere_step: kick_drift={:.1} rebuild={:.1} contacts={:.1} bodies={:.1} other={:.1}",
            per(p.kick_drift),
            per(p.rebuild),
            per(p.contacts),
            per(p.bodies),
            per(std::time::Duration::from_secs_f64(wall).saturating_sub(timed))
        );
    }
    println!(
        "contacts={} contacts_per_sphere={:.4} wall_contacts={}",
        world.contacts.touching,
        world.contacts.touching as f64 / n.max(1) as f64,
        world.contacts.wall_touching
    );
    println!(
        "scene={} spheres={} steps={} wall_s={:.3} sphere_steps_per_s={:.4e} state_hash={:016x}",
        scene.name(),
        n,
        args.steps,
        wall,
        rate,
        world.state_hash()
    );
    Ok(())
}
