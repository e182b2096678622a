//! A procedure's session: the bench, its recording and the bookkeeping the script's
//! functions share (latest samples, DEM statistics and snapshots on their own rates, the
//! progress display).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::lab::bench::{Bench, BenchObserver, Completion, InstrumentId, RequestId};
use crate::lab::recording::{snapshot, stats, Every};
use crate::math::Real;
use crate::record::{LogLevel, Recorder, StatsRecord};
use crate::twin::TwinEvent;

/// The bench's observer during a procedure: forwards everything to the recording and keeps
/// each instrument's latest sample for `telemetry()`.
pub(crate) struct Observer {
    pub(crate) recorder: Option<Recorder>,
    /// Latest sample per instrument: (seq, time, values).
    pub(crate) latest: Vec<Option<(u64, Real, Vec<Real>)>>,
}

impl BenchObserver for Observer {
    fn sample(&mut self, instrument: InstrumentId, seq: u64, time: Real, values: &[Real]) {
        if let Some(r) = &mut self.recorder {
            BenchObserver::sample(r, instrument, seq, time, values);
        }
        self.latest[instrument.0] = Some((seq, time, values.to_vec()));
    }

    fn event(&mut self, instrument: InstrumentId, event: &TwinEvent) {
        if let Some(r) = &mut self.recorder {
            BenchObserver::event(r, instrument, event);
        }
    }

    fn rate(&mut self, instrument: InstrumentId, time: Real, rate: Real) {
        if let Some(r) = &mut self.recorder {
            BenchObserver::rate(r, instrument, time, rate);
        }
    }

    fn exchange(
        &mut self,
        instrument: InstrumentId,
        request: RequestId,
        line: &str,
        received: Real,
        answered: Real,
        reply: Option<&str>,
    ) {
        if let Some(r) = &mut self.recorder {
            BenchObserver::exchange(r, instrument, request, line, received, answered, reply);
        }
    }
}

/// Why the session stopped stepping.
#[derive(Debug)]
pub(crate) enum Halt {
    /// The DEM blew up.
    BlowUp(String),
    /// Ctrl-C (the stop flag).
    Stopped,
    /// The run went past its wall-time budget ([`crate::procedure::RunOptions::max_wall`]):
    /// what to say.
    OutOfTime(String),
}

/// What a run that went past its wall-time budget `budget` says.
pub(crate) fn out_of_time(budget: std::time::Duration) -> String {
    format!(
        "the procedure ran past its wall-time budget of {:.0} s (granlab run --max-wall)",
        budget.as_secs_f64()
    )
}

/// The progress display: a bar on a terminal, nothing otherwise.
///
/// The plan counts *stepped* simulated time: the time the DEM integrates, not the time a
/// resting world skips ([`crate::dem::rest`]), since that is what costs. It is a list of
/// parts, each so many stepped seconds at a cost per simulated second (in a unit of the
/// procedure's choosing: a column built on the soft grain's step and tested on a stiffer
/// grain's, with flexible particles, plans the test's seconds at the build's cost times
/// the ratio of the steps and of the costs per step). The ETA is the work still planned
/// over the rate at which the last stretch was worked (a moving average over about
/// [`RATE_WINDOW`] of wall time), so it counts the slower test ahead while the column is
/// still being built, and follows a run whose cost changes otherwise (a growing pour): a
/// procedure plans again (`plan`) once it knows more, e.g. how many particles the pour put
/// in, or when a part begins whose cost it can state better. The bar is the wall time
/// gone over that and the ETA.
pub(crate) struct Progress {
    bar: ProgressBar,
    started: Instant,
    last_draw: Instant,
    /// The plan's parts: the stepped simulated time at which each ends [s] and its cost per
    /// simulated second (empty: no plan).
    parts: Vec<(Real, Real)>,
    /// The last rate sample: wall time, stepped time, and the smoothed rate [work/s].
    rate: Option<(Instant, Real, Real)>,
    stage: String,
}

/// Wall time over which the ETA's rate is averaged [s].
const RATE_WINDOW: f64 = 20.0;

