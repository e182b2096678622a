//! The lab bench: one simulation clock for the DEM and every instrument.
//!
//! Time advances in control ticks of `control_dt` (default 1 ms, rounded to a whole number
//! of DEM steps). At each tick at time `t`, in this order:
//!
//! 1. each instrument's [`Device`] takes the lines that arrived since the last tick, oldest
//!    first, and answers them at time `t` (a command takes effect at the next control tick,
//!    never in the middle of one); lines held by `*OPC?` or `*WAI` are retried first (a
//!    held line whose client hung up or sent a device clear is let go), and while a
//!    client's line is held, that client's later lines wait behind it; other clients' lines
//!    are taken as usual (IEEE 488.2: the wait is the sender's);
//! 2. each twin's [`Twin::tick`](crate::twin::Twin::tick) applies its state to the world and
//!    runs its control logic (limits, end criteria, schedules);
//! 3. the DEM steps to the next tick; before each step every twin's
//!    [`Twin::drive`](crate::twin::Twin::drive) moves its walls to where they are at the end
//!    of the step, and after each step every twin whose next sample is due is sampled.
//!
//! Errors a twin raised on its own during its tick ([`Twin::take_errors`](crate::twin::Twin::take_errors))
//! are queued right after it, so a `SYST:ERR?` at the next tick reads them.
//!
//! Samples are due on the grid `t_k = t_a + k / rate`, k = 1, 2, ... (anchored at the tick
//! where the instrument was added or its rate was last set) and taken after the first DEM
//! step that reaches `t_k - dt/2`; they carry the time of that
//! step, so a sample's timestamp is its true simulation time and differs from the ideal grid
//! by less than half a DEM step.
//!
//! **Interlock.** [`Bench::run_tick_interlocked`] (the live lab's tick) keeps the world as
//! it was at the tick's start; when a step blows up (a client drove the crosshead into the
//! bed at full speed), the world is put back and every twin's
//! [`Twin::interlock`](crate::twin::Twin::interlock) stops its motion and queues an error,
//! as a real instrument's interlock would. A procedure's [`Bench::run_tick`] ends with the
//! blow-up instead (`result=guard`).
//!
//! The bench is synchronous and owns no clock but the simulation's: the server paces it to
//! the wall clock ([`crate::lab::server`]); tests and procedures just call
//! [`Bench::run_tick`] or [`Bench::run_until`].

use std::collections::VecDeque;

use std::sync::Arc;

use crate::dem::{BlowUp, Pipeline, RestParams, RestWatch, World};
use crate::math::Real;
use crate::protocol::{ConnectionWatch, FrameError};
use crate::twin::device::{Client, PANEL};
use crate::twin::{Device, Response, Twin, TwinEvent};

/// Index of an instrument on the bench.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct InstrumentId(pub usize);

/// Identifies a request so its reply can be routed back (a connection's line counter, a
/// script's call).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RequestId(pub u64);

/// Request ids from here up are the bench's own ([`Bench::query`]); transports number
/// theirs below.
pub const INTERNAL_REQUESTS: u64 = 1 << 62;

/// How the bench runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BenchParams {
    /// Control tick [s] (default: 1e-3), rounded to a whole number of DEM steps (at least 1).
    pub control_dt: Real,
    /// Worker threads of the DEM (default: 2).
    pub threads: usize,
    /// When the world rests and its steps are skipped ([`crate::dem::rest`]); `None`:
    /// every step is taken (default: `Some(RestParams::default())`).
    pub rest: Option<RestParams>,
}

impl Default for BenchParams {
    fn default() -> Self {
        BenchParams {
            control_dt: 1e-3,
            threads: 2,
            rest: Some(RestParams::default()),
        }
    }
}

/// A request answered at a tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Completion {
    /// The instrument that answered.
    pub instrument: InstrumentId,
    /// The request.
    pub request: RequestId,
    /// The reply line, if the line had queries.
    pub reply: Option<String>,
    /// Simulation time the line was taken up [s] (as seconds, for the record).
    pub received: Real,
}

/// What the bench reports as it runs: telemetry, events, exchanges. The defaults ignore them.
pub trait BenchObserver {
    /// A telemetry sample of `instrument` taken at `time` [s] (values in the definition's
    /// channel order and units).
    fn sample(&mut self, _instrument: InstrumentId, _seq: u64, _time: Real, _values: &[Real]) {}
    /// A twin reported something on its own.
    fn event(&mut self, _instrument: InstrumentId, _event: &TwinEvent) {}
    /// The acquisition rate of `instrument` was set to `rate` [Hz] at `time` [s].
    fn rate(&mut self, _instrument: InstrumentId, _time: Real, _rate: Real) {}
    /// A line was answered: taken up at `received`, answered at `answered` [s].
    fn exchange(
        &mut self,
        _instrument: InstrumentId,
        _request: RequestId,
        _line: &str,
        _received: Real,
        _answered: Real,
        _reply: Option<&str>,
    ) {
    }
}

