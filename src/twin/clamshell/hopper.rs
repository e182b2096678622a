//! The clamshell's hopper and gauges: placing a pour above the fill, watching it settle, and
//! the measurements read from the world. The behaviour is documented in [`super`].

use rand::SeedableRng;

use crate::dem::pour::{insert_stream, pour, CylinderRegion, PourError, PourParams, StreamBand};
use crate::dem::{BodyState, WallShape, World};
use crate::math::{vector, Real};
use crate::protocol::{ErrorCode, ErrorEntry};

use super::twin::{
    show, Clamshell, Order, PourMethod, PourState, Settling, Streaming, HOPPER_RADIUS, TIME_EPS,
};

/// A stream's particles enter with the top of their band this far below the outlet [m], so
/// they enter moving at `sqrt(2 g EXIT)` (0.31 m/s) at least and leave the band quickly.
const EXIT: Real = 5e-3;
/// Height of the band the stream's particle centres enter in [m].
const BAND: Real = 5e-3;
/// The band's lowest particle clears the pile's surface by this much [m].
const GAP: Real = 1e-3;
/// A body slower than this has landed on the pile [m/s]; the stream's particles are faster
/// (at least `sqrt(2 g EXIT)`) until they land.
const LANDED: Real = 0.1;
/// Extra gap kept between the highest point a pour can place a sphere and the platen [m].
const CEILING_MARGIN: Real = 1e-3;
/// Extra gap between the spheres a pour places, as a fraction of the sum of radii.
const CLEARANCE: Real = 0.15;

impl Clamshell {
    /// Fill height above the floor [m]: the highest sphere top among spheres centred inside
    /// the mould radius (0 when there are none).
    pub(super) fn fill_height(&self, world: &World) -> Real {
        let r2 = self.rig.radius * self.rig.radius;
        let s = &world.spheres;
        let mut top: Real = 0.0;
        for (p, r) in s.position.iter().zip(&s.radius) {
            let d = p - self.rig.base;
            if d.x * d.x + d.y * d.y <= r2 {
                top = top.max(d.z + r);
            }
        }
        top
    }

    /// Particles centred beyond the mould radius plus the margin, or below the floor.
    pub(super) fn lost_count(&self, world: &World) -> usize {
        let reach = self.rig.radius + self.cfg.lost_margin;
        world
            .particles()
            .iter()
            .filter(|p| {
                let d = world.particle_motion(p).0 - self.rig.base;
                d.x * d.x + d.y * d.y > reach * reach || d.z < 0.0
            })
            .count()
    }

    /// Outward force of the particles on the active halves [N].
    pub(super) fn outward_force(&self, world: &World) -> Real {
        let Some(h) = self.halves else {
            return 0.0;
        };
        (0..2)
            .filter_map(|k| {
                let w = world.walls.walls.get(self.rig.halves[k].0 as usize)?;
                w.active.then(|| w.force.dot(&h.sides[k]))
            })
            .fold(0.0, |a, b| a + b)
    }

