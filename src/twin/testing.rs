//! A test harness for one twin: the lab bench's loop in miniature, on a world of the test's
//! own (the twins cannot use [`crate::lab::Bench`], which depends on them). Lines go to the
//! front panel at control ticks (1 ms), held lines are resumed, `tick`, then `drive` before
//! every DEM step and a sample whenever one is due at the twin's rate.

use crate::dem::{Pipeline, World};
use crate::math::Real;
use crate::twin::{Device, Response, Twin, TwinEvent};

/// The bench's loop, in miniature, around one twin.
pub(crate) struct TwinLab {
    pub(crate) world: World,
    pub(crate) pipeline: Pipeline,
    pub(crate) device: Device,
    pub(crate) steps_per_tick: u64,
    pub(crate) held: bool,
    pub(crate) reply: Option<Option<String>>,
    pub(crate) rate: Real,
    pub(crate) anchor: Real,
    pub(crate) index: u64,
    pub(crate) samples: Vec<(Real, Vec<Real>)>,
    pub(crate) events: Vec<TwinEvent>,
}

impl TwinLab {
    /// A lab of `world` and `twin`, at the world's time.
    pub(crate) fn new(world: World, twin: impl Twin + 'static) -> TwinLab {
        let rate = twin.sample_rate();
        let steps_per_tick = ((1e-3 / world.dt()).round() as u64).max(1);
        let anchor = world.time;
        TwinLab {
            world,
            pipeline: Pipeline::new(1),
            device: Device::new(Box::new(twin)),
            steps_per_tick,
            held: false,
            reply: None,
            rate,
            anchor,
            index: 0,
            samples: Vec::new(),
            events: Vec::new(),
        }
    }

    pub(crate) fn now(&self) -> Real {
        self.world.time
    }

    /// One control tick at the current time, then the DEM steps to the next.
    pub(crate) fn tick(&mut self) {
        let now = self.world.time;
        if self.held {
            if let Some(reply) = self.device.resume(now) {
                self.held = false;
                self.reply = Some(reply);
            }
        }
        let events = self.device.twin_mut().tick(&mut self.world, now);
        self.events.extend(events);
        for e in self.device.twin_mut().take_errors() {
            self.device.report(e);
        }
        let rate = self.device.twin().sample_rate();
        if rate != self.rate {
            (self.rate, self.anchor, self.index) = (rate, now, 0);
        }
        let dt = self.world.dt();
        for _ in 0..self.steps_per_tick {
            let t_end = self.world.time + dt;
            self.device.twin_mut().drive(&mut self.world, t_end);
            self.pipeline.step(&mut self.world).expect("no blow-up");
            let t = self.world.time;
            let due = |i: u64| self.anchor + i as Real / self.rate;
            if due(self.index) <= t + 0.5 * dt {
                let values = self.device.twin_mut().sample(&self.world, t);
                self.samples.push((t, values));
                while due(self.index) <= t + 0.5 * dt {
                    self.index += 1;
                }
            }
        }
        for e in self.device.twin_mut().take_errors() {
            self.device.report(e);
        }
    }

    pub(crate) fn run_until(&mut self, t: Real) {
        while self.world.time + 1e-9 < t {
            self.tick();
        }
    }

    /// A line handed to the front panel at the current tick (its effects follow in `tick`).
    pub(crate) fn say(&mut self, line: &str) -> Option<String> {
        assert!(!self.held, "a line is held");
        match self.device.handle_line(Ok(line), self.now()) {
            Response::Done(reply) => reply,
            Response::Held => {
                self.held = true;
                None
            }
        }
    }

    pub(crate) fn ask(&mut self, line: &str) -> String {
        self.say(line)
            .unwrap_or_else(|| panic!("{line} gave no reply"))
    }

    /// Sends a line and runs ticks until it is answered; returns the reply and the time.
    pub(crate) fn wait(&mut self, line: &str, timeout: Real) -> (Option<String>, Real) {
        if let Some(reply) = self.say(line) {
            return (Some(reply), self.now());
        }
        self.finish(timeout)
    }

    /// Runs ticks until the held line is answered; returns the reply and the tick's time.
    pub(crate) fn finish(&mut self, timeout: Real) -> (Option<String>, Real) {
        assert!(self.held || self.reply.is_some(), "nothing is held");
        let deadline = self.now() + timeout;
        self.tick();
        while self.reply.is_none() {
            assert!(self.now() < deadline, "not answered by {deadline} s");
            self.tick();
        }
        let t = self.now() - self.world.dt() * self.steps_per_tick as Real;
        (self.reply.take().unwrap(), t)
    }

    pub(crate) fn error(&mut self) -> String {
        self.ask("SYST:ERR?")
    }

    pub(crate) fn event_at(&self, text: &str) -> Real {
        self.events
            .iter()
            .find(|e| e.message.contains(text))
            .unwrap_or_else(|| panic!("no event {text:?} in {:?}", self.events))
            .time
    }
}
