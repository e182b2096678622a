//! Running the bench live: the instruments reachable over byte streams, the bench paced to
//! the wall clock.
//!
//! A [`Lab`] runs a [`Bench`] on a thread of its own (its DEM uses the rayon pool) and a
//! small tokio runtime for the transports. Each instrument can be reached over any number of
//! byte streams at once: the mock serial link ([`Lab::connect`], a duplex pipe with optional
//! baud-rate and latency emulation) and TCP ([`Lab::listen`]: a command port speaking SCPI
//! lines, see [`crate::twin::device`], and a telemetry port, one-way sample lines, see
//! [`crate::protocol::telemetry`]). Between control ticks the bench takes every line that
//! arrived (in arrival order, per instrument), so a command takes effect at the next control
//! tick, and sends each reply back to the stream that asked.
//!
//! **Several clients at once.** Any number of clients may connect to one instrument. They
//! share it as they would share a real instrument on a LAN: one state, one error queue and
//! one set of status registers. Lines from different clients interleave at line granularity
//! in the order they arrived, each connection's lines stay in their own order, and a reply
//! goes only to the client whose query it answers. An error left by one client can therefore
//! be read by another with `SYST:ERR?`, as on the real thing. Telemetry viewers each get the
//! whole stream from the moment they connect.
//!
//! **Pacing.** With [`Pace::RealTime`] simulation time is held to the wall clock: when the
//! DEM is faster, the bench sleeps; when it is slower, simulation time falls behind and the
//! real-time factor (simulated seconds per wall second) is reported on stderr every few
//! seconds. [`Pace::Factor`] runs at a multiple of real time, [`Pace::Free`] as fast as the
//! DEM goes (tests use it: their waits are in simulation time).

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tokio::net::TcpListener;
use tokio::runtime::Runtime;
use tokio::sync::{broadcast, mpsc, oneshot};

use crate::dem::BlowUp;
use crate::math::Real;
use crate::protocol::accept::{Acceptor, PortHealth, PortLog};
use crate::protocol::link::{serial_link, LinkParams, SerialEnd};
use crate::protocol::server::{
    serve_accepted, serve_connection, ClientId, DeviceHandle, DeviceRequest,
};
use crate::protocol::telemetry::{serve_viewers, TelemetryFormat};
use crate::record::{LogLevel, RecordError, RecordOptions, Recorder};

use super::bench::{Bench, BenchObserver, InstrumentId, RequestId};
use super::recording::Every;

/// How simulation time relates to the wall clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pace {
    /// One simulated second per wall second, when the DEM keeps up.
    RealTime,
    /// This many simulated seconds per wall second, when the DEM keeps up.
    Factor(Real),
    /// As fast as the DEM runs.
    Free,
}

/// How a live lab runs.
#[derive(Clone, Debug, PartialEq)]
pub struct LabOptions {
    /// Pacing (default: real time).
    pub pace: Pace,
    /// How often the real-time factor is reported when below the pace (default: 5 s).
    pub report_every: Duration,
    /// Stop after this much simulation time [s] (default: never).
    pub stop_after: Option<Real>,
    /// Record everything to this MCAP file (default: no recording).
    pub record: Option<RecordOptions>,
    /// `/dem/stats` rate of a recording [Hz of simulation time] (default: 100, as `granlab
    /// run`; 0: none).
    pub stats_rate: Real,
    /// DEM snapshot rate of a recording [Hz of simulation time] (default: 10, as `granlab
    /// run`; 0: only the last, at the end).
    pub snapshot_rate: Real,
}

impl Default for LabOptions {
    fn default() -> Self {
        LabOptions {
            pace: Pace::RealTime,
            report_every: Duration::from_secs(5),
            stop_after: None,
            record: None,
            stats_rate: 100.0,
            snapshot_rate: 10.0,
        }
    }
}

