//! Running a [`Scene`]: its pours (each placed, then settled if asked), then the main phase
//! with its scheduled wall motions, sampling into a [`Sink`] as the output plan says.
//!
//! Phases, in order:
//! 1. at `t = 0`, forces are evaluated and the first sample is taken;
//! 2. each `[[pour]]` in file order places its particles (random sequential addition around
//!    what is already there) and, with `settle`, steps until the mean kinetic energy per
//!    body falls below the threshold (checked every `check_every` steps, after `min_time`),
//!    with its viscous damping in force; past `max_time` the run fails. Walls stay where they
//!    are during the pours;
//! 3. the main phase runs for `simulation.duration`; wall motions, stops and removals happen
//!    at the first step boundary at or after their time (rounded to the nearest step),
//!    measured from the start of this phase.
//!
//! Samples are taken every `output.every` steps (counted from step 0) or whenever
//! `output.interval` of simulated time has passed, during the pours' settling unless
//! `output.settling = false`, and always at the last step. A run that stops (a blow-up, a
//! pour that cannot be placed, a packing that does not settle) flushes the sink first, so
//! the outputs keep everything up to the last sample.

use crate::dem::pour::{pour, PourError, SettleError};
use crate::dem::{BlowUp, EngineStats, World};
use crate::math::Real;

use super::build::{Sampling, Scene, WallAction};

/// What a run writes to: the CSV writers, or a test's recorder.
pub trait Sink {
    /// A sample is due: `world` is the state after a step (or the initial state).
    fn sample(&mut self, world: &World, stats: &EngineStats) -> std::io::Result<()>;

    /// Something happened (a pour placed or settled, a phase began, a wall changed); for
    /// progress messages. The default ignores it.
    fn event(&mut self, _world: &World, _event: &Event) {}

    /// Called every 1000 steps; for progress messages. The default ignores it.
    fn progress(&mut self, _world: &World) {}

    /// The run ended normally: write what is written at the end, flush.
    fn finish(&mut self, world: &World) -> std::io::Result<()>;

    /// The run stopped early: flush what was written.
    fn flush(&mut self) -> std::io::Result<()>;
}

/// Milestones of a run, for progress messages.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// Pour `index` placed `count` particles of `shape`.
    Placed {
        /// Index of the `[[pour]]`.
        index: usize,
        /// Particles placed.
        count: usize,
        /// Shape name.
        shape: String,
    },
    /// Pour `index` came to rest after `time` [s] of settling.
    Settled {
        /// Index of the `[[pour]]`.
        index: usize,
        /// Simulated settling time [s].
        time: Real,
    },
    /// The main phase began at `time` [s] and lasts `duration` [s].
    MainPhase {
        /// Simulation time at its start [s].
        time: Real,
        /// Its length [s].
        duration: Real,
    },
    /// A wall started, stopped or was removed.
    Wall {
        /// Wall name.
        name: String,
        /// What happened, in words.
        what: &'static str,
    },
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The state became unphysical.
    #[error("the run blew up: {0}")]
    BlowUp(#[from] BlowUp),
    /// A pour could not place its particles.
    #[error("pour[{index}]: {error}")]
    Pour {
        /// Index of the `[[pour]]`.
        index: usize,
        /// Why.
        error: PourError,
    },
    /// A pour did not settle in time (or blew up while settling).
    #[error("{}", settle_message(*.index, .error))]
    Settle {
        /// Index of the `[[pour]]`.
        index: usize,
        /// Why.
        error: SettleError,
    },
    /// Writing an output failed.
    #[error("writing the outputs: {0}")]
    Io(#[from] std::io::Error),
}

/// What a finished run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunSummary {
    /// Steps taken.
    pub steps: u64,
    /// Simulated time at the end [s].
    pub time: Real,
    /// Simulation time at which the main phase began [s].
    pub main_start: Real,
    /// Sum over steps of the number of spheres.
    pub sphere_steps: u128,
    /// Bodies at the end.
    pub bodies: usize,
    /// Spheres at the end.
    pub spheres: usize,
    /// Sphere-sphere contacts at the end.
    pub pair_contacts: u64,
    /// Sphere-wall contacts at the end.
    pub wall_contacts: u64,
    /// Neighbour-list builds.
    pub rebuilds: u64,
    /// Samples written.
    pub samples: u64,
}

/// Decides when samples are due.
struct Sampler {
    sampling: Sampling,
    next_time: Real,
    last_step: Option<u64>,
}

impl Sampler {
    fn due(&self, world: &World) -> bool {
        match self.sampling {
            Sampling::Steps(n) => world.step.is_multiple_of(n),
            Sampling::Interval(_) => world.time >= self.next_time - 0.5 * world.params.dt,
        }
    }

