//! The VG-100's control loop: ramp ends and level steps processed at their exact times, the
//! limits and end criteria, and the table driven in the world. The behaviour is documented
//! in [`super`].

use crate::dem::{WallMotion, World};
use crate::math::Real;
use crate::protocol::{ErrorCode, ErrorEntry};
use crate::twin::device::fmt_number;
use crate::units::STANDARD_GRAVITY as G;

use super::motion::{cycles, table_motion, CycleFit, Motion, Ramp, TIME_EPS};
use super::twin::{show, Shaker, ShakerState, StopReason, TableWall};

impl Shaker {
    /// Starts the ramp down from the level reached at `t` over `cycles`.
    pub(super) fn ramp_down(&mut self, t: Real, cycles: Real) {
        if let Some(run) = self.run.as_mut() {
            let current = run.ramp.eval(t).0;
            run.ramp = Ramp::new(current, 0.0, t, cycles / run.frequency);
            run.ramping = true;
            run.schedule = None;
            run.target = 0.0;
            run.running_since = None;
            run.lost_since = None;
        }
    }

    /// A limit tripped at `t`: ABORTED, ramp down over the shutdown cycles, `-200` queued.
    pub(super) fn trip(&mut self, reason: StopReason, t: Real, why: String) {
        self.state = ShakerState::Aborted;
        self.reason = reason;
        self.ramp_down(t, self.cfg.shutdown_cycles);
        let detail = format!(
            "{}: {why}; aborted at {} s",
            reason.keyword(),
            fmt_number(t)
        );
        self.errors.push(ErrorEntry::with_detail(
            ErrorCode::ExecutionError,
            detail.clone(),
        ));
        self.event(t, format!("ABORTED {detail}"));
    }

    /// The test ended normally at `t`: ENDED, ramp down over the ramp cycles.
    pub(super) fn end_test(&mut self, reason: StopReason, t: Real, why: String) {
        self.state = ShakerState::Ended;
        self.reason = reason;
        self.ramp_down(t, self.set.ramp_cycles);
        self.event(t, format!("ENDED {}: {why}", reason.keyword()));
    }

    /// Processes, in time order, what happens on its own up to `until` [s]: ramp ends and
    /// level steps, each at its exact time.
    pub(super) fn advance(&mut self, until: Real) {
        loop {
            let Some(run) = self.run.as_ref() else {
                return;
            };
            let ramp_end = run.ramping.then(|| run.ramp.end());
            let step = if self.state.is_testing() {
                run.schedule
                    .as_ref()
                    .map(|s| run.t_start + s.next as Real * s.interval)
            } else {
                None
            };
            let (t, is_step) = match (ramp_end, step) {
                (Some(a), Some(b)) if b < a => (b, true),
                (Some(a), _) => (a, false),
                (None, Some(b)) => (b, true),
                (None, None) => return,
            };
            if t > until + TIME_EPS {
                return;
            }
            if is_step {
                self.level_step(t);
            } else {
                self.ramp_done(t);
            }
        }
    }

    fn ramp_done(&mut self, t: Real) {
        let Some(run) = self.run.as_mut() else {
            return;
        };
        run.ramping = false;
        match self.state {
            ShakerState::Starting | ShakerState::Changing => {
                run.running_since = Some(t);
                self.state = ShakerState::Running;
            }
            ShakerState::Stopping | ShakerState::Aborted | ShakerState::Ended => {
                run.at_rest = true;
                if self.state == ShakerState::Stopping {
                    self.state = ShakerState::Idle;
                }
                self.measured_level = 0.0;
                self.drive = 0.0;
                let state = self.state.keyword();
                self.event(t, format!("table at rest ({state})"));
            }
            ShakerState::Idle | ShakerState::Running => {}
        }
    }

    fn level_step(&mut self, tk: Real) {
        let Some(run) = self.run.as_mut() else {
            return;
        };
        let Some(s) = run.schedule.as_mut() else {
            return;
        };
        let k = s.next;
        s.next += 1;
        if s.last.is_some_and(|last| k > last) {
            let why = format!(
                "the schedule held its maximum, level {} ({} g), for {} s",
                k - 1,
                show(run.level / G),
                show(s.interval)
            );
            self.end_test(StopReason::Maximum, tk, why);
            return;
        }
        let level = s.start + k as Real * s.step;
        let frequency = run.frequency;
        if let Some((reason, why)) = self.level_need(level, frequency) {
            self.trip(reason, tk, format!("level {k} of the schedule: {why}"));
            return;
        }
        let duration = self.set.ramp_cycles / frequency;
        let Some(run) = self.run.as_mut() else {
            return;
        };
        let current = run.ramp.eval(tk).0;
        run.ramp = Ramp::new(current, level, tk, duration);
        run.ramping = true;
        run.level = level;
        run.target = level;
        run.index = k;
        run.running_since = None;
        self.state = ShakerState::Changing;
        self.event(tk, format!("level {k}: {} g", fmt_number(level / G)));
    }

    /// Force the particles exert on the table walls along the axis [N].
    pub(super) fn particle_force(&self, world: &World) -> Real {
        self.rig
            .table
            .iter()
            .filter_map(|id| world.walls.walls.get(id.0 as usize))
            .filter(|w| w.active)
            .map(|w| w.force.dot(&self.rig.axis))
            .fold(0.0, |a, b| a + b)
    }