/// Where an instrument listens on TCP.
#[derive(Clone, Debug, PartialEq)]
pub struct Endpoint {
    /// Instrument name.
    pub name: String,
    /// Command port address.
    pub command: SocketAddr,
    /// Telemetry port address.
    pub telemetry: SocketAddr,
}

/// Why a live lab stopped with an error, or could not open a port.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A port could not be bound.
    #[error("cannot listen on {addr} for {name}: {error}")]
    Bind {
        /// Instrument.
        name: String,
        /// Address.
        addr: SocketAddr,
        /// The system's message.
        error: std::io::Error,
    },
    /// No instrument of that name on the bench.
    #[error("no instrument called {0} on the bench")]
    UnknownInstrument(String),
    /// The runtime could not start.
    #[error("cannot start the network runtime: {0}")]
    Runtime(std::io::Error),
    /// The simulation blew up.
    #[error(transparent)]
    BlowUp(#[from] BlowUp),
    /// The recording could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The bench thread panicked (a bug).
    #[error("the bench thread stopped unexpectedly")]
    Panicked,
}

/// How a live session ended.
#[derive(Clone, Debug, PartialEq)]
pub struct ServeSummary {
    /// Simulation time reached [s].
    pub time: Real,
    /// Wall time [s].
    pub wall: Real,
    /// Lines answered.
    pub lines: u64,
    /// Ticks whose steps blew up and were rolled back, every motion stopped (see
    /// [`Bench::run_tick_interlocked`]).
    pub interlocks: u64,
}

struct Wire {
    name: String,
    device: DeviceHandle,
    telemetry: broadcast::Sender<Arc<str>>,
    header: String,
}

/// A bench running live. See the module docs.
pub struct Lab {
    runtime: Option<Runtime>,
    wires: Vec<Wire>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(Bench, ServeSummary), ServeError>>>,
    next_client: std::sync::atomic::AtomicU64,
    /// Messages of the transports for the lab's log (the bench thread records them).
    log: LabLog,
    /// Each port's counts, by name.
    ports: std::sync::Mutex<Vec<(String, Arc<PortHealth>)>>,
}

/// The first client number of the mock serial links ([`Lab::connect`]).
const SERIAL_CLIENTS: u64 = 1 << 32;

/// A message for the lab's log from outside the bench thread: (source, level, text).
type LabLog = std::sync::mpsc::Sender<(String, LogLevel, String)>;

/// Publishes telemetry lines to each instrument's viewers.
struct Publisher {
    formats: Vec<TelemetryFormat>,
    senders: Vec<broadcast::Sender<Arc<str>>>,
    /// Whether the definition's first channel is `time`, which the line format already
    /// carries as its second field (so it is not repeated).
    skip_time: Vec<bool>,
    /// The recording, if any.
    recorder: Option<Recorder>,
}

