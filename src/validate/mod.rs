//! The validator: checks a recording against its protocol from the recording alone
//! (`granlab validate FILE`).
//!
//! [`validate_recording`] reads an MCAP recording ([`crate::record`]) and returns a
//! [`Report`]: one [`Check`] per row, each with what it checks, on which topic, the verdict
//! ([`Status`]), what the recording shows, what the protocol asks (with its tolerance) and,
//! for a failure, where and why. A check whose instrument, topic or mark the recording lacks
//! is skipped, never failed for the absence. A recording that is not whole (a killed run)
//! is refused with [`RecordError::Incomplete`], which points at `granlab recover`.
//!
//! The tolerances come from how the lab works (see [`crate::lab::bench`]): the DEM step `dt`
//! and the control tick `control_dt` of the `run` metadata, and each instrument's sample
//! period. Times closer than 1 ns ([`TIME_EPS`]) are the same instant.
//!
//! # The checks
//!
//! | check | subject | passes when | tolerance |
//! |---|---|---|---|
//! | `seq` | `/<i>/telemetry` | `seq` and `time` strictly increase | - |
//! | `missed samples` | `/<i>/telemetry` | `seq` steps by 1 and no interval is over 1.5 / rate (a rate change re-anchors the grid: the first sample after it is due one new period later); a failure names the times around each gap | - |
//! | `rate` | `/<i>/telemetry` | per stretch of one configured rate (the channel's `rate` metadata, then each `/<i>/rate` change), the mean interval between consecutive samples is 1 / rate | `dt x runs / intervals`: each sample lies within dt/2 of its grid point, so only the two ends of each run of consecutive intervals count |
//! | `jitter` | `/<i>/telemetry` | max and rms of `interval - 1/rate` over consecutive samples (and from a rate change to the first sample after it, which places the new grid); the max is under dt | `dt` |
//! | `reply latency` | `/<i>/reply` | every line without `*OPC?`/`*WAI` is answered (`answered - received`) within one control tick; lines that hold are reported (count, longest), not failed | `control_dt` |
//! | `schedule levels` | `/shaker/telemetry` | for each scheduled test (`SCHEDule:STATe ON` at `INITiate`), the k-th level the `level` channel shows is `SOURce:LEVel + k SCHEDule:STEP`, none above `SCHEDule:MAXimum` | [`LEVEL_TOLERANCE_G`] (1 ug) |
//! | `schedule timing` | `/shaker/telemetry` | level k first shows at `t0 + k SCHEDule:INTerval` (`t0` the `INITiate` tick), no level that was due is missing, the maximum is held one interval | a control tick plus the sample period: a step is taken at its instant and first shown by the next sample |
//! | `frequency` | `/shaker/telemetry` | the zero crossings of `demand` in each hold (a level after its `CONTrol:RAMP` cycles) give `SOURce:FREQuency`: (crossings - 1) / (2 (last - first)) | [`FREQUENCY_TOLERANCE`] (0.1 %) |
//! | `pre-strain` | `/instron/telemetry` | at the `prestrain` mark, the Instron extension (first sample at or after it) over `height_mm` reaches `target`, and the mark's `extension_mm` agrees with it | [`TARGET_TOLERANCE`] (0.1 %) |
//! | `end of test` | `/<i>/telemetry` | for each `test_end` mark: the instrument reported an end by the mark's criterion (`END:<C>` / `ENDED <C>` event) after the test's start, the mark's reason names the criterion, and the telemetry shows it: strain or extension reached `target` (at most a sample period and a control tick before the end), load reached it, the load dropped by it from its peak, or `contact` read 0 in every sample of the debounce before the end after reading 1 | [`TARGET_TOLERANCE`]; for load, plus the last sample-to-sample change; for contact, a DEM step |
//! | `time scale` | `procedure` | the `procedure` metadata's `time_scale` is 1 and every schedule interval is the lab's (`nominal_interval_s` of the `schedule` mark, else [`LAB_INTERVAL`], 10 s); otherwise an info row "protocol time-compressed x20: schedule interval 0.5 s against the lab's 10 s", not a failure | 1e-9 relative |
//!
//! The shaker's tests are read from its command lines as its front panel read them
//! (`commands.rs`, `shaker.rs`): settings start at the definition's power-on values (the
//! attached `instruments/vg-100.toml`, else the built-in one), `*RST` restores them, and an
//! `INITiate` starts a test only if the shaker's `INITiate:` event confirms it (where the
//! recording has the shaker's events). The procedure's marks (see [`crate::record`]) say
//! what it meant to do; the rows that use them pass only when the telemetry shows it done.
//!
//! ```no_run
//! # fn main() -> Result<(), granlab::record::RecordError> {
//! let report = granlab::validate::validate_recording("run.mcap")?;
//! println!("{report}");
//! for c in report.failures() {
//!     eprintln!("{} on {}: {}", c.name, c.subject, c.reason);
//! }
//! std::process::exit(if report.passed() { 0 } else { 1 });
//! # }
//! ```

mod commands;
mod criteria;
mod data;
mod latency;
mod protocol;
mod report;
mod schedule;
mod shaker;
mod show;
mod timing;

use std::path::Path;

use crate::math::Real;
use crate::record::RecordError;

pub use criteria::TARGET_TOLERANCE;
pub use protocol::LAB_INTERVAL;
pub use report::{Check, Report, Status};
pub use schedule::{FREQUENCY_TOLERANCE, LEVEL_TOLERANCE_G};

/// Times closer than this are the same instant [s] (sums of DEM steps differ by rounding).
pub const TIME_EPS: Real = 1e-9;

/// Validates the recording at `path`: every check of the [module docs](self), in this
/// order: per instrument (by name) `seq`, `missed samples`, `rate`, `jitter`; per instrument
/// `reply latency`; the shaker's `schedule levels`, `schedule timing`, `frequency`;
/// `pre-strain`; `end of test`; `time scale`. Fails only when the file cannot be read as a
/// whole recording.
pub fn validate_recording(path: impl AsRef<Path>) -> Result<Report, RecordError> {
    let data = data::load(path.as_ref())?;
    let mut checks = Vec::new();
    for (subject, note) in &data.notes {
        checks.push(Check::new("definition", subject, Status::Info).reason(note.clone()));
    }
    for inst in data.instruments.values() {
        checks.extend(timing::check(inst, data.dt));
    }
    for inst in data.instruments.values() {
        checks.push(latency::check(inst, data.control_dt));
    }
    let (rows, runs) = schedule::check(&data);
    checks.extend(rows);
    checks.extend(criteria::prestrain(&data));
    checks.extend(criteria::end_of_test(&data, &runs));
    checks.push(protocol::check(&data, &runs));
    Ok(Report {
        file: data.path,
        checks,
    })
}
