//! The VTS VG-100 electrodynamic shaker with its sine controller, as a twin.
//!
//! The table carries the column's end caps ([`TableRig::table`]) along one horizontal axis.
//! Every DEM step ([`crate::twin::Twin::drive`]) the shaker writes their position and
//! velocity along that axis from the closed-form demand, so the sine is exact to the step:
//! `x(t) = A(t) sin(phi)`, `A = Gamma(t) g / (2 pi f)^2`, `phi = 2 pi f (t - t_start)`,
//! velocity and acceleration its exact derivatives (`motion.rs`). The walls are set to where
//! the table is at the end of the step, where the step evaluates its forces. Only the
//! component along the axis is written: the crosshead may hold the top cap in z.
//!
//! **States** (`SHAKer:STATe?`): `INITiate` takes IDLE (or ABORTED, ENDED once the table is
//! at rest) to STARTING, the level ramping from 0 over `CONTrol:RAMP` cycles (a raised
//! cosine of the level, so displacement, velocity and acceleration all start from zero);
//! then RUNNING, holding the level. A new level (commanded by `SOURce:LEVel`, or the
//! schedule's next step) ramps over the same number of cycles: CHANGING, then RUNNING.
//! `ABORt` ramps down over `CONTrol:RAMP` cycles (STOPPING), then IDLE. A limit that trips
//! gives ABORTED and ramps down over `settings.shutdown_cycles`; the schedule's end gives
//! ENDED and ramps down over `CONTrol:RAMP` cycles. ABORTED and ENDED stay until the next
//! `INITiate`. The frequency is fixed while the table moves (a dwell, not a sweep), so the
//! phase runs on unbroken through every level change.
//!
//! **Schedule.** With `SCHEDule:STATe ON`, `INITiate` at the control tick `t_start` starts
//! level 0 = `SOURce:LEVel`; level k = `SOURce:LEVel + k SCHEDule:STEP` starts (its ramp
//! begins) at exactly `t_start + k SCHEDule:INTerval`, computed by multiplication, not by
//! adding intervals. At 20 Hz a 10 s level is 200 cycles, and each level's ramp starts at a
//! zero crossing of the displacement. The last level is the highest not above
//! `SCHEDule:MAXimum`; after holding it one interval the test ends (ENDED, reason MAXIMUM).
//!
//! **Limits** abort in simulation time: a level needing more peak stroke
//! (`Gamma g / w^2 > LIMit:STROke`), velocity (`Gamma g / w > LIMit:VELocity`) or inertial
//! force (`(m_armature + m_payload) Gamma g > LIMit:FORCe`) is refused when commanded
//! (`-222` with the numbers) and aborts a schedule at the exact time of that level's step. A
//! limit lowered below the running level trips at the next control tick. The drive force,
//! `F = (m_armature + m_payload) a(t) - F_p`, `F_p` the particles' force on the table walls
//! along the axis (Newton for the table: `m a = F + F_p`), is checked before every DEM step
//! (reason FORCE). Every trip also queues `-200,"Execution error;<REASON>: ..."`
//! ([`crate::twin::Twin::take_errors`]).
//!
//! **Measured level** (`MEASure:LEVel?`, and the tolerance check): the amplitude of a
//! least-squares fit of `p sin(phi) + q cos(phi)` to the control accelerometer over each
//! whole cycle (the DEM steps in it), a tracking filter; exact for a pure sine whatever the
//! step. The accelerometer reads the table's driven acceleration. While RUNNING, a whole cycle
//! inside the hold whose measured level differs from the demand's fit over the same cycle by
//! more than `LIMit:TOLerance` dB aborts (reason TOLERANCE). The table is driven
//! kinematically, so in this model the two agree unless the sensor is faulty: the check
//! guards the control loop, and a test shows it with an injected sensor fault.
//!
//! **Contact end.** `MEASure:CONTact?` is 1 while the top cap has contacts. With
//! `SCHEDule:END:CONTact ON` a test ends (ENDED, reason CONTACT) at the first DEM step at
//! which the top cap has had no contact for longer than `SCHEDule:END:DEBounce` (default
//! 0.5 s, ten cycles at 20 Hz: a column bouncing at high Gamma loses contact for part of
//! every cycle and regains it; one that has failed does not). `MEASure:FAILure?` then gives
//! the level held when the contact was lost: the level the test was at or heading for
//! (level k from its step on, even during its ramp).
//!
//! **Busy** (`*OPC?` waits): while STARTING, CHANGING or STOPPING; while RUNNING with a
//! schedule or the contact end armed (a test with an end of its own: `INIT;*OPC?` returns
//! when it has ended and the table is at rest); while ABORTED or ENDED and still coming to
//! rest. A dwell without either is not busy once its level is reached.
//!
//! **Telemetry**: time [s], demand [g] (instantaneous demanded acceleration), acceleration
//! [g] (measured), displacement [mm] (from the rest position at `INITiate`), drive [1]
//! (drive force over the rated force, signed), level [g] (the level the controller heads
//! for; 0 while stopping or at rest), contact [1]. 2 kHz by default (100 Hz to 10 kHz).
//!
//! The ratings (force, armature mass, stroke, velocity) are placeholders in the definition's
//! `[settings]`: no VG-100 datasheet is public.

mod command;
mod control;
mod motion;
mod spec;
mod twin;

#[cfg(test)]
mod tests;

pub use spec::{ShakerConfig, ShakerSetupError, TableRig, SPEC};
pub use twin::{Shaker, ShakerState, StopReason};
