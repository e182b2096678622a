//! The clamshell's hopper and gauges: placing a pour above the fill, watching it settle, and
//! the measurements read from the world. The behaviour is documented in [`super`].

use crate::dem::pour::{pour, CylinderRegion, PourError, PourParams};
use crate::dem::{BodyState, World};
use crate::math::{vector, Real};
use crate::protocol::{ErrorCode, ErrorEntry};

use super::twin::{show, Clamshell, Order, PourState, Settling, HOPPER_RADIUS, TIME_EPS};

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

    /// Bodies centred beyond the mould radius plus the margin, or below the floor.
    pub(super) fn lost_count(&self, world: &World) -> usize {
        let reach = self.rig.radius + self.cfg.lost_margin;
        world
            .bodies
            .position
            .iter()
            .filter(|p| {
                let d = *p - self.rig.base;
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

    /// Places an ordered pour, or refuses it.
    pub(super) fn pour_now(&mut self, world: &mut World, now: Real) {
        let Some(order) = self.order.take() else {
            return;
        };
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

    /// Watches a settling pour.
    pub(super) fn watch(&mut self, world: &World, now: Real) {
        let Some(settling) = self.settling.as_mut() else {
            return;
        };
        let start = settling.start;
        let n = world.bodies.len().max(1) as Real;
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