    fn taken(&mut self, world: &World) {
        self.last_step = Some(world.step);
        if let Sampling::Interval(dt) = self.sampling {
            let k = ((world.time + 0.5 * world.params.dt) / dt).floor() + 1.0;
            self.next_time = k * dt;
        }
    }
}

impl Scene {
    /// Runs the scene to its end, writing samples to `sink`.
    pub fn run(&mut self, sink: &mut dyn Sink) -> Result<RunSummary, RunError> {
        let mut summary = RunSummary::default();
        let result = self.run_phases(sink, &mut summary);
        let w = &self.world;
        summary.time = w.time;
        summary.bodies = w.bodies.len();
        summary.spheres = w.spheres.len();
        summary.pair_contacts = w.contacts.touching;
        summary.wall_contacts = w.contacts.wall_touching;
        summary.rebuilds = self.pipeline.stats.rebuilds;
        match result {
            Ok(()) => {
                sink.finish(&self.world)?;
                Ok(summary)
            }
            Err(e) => {
                // Keep what was written; the run's own error matters more than a flush's.
                let _ = sink.flush();
                Err(e)
            }
        }
    }

    fn run_phases(
        &mut self,
        sink: &mut dyn Sink,
        summary: &mut RunSummary,
    ) -> Result<(), RunError> {
        let mut sampler = Sampler {
            sampling: self.output.sampling,
            next_time: 0.0,
            last_step: None,
        };
        self.pipeline.evaluate_forces(&mut self.world)?;
        sink.sample(&self.world, &self.pipeline.stats)?;
        sampler.taken(&self.world);
        summary.samples += 1;

        for stage in self.pours.clone() {
            let placed = pour(
                &mut self.world,
                stage.template,
                stage.material,
                &stage.region,
                &stage.params,
            )
            .map_err(|error| RunError::Pour {
                index: stage.index,
                error,
            })?;
            let shape = self.world.templates[stage.template.0 as usize].name.clone();
            sink.event(
                &self.world,
                &Event::Placed {
                    index: stage.index,
                    count: placed.len(),
                    shape,
                },
            );
            let Some(settle) = &stage.settle else {
                continue;
            };
            let p = &settle.params;
            self.world.params.viscous_damping = settle.damping;
            let t0 = self.world.time;
            let record = self.output.settling;
            loop {
                for _ in 0..p.check_every {
                    self.step(sink, &mut sampler, summary, record)
                        .map_err(|e| settle_error(stage.index, e))?;
                }
                let elapsed = self.world.time - t0;
                let ke = self.world.kinetic_energy() / self.world.bodies.len().max(1) as Real;
                if elapsed >= p.min_time && ke < p.kinetic_energy_per_body {
                    sink.event(
                        &self.world,
                        &Event::Settled {
                            index: stage.index,
                            time: elapsed,
                        },
                    );
                    break;
                }
                if elapsed >= p.max_time {
                    let error = SettleError::NotSettled {
                        time: elapsed,
                        ke,
                        threshold: p.kinetic_energy_per_body,
                    };
                    return Err(RunError::Settle {
                        index: stage.index,
                        error,
                    });
                }
            }
            self.world.params.viscous_damping = self.viscous_damping;
        }

        let t_main = self.world.time;
        let dt = self.world.params.dt;
        sink.event(
            &self.world,
            &Event::MainPhase {
                time: t_main,
                duration: self.duration,
            },
        );
        let steps = if self.duration > 0.0 {
            (self.duration / dt - 1e-9).ceil().max(1.0) as u64
        } else {
            0
        };
        let mut next_event = 0;
        for _ in 0..steps {
            while next_event < self.schedule.len()
                && self.world.time - t_main >= self.schedule[next_event].at - 0.5 * dt
            {
                let ev = self.schedule[next_event];
                next_event += 1;
                let now = self.world.time;
                let wall = self.world.walls.get_mut(ev.wall);
                let what = match ev.action {
                    WallAction::Move(mut m) => {
                        if let crate::dem::WallMotion::Sine { t0, .. } = &mut m {
                            *t0 = now;
                        }
                        wall.set_motion(m, now);
                        "starts moving"
                    }
                    WallAction::Stop => {
                        wall.set_motion(crate::dem::WallMotion::Fixed, now);
                        "stops"
                    }
                    WallAction::Remove => {
                        wall.active = false;
                        "is removed"
                    }
                };
                let name = wall.name.clone();
                self.world.touch();
                sink.event(&self.world, &Event::Wall { name, what });
            }
            self.step(sink, &mut sampler, summary, true)?;
        }
        summary.main_start = t_main;
        if sampler.last_step != Some(self.world.step) {
            sink.sample(&self.world, &self.pipeline.stats)?;
            sampler.taken(&self.world);
            summary.samples += 1;
        }
        Ok(())
    }