    /// Places an ordered pour in the hopper region; the number placed, or why not.
    pub(super) fn place(
        &self,
        world: &mut World,
        order: &Order,
    ) -> Result<(String, usize, Real), String> {
        let Some((name, template)) = self.rig.shapes.get(order.shape).cloned() else {
            return Err("the hopper holds no particles of that shape".to_string());
        };
        if template.0 as usize >= world.templates.len()
            || self.rig.material.0 as usize >= world.materials.len()
        {
            return Err(format!(
                "the scene has no {name} template or no particle material (see MouldRig::check)"
            ));
        }
        let fill = self.fill_height(world);
        let radius = HOPPER_RADIUS * self.rig.radius;
        let region = CylinderRegion {
            base: self.rig.base + vector(0.0, 0.0, fill),
            radius,
            height: order.height,
        };
        let mut params = PourParams::new(order.count, order.seed);
        params.max_tilt = order.tilt;
        // Placed in a scratch world first: the region lies above every sphere inside the
        // mould, so nothing there is an obstacle, and a pour that fails leaves the world as
        // it was.
        let mut scratch = World::new(world.params.clone());
        scratch.materials = world.materials.clone();
        scratch.templates = world.templates.clone();
        let placed = pour(&mut scratch, template, self.rig.material, &region, &params);
        if let Err(e) = placed {
            let hopper = format!(
                "the hopper (radius {} mm, {} mm high above the fill at {} mm)",
                show(radius * 1e3),
                show(order.height * 1e3),
                show(fill * 1e3)
            );
            return Err(match e {
                PourError::RegionFull { placed, .. } => format!(
                    "only {placed} of {} {name} particles fit {hopper}; raise POUR:HEIGht or \
                     lower POUR:COUNt",
                    order.count
                ),
                PourError::TooLarge { size, .. } => format!(
                    "a {name} particle ({} mm across) does not fit {hopper}; raise POUR:HEIGht",
                    show(size * 1e3)
                ),
            });
        }
        let b = &scratch.bodies;
        for i in 0..b.len() {
            let state = BodyState {
                position: b.position[i],
                orientation: b.orientation[i],
                velocity: b.velocity[i],
                angular_velocity: b.angular_velocity[i],
            };
            world.add_body(template, self.rig.material, state);
        }
        Ok((name, b.len(), fill))
    }

    /// The pile's surface above the floor [m]: the highest sphere top among the bodies
    /// centred inside the mould radius that have landed (slower than [`LANDED`]).
    pub(super) fn landed_surface(&self, world: &World) -> Real {
        let r2 = self.rig.radius * self.rig.radius;
        let (b, s) = (&world.bodies, &world.spheres);
        let mut top: Real = 0.0;
        for i in 0..b.len() {
            let d = b.position[i] - self.rig.base;
            if d.x * d.x + d.y * d.y > r2 || b.velocity[i].norm() >= LANDED {
                continue;
            }
            let first = b.first_sphere[i] as usize;
            for k in first..first + b.sphere_count[i] as usize {
                top = top.max(s.position[k].z - self.rig.base.z + s.radius[k]);
            }
        }
        top
    }

    /// The lowest active plane facing down above the mould's floor (the platen), as a
    /// height above the floor [m].
    pub(super) fn ceiling(&self, world: &World) -> Option<Real> {
        world
            .walls
            .walls
            .iter()
            .filter(|w| w.active)
            .filter_map(|w| match w.shape {
                WallShape::Plane { normal } if normal.z < -0.5 => {
                    Some(w.origin.z - self.rig.base.z)
                }
                _ => None,
            })
            .filter(|z| *z > 0.0)
            .fold(None, |m: Option<Real>, z| Some(m.map_or(z, |m| m.min(z))))
    }

    /// Reach of the shape a pour pours: its bounding radius [m].
    fn reach(&self, world: &World, shape: usize) -> Real {
        self.rig
            .shapes
            .get(shape)
            .and_then(|(_, t)| world.templates.get(t.0 as usize))
            .map_or(0.0, |t| t.bounding_radius())
    }

    /// The least `POUR:DROP` a stream of a shape of `reach` [m] needs: the band sits a
    /// particle's reach plus [`GAP`] above the pile, [`BAND`] high, [`EXIT`] below the outlet.
    pub(super) fn min_drop(reach: Real) -> Real {
        reach + GAP + BAND + EXIT
    }

