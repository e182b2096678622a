//! The replay clock: which recorded instant the wall clock stands for, and when a recorded
//! instant is due.
//!
//! Recorded time is kept in integer nanoseconds, as the recording's log times are, so a
//! deadline is computed from exact offsets: recorded instant `t` of cycle `k` is due
//! `(k * span + t - start) / rate` after the clock began, rounded to the nanosecond, where
//! `span = end - start`. The clock runs on `tokio::time`, so tests drive it with paused
//! time.

use std::sync::OnceLock;
use std::time::Duration;

use tokio::time::Instant;

/// Recorded time against the wall clock. See the [module docs](self).
#[derive(Debug)]
pub struct ReplayClock {
    start_ns: u64,
    end_ns: u64,
    rate: f64,
    looping: bool,
    began: OnceLock<Instant>,
}

impl ReplayClock {
    /// A clock over recorded times `start_ns..=end_ns` [ns] running `rate` recorded seconds
    /// per wall second, wrapping back to `start_ns` at `end_ns` when `looping`. It stands
    /// still at `start_ns` until [`begin`](Self::begin).
    pub fn new(start_ns: u64, end_ns: u64, rate: f64, looping: bool) -> ReplayClock {
        ReplayClock {
            start_ns,
            end_ns: end_ns.max(start_ns),
            rate,
            looping,
            began: OnceLock::new(),
        }
    }

    /// Starts the clock at wall instant `at` (only the first call counts).
    pub fn begin(&self, at: Instant) {
        let _ = self.began.set(at);
    }

    /// The wall instant it began, if it has.
    pub fn began(&self) -> Option<Instant> {
        self.began.get().copied()
    }

    /// The recorded time it starts from [ns].
    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// The recorded time it ends (or wraps) at [ns].
    pub fn end_ns(&self) -> u64 {
        self.end_ns
    }

    /// Recorded nanoseconds of one cycle, `end - start`.
    pub fn span_ns(&self) -> u64 {
        self.end_ns - self.start_ns
    }

    /// The recorded time [ns] the wall instant `now` stands for: `start` before the clock
    /// began, then rising at `rate`, held at `end` at the end (or wrapped, when looping).
    pub fn at(&self, now: Instant) -> u64 {
        let Some(&began) = self.began.get() else {
            return self.start_ns;
        };
        let wall = now.saturating_duration_since(began).as_nanos() as f64;
        // `as` saturates: a clock run for centuries stays at the end.
        let offset = (wall * self.rate).round() as u64;
        let span = self.span_ns();
        if self.looping && span > 0 {
            self.start_ns + offset % span
        } else {
            self.start_ns.saturating_add(offset).min(self.end_ns)
        }
    }

    /// The wall duration that `recorded_ns` of recorded time takes at this rate.
    pub fn wall(&self, recorded_ns: u64) -> Duration {
        Duration::from_nanos((recorded_ns as f64 / self.rate).round() as u64)
    }

    /// When recorded instant `t_ns` of cycle `cycle` (0 for the first pass) is due; `None`
    /// before the clock began. An instant before `start` is due at the cycle's start.
    pub fn deadline(&self, cycle: u64, t_ns: u64) -> Option<Instant> {
        let began = *self.began.get()?;
        let offset = u128::from(cycle) * u128::from(self.span_ns())
            + u128::from(t_ns.saturating_sub(self.start_ns));
        let wall = (offset as f64 / self.rate).round() as u64;
        Some(began + Duration::from_nanos(wall))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stands_still_until_it_begins_then_runs_at_its_rate() {
        let clock = ReplayClock::new(2_000_000_000, 5_000_000_000, 10.0, false);
        let t0 = Instant::now();
        assert_eq!(clock.at(t0 + Duration::from_secs(3)), 2_000_000_000);
        assert_eq!(clock.deadline(0, 3_000_000_000), None);
        clock.begin(t0);
        clock.begin(t0 + Duration::from_secs(9)); // ignored
        assert_eq!(clock.at(t0), 2_000_000_000);
        assert_eq!(clock.at(t0 + Duration::from_millis(100)), 3_000_000_000);
        // Held at the end.
        assert_eq!(clock.at(t0 + Duration::from_secs(60)), 5_000_000_000);
        assert_eq!(
            clock.deadline(0, 3_000_000_000),
            Some(t0 + Duration::from_millis(100))
        );
        assert_eq!(clock.deadline(0, 0), Some(t0));
        assert_eq!(clock.wall(1_000_000_000), Duration::from_millis(100));
    }

    #[test]
    fn a_looping_clock_wraps_to_its_start() {
        let clock = ReplayClock::new(1_000, 3_000, 1.0, true);
        let t0 = Instant::now();
        clock.begin(t0);
        assert_eq!(clock.span_ns(), 2_000);
        assert_eq!(clock.at(t0 + Duration::from_nanos(1_500)), 2_500);
        assert_eq!(clock.at(t0 + Duration::from_nanos(2_000)), 1_000);
        assert_eq!(clock.at(t0 + Duration::from_nanos(4_700)), 1_700);
        assert_eq!(
            clock.deadline(2, 1_500),
            Some(t0 + Duration::from_nanos(4_500))
        );
    }
}
