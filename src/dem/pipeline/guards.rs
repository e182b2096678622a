//! The blow-up guards that are not the drift's own flags: the energy balance between
//! checks ([`Pipeline::check_energy`]) and non-finite state ([`check_finite`]).

use super::*;

impl Pipeline {
    /// Energy balance between two checks: mechanical energy must not rise by more than the
    /// walls put in (damping, friction and the force clamp only remove energy).
    pub(super) fn check_energy(&mut self, world: &mut World) -> Result<(), BlowUp> {
        let ke = world.kinetic_energy();
        let tether_energy: Real =
            world.tethers.iter().map(|t| t.energy).sum::<Real>() + world.flex.energy;
        let e = ke + world.potential_energy() + self.stats.elastic_energy + tether_energy;
        let work: Real = world.walls.walls.iter().map(|w| w.work).sum::<Real>()
            + world.tethers.iter().map(|t| t.work).sum::<Real>();
        if let Some((step0, e0, w0)) = world.energy_reference {
            let rise = (e - e0) - (work - w0);
            let scale = ke + self.stats.elastic_energy + (work - w0).abs();
            let floor = 1e-9
                * world.total_mass()
                * world.params.gravity.norm().max(1.0)
                * world.min_radius();
            let allowed = world.params.energy_tolerance * scale + floor;
            if rise > allowed && rise > 0.0 {
                let b = &world.bodies;
                let fastest = (0..b.len())
                    .max_by(|&x, &y| {
                        (b.mass[x] * b.velocity[x].norm_squared())
                            .total_cmp(&(b.mass[y] * b.velocity[y].norm_squared()))
                    })
                    .unwrap_or(0) as u32;
                return Err(BlowUp::EnergyRise {
                    step: world.step,
                    time: world.time,
                    rise,
                    work: work - w0,
                    allowed,
                    interval: world.step - step0,
                    body: fastest,
                });
            }
        }
        world.energy_reference = Some((world.step, e, work));
        Ok(())
    }
}

/// The first body (lowest index) whose velocity, position or angular momentum is not
/// finite, as a [`BlowUp::NonFinite`] at the world's current step.
pub(super) fn check_finite(world: &World) -> Result<(), BlowUp> {
    let b = &world.bodies;
    let finite = |v: &Vector| v.iter().all(|c| c.is_finite());
    for i in 0..b.len() {
        let bad = if !finite(&b.velocity[i]) {
            Some("velocity")
        } else if !finite(&b.position[i]) {
            Some("position")
        } else if !finite(&b.angular_momentum[i]) {
            Some("angular momentum")
        } else {
            None
        };
        if let Some(quantity) = bad {
            return Err(BlowUp::NonFinite {
                step: world.step + 1,
                time: world.time,
                body: i as u32,
                quantity,
            });
        }
    }
    Ok(())
}
