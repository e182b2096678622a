//! The Instron 5800 universal testing machine: an electromechanical frame whose crosshead
//! carries a compression platen, a 3-point-bending indenter or a pull hook, with a load
//! cell, modelled on Bluehill's test methods and the frame's control panel (research notes
//! `lab-control-anchors.md` 1.1-1.3).
//!
//! Build it with [`Instron::new`]`(definition, rig)` from [`Instron::builtin_definition`] (or
//! a file checked against [`SPEC`]; [`FrameConfig::check`] then tells whether its settings
//! make a frame) and a [`FrameRig`] naming the fixtures in the world ([`FrameRig::check`]).
//!
//! # Frame states
//!
//! ```text
//!            FRAMe:UNLock            TEST:STARt            end / limit / STOP
//!   SETUP ----------------> READY ---------------> TESTING -------------------> STOPPED
//!     ^  <-- caution timeout --'                                       |   |
//!     |                                     FRAMe:UNLock (continues) <-'   | FRAMe:RETurn
//!     '------------------------- RETURNING <-------------------------------'
//! ```
//!
//! - Power-on and `*RST`: SETUP. Jogs, fixture and load-cell changes only in SETUP.
//! - `FRAMe:UNLock`: SETUP or STOPPED -> READY. READY falls back to SETUP unless `TEST:STARt`
//!   follows within `caution_timeout` (2 s; a start at exactly 2 s is accepted).
//! - `TEST:STARt` (READY only): TESTING; the crosshead moves at the crosshead speed in the
//!   set direction until an end criterion, a limit, the overload protection or a stop, then
//!   STOPPED. A start from a READY that came from STOPPED *continues* the test: its start
//!   position and time are kept (`FRAMe:RETurn` goes back to before the first segment,
//!   `MEASure:TIME?` keeps counting), while the peak and the contact bookkeeping start
//!   afresh. This is the lab's pre-strain, un-mould, `STRain:RESet`, compress-on sequence.
//! - `FRAMe:RETurn`: from STOPPED to where the test started, from SETUP to the zero of
//!   extension, at `return_speed`; RETURNING, then SETUP.
//! - `busy()` (what `*OPC?` and `*WAI` wait for) while the crosshead moves: a test, a jog or
//!   a return. `TEST:STARt;*OPC?` therefore replies when the test ends.
//!
//! While TESTING, every command that would change the test is refused with `-221` (direction,
//! end criteria, limits, gauge length, diameter, balance, zeroes, fixture, load cell, jogs);
//! the crosshead speed and the data rate are accepted in every state and take effect at once
//! (Bluehill lets a method change rate; the acquisition rate does not change the test).
//!
//! # Coordinates and sign convention
//!
//! The crosshead position is absolute, the world's z, up positive: `crosshead_start` at
//! power-on. Every fixture rides on the crosshead at the vertical offset the scene gave it at
//! power-on (so the position reads the z of the power-on fixture's reference when
//! `crosshead_start` is that z), and is placed by the twin before every DEM step
//! ([`crate::dem::WallMotion::External`], z only: the shaker moves the platen in x). Only the
//! mounted fixture's wall is active.
//!
//! With COMPression and BENDing, extension, load, strain and stress are positive in
//! compression (the crosshead moved down, the specimen pushes the fixture up); with HOOK they
//! are positive in tension (the crosshead moved up). Bluehill's compression exports show the
//! opposite sign; its compression and flexure *methods* report them positive, as here.
//!
//! - load = `wall.force.z` of the platen or indenter (the force the particles exert on it),
//!   or the tension of the hook's wire, minus the balance (`LCELl:BALance`);
//! - extension = crosshead travel since `EXTension:ZERO` (power-on and `*RST` zero it at the
//!   current position);
//! - strain = extension since `STRain:RESet` / gauge length (`EXTension:ZERO` resets it too);
//! - stress = load / (pi d^2 / 4), reported in kPa;
//! - contact: the mounted fixture's wall has sphere contacts (the hook: its wire is taut).
//!
//! # Stops, limits and errors
//!
//! Control runs before every DEM step ([`crate::twin::Twin::drive`]), so each stop is exact
//! to one step; position-based stops (travel, extension limits, extension and strain ends,
//! jog and return targets) land exactly on their position. The load checks use the forces of
//! the last step.
//!
//! | reason (`TEST:REASon?`) | when | error queued |
//! |---|---|---|
//! | `OVERLOAD` | \|raw load\| > `overload` (110 %) of the cell's capacity, on any motion that loads further | `-200,"Execution error;OVERLOAD: ..."` |
//! | `LIMIT:LOAD` | \|load\| > `LIMit:LOAD`, on any motion that loads further | `-200,"Execution error;LIMIT:LOAD: ..."` |
//! | `LIMIT:EXTENSION` | any motion reaching `LIMit:EXTension:UPPer` (extension rising) or `:LOWer` (falling) | `-200,"Execution error;LIMIT:EXTENSION: ..."` |
//! | `LIMIT:TRAVEL` | a test or return reaching `travel_lower`/`travel_upper` (jogs beyond them are refused with -222) | `-200,"Execution error;LIMIT:TRAVEL: ..."` |
//! | `END:EXTENSION`, `END:STRAIN` | the extension / strain reaches the criterion in the direction the test moves (at once if already past) | none |
//! | `END:LOAD` | load >= criterion | none |
//! | `END:DROP` | load <= peak (1 - drop), once the peak >= the drop minimum (and > 0) | none |
//! | `END:CONTACT` | the fixture, having touched since `TEST:STARt`, has had no contact for `contact_debounce` (10 ms) | none |
//! | `STOP` | `TEST:STOP`, `CROSshead:STOP` | none |
//! | `TARGET`, `RETURN` | a jog / a return arrived | none |
//! | `NONE` | power-on, `*RST`, while moving | - |
//!
//! Protections stop only motion that goes further into them ("loads further": the load's
//! magnitude grows, i.e. the crosshead moves the fixture's loading way for a positive
//! reading), so the operator can always jog or return away, as a real frame's collision
//! mitigation allows. Errors are SCPI's `-200 Execution error` with the reason and the
//! numbers as detail: the standard codes have no device-specific range here. The frame
//! hands them to the bench with [`crate::twin::Twin::take_errors`], and every stop is also a
//! [`crate::twin::TwinEvent`].
//!
//! # Commands
//!
//! Numbers take units (`5 MM/MIN`, `1 MM/S`); bare numbers are in the unit shown. A query of
//! a setting replies in that unit, `OFF` for a criterion or limit that is not set.
//!
//! | wire form | parameters | reply / effect |
//! |---|---|---|
//! | `FRAMe:STATe?` | | `SETUP`, `READY`, `TESTING`, `STOPPED`, `RETURNING` |
//! | `FRAMe:UNLock` | | SETUP/STOPPED -> READY; `-221` in other states or while jogging |
//! | `FRAMe:RETurn` | | STOPPED/SETUP -> RETURNING -> SETUP; `-221` otherwise |
//! | `TEST:STARt` | | READY -> TESTING; `-221` naming the state otherwise |
//! | `TEST:STOP` | | ends a test (`STOP`); nothing in other states |
//! | `TEST:REASon?` | | the reason keyword above |
//! | `TEST:END:EXTension[?]` | extension [mm], -2000..2000 | end at this extension |
//! | `TEST:END:STRain[?]` | strain [%], -100..1000 | end at this strain |
//! | `TEST:END:LOAD[?]` | load [N], 0..1e6 | end when load >= value |
//! | `TEST:END:DROP[?]` | drop [%], 0.1..100 | end on a drop from the peak |
//! | `TEST:END:DROP:MINimum[?]` | load [N], 0..1e6, default 1 | the peak the drop needs |
//! | `TEST:END:CONTact[?]` | ON/OFF | end on loss of contact; query `1`/`0` |
//! | `TEST:END:CLEar` | optional: `EXTension`\|`STRain`\|`LOAD`\|`DROP`\|`CONTact`\|`ALL` | clears one, or all |
//! | `LIMit:LOAD[?]` | load [N], 0..1e6 | \|load\| limit |
//! | `LIMit:EXTension:UPPer[?]` | extension [mm], -2000..2000 | upper extension limit |
//! | `LIMit:EXTension:LOWer[?]` | extension [mm], -2000..2000 | lower extension limit |
//! | `LIMit:CLEar` | optional: `LOAD`\|`UPPer`\|`LOWer`\|`ALL` | clears one, or all |
//! | `CROSshead:SPEed[?]` | speed [mm/min], 0.001..1000, default 5 | test and jog speed, any state |
//! | `CROSshead:DIRection[?]` | `UP`\|`DOWN` | test direction |
//! | `CROSshead:POSition?` | | absolute position [mm], up positive |
//! | `CROSshead:MOVE:ABSolute` | position [mm] | jog there (SETUP; within the travel, else `-222`) |
//! | `CROSshead:MOVE:RELative` | distance [mm], up positive | jog by it (same rules) |
//! | `CROSshead:STOP` | | stops any motion (`STOP`) |
//! | `LCELl:CAPacity[?]` | capacity [N] | fits one of the `capacity_n` cells (SETUP, at rest); another value `-224` naming the list; clears the balance |
//! | `LCELl:BALance` | | tare: the load reads 0 now |
//! | `EXTension:ZERO` | | extension (and strain) zero here |
//! | `STRain:RESet` | | strain zero at the current extension |
//! | `GAUGe:LENGth[?]` | length [mm], 0.01..2000, default 100 | strain's gauge length |
//! | `SPECimen:DIAMeter[?]` | diameter [mm], 0.01..2000, default 50 | stress's diameter |
//! | `FIXTure[?]` | `COMPression`\|`BENDing`\|`HOOK` | mounts it (SETUP, at rest; `-221` if the rig lacks it); sets the direction (DOWN, DOWN, UP); clears the balance |
//! | `DATA:RATE[?]` | rate [Hz], 1..1000, default 100 | telemetry rate, any state |
//! | `MEASure:LOAD?` | | load [N] |
//! | `MEASure:EXTension?` | | extension [mm] |
//! | `MEASure:STRain?` | | strain [%] |
//! | `MEASure:STREss?` | | stress [kPa] |
//! | `MEASure:TIME?` | | simulation time since the current test started, frozen when it stops [s]; 0 before |
//! | `MEASure:CONTact?` | | `1`/`0` |
//! | `MEASure:PEAK?` | | highest load since the last `TEST:STARt` [N]; 0 before |
//!
//! (`MEASure:STRain?` is `MEAS:STR?`; the stress's short form is `MEAS:STRE?`, so the two
//! stay distinct.) `MEASure` queries read the values the last tick or DEM
//! step left (at most one DEM step old); telemetry samples read the world at their own time.
//!
//! `*RST` sets back the method (speed, direction for the mounted fixture, criteria, limits,
//! gauge length, diameter, drop minimum, rate), zeroes extension and strain at the current
//! position, clears the balance, the peak and the test's start, and stops the crosshead
//! where it is; the mounted fixture and load cell stay (they are hardware).
//!
//! # Telemetry
//!
//! Channels, in order, in the units the definition file names (these by default): `time`
//! [s] (simulation time), `extension` [mm], `load` [N], `strain` [%], `stress` [kPa],
//! `contact` [1]; 100 Hz by default, `DATA:RATE` 1 Hz to 1 kHz.
//!
//! # Settings (`[settings]`)
//!
//! `travel_lower`, `travel_upper` [length] (0, 1079 mm), `return_speed` [velocity]
//! (1000 mm/min), `caution_timeout` [time] (2 s), `contact_debounce` [time] (10 ms),
//! `overload` [-] (110 %), `capacity_1` .. `capacity_6` [force] (100 N, 500 N, 1 kN, 5 kN,
//! 30 kN, 50 kN; a slot of 0 N is empty). Power-on fits the largest cell (the load-cell rule
//! when the expected load is unknown). Capacities are six settings because a setting has
//! one dimension and one value.

mod command;
mod control;
mod frame;
mod rig;
mod spec;
mod state;

#[cfg(test)]
mod tests;

pub use frame::Instron;
pub use rig::{Fixture, FrameRig, RigError};
pub use spec::{FrameConfig, SettingsError, CAPACITY_SLOTS, SPEC};
pub use state::{FrameState, StopReason};