impl BenchObserver for Publisher {
    fn event(&mut self, instrument: InstrumentId, event: &crate::twin::TwinEvent) {
        if let Some(r) = self.recorder.as_mut() {
            r.event(instrument, event);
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
        if let Some(r) = self.recorder.as_mut() {
            r.exchange(instrument, request, line, received, answered, reply);
        }
    }

    fn rate(&mut self, instrument: InstrumentId, time: Real, rate: Real) {
        if let Some(r) = self.recorder.as_mut() {
            BenchObserver::rate(r, instrument, time, rate);
        }
    }

    fn sample(&mut self, instrument: InstrumentId, seq: u64, time: Real, values: &[Real]) {
        if let Some(r) = self.recorder.as_mut() {
            BenchObserver::sample(r, instrument, seq, time, values);
        }
        let tx = &self.senders[instrument.0];
        if tx.receiver_count() > 0 {
            let values = if self.skip_time[instrument.0] && !values.is_empty() {
                &values[1..]
            } else {
                values
            };
            let line = self.formats[instrument.0].line(seq, time, values);
            let _ = tx.send(Arc::from(line));
        }
    }
}

impl Lab {
    /// Starts `bench` running on its own thread.
    pub fn start(bench: Bench, options: LabOptions) -> Result<Lab, ServeError> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("granlab-net")
            .enable_all()
            .build()
            .map_err(ServeError::Runtime)?;
        let mut wires = Vec::new();
        let mut receivers = Vec::new();
        let recorder = match options.record.clone() {
            Some(opts) => Some(super::recording::create(&bench, opts, &[])?),
            None => None,
        };
        let mut publisher = Publisher {
            formats: Vec::new(),
            senders: Vec::new(),
            skip_time: Vec::new(),
            recorder,
        };
        for (k, name) in bench.names().iter().enumerate() {
            let def = bench.device(InstrumentId(k)).twin().definition();
            let skip_time = def
                .telemetry
                .channels
                .first()
                .is_some_and(|c| c.name == "time");
            let format = TelemetryFormat {
                twin: name.to_string(),
                channels: def
                    .telemetry
                    .channels
                    .iter()
                    .skip(usize::from(skip_time))
                    .map(|c| (c.name.clone(), c.unit.clone()))
                    .collect(),
            };
            let (tx, rx) = mpsc::channel::<DeviceRequest>(256);
            let (ttx, _) = broadcast::channel(8192);
            wires.push(Wire {
                name: name.to_string(),
                device: tx,
                telemetry: ttx.clone(),
                header: format.header(),
            });
            receivers.push((InstrumentId(k), rx));
            publisher.formats.push(format);
            publisher.senders.push(ttx);
            publisher.skip_time.push(skip_time);
        }
        let stop = Arc::new(AtomicBool::new(false));
        let (log, messages) = std::sync::mpsc::channel();
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("granlab-bench".into())
                .spawn(move || run_bench(bench, receivers, publisher, messages, &options, &stop))
                .map_err(ServeError::Runtime)?
        };
        Ok(Lab {
            runtime: Some(runtime),
            wires,
            stop,
            thread: Some(thread),
            // Serial clients are numbered apart from the TCP listeners' (1, 2, 3, ...), so
            // that each client's *OPC? holds it alone.
            next_client: std::sync::atomic::AtomicU64::new(SERIAL_CLIENTS),
            log,
            ports: std::sync::Mutex::new(Vec::new()),
        })
    }

    fn wire(&self, name: &str) -> Result<&Wire, ServeError> {
        self.wires
            .iter()
            .find(|w| w.name == name)
            .ok_or_else(|| ServeError::UnknownInstrument(name.to_string()))
    }

    /// The runtime the transports run on (tests and clients run their futures on it).
    pub fn runtime(&self) -> &Runtime {
        self.runtime.as_ref().expect("running")
    }

    /// A mock serial cable to instrument `name`: the returned end is the client's.
    pub fn connect(&self, name: &str, link: LinkParams) -> Result<SerialEnd, ServeError> {
        let wire = self.wire(name)?;
        let (client, instrument) = serial_link(link);
        let id = ClientId(self.next_client.fetch_add(1, Ordering::Relaxed));
        let device = wire.device.clone();
        self.runtime().spawn(async move {
            let _ = serve_connection(instrument, id, device).await;
        });
        Ok(client)
    }

    /// The telemetry of instrument `name`: its header line and a receiver of sample lines
    /// (from now on).
    pub fn telemetry(
        &self,
        name: &str,
    ) -> Result<(String, broadcast::Receiver<Arc<str>>), ServeError> {
        let wire = self.wire(name)?;
        Ok((wire.header.clone(), wire.telemetry.subscribe()))
    }

    /// Opens instrument `name`'s command and telemetry ports (port 0: any free port). A
    /// port never closes by itself: an accept that fails (out of file descriptors) is
    /// reported on stderr and in the lab's log, and retried ([`crate::protocol::accept`]).
    pub fn listen(
        &self,
        name: &str,
        command: SocketAddr,
        telemetry: SocketAddr,
    ) -> Result<Endpoint, ServeError> {
        let wire = self.wire(name)?;
        let bind = |addr: SocketAddr| {
            self.runtime()
                .block_on(TcpListener::bind(addr))
                .map_err(|error| ServeError::Bind {
                    name: name.to_string(),
                    addr,
                    error,
                })
        };
        let commands = bind(command)?;
        let viewers = bind(telemetry)?;
        let endpoint = Endpoint {
            name: name.to_string(),
            command: commands.local_addr().unwrap_or(command),
            telemetry: viewers.local_addr().unwrap_or(telemetry),
        };
        let sink = self.log.clone();
        let log: PortLog = Arc::new(move |port: &str, message: &str| {
            eprintln!("granlab: {port}: {message}");
            let _ = sink.send((port.to_string(), LogLevel::Warning, message.to_string()));
        });
        let commands = Acceptor::new(
            commands,
            format!("{name} command port {}", endpoint.command),
            log.clone(),
        );
        let viewers = Acceptor::new(
            viewers,
            format!("{name} telemetry port {}", endpoint.telemetry),
            log,
        );
        if let Ok(mut ports) = self.ports.lock() {
            ports.push((format!("{name} command port"), commands.health()));
            ports.push((format!("{name} telemetry port"), viewers.health()));
        }
        let (device, header, telemetry) = (
            wire.device.clone(),
            wire.header.clone(),
            wire.telemetry.clone(),
        );
        let runtime = self.runtime();
        runtime.spawn(async move { serve_accepted(commands, device).await });
        runtime.spawn(serve_viewers(viewers, header, telemetry));
        Ok(endpoint)
    }

    /// Each open port's counts: connections open and accepted, failed accepts.
    pub fn health(&self) -> Vec<(String, Arc<PortHealth>)> {
        self.ports.lock().map(|p| p.clone()).unwrap_or_default()
    }

    /// A flag that stops the bench at its next tick when set (for Ctrl-C handlers).
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }

    /// Waits until the bench stops (the stop flag, `stop_after`, or a blow-up); returns the
    /// bench as it was left.
    pub fn wait(mut self) -> Result<(Bench, ServeSummary), ServeError> {
        let thread = self.thread.take().expect("joined once");
        let result = thread.join().map_err(|_| ServeError::Panicked)?;
        if let Some(runtime) = self.runtime.take() {
            runtime.shutdown_timeout(Duration::from_millis(200));
        }
        result
    }

    /// Stops the bench at its next tick and returns it.
    pub fn stop(self) -> Result<(Bench, ServeSummary), ServeError> {
        self.stop.store(true, Ordering::Relaxed);
        self.wait()
    }
}