    /// Refuses, ahead, a pour that would place particles into the platen, or a stream whose
    /// drop is too short for its particles (`-222` with why).
    pub(super) fn check_room(&self, world: &World, order: &Order) -> Result<(), ErrorEntry> {
        let name = self
            .rig
            .shapes
            .get(order.shape)
            .map_or("?".to_string(), |(k, _)| k.to_ascii_uppercase());
        let reach = self.reach(world, order.shape);
        let refuse = |why: String| {
            Err(ErrorEntry::with_detail(
                ErrorCode::DataOutOfRange,
                format!("POUR:STARt: {why}; nothing was poured"),
            ))
        };
        let fill = self.fill_height(world);
        let (top, what) = match order.method {
            PourMethod::Cloud => (
                fill + order.height,
                format!(
                    "the hopper region reaches {} mm (fill {} mm + POUR:HEIGht {} mm)",
                    show((fill + order.height) * 1e3),
                    show(fill * 1e3),
                    show(order.height * 1e3)
                ),
            ),
            PourMethod::Stream => {
                let least = Clamshell::min_drop(reach);
                if order.drop < least - 1e-12 {
                    return refuse(format!(
                        "POUR:DROP {} mm is too short for a stream of {name}: its particles \
                         ({} mm across) need at least {} mm above the pile",
                        show(order.drop * 1e3),
                        show(2.0 * reach * 1e3),
                        show(least * 1e3)
                    ));
                }
                let surface = if order.level > 0.0 {
                    order.level.max(fill)
                } else {
                    fill
                };
                (
                    surface + order.drop - EXIT + reach,
                    format!(
                        "the stream's particles reach {} mm (pile at {} mm + POUR:DROP {} mm, \
                         less {} mm, plus a particle's reach of {} mm)",
                        show((surface + order.drop - EXIT + reach) * 1e3),
                        show(surface * 1e3),
                        show(order.drop * 1e3),
                        show(EXIT * 1e3),
                        show(reach * 1e3)
                    ),
                )
            }
        };
        let top = top + CEILING_MARGIN;
        match self.ceiling(world) {
            Some(c) if c < top => refuse(format!(
                "{what}, above the platen at {} mm; raise the crosshead",
                show(c * 1e3)
            )),
            _ => Ok(()),
        }
    }

    /// Places an ordered pour (a cloud), or starts an ordered stream.
    pub(super) fn pour_now(&mut self, world: &mut World, now: Real) {
        let Some(order) = self.order.take() else {
            return;
        };
        if let Err(e) = self.check_room(world, &order) {
            self.pour = order.before;
            self.event(now, e.detail.clone().unwrap_or_default());
            self.errors.push(e);
            return;
        }
        if order.method == PourMethod::Stream {
            let name = self
                .rig
                .shapes
                .get(order.shape)
                .map_or("?".to_string(), |(k, _)| k.to_ascii_uppercase());
            let what = if order.level > 0.0 {
                format!(
                    "until the pile reaches {} mm (at most {})",
                    show(order.level * 1e3),
                    order.count
                )
            } else {
                format!("{} particles", order.count)
            };
            self.event(
                now,
                format!(
                    "pouring a stream of {name} at {}/s from {} mm above the pile, {what} \
                     (seed {})",
                    show(order.rate),
                    show(order.drop * 1e3),
                    order.seed
                ),
            );
            self.streaming = Some(Streaming {
                rng: rand_pcg::Pcg64::seed_from_u64(order.seed),
                order,
                start: now,
                placed: 0,
                release: Real::NEG_INFINITY,
            });
            return;
        }
        match self.place(world, &order) {
            Ok((name, n, fill)) => {
                let g = world.params.gravity.norm();
                // Nothing can have landed before the top of the hopper has fallen to the fill.
                let fall = if g > 0.0 {
                    (2.0 * order.height / g).sqrt()
                } else {
                    0.0
                };
                self.settling = Some(Settling {
                    start: now,
                    earliest: now + fall,
                    quiet_since: None,
                });
                self.pour = PourState::Settling;
                self.event(
                    now,
                    format!(
                        "poured {n} {name} particles above the fill at {} mm (seed {})",
                        show(fill * 1e3),
                        order.seed
                    ),
                );
            }
            Err(why) => {
                self.pour = order.before;
                let detail = format!("POUR:STARt: {why}; nothing was poured");
                self.errors.push(ErrorEntry::with_detail(
                    ErrorCode::DataOutOfRange,
                    detail.clone(),
                ));
                self.event(now, detail);
            }
        }
    }