/// An observer that drops everything.
pub struct NoObserver;

impl BenchObserver for NoObserver {}

struct Pending {
    /// Who sent it ([`PANEL`] for the bench's own queries and [`Bench::submit`]).
    client: Client,
    request: RequestId,
    line: Result<String, FrameError>,
    received: Option<Real>,
    /// The sender's connection and its device-clear count when it sent the line: a held
    /// line is let go once the connection is gone or cleared since.
    watch: Option<(Arc<ConnectionWatch>, u64)>,
}

impl Pending {
    fn released(&self) -> bool {
        self.watch
            .as_ref()
            .is_some_and(|(w, clears)| w.released_since(*clears))
    }
}

/// A sample taken during a tick: (instrument, seq, time [s], values).
type Sample = (usize, u64, Real, Vec<Real>);

struct Sampler {
    rate: Real,
    anchor: Real,
    index: u64,
    seq: u64,
}

impl Sampler {
    fn due(&self) -> Real {
        self.anchor + self.index as Real / self.rate
    }
}

struct Instrument {
    name: String,
    device: Device,
    inbox: VecDeque<Pending>,
    /// The lines held by `*OPC?` or `*WAI`, at most one per client, oldest first.
    held: Vec<Pending>,
    sampler: Sampler,
}

/// The bench: a world, its pipeline and the instruments around it. See the module docs.
pub struct Bench {
    /// The simulated world.
    pub world: World,
    pipeline: Pipeline,
    rest: RestWatch,
    instruments: Vec<Instrument>,
    steps_per_tick: u64,
    ticks: u64,
    /// Simulated time stepped (not skipped at rest) [s].
    stepped: Real,
    next_internal: u64,
}

impl Bench {
    /// A bench around `world` (its time step must be set or derivable).
    pub fn new(world: World, params: BenchParams) -> Bench {
        let dt = world.dt();
        let steps_per_tick = ((params.control_dt / dt).round() as u64).max(1);
        Bench {
            world,
            pipeline: Pipeline::new(params.threads),
            rest: match params.rest {
                Some(p) => RestWatch::new(p),
                None => RestWatch::default(),
            },
            instruments: Vec::new(),
            steps_per_tick,
            ticks: 0,
            stepped: 0.0,
            next_internal: INTERNAL_REQUESTS,
        }
    }

    /// Puts an instrument on the bench under `name` (`"instron"`, `"shaker"`, `"clamshell"`).
    pub fn add(&mut self, name: &str, twin: Box<dyn Twin>) -> InstrumentId {
        let rate = twin.sample_rate();
        let now = self.world.time;
        self.instruments.push(Instrument {
            name: name.to_string(),
            device: Device::new(twin),
            inbox: VecDeque::new(),
            held: Vec::new(),
            sampler: Sampler {
                rate,
                anchor: now,
                index: 1,
                seq: 0,
            },
        });
        InstrumentId(self.instruments.len() - 1)
    }

    /// The instrument called `name`.
    pub fn find(&self, name: &str) -> Option<InstrumentId> {
        self.instruments
            .iter()
            .position(|i| i.name == name)
            .map(InstrumentId)
    }

    /// The instruments' names, in order of their ids.
    pub fn names(&self) -> Vec<&str> {
        self.instruments.iter().map(|i| i.name.as_str()).collect()
    }

    /// The device of an instrument (to read its twin's state).
    pub fn device(&self, id: InstrumentId) -> &Device {
        &self.instruments[id.0].device
    }

    /// The DEM pipeline.
    pub fn pipeline(&mut self) -> &mut Pipeline {
        &mut self.pipeline
    }

    /// Sets the rate [1/s] at which the rest watch damps a calm world (0: never;
    /// [`crate::dem::RestWatch::set_calm`]).
    pub fn set_calm(&mut self, rate: Real) {
        self.rest.set_calm(&mut self.world, rate);
    }

    /// Simulated time the DEM has stepped, not counting the time the world rested [s].
    pub fn stepped_time(&self) -> Real {
        self.stepped
    }

    /// The watch that lets the world rest (its counters: steps skipped, rests).
    pub fn rest(&self) -> &RestWatch {
        &self.rest
    }