impl Drop for Lab {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        if let Some(runtime) = self.runtime.take() {
            runtime.shutdown_background();
        }
    }
}

type Waiting = HashMap<(InstrumentId, RequestId), oneshot::Sender<Option<String>>>;

/// Consecutive ticks that blew up after which the bench waits between tries (the state put
/// back blows up again: the clients must change something, e.g. raise the crosshead).
const STUCK_AFTER: u32 = 3;

/// The bench thread: take lines, tick, answer, pace, report, record.
fn run_bench(
    mut bench: Bench,
    mut receivers: Vec<(InstrumentId, mpsc::Receiver<DeviceRequest>)>,
    mut publisher: Publisher,
    messages: std::sync::mpsc::Receiver<(String, LogLevel, String)>,
    options: &LabOptions,
    stop: &AtomicBool,
) -> Result<(Bench, ServeSummary), ServeError> {
    let start = Instant::now();
    let t0 = bench.time();
    let mut waiting = Waiting::new();
    let mut next_request = 0u64;
    let mut lines = 0u64;
    let mut last_report = Instant::now();
    let mut last_report_sim = t0;
    let factor = match options.pace {
        Pace::RealTime => Some(1.0),
        Pace::Factor(f) => Some(f),
        Pace::Free => None,
    };
    let mut stats = Every::new(options.stats_rate, t0);
    let mut snapshots = Every::new(options.snapshot_rate, t0);
    let mut interlocks = 0u64;
    let mut failing = 0u32;
    loop {
        if stop.load(Ordering::Relaxed)
            || options
                .stop_after
                .is_some_and(|limit| bench.time() - t0 >= limit)
        {
            break;
        }
        while let Ok((source, level, message)) = messages.try_recv() {
            if let Some(r) = publisher.recorder.as_ref() {
                r.log(bench.time(), level, &source, &message, "", 0);
            }
        }
        for (id, rx) in receivers.iter_mut() {
            while let Ok(request) = rx.try_recv() {
                let r = RequestId(next_request);
                next_request += 1;
                waiting.insert((*id, r), request.reply);
                bench.submit_from(
                    *id,
                    request.client.0,
                    r,
                    request.line,
                    Some((request.watch, request.clears)),
                );
            }
        }
        let now = bench.time();
        let (done, blowup) = bench.run_tick_interlocked(&mut publisher);
        for c in done {
            lines += 1;
            if let Some(tx) = waiting.remove(&(c.instrument, c.request)) {
                let _ = tx.send(c.reply);
            }
        }
        match blowup {
            None => failing = 0,
            Some(e) => {
                interlocks += 1;
                failing += 1;
                let message = format!(
                    "interlock: the simulation stopped at {e}; the world is back at \
                     t = {now:.6} s and every instrument stopped its motion"
                );
                if failing <= STUCK_AFTER {
                    eprintln!("granlab: {message}");
                    if let Some(r) = publisher.recorder.as_ref() {
                        r.log(now, LogLevel::Error, "lab", &message, "", 0);
                    }
                }
                if failing == STUCK_AFTER {
                    let stuck = format!(
                        "the state at t = {now:.6} s blows up again with every motion \
                         stopped; the simulation waits there (commands are still taken: \
                         move or reset the instrument that caused it)"
                    );
                    eprintln!("granlab: {stuck}");
                    if let Some(r) = publisher.recorder.as_ref() {
                        r.log(now, LogLevel::Error, "lab", &stuck, "", 0);
                    }
                }
                if failing >= STUCK_AFTER {
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        }
        if let Some(r) = publisher.recorder.as_ref() {
            let (t, half) = (bench.time(), 0.5 * bench.world.dt());
            if stats.due(t, half) {
                r.stats(t, &super::recording::stats(&bench.world));
            }
            if snapshots.due(t, half) {
                r.snapshot(t, &super::recording::snapshot(&bench.world));
            }
        }
        let sim = bench.time() - t0;
        if let Some(f) = factor {
            let ahead = sim / f - start.elapsed().as_secs_f64();
            if ahead > 1e-3 {
                std::thread::sleep(Duration::from_secs_f64(ahead.min(0.05)));
            }
        }
        if last_report.elapsed() >= options.report_every {
            let rate = (bench.time() - last_report_sim) / last_report.elapsed().as_secs_f64();
            if factor.is_none_or(|f| rate < 0.98 * f) {
                eprintln!(
                    "t = {:.3} s simulated in {:.1} s: real-time factor {:.3}{}",
                    sim,
                    start.elapsed().as_secs_f64(),
                    rate,
                    if factor.is_some() {
                        " (the DEM cannot keep up with the wall clock)"
                    } else {
                        ""
                    }
                );
            }
            last_report = Instant::now();
            last_report_sim = bench.time();
        }
    }
    if let Some(recorder) = publisher.recorder.take() {
        while let Ok((source, level, message)) = messages.try_recv() {
            recorder.log(bench.time(), level, &source, &message, "", 0);
        }
        recorder.stats(bench.time(), &super::recording::stats(&bench.world));
        recorder.snapshot(bench.time(), &super::recording::snapshot(&bench.world));
        recorder.finish()?;
    }
    let summary = ServeSummary {
        time: bench.time(),
        wall: start.elapsed().as_secs_f64(),
        lines,
        interlocks,
    };
    Ok((bench, summary))
}
