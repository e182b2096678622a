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
const CACHE_VERSION: u32 = 10;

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
    /// Turn the settled bed's particles flexible (beads held by bonds, `World::make_bodies_flexible`)
    /// before timing: the z-1000 scene only.
    #[arg(long)]
    pub flexible: bool,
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
                    crate::outln!("settled bed read from {}", path.display());
                    world = Some(w);
                }
                Err(e) => eprintln!("granlab: ignoring cached bed {}: {e}", path.display()),
            }
        }
    }
    let mut world = match world {
        Some(w) => w,
        None => {
            crate::outln!(
                "preparing {} (seed {}): pour and settle, not timed",
                scene.name(),
                args.seed
            );
            let t0 = Instant::now();
            let w = prepare(scene, args.seed, &mut pipeline)
                .map_err(|e| Failure::Run(format!("bench: preparing {}: {e}", scene.name())))?;
            crate::outln!(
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
        crate::outln!("LAMMPS data file written to {}", path.display());
    }
    if args.flexible {
        let template = crate::dem::TemplateId(0);
        if world.templates.first().is_none_or(|t| t.spheres.len() < 2) {
            return Err(Failure::Input(format!(
                "bench: --flexible needs a scene of particles made of several spheres (z-1000), not {}",
                scene.name()
            )));
        }
        let turned = world
            .make_bodies_flexible(template)
            .map_err(|e| Failure::Run(format!("bench: making {} flexible: {e}", scene.name())))?;
        crate::outln!("{turned} particles made flexible");
    }
    let n = world.spheres.len();
    let (rebuilds0, renewals0) = (pipeline.stats.rebuilds, pipeline.stats.near_renewals);
    pipeline.profile = args.profile;
    pipeline.stats.phases = Default::default();
    let cpu0 = cpu_times();
    let t0 = Instant::now();
    pipeline
        .run(&mut world, args.steps)
        .map_err(|e| Failure::Run(format!("bench: {}: {e}", scene.name())))?;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = cpu0
        .zip(cpu_times())
        .and_then(|(a, b)| CpuShares::between(&a, &b));
    let rate = (n as f64 * args.steps as f64) / wall;
    crate::outln!(
        "threads={} dt={:.3e} rebuilds={} near_renewals={} kinetic_energy={:.4e}",
        pipeline.threads(),
        world.dt(),
        pipeline.stats.rebuilds - rebuilds0,
        pipeline.stats.near_renewals - renewals0,
        world.kinetic_energy()
    );
    if args.profile {
        let p = pipeline.stats.phases;
        let per = |d: std::time::Duration| d.as_secs_f64() * 1e9 / (n as f64 * args.steps as f64);
        let timed = p.kick_drift + p.rebuild + p.contacts + p.bodies + p.bonds;
        crate::outln!(
            "ns_per_sphere_step: kick_drift={:.1} rebuild={:.1} contacts={:.1} bodies={:.1} bonds={:.1} other={:.1}",
            per(p.kick_drift),
            per(p.rebuild),
            per(p.contacts),
            per(p.bodies),
            per(p.bonds),
            per(std::time::Duration::from_secs_f64(wall).saturating_sub(timed))
        );
    }
    if let Some(c) = cpu {
        // On a shared host (a VM) the same binary can run twice as slow from one minute to
        // the next: this says how busy the machine was while the bench ran.
        crate::outln!(
            "cpu_during_run: user={:.0}% system={:.0}% idle={:.0}% steal={:.0}% (all CPUs, /proc/stat)",
            c.user, c.system, c.idle, c.steal
        );
    }
    crate::outln!(
        "contacts={} contacts_per_sphere={:.4} wall_contacts={}",
        world.contacts.touching,
        world.contacts.touching as f64 / n.max(1) as f64,
        world.contacts.wall_touching
    );
    crate::outln!(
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

/// Time the CPUs spent in each state, summed over all CPUs, in clock ticks: `user nice system
/// idle iowait irq softirq steal`, the first eight fields of `/proc/stat`'s `cpu` line.
type CpuTicks = [u64; 8];

/// [`CpuTicks`] now, where the system has a `/proc/stat` (Linux).
fn cpu_times() -> Option<CpuTicks> {
    parse_cpu_line(&std::fs::read_to_string("/proc/stat").ok()?)
}

/// The ticks of the `cpu` line (the first) of `/proc/stat`'s text.
fn parse_cpu_line(text: &str) -> Option<CpuTicks> {
    let mut fields = text.lines().next()?.split_whitespace();
    if fields.next()? != "cpu" {
        return None;
    }
    let mut ticks = [0; 8];
    for t in ticks.iter_mut() {
        *t = fields.next()?.parse().ok()?;
    }
    Some(ticks)
}

/// How the CPUs' time between two readings divided, in percent.
#[derive(Clone, Copy, Debug, PartialEq)]
struct CpuShares {
    /// User code (with niced).
    user: f64,
    /// The kernel (with interrupts).
    system: f64,
    /// Idle (with waiting for I/O).
    idle: f64,
    /// Taken by the hypervisor for other guests while this one had work.
    steal: f64,
}

impl CpuShares {
    /// The shares from reading `a` to reading `b`; None when no tick passed.
    fn between(a: &CpuTicks, b: &CpuTicks) -> Option<CpuShares> {
        let d: [f64; 8] = std::array::from_fn(|k| b[k].saturating_sub(a[k]) as f64);
        let total: f64 = d.iter().sum();
        if total <= 0.0 {
            return None;
        }
        let pct = |x: f64| 100.0 * x / total;
        Some(CpuShares {
            user: pct(d[0] + d[1]),
            system: pct(d[2] + d[5] + d[6]),
            idle: pct(d[3] + d[4]),
            steal: pct(d[7]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_line_of_proc_stat_is_read_and_divided() {
        let a = "cpu  100 0 10 50 0 0 0 40 0 0\ncpu0 50 0 5 25 0 0 0 20 0 0\n";
        let b = "cpu  160 10 20 70 10 5 5 60 0 0\n";
        let (a, b) = (parse_cpu_line(a).unwrap(), parse_cpu_line(b).unwrap());
        assert_eq!(a, [100, 0, 10, 50, 0, 0, 0, 40]);
        // Differences: user 60 + nice 10, system 10 + irq 5 + softirq 5, idle 20 + iowait
        // 10, steal 20; 140 in all.
        let s = CpuShares::between(&a, &b).unwrap();
        let close = |x: f64, y: f64| (x - y).abs() < 1e-9;
        assert!(close(s.user, 50.0), "{s:?}");
        assert!(close(s.system, 100.0 * 20.0 / 140.0), "{s:?}");
        assert!(close(s.idle, 100.0 * 30.0 / 140.0), "{s:?}");
        assert!(close(s.steal, 100.0 * 20.0 / 140.0), "{s:?}");
        assert_eq!(CpuShares::between(&a, &a), None);
        assert_eq!(parse_cpu_line("intr 1 2 3\n"), None);
        assert_eq!(parse_cpu_line("cpu 1 2 3\n"), None);
    }
}