    /// One step, then a sample if one is due (and `record`).
    fn step(
        &mut self,
        sink: &mut dyn Sink,
        sampler: &mut Sampler,
        summary: &mut RunSummary,
        record: bool,
    ) -> Result<(), RunError> {
        self.pipeline.step(&mut self.world)?;
        summary.steps += 1;
        summary.sphere_steps += self.world.spheres.len() as u128;
        if record && sampler.due(&self.world) {
            sink.sample(&self.world, &self.pipeline.stats)?;
            sampler.taken(&self.world);
            summary.samples += 1;
        }
        if self.world.step.is_multiple_of(1000) {
            sink.progress(&self.world);
        }
        Ok(())
    }
}

fn settle_message(index: usize, error: &SettleError) -> String {
    match error {
        SettleError::BlowUp(b) => format!("the run blew up while pour[{index}] settled: {b}"),
        // "settle: still moving after ..."
        other => format!("pour[{index}].{other}"),
    }
}

/// A blow-up while settling is reported as the pour's.
fn settle_error(index: usize, e: RunError) -> RunError {
    match e {
        RunError::BlowUp(b) => RunError::Settle {
            index,
            error: SettleError::BlowUp(b),
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    //! Runs of small scenes: the schedule of wall motions, the sampling, a blow-up that keeps
    //! its data, and the shipped Hertz impact against theory.
    //!
    //! The Hertz impact (`scenes/hertz-impact.toml`): two equal elastic spheres meet head-on
    //! at relative speed `v`, with no gravity, friction or damping. Energy conservation gives
    //! the peak overlap `delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)`, the peak force
    //! `4/3 E* sqrt(R*) delta_max^(3/2)` and the contact time `2.9433 delta_max / v` (Johnson,
    //! *Contact Mechanics*, sec. 11.4; [`crate::dem::timestep::HertzImpact`]); at the scene's
    //! step of `t_c / 1500` the run, read back from the CSV it wrote, must agree within 1%.
    use super::*;
    use crate::dem::timestep::HertzImpact;
    use crate::dem::{PairCoeffs, WallId};
    use crate::math::Vector;
    use crate::scene::build::{build, BuildOptions};
    use crate::scene::file::{parse, read};
    use crate::scene::output::CsvOutputs;

    /// Keeps what a run reports, in memory.
    #[derive(Default)]
    struct Recorder {
        samples: Vec<(Real, u64, Vec<Vector>)>,
        events: Vec<Event>,
        finished: bool,
        flushed: bool,
    }

    impl Sink for Recorder {
        fn sample(&mut self, world: &World, _: &EngineStats) -> std::io::Result<()> {
            let walls = world.walls.walls.iter().map(|w| w.origin).collect();
            self.samples.push((world.time, world.step, walls));
            Ok(())
        }
        fn event(&mut self, _: &World, event: &Event) {
            self.events.push(event.clone());
        }
        fn finish(&mut self, _: &World) -> std::io::Result<()> {
            self.finished = true;
            Ok(())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            self.flushed = true;
            Ok(())
        }
    }

    const EMPTY: &str = r#"
[simulation]
duration = "5 ms"
dt = "0.1 ms"
gravity = [0, 0, 0]

[[material]]
name = "steel"
young = "200 GPa"
poisson = 0.3
density = "7800 kg/m^3"
friction = 0.3
restitution = 0.9
"#;

    fn scene(text: &str) -> Scene {
        let parsed = parse("t.toml", text).unwrap_or_else(|e| panic!("{e}"));
        build(&parsed, &BuildOptions { threads: Some(1) }).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn wall_motions_start_stop_and_remove_on_schedule() {
        let text = format!(
            "{EMPTY}
[[wall]]
name = \"platen\"
kind = \"plane\"
material = \"steel\"
point = \"0 0 10 mm\"
normal = [0, 0, -1]
motion = {{ kind = \"velocity\", velocity = \"0 0 -2 mm/s\", start = \"1 ms\", duration = \"2 ms\" }}
remove_at = \"4 ms\"

[output]
every = 1
"
        );
        let mut s = scene(&text);
        let mut rec = Recorder::default();
        let summary = s.run(&mut rec).unwrap();
        assert_eq!(summary.steps, 50);
        assert_eq!((summary.samples, rec.samples.len()), (51, 51));
        assert!(rec.finished && !rec.flushed);
        let z = |k: usize| rec.samples[k].2[0].z;
        // At rest until 1 ms (step 10), then -2 mm/s for 2 ms (20 steps), then at rest.
        for k in 0..=10 {
            assert_eq!(z(k), 0.01, "step {k}");
        }
        for k in 11..=30 {
            let want = 0.01 - 2e-3 * (k as Real - 10.0) * 1e-4;
            assert!((z(k) - want).abs() < 1e-15, "step {k}: {} vs {want}", z(k));
        }
        for k in 30..=50 {
            assert!((z(k) - (0.01 - 4e-6)).abs() < 1e-15, "step {k}");
        }
        assert!(!s.world.walls.get(WallId(0)).active);
        let walls: Vec<&str> = rec
            .events
            .iter()
            .filter_map(|e| match e {
                Event::Wall { what, .. } => Some(*what),
                _ => None,
            })
            .collect();
        assert_eq!(walls, ["starts moving", "stops", "is removed"]);
    }

    #[test]
    fn sampling_by_steps_and_by_interval_ends_with_the_last_step() {
        let mut s = scene(&format!("{EMPTY}\n[output]\nevery = 20\n"));
        let mut rec = Recorder::default();
        s.run(&mut rec).unwrap();
        let steps: Vec<u64> = rec.samples.iter().map(|x| x.1).collect();
        assert_eq!(steps, [0, 20, 40, 50]);
        let mut s = scene(&format!("{EMPTY}\n[output]\ninterval = \"1.5 ms\"\n"));
        let mut rec = Recorder::default();
        s.run(&mut rec).unwrap();
        let steps: Vec<u64> = rec.samples.iter().map(|x| x.1).collect();
        assert_eq!(steps, [0, 15, 30, 45, 50]);
    }

    #[test]
    fn a_blow_up_flushes_and_names_the_bodies() {
        // Two spheres placed half a radius into each other: the overlap guard stops the run
        // at the first force evaluation.
        let text = format!(
            "{EMPTY}
[[shape]]
name = \"ball\"
kind = \"sphere\"
d = \"2 mm\"

[[body]]
shape = \"ball\"
material = \"steel\"
position = [0, 0, 0]

[[body]]
shape = \"ball\"
material = \"steel\"
position = \"1.5 0 0 mm\"
"
        );
        let mut s = scene(&text);
        let mut rec = Recorder::default();
        let e = s.run(&mut rec).unwrap_err();
        assert!(rec.flushed && !rec.finished);
        assert!(rec.samples.is_empty());
        assert_eq!(
            e.to_string(),
            "the run blew up: step 0 (t = 0.000000e0 s): body 0 overlaps body 1 by 0.500 of the \
             smaller radius (limit 0.2); the time step is too large or the material too soft \
             for the load"
        );
    }

    #[test]
    fn hertz_impact_scene_matches_theory() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/hertz-impact.toml");
        let parsed = read(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{e}"));
        let mut s = build(&parsed, &BuildOptions { threads: Some(2) }).unwrap();
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        let w = &s.world;
        let (m, r) = (w.bodies.mass[0], w.spheres.radius[0]);
        let v = (w.bodies.velocity[0] - w.bodies.velocity[1]).norm();
        let grain = w.materials.get(w.spheres.material[0]);
        let theory = HertzImpact::new(
            m / 2.0,
            r / 2.0,
            PairCoeffs::between(grain, grain).e_star,
            v,
        );
        let dt = s.dt();

        let dir = std::env::temp_dir().join(format!("granlab-hertz-scene-{}", std::process::id()));
        let mut out = CsvOutputs::create(&dir, &s).unwrap();
        s.run(&mut out).unwrap();
        drop(out);
        let text = std::fs::read_to_string(dir.join("particles.csv")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();

        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let (body, x, fx) = (col("body"), col("x_m"), col("fx_N"));
        let rows: Vec<Vec<Real>> = lines
            .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
            .collect();
        let (mut peak_force, mut peak_overlap, mut touching) = (0.0 as Real, 0.0 as Real, 0u32);
        for pair in rows.chunks(2) {
            assert_eq!((pair[0][body], pair[1][body]), (0.0, 1.0));
            peak_force = peak_force.max(pair[0][fx].abs());
            peak_overlap = peak_overlap.max(2.0 * r - (pair[1][x] - pair[0][x]));
            touching += u32::from(pair[0][fx] != 0.0);
        }
        let duration = touching as Real * dt;
        let rel = |a: Real, b: Real| (a - b).abs() / b;
        let report = format!(
            "force {peak_force:.6e} vs {:.6e} N, overlap {peak_overlap:.6e} vs {:.6e} m, \
             contact {duration:.6e} vs {:.6e} s",
            theory.max_force, theory.max_overlap, theory.duration
        );
        assert!(rel(peak_force, theory.max_force) < 0.01, "{report}");
        assert!(rel(peak_overlap, theory.max_overlap) < 0.01, "{report}");
        assert!(rel(duration, theory.duration) < 0.01, "{report}");
    }
}