impl Progress {
    pub(crate) fn new(visible: bool) -> Progress {
        let bar = if visible {
            ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr())
        } else {
            ProgressBar::hidden()
        };
        bar.set_style(
            ProgressStyle::with_template("{bar:30.cyan/blue} {msg}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        Progress {
            bar,
            started: Instant::now(),
            last_draw: Instant::now(),
            parts: Vec::new(),
            rate: None,
            stage: String::new(),
        }
    }

    /// Plans the simulated time still to be stepped from `stepped` [s] on: `parts`, each
    /// (seconds, cost per simulated second), one after another.
    pub(crate) fn plan(&mut self, stepped: Real, parts: &[(Real, Real)]) {
        let mut end = stepped;
        self.parts = parts
            .iter()
            .map(|&(seconds, cost)| {
                end += seconds;
                (end, cost)
            })
            .collect();
    }

    /// Stepped simulated time at which the plan ends [s] (0: no plan).
    fn planned_end(&self) -> Real {
        self.parts.last().map_or(0.0, |p| p.0)
    }

    /// The planned work of stepping from `a` to `b` [s]: each stretch at the cost of the
    /// part it falls in (before the plan, the first part's; past it, the last part's).
    fn work(&self, a: Real, b: Real) -> Real {
        let mut work = 0.0;
        let mut from = a;
        for (k, &(end, cost)) in self.parts.iter().enumerate() {
            let last = k + 1 == self.parts.len();
            let to = if last { b } else { end.min(b) };
            if to > from {
                work += (to - from) * cost;
                from = to;
            }
        }
        work
    }

    /// The smoothed working rate [work per wall s] after a sample at `stepped`.
    fn sample_rate(&mut self, stepped: Real) -> Option<Real> {
        let now = Instant::now();
        match self.rate {
            None => {
                self.rate = Some((now, stepped, 0.0));
                None
            }
            Some((at, from, smoothed)) => {
                let wall = now.duration_since(at).as_secs_f64();
                if wall < 0.5 {
                    return (smoothed > 0.0).then_some(smoothed);
                }
                let recent = self.work(from, stepped) / wall;
                let w = (wall / RATE_WINDOW).min(1.0);
                let rate = if smoothed > 0.0 {
                    smoothed + w * (recent - smoothed)
                } else {
                    recent
                };
                self.rate = Some((now, stepped, rate));
                (rate > 0.0).then_some(rate)
            }
        }
    }

    /// Redraws at most ten times a second: simulated time, stepped time of the plan,
    /// real-time factor, ETA and the stage. `stepped` is the stepped simulated time [s].
    fn update(&mut self, t: Real, stepped: Real, force: bool) {
        if self.bar.is_hidden() || (!force && self.last_draw.elapsed().as_millis() < 100) {
            return;
        }
        self.last_draw = Instant::now();
        let wall = self.started.elapsed().as_secs_f64();
        let rtf = if wall > 0.0 { t / wall } else { 0.0 };
        let rate = self.sample_rate(stepped);
        let mut msg = format!("t = {t:.3} s");
        let planned_end = self.planned_end();
        if planned_end > 0.0 {
            msg.push_str(&format!("  stepped {stepped:.3} of {planned_end:.3} s"));
        }
        msg.push_str(&format!("  RTF {rtf:.4}"));
        if let (true, Some(rate)) = (planned_end > stepped, rate) {
            // The bar shows the wall time gone over the time gone and the time to go, so
            // it neither runs ahead while the cheap part is stepped nor jumps back when
            // the procedure plans again.
            let eta = self.work(stepped, planned_end) / rate;
            msg.push_str(&format!("  ETA {}", clock(eta)));
            self.bar
                .set_position((1000.0 * wall / (wall + eta)).clamp(0.0, 1000.0) as u64);
        }
        if !self.stage.is_empty() {
            msg.push_str(&format!("  {}", self.stage));
        }
        self.bar.set_message(msg);
    }

    pub(crate) fn set_stage(&mut self, stage: &str, t: Real, stepped: Real) {
        self.stage = stage.to_string();
        self.update(t, stepped, true);
    }