    /// Feeds a running stream: the particles due by `now` enter above the pile; at the
    /// count, at the level, or at the platen, the stream ends and the pour settles.
    pub(super) fn stream(&mut self, world: &mut World, now: Real) {
        let Some(mut st) = self.streaming.take() else {
            return;
        };
        let order = st.order.clone();
        let Some((name, template)) = self.rig.shapes.get(order.shape).cloned() else {
            return;
        };
        let reach = self.reach(world, order.shape);
        let surface = self.landed_surface(world);
        let level_reached = order.level > 0.0 && surface >= order.level;
        let mut stop = None;
        if !level_reached && st.placed < order.count {
            let due =
                ((order.rate * (now - st.start) + 1e-9).floor() as usize + 1).min(order.count);
            if due > st.placed {
                let base = self.rig.base.z;
                st.release = st.release.max(base + surface + order.drop);
                // The outlet only rises, so the band always lies BAND below its top and
                // at least a particle's reach plus GAP above the pile (POUR:DROP was
                // checked against min_drop).
                let z_hi = st.release - EXIT;
                let band = StreamBand {
                    axis: self.rig.base,
                    radius: HOPPER_RADIUS * self.rig.radius,
                    z_lo: z_hi - BAND,
                    z_hi,
                    release: st.release,
                };
                match self.ceiling(world) {
                    Some(c) if base + c < band.z_hi + reach + CEILING_MARGIN => {
                        stop = Some(format!(
                            "POUR: the stream stopped after {} of {} particles: the pile at {} mm \
                             and POUR:DROP {} mm bring its particles up to the platen at {} mm; \
                             raise the crosshead",
                            st.placed,
                            order.count,
                            show(surface * 1e3),
                            show(order.drop * 1e3),
                            show(c * 1e3)
                        ));
                    }
                    _ => {
                        let n = due - st.placed;
                        let added = insert_stream(
                            world,
                            template,
                            self.rig.material,
                            &band,
                            order.tilt,
                            CLEARANCE,
                            n,
                            200 * n as u64,
                            &mut st.rng,
                        );
                        st.placed += added.len();
                    }
                }
            }
        }
        if stop.is_none() && !level_reached && st.placed < order.count {
            self.streaming = Some(st);
            return;
        }
        if let Some(detail) = &stop {
            self.errors.push(ErrorEntry::with_detail(
                ErrorCode::ExecutionError,
                detail.clone(),
            ));
            self.event(now, detail.clone());
        }
        let g = world.params.gravity.norm();
        // The last particles still fall from the band to the pile.
        let fall = if g > 0.0 {
            (2.0 * (st.release - self.rig.base.z - surface).max(0.0) / g).sqrt()
        } else {
            0.0
        };
        self.event(
            now,
            format!(
                "the stream ended: {} {name} particles poured in {} s{}",
                st.placed,
                show(now - st.start),
                if level_reached {
                    format!(", the pile at {} mm", show(surface * 1e3))
                } else {
                    String::new()
                }
            ),
        );
        self.settling = Some(Settling {
            start: now,
            earliest: now + fall,
            quiet_since: None,
        });
        self.pour = PourState::Settling;
    }

    /// Watches a settling pour.
    pub(super) fn watch(&mut self, world: &World, now: Real) {
        let Some(settling) = self.settling.as_mut() else {
            return;
        };
        let start = settling.start;
        let n = world.particle_count().max(1) as Real;
        let ke = world.kinetic_energy() / n;
        let threshold = self.rig.settle_energy;
        let quiet = now + TIME_EPS >= settling.earliest && ke < threshold;
        settling.quiet_since = match (quiet, settling.quiet_since) {
            (false, _) => None,
            (true, None) => Some(now),
            (true, since) => since,
        };
        let held = settling
            .quiet_since
            .is_some_and(|since| now - since + TIME_EPS >= self.rig.settle_hold);
        if held {
            self.settling = None;
            self.pour = PourState::Settled;
            self.event(
                now,
                format!(
                    "settled after {} s ({} J per body)",
                    show(now - start),
                    show(ke)
                ),
            );
        } else if now - start >= self.rig.settle_time - TIME_EPS {
            self.settling = None;
            self.pour = PourState::Unsettled;
            let detail = format!(
                "POUR: did not settle within {} s: kinetic energy {} J per body, threshold {} J; \
                 the particles stay as they are (POUR:STATe? UNSETTLED)",
                show(self.rig.settle_time),
                show(ke),
                show(threshold)
            );
            self.errors.push(ErrorEntry::with_detail(
                ErrorCode::ExecutionError,
                detail.clone(),
            ));
            self.event(now, detail);
        }
    }
}