    /// Gives the grains (every material) the Young's modulus `young` [Pa] and the DEM the
    /// step `dt` [s] (the caller keeps its fraction of the Rayleigh time), keeping the
    /// control tick: see [`World::set_young`]. Returns the elastic energy this adds to the
    /// contacts as they stand [J]: Hertz's normal energy `(8/15) E* sqrt(R*) delta^(5/2)`
    /// grows in the ratio of the moduli at the same overlaps (the tangential springs' in
    /// the same ratio, not counted), as does a flexible particle's bonds' energy, and the
    /// packing gives it back as it relaxes to its smaller overlaps.
    pub fn set_young(
        &mut self,
        young: Real,
        dt: Real,
    ) -> Result<Real, crate::dem::material::MaterialError> {
        let tick = self.control_dt();
        let before: Real = crate::dem::contact_list(&self.world)
            .iter()
            .map(|c| 0.4 * c.normal_force.max(0.0) * c.overlap.max(0.0))
            .sum::<Real>()
            // The bonds of flexible particles stiffen with the grains.
            + self.world.flex.energy;
        let old: Vec<Real> = (0..self.world.materials.len())
            .map(|k| {
                self.world
                    .materials
                    .get(crate::dem::MaterialId(k as u16))
                    .young
            })
            .collect();
        self.world.set_young(young)?;
        self.world.params.dt = dt;
        self.steps_per_tick = ((tick / dt).round() as u64).max(1);
        self.rest.wake_in(&mut self.world);
        // Every contact's normal energy scales with E*; the grains share one modulus.
        let ratio = old.first().map_or(1.0, |e| young / e);
        Ok(before * (ratio - 1.0))
    }

    /// Scales gravity to `fraction` of the standard 9.81 m/s^2, downwards (1: the lab's).
    /// Used to keep a soft model's weight in the lab's proportion to its stiffness: in a
    /// quasi-static packing of Hertz contacts and elastic particles the state depends on
    /// the loads only through `sigma / E`, so grains `s` times softer than the lab's under
    /// `s` times less gravity stand as the lab's do, with every stress `s` times smaller.
    pub fn set_gravity(&mut self, fraction: Real) {
        self.world.params.gravity =
            crate::math::Vector::new(0.0, 0.0, -crate::dem::world::STANDARD_GRAVITY * fraction);
        self.rest.wake_in(&mut self.world);
    }

    /// Makes the particles of `template` flexible from now on, those in the world included
    /// ([`World::make_bodies_flexible`]: nothing moves, every contact carries on); returns
    /// how many were turned.
    pub fn make_flexible(
        &mut self,
        template: crate::dem::TemplateId,
    ) -> Result<usize, crate::dem::FlexError> {
        let turned = self.world.make_bodies_flexible(template)?;
        self.rest.wake_in(&mut self.world);
        Ok(turned)
    }

    /// Control tick [s]: a whole number of DEM steps.
    pub fn control_dt(&self) -> Real {
        self.steps_per_tick as Real * self.world.dt()
    }

    /// Simulation time [s].
    pub fn time(&self) -> Real {
        self.world.time
    }

    /// Queues a line (or the framing error that replaced it) for `instrument` from the
    /// front panel ([`PANEL`]); it is taken up at the next control tick.
    pub fn submit(
        &mut self,
        instrument: InstrumentId,
        request: RequestId,
        line: Result<String, FrameError>,
    ) {
        self.submit_from(instrument, PANEL, request, line, None);
    }

    /// Queues a line of `client` for `instrument`; it is taken up at the next control tick,
    /// after the client's earlier lines. `watch`: the client's connection and its
    /// device-clear count when the line was sent ([`DeviceRequest`](crate::protocol::DeviceRequest)):
    /// if the line is held by `*OPC?` or `*WAI`, it is let go, unanswered, once the
    /// connection is gone or cleared again.
    pub fn submit_from(
        &mut self,
        instrument: InstrumentId,
        client: Client,
        request: RequestId,
        line: Result<String, FrameError>,
        watch: Option<(Arc<ConnectionWatch>, u64)>,
    ) {
        self.instruments[instrument.0].inbox.push_back(Pending {
            client,
            request,
            line,
            received: None,
            watch,
        });
    }

    /// Whether any line is waiting or held.
    pub fn has_pending(&self) -> bool {
        self.instruments
            .iter()
            .any(|i| !i.held.is_empty() || !i.inbox.is_empty())
    }