    /// Prints a line above the bar (or to stderr without one).
    pub(crate) fn println(&self, line: &str) {
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    pub(crate) fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// `h:mm:ss` or `m:ss`.
fn clock(seconds: Real) -> String {
    let s = seconds.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{}:{:02}", s / 60, s % 60)
    }
}

/// What the script's functions act on.
pub(crate) struct Session {
    pub(crate) bench: Bench,
    pub(crate) observer: Observer,
    /// Period of `/dem/stats` [s] (0: off).
    stats: Every,
    /// Period of DEM snapshots [s] (0: only those the script asks for).
    snapshots: Every,
    /// The statistics written while the world rests, the rest they were taken in: a
    /// resting world's particles and contacts do not change, so they are written again
    /// (at the new time) instead of taken anew; likewise one periodic snapshot per rest.
    rest_stats: Option<(u64, StatsRecord)>,
    rest_snapshot: Option<u64>,
    pub(crate) progress: Progress,
    pub(crate) stop: Arc<AtomicBool>,
    /// When the run's wall-time budget ends, and how long it was.
    pub(crate) deadline: Option<(Instant, std::time::Duration)>,
    /// Longest a `send`/`query` may wait for its answer [s of simulation time].
    pub(crate) timeout: Real,
    /// Echo the log on stderr.
    pub(crate) echo: bool,
    /// The log so far: (time, level, message).
    pub(crate) log: Vec<(Real, LogLevel, String)>,
    /// Why stepping stopped, once it has (the script then ends with an error).
    pub(crate) halt: Option<Halt>,
    /// Why the specimen failed, if the script said so (`specimen_failed`): the procedure
    /// ran, but its test has no result.
    pub(crate) specimen: Option<String>,
    next_request: u64,
}

impl Session {
    pub(crate) fn new(
        bench: Bench,
        recorder: Option<Recorder>,
        stats_rate: Real,
        snapshot_rate: Real,
        progress: Progress,
        stop: Arc<AtomicBool>,
        echo: bool,
    ) -> Session {
        let n = bench.names().len();
        let now = bench.time();
        Session {
            bench,
            observer: Observer {
                recorder,
                latest: vec![None; n],
            },
            stats: Every::new(stats_rate, now),
            snapshots: Every::new(snapshot_rate, now),
            rest_stats: None,
            rest_snapshot: None,
            progress,
            stop,
            deadline: None,
            timeout: 3600.0,
            echo,
            log: Vec::new(),
            halt: None,
            specimen: None,
            next_request: 1,
        }
    }

    /// The instrument called `name`, or an error that lists the bench's instruments.
    pub(crate) fn instrument(&self, name: &str) -> Result<InstrumentId, String> {
        self.bench.find(name).ok_or_else(|| {
            format!(
                "no instrument `{name}`; the bench has: {}",
                self.bench.names().join(", ")
            )
        })
    }

    /// One control tick, then the statistics and snapshots that fell due.
    pub(crate) fn tick(&mut self) -> Result<Vec<Completion>, Halt> {
        if self.stop.load(Ordering::Relaxed) {
            return Err(Halt::Stopped);
        }
        if let Some((end, budget)) = self.deadline {
            if Instant::now() >= end {
                return Err(Halt::OutOfTime(out_of_time(budget)));
            }
        }
        let done = self
            .bench
            .run_tick(&mut self.observer)
            .map_err(|e| Halt::BlowUp(e.to_string()))?;
        let t = self.bench.time();
        let half = 0.5 * self.bench.world.dt();
        if self.stats.due(t, half) {
            self.write_stats();
        }
        if self.snapshots.due(t, half) {
            let rest = self.bench.rest();
            let rest = rest.resting().then_some(rest.rests);
            if rest.is_none() || rest != self.rest_snapshot {
                self.write_snapshot();
            }
            self.rest_snapshot = rest;
        }
        let stepped = self.bench.stepped_time();
        self.progress.update(t, stepped, false);
        Ok(done)
    }