    pub(super) fn top_contact(&self, world: &World) -> bool {
        world
            .walls
            .walls
            .get(self.rig.top_cap.0 as usize)
            .is_some_and(|w| w.active && w.contacts > 0)
    }

    /// The first time the world is seen after `INITiate`: takes the table walls over.
    pub(super) fn attach(&mut self, world: &mut World, t: Real) {
        let Some(run) = self.run.as_mut() else {
            return;
        };
        if run.walls.is_some() {
            return;
        }
        let mut walls = Vec::new();
        let mut missing = Vec::new();
        for &id in &self.rig.table {
            match world.walls.walls.get_mut(id.0 as usize) {
                Some(wall) => {
                    let took_over = wall.motion != WallMotion::External;
                    if took_over {
                        wall.set_motion(WallMotion::External, t);
                    }
                    walls.push(TableWall {
                        id,
                        rest: wall.origin.dot(&self.rig.axis),
                        took_over,
                    });
                }
                None => missing.push(id.0),
            }
        }
        run.walls = Some(walls);
        if !missing.is_empty() && !self.missing_reported {
            self.missing_reported = true;
            self.event(
                t,
                format!("table walls {missing:?} are not in the world; they are not driven"),
            );
        }
    }

    /// Puts the table walls where the motion is at `t`; at rest, gives them back.
    pub(super) fn move_table(&mut self, world: &mut World, t: Real) {
        let axis = self.rig.axis;
        let Some(run) = self.run.as_mut() else {
            return;
        };
        if run.released {
            return;
        }
        let Some(walls) = run.walls.as_ref() else {
            return;
        };
        let m = if run.at_rest {
            Motion::default()
        } else {
            table_motion(&run.ramp, run.frequency, run.t_start, t)
        };
        for tw in walls {
            if let Some(wall) = world.walls.walls.get_mut(tw.id.0 as usize) {
                // Only the component along the axis is the shaker's.
                let origin = wall.origin + axis * (tw.rest + m.x - wall.origin.dot(&axis));
                let velocity = wall.velocity + axis * (m.v - wall.velocity.dot(&axis));
                wall.set_state(origin, velocity);
                if run.at_rest && tw.took_over {
                    wall.set_motion(WallMotion::Fixed, t);
                }
            }
        }
        if run.at_rest {
            run.released = true;
        }
    }

    /// Reads the sensors at `t` (before the DEM step from `t`) and runs the checks that
    /// need them: the cycle fit and tolerance, the force limit, the contact end.
    pub(super) fn observe(&mut self, world: &World, t: Real) {
        let particles = self.particle_force(world);
        let contact = self.top_contact(world);
        self.contact = contact;
        let mass = self.moving_mass();
        let gain = self.sensor_gain;
        let Some(run) = self.run.as_mut() else {
            return;
        };
        if run.at_rest {
            return;
        }
        let f = run.frequency;
        let m = table_motion(&run.ramp, f, run.t_start, t);
        let required = mass * m.a - particles;
        self.drive = required / self.cfg.rated_force;
        // The cycle fit: a cycle is done at the first sample of the next one.
        let n = cycles(f, run.t_start, t).floor() as i64;
        let mut tolerance_trip = None;
        if n != run.cycle {
            if run.fit_measured.len() > 0 {
                let measured = run.fit_measured.amplitude();
                let demand = run.fit_demand.amplitude();
                self.measured_level = measured;
                let cycle_start = run.t_start + run.cycle as Real / f;
                let whole_hold = self.state == ShakerState::Running
                    && run
                        .running_since
                        .is_some_and(|s| cycle_start + TIME_EPS >= s);
                if whole_hold && demand > 0.0 {
                    let db = 20.0 * (measured / demand).log10();
                    if db.is_nan() || db.abs() > self.set.tolerance {
                        tolerance_trip = Some(format!(
                            "measured {} g against a demand of {} g over the cycle from {} s \
                             ({} dB); LIMit:TOLerance is {} dB",
                            show(measured / G),
                            show(demand / G),
                            show(cycle_start),
                            show(db),
                            show(self.set.tolerance)
                        ));
                    }
                }
            }
            run.fit_measured = CycleFit::default();
            run.fit_demand = CycleFit::default();
            run.cycle = n;
        }
        run.fit_measured.add(m.phase, m.a * gain);
        run.fit_demand.add(m.phase, m.a);
        if let Some(why) = tolerance_trip {
            self.trip(StopReason::Tolerance, t, why);
            return;
        }
        if self.state.is_testing() && required.abs() > self.set.force {
            let why = format!(
                "the drive needs {} N ({} N for the armature and payload, {} N against the \
                 particles); LIMit:FORCe is {} N",
                show(required.abs()),
                show(mass * m.a),
                show(-particles),
                show(self.set.force)
            );
            self.trip(StopReason::Force, t, why);
            return;
        }
        if self.state.is_testing() && self.set.end_contact {
            let Some(run) = self.run.as_mut() else {
                return;
            };
            if contact {
                run.lost_since = None;
            } else {
                match run.lost_since {
                    None => run.lost_since = Some((t, run.level)),
                    Some((since, level)) if t - since > self.set.debounce => {
                        self.failure = Some(level);
                        let why = format!(
                            "the top cap lost contact at {} s at {} g and had none for {} s",
                            fmt_number(since),
                            fmt_number(level / G),
                            show(t - since)
                        );
                        self.end_test(StopReason::Contact, t, why);
                    }
                    Some(_) => {}
                }
            }
        }
    }
}