    /// One control tick (see the module docs): returns the requests answered at its start.
    pub fn run_tick(
        &mut self,
        observer: &mut dyn BenchObserver,
    ) -> Result<Vec<Completion>, BlowUp> {
        let mut done = Vec::new();
        self.take_lines(observer, &mut done);
        self.tick_twins(observer);
        let mut samples = Vec::new();
        let stepped = self.step_tick(&mut samples);
        if stepped.is_err() {
            // What was sampled up to the blow-up is kept.
            for (k, seq, t, values) in &samples {
                observer.sample(InstrumentId(*k), *seq, *t, values);
            }
        }
        stepped?;
        self.publish(samples, observer);
        Ok(done)
    }

    /// One control tick that a blow-up cannot end (the live lab's): the world is kept as
    /// it was at the tick's start, and when a step of the tick blows up, it is put back,
    /// the tick's samples are dropped (the sample grid rewound), and every twin's
    /// [`Twin::interlock`](crate::twin::Twin::interlock) stops what it drives, queues an
    /// error and reports an event. The lines taken at the tick's start stay answered.
    /// Returns the completions and the blow-up, if there was one. The copy costs about 1 %
    /// of a tick: 1.6 ms for the settled `z-1000` bed (22,000 spheres with their contacts)
    /// against 173 ms for its 200 steps on 2 threads (measured on the 2-core CI machine).
    pub fn run_tick_interlocked(
        &mut self,
        observer: &mut dyn BenchObserver,
    ) -> (Vec<Completion>, Option<BlowUp>) {
        let mut done = Vec::new();
        let checkpoint = self.world.clone();
        let grids: Vec<(u64, u64)> = self
            .instruments
            .iter()
            .map(|i| (i.sampler.index, i.sampler.seq))
            .collect();
        let now = self.world.time;
        self.take_lines(observer, &mut done);
        self.tick_twins(observer);
        let mut samples = Vec::new();
        match self.step_tick(&mut samples) {
            Ok(()) => {
                self.publish(samples, observer);
                (done, None)
            }
            Err(blowup) => {
                self.world = checkpoint;
                // Caches and forces are taken anew from the state put back.
                self.world.contacts.invalidate();
                self.world.touch();
                self.rest.wake_in(&mut self.world);
                let cause = format!("stopped at {blowup}; rolled back to t = {now:.6} s");
                for (inst, (index, seq)) in self.instruments.iter_mut().zip(grids) {
                    inst.sampler.index = index;
                    inst.sampler.seq = seq;
                    // Its events come with its next tick.
                    inst.device.twin_mut().interlock(&self.world, now, &cause);
                    for error in inst.device.twin_mut().take_errors() {
                        inst.device.report(error);
                    }
                }
                self.ticks += 1;
                (done, Some(blowup))
            }
        }
    }

    /// The tick's first phase: each instrument takes its lines at the tick's time.
    fn take_lines(&mut self, observer: &mut dyn BenchObserver, done: &mut Vec<Completion>) {
        let now = self.world.time;
        for (k, inst) in self.instruments.iter_mut().enumerate() {
            let id = InstrumentId(k);
            inst.device.poll();
            // Held lines first, oldest first: let go those whose client left or cleared,
            // go on with those whose operation is done.
            let mut i = 0;
            while i < inst.held.len() {
                let client = inst.held[i].client;
                if inst.held[i].released() {
                    inst.device.release(client);
                    let held = inst.held.remove(i);
                    finish(id, held, None, now, observer, done);
                    continue;
                }
                match inst.device.resume_for(client, now) {
                    Some(reply) => {
                        let held = inst.held.remove(i);
                        finish(id, held, reply, now, observer, done);
                    }
                    None => i += 1,
                }
            }
            // New lines in arrival order; a client's line waits behind its held one.
            let mut later = VecDeque::new();
            while let Some(mut pending) = inst.inbox.pop_front() {
                let client = pending.client;
                if inst.device.is_held_by(client)
                    || later.iter().any(|p: &Pending| p.client == client)
                {
                    later.push_back(pending);
                    continue;
                }
                pending.received = Some(now);
                let response = match &pending.line {
                    Ok(line) => inst.device.handle_line_from(client, Ok(line), now),
                    Err(e) => inst.device.handle_line_from(client, Err(e), now),
                };
                match response {
                    Response::Done(reply) => finish(id, pending, reply, now, observer, done),
                    Response::Held => inst.held.push(pending),
                }
            }
            inst.inbox = later;
        }
    }