    /// Sends `line` to `instrument` and ticks until it is answered; `Ok(None)` after
    /// `timeout` of simulation time without an answer.
    pub(crate) fn exchange(
        &mut self,
        instrument: InstrumentId,
        line: &str,
    ) -> Result<Option<Option<String>>, Halt> {
        let request = RequestId(self.next_request);
        self.next_request += 1;
        self.bench.submit(instrument, request, Ok(line.to_string()));
        let deadline = self.bench.time() + self.timeout;
        loop {
            for c in self.tick()? {
                if c.request == request && c.instrument == instrument {
                    return Ok(Some(c.reply));
                }
            }
            if self.bench.time() > deadline {
                return Ok(None);
            }
        }
    }

    /// Runs until simulation time `t` [s].
    pub(crate) fn run_until(&mut self, t: Real) -> Result<(), Halt> {
        let half = 0.5 * self.bench.world.dt();
        while self.bench.time() + half < t {
            self.tick()?;
        }
        Ok(())
    }

    /// A log line: recorded on `/log`, kept, and echoed.
    pub(crate) fn log(&mut self, level: LogLevel, message: &str, file: &str, line: u32) {
        let t = self.bench.time();
        if let Some(r) = &self.observer.recorder {
            r.log(t, level, "procedure", message, file, line);
        }
        if self.echo {
            let tag = match level {
                LogLevel::Debug => "debug",
                LogLevel::Info => "info",
                LogLevel::Warning => "warning",
                LogLevel::Error => "error",
                LogLevel::Fatal => "fatal",
            };
            let at = if file.is_empty() {
                String::new()
            } else {
                format!(" {file}:{line}")
            };
            self.progress
                .println(&format!("[t = {t:.4} s] {tag}{at}: {message}"));
        }
        self.log.push((t, level, message.to_string()));
    }

    /// Engine statistics now, on `/dem/stats`.
    pub(crate) fn write_stats(&mut self) {
        let Some(r) = &self.observer.recorder else {
            return;
        };
        let rest = self.bench.rest();
        let record = match (rest.resting(), &self.rest_stats) {
            (true, Some((n, record))) if *n == rest.rests => record.clone(),
            (true, _) => {
                let record = stats(&self.bench.world);
                self.rest_stats = Some((rest.rests, record.clone()));
                record
            }
            (false, _) => stats(&self.bench.world),
        };
        r.stats(self.bench.time(), &record);
    }

    /// The particles and walls now, on `/dem/particles`, `/dem/bodies` and `/dem/walls`.
    pub(crate) fn write_snapshot(&mut self) {
        let Some(r) = &self.observer.recorder else {
            return;
        };
        r.snapshot(self.bench.time(), &snapshot(&self.bench.world));
    }
}

#[cfg(test)]
mod tests {
    use super::Progress;

    /// A plan of 2 s at cost 1 then 1 s at cost 8 (a test on a step three times shorter
    /// and a step 2.7 times dearer): 10 units of work in all, 8 of them in the last
    /// second, whatever stretch of it is asked; stepping past the plan goes on at the
    /// last part's cost, and before it at the first's.
    #[test]
    fn the_plan_weighs_each_part_by_its_cost() {
        let mut p = Progress::new(false);
        p.plan(0.5, &[(2.0, 1.0), (1.0, 8.0)]);
        assert_eq!(p.planned_end(), 3.5);
        assert_eq!(p.work(0.5, 3.5), 10.0);
        assert_eq!(p.work(2.5, 3.5), 8.0);
        assert_eq!(p.work(2.0, 3.0), 0.5 + 4.0);
        assert_eq!(p.work(3.5, 4.0), 4.0);
        assert_eq!(p.work(0.0, 0.5), 0.5);
        assert_eq!(p.work(3.0, 2.0), 0.0);
        // Planned again, the old parts are gone.
        p.plan(1.0, &[(1.0, 3.0)]);
        assert_eq!(p.work(1.0, 2.0), 3.0);
        assert_eq!(p.work(0.0, 1.0), 3.0);
    }
}