    /// The tick's second phase: each twin's tick, its errors and its sample rate.
    fn tick_twins(&mut self, observer: &mut dyn BenchObserver) {
        let now = self.world.time;
        for (k, inst) in self.instruments.iter_mut().enumerate() {
            for event in inst.device.twin_mut().tick(&mut self.world, now) {
                observer.event(InstrumentId(k), &event);
            }
            for error in inst.device.twin_mut().take_errors() {
                inst.device.report(error);
            }
            // A rate set by a command re-anchors the sample grid here.
            let rate = inst.device.twin().sample_rate();
            if rate != inst.sampler.rate {
                observer.rate(InstrumentId(k), now, rate);
                inst.sampler.rate = rate;
                inst.sampler.anchor = now;
                inst.sampler.index = 1;
            }
        }
    }

    /// The tick's steps; the samples taken go to `samples`, (instrument, seq, time, values).
    fn step_tick(&mut self, samples: &mut Vec<Sample>) -> Result<(), BlowUp> {
        let dt = self.world.dt();
        let steps = self.steps_per_tick;
        let (world, instruments, pipeline, rest, stepped) = (
            &mut self.world,
            &mut self.instruments,
            &mut self.pipeline,
            &mut self.rest,
            &mut self.stepped,
        );
        // The tick's steps run inside the DEM's thread pool (one hand-off per tick, not per
        // step); the samples are handed to the observer afterwards, in order.
        pipeline.install_with(|pipeline| -> Result<(), BlowUp> {
            for _ in 0..steps {
                let t_end = world.time + dt;
                for inst in instruments.iter_mut() {
                    inst.device.twin_mut().drive(world, t_end);
                }
                if rest.may_skip(world) {
                    rest.skip(world);
                } else {
                    pipeline.step(world)?;
                    *stepped += dt;
                    rest.stepped(world);
                }
                let t = world.time;
                for (k, inst) in instruments.iter_mut().enumerate() {
                    let s = &mut inst.sampler;
                    while s.due() <= t + 0.5 * dt {
                        // A sample grid point passed: take one sample now, skip any others
                        // that fell in the same step (a rate above 1/dt).
                        let values = inst.device.twin_mut().sample(world, t);
                        samples.push((k, s.seq, t, values));
                        s.seq += 1;
                        s.index += 1;
                        while s.due() <= t + 0.5 * dt {
                            s.index += 1;
                        }
                    }
                }
            }
            Ok(())
        })
    }

    /// The tick's end: its samples to the observer, in order, and the errors raised during
    /// the steps (a limit that stopped the crosshead mid-tick) queued, so a query at the
    /// next tick reads them.
    fn publish(&mut self, samples: Vec<Sample>, observer: &mut dyn BenchObserver) {
        for (k, seq, t, values) in &samples {
            observer.sample(InstrumentId(*k), *seq, *t, values);
        }
        for inst in self.instruments.iter_mut() {
            for error in inst.device.twin_mut().take_errors() {
                inst.device.report(error);
            }
        }
        self.ticks += 1;
    }

    /// Runs ticks until the simulation time reaches `t` [s]; returns every completion.
    pub fn run_until(
        &mut self,
        t: Real,
        observer: &mut dyn BenchObserver,
    ) -> Result<Vec<Completion>, BlowUp> {
        let mut all = Vec::new();
        let half = 0.5 * self.world.dt();
        while self.world.time + half < t {
            all.extend(self.run_tick(observer)?);
        }
        Ok(all)
    }

    /// Sends `line` to `instrument` and runs ticks until it is answered (a test's and a
    /// script's synchronous query); gives up after `timeout` [s] of simulation time.
    pub fn query(
        &mut self,
        instrument: InstrumentId,
        line: &str,
        timeout: Real,
        observer: &mut dyn BenchObserver,
    ) -> Result<Option<Option<String>>, BlowUp> {
        let request = RequestId(self.next_internal);
        self.next_internal += 1;
        self.submit(instrument, request, Ok(line.to_string()));
        let deadline = self.world.time + timeout;
        loop {
            for c in self.run_tick(observer)? {
                if c.request == request && c.instrument == instrument {
                    return Ok(Some(c.reply));
                }
            }
            if self.world.time > deadline {
                return Ok(None);
            }
        }
    }
}

fn finish(
    id: InstrumentId,
    pending: Pending,
    reply: Option<String>,
    now: Real,
    observer: &mut dyn BenchObserver,
    done: &mut Vec<Completion>,
) {
    let received = pending.received.unwrap_or(now);
    let line = match &pending.line {
        Ok(l) => l.clone(),
        Err(e) => format!("<{e}>"),
    };
    observer.exchange(id, pending.request, &line, received, now, reply.as_deref());
    done.push(Completion {
        instrument: id,
        request: pending.request,
        reply,
        received,
    });
}
