//! The async shell of a replay: the ports, the task that writes the telemetry on the replay
//! clock, and one task per instrument that answers its command lines.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::net::TcpListener;
use tokio::sync::{broadcast, mpsc};
use tokio::task::{AbortHandle, JoinSet};
use tokio::time::{sleep_until, timeout, Instant};

use crate::protocol::server::{listen_tcp, DeviceHandle, DeviceRequest};
use crate::protocol::telemetry::serve_telemetry;
use crate::record::ns_to_seconds;

use super::super::server::Endpoint;
use super::answers::Answers;
use super::clock::ReplayClock;
use super::error::ReplayError;
use super::plan::{self, ReplayOptions};
use super::samples::{SampleLine, SampleReader, SampleSource};

/// Samples read from the file per batch: the replay holds at most two batches.
const BATCH: usize = 4096;

/// Lines a telemetry viewer may fall behind by before it gets a `# lost` notice, as live.
const TELEMETRY_QUEUE: usize = 8192;

/// How long the end of a replay waits for the viewers to be sent their last lines [wall
/// time]; a viewer that reads nothing is dropped after it.
const VIEWER_GRACE: Duration = Duration::from_secs(2);

/// The tasks writing the telemetry streams.
type Viewers = Arc<Mutex<JoinSet<()>>>;

/// One replayed instrument's wiring.
struct Wire {
    name: String,
    header: String,
    /// What its telemetry reader needs, when its telemetry is replayed.
    source: Option<SampleSource>,
    telemetry: broadcast::Sender<Arc<str>>,
    device: DeviceHandle,
    /// The command answerer, until its task is started by the first [`Replay::listen`].
    answerer: Option<(mpsc::Receiver<DeviceRequest>, Answers)>,
}

/// How a replay ended.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplaySummary {
    /// Passes over the recording (1 without looping).
    pub cycles: u64,
    /// Telemetry lines written (to the broadcast channels, once per line whatever the
    /// number of viewers).
    pub samples: u64,
    /// Lines the command ports took (answered, or refused with an error).
    pub lines: u64,
    /// Recorded time the replay clock reached [s].
    pub time: f64,
}

/// A recording being replayed. See the [module docs](super).
pub struct Replay {
    path: PathBuf,
    first_ns: u64,
    looping: bool,
    clock: Arc<ReplayClock>,
    wires: Vec<Wire>,
    tasks: Vec<AbortHandle>,
    viewers: Viewers,
    lines: Arc<AtomicU64>,
}

impl std::fmt::Debug for Replay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Replay")
            .field("path", &self.path)
            .field("clock", &self.clock)
            .field("instruments", &self.instruments())
            .finish_non_exhaustive()
    }
}

impl Replay {
    /// Opens the recording at `path` and checks `options` against it: the rate, the start
    /// time against the recording's time range, the topics against its topics. Reads the
    /// recorded exchanges (one pass over the file); the telemetry is read while it plays.
    /// Needs no runtime.
    pub fn open(path: impl AsRef<Path>, options: &ReplayOptions) -> Result<Replay, ReplayError> {
        let plan = plan::open(path.as_ref(), options)?;
        let clock = ReplayClock::new(plan.start_ns, plan.end_ns, options.rate, options.looping);
        let wires = plan
            .instruments
            .into_iter()
            .map(|i| {
                let (device, requests) = mpsc::channel(256);
                let (telemetry, _) = broadcast::channel(TELEMETRY_QUEUE);
                Wire {
                    header: i.format.header(),
                    source: i.telemetry.then(|| SampleSource {
                        topic: i.telemetry_topic.clone(),
                        format: i.format.clone(),
                        fields: i.fields.clone(),
                    }),
                    name: i.name,
                    telemetry,
                    device,
                    answerer: Some((requests, i.answers)),
                }
            })
            .collect();
        Ok(Replay {
            path: plan.path,
            first_ns: plan.first_ns,
            looping: options.looping,
            clock: Arc::new(clock),
            wires,
            tasks: Vec::new(),
            viewers: Viewers::default(),
            lines: Arc::new(AtomicU64::new(0)),
        })
    }

    /// The recording.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The instruments replayed (those with a re-served topic), in the order of their
    /// topics.
    pub fn instruments(&self) -> Vec<&str> {
        self.wires.iter().map(|w| w.name.as_str()).collect()
    }

    /// The recording's first message [s].
    pub fn first(&self) -> f64 {
        ns_to_seconds(self.first_ns)
    }

    /// Where the replay starts [s].
    pub fn start(&self) -> f64 {
        ns_to_seconds(self.clock.start_ns())
    }

    /// The recording's last message [s]: where the replay ends, or starts over.
    pub fn end(&self) -> f64 {
        ns_to_seconds(self.clock.end_ns())
    }

    /// The replay clock (it begins when [`run`](Self::run) is called).
    pub fn clock(&self) -> Arc<ReplayClock> {
        self.clock.clone()
    }

    fn wire(&mut self, name: &str) -> Result<&mut Wire, ReplayError> {
        let instruments = self.wires.iter().map(|w| w.name.clone()).collect();
        self.wires
            .iter_mut()
            .find(|w| w.name == name)
            .ok_or_else(|| ReplayError::UnknownInstrument {
                name: name.to_string(),
                instruments,
            })
    }

    /// Instrument `name`'s telemetry in this process: its header line and a receiver of
    /// its lines (from now on), as [`Lab::telemetry`](crate::lab::server::Lab::telemetry)
    /// gives them.
    pub fn telemetry(
        &mut self,
        name: &str,
    ) -> Result<(String, broadcast::Receiver<Arc<str>>), ReplayError> {
        let wire = self.wire(name)?;
        Ok((wire.header.clone(), wire.telemetry.subscribe()))
    }

    /// Opens instrument `name`'s command and telemetry ports (port 0: any free port), as
    /// [`Lab::listen`](crate::lab::server::Lab::listen) does for a live twin. Viewers and
    /// clients may connect before [`run`](Self::run): until then the clock stands at the
    /// start. Must be called inside a tokio runtime.
    pub async fn listen(
        &mut self,
        name: &str,
        command: SocketAddr,
        telemetry: SocketAddr,
    ) -> Result<Endpoint, ReplayError> {
        let bind = |addr: SocketAddr| async move {
            TcpListener::bind(addr)
                .await
                .map_err(|error| ReplayError::Bind {
                    name: name.to_string(),
                    addr,
                    error,
                })
        };
        self.wire(name)?;
        let commands = bind(command).await?;
        let viewer_port = bind(telemetry).await?;
        let endpoint = Endpoint {
            name: name.to_string(),
            command: commands.local_addr().unwrap_or(command),
            telemetry: viewer_port.local_addr().unwrap_or(telemetry),
        };
        let clock = self.clock.clone();
        let lines = self.lines.clone();
        let wire = self.wire(name)?;
        let mut tasks = Vec::new();
        if let Some((requests, answers)) = wire.answerer.take() {
            tasks.push(tokio::spawn(answer_lines(requests, answers, clock, lines)));
        }
        let device = wire.device.clone();
        tasks.push(tokio::spawn(async move {
            let _ = listen_tcp(commands, device).await;
        }));
        let header = wire.header.clone();
        let tx = wire.telemetry.downgrade();
        tasks.push(tokio::spawn(accept_viewers(
            viewer_port,
            header,
            tx,
            self.viewers.clone(),
        )));
        self.tasks.extend(tasks.iter().map(|t| t.abort_handle()));
        Ok(endpoint)
    }

    /// Starts the clock and replays until the recording's end (forever when looping), then
    /// closes the ports and returns once every telemetry stream has been written out (or
    /// after a grace of 2 s for a viewer that does not read): the streams end after their
    /// last line, command connections are dropped.
    pub async fn run(mut self) -> Result<ReplaySummary, ReplayError> {
        self.clock.begin(Instant::now());
        let result = self.play().await;
        self.stop();
        let mut viewers = std::mem::take(&mut *lock(&self.viewers));
        let _ = timeout(VIEWER_GRACE, async {
            while viewers.join_next().await.is_some() {}
        })
        .await;
        result
    }

    /// The telemetry on the clock, pass after pass.
    async fn play(&mut self) -> Result<ReplaySummary, ReplayError> {
        let sources: Vec<SampleSource> =
            self.wires.iter().filter_map(|w| w.source.clone()).collect();
        // By the reader's instrument index (the order of `sources`).
        let senders: Vec<broadcast::Sender<Arc<str>>> = self
            .wires
            .iter()
            .filter(|w| w.source.is_some())
            .map(|w| w.telemetry.clone())
            .collect();
        let clock = self.clock.clone();
        let mut samples = 0u64;
        let mut cycle = 0u64;
        loop {
            if !sources.is_empty() {
                let (path, sources, start) = (self.path.clone(), sources.clone(), clock.start_ns());
                // Batches are read on the blocking pool, the next while this one plays.
                // (With tokio's paused time, a running blocking task holds the clock, so
                // tests see no time pass while the file is read.)
                let mut next = tokio::task::spawn_blocking(move || {
                    let mut reader = SampleReader::open(&path, sources, start)?;
                    let batch = reader.next_batch(BATCH)?;
                    Ok::<_, ReplayError>((reader, batch))
                });
                loop {
                    let (mut reader, batch) = next
                        .await
                        .map_err(|e| ReplayError::Reader(e.to_string()))??;
                    if batch.is_empty() {
                        break;
                    }
                    next = tokio::task::spawn_blocking(move || {
                        let batch = reader.next_batch(BATCH)?;
                        Ok((reader, batch))
                    });
                    for SampleLine {
                        instrument,
                        t_ns,
                        line,
                    } in batch
                    {
                        if let Some(due) = clock.deadline(cycle, t_ns) {
                            sleep_until(due).await;
                        }
                        // No viewer is no error.
                        let _ = senders[instrument].send(line);
                        samples += 1;
                    }
                }
            }
            if let Some(due) = clock.deadline(cycle, clock.end_ns()) {
                sleep_until(due).await;
            }
            cycle += 1;
            if !self.looping {
                break;
            }
        }
        Ok(ReplaySummary {
            cycles: cycle,
            samples,
            lines: self.lines.load(Ordering::Relaxed),
            time: ns_to_seconds(clock.at(Instant::now())),
        })
    }

    /// Stops the listeners and answerers, and closes the telemetry channels.
    fn stop(&mut self) {
        for t in self.tasks.drain(..) {
            t.abort();
        }
        // The listeners hold only weak handles: dropping the senders ends every stream.
        self.wires.clear();
    }
}

impl Drop for Replay {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Locks the viewer tasks (a panic elsewhere cannot leave them inconsistent: each
/// operation on them is one call).
fn lock(viewers: &Viewers) -> std::sync::MutexGuard<'_, JoinSet<()>> {
    viewers.lock().unwrap_or_else(|e| e.into_inner())
}

/// Accepts telemetry viewers as
/// [`listen_telemetry_tcp`](crate::protocol::telemetry::listen_telemetry_tcp) does (each gets
/// `TCP_NODELAY`, its own receiver from accept time on and its own [`serve_telemetry`]
/// task), but keeps their tasks in `viewers`, so that the end of the replay can wait for the
/// last lines to be written. Holds only a weak handle on the channel: once the replay drops
/// its sender the streams end.
async fn accept_viewers(
    listener: TcpListener,
    header: String,
    tx: broadcast::WeakSender<Arc<str>>,
    viewers: Viewers,
) {
    while let Ok((stream, _peer)) = listener.accept().await {
        let Some(rx) = tx.upgrade().map(|tx| tx.subscribe()) else {
            return;
        };
        let _ = stream.set_nodelay(true);
        let header = header.clone();
        let mut viewers = lock(&viewers);
        while viewers.try_join_next().is_some() {}
        viewers.spawn(async move {
            let _ = serve_telemetry(stream, header, rx).await;
        });
    }
}

/// Answers one instrument's command lines, from every connection, in arrival order. A reply
/// due later (the recorded instrument took that long) is sent when the clock reaches it,
/// without holding up the other clients' lines.
async fn answer_lines(
    mut requests: mpsc::Receiver<DeviceRequest>,
    mut answers: Answers,
    clock: Arc<ReplayClock>,
    lines: Arc<AtomicU64>,
) {
    let mut delayed = JoinSet::new();
    while let Some(request) = requests.recv().await {
        while delayed.try_join_next().is_some() {}
        let now = Instant::now();
        let now_ns = clock.at(now);
        let answer = answers.answer(request.line.as_deref(), now_ns);
        lines.fetch_add(1, Ordering::Relaxed);
        if answer.at_ns > now_ns {
            let due = now + clock.wall(answer.at_ns - now_ns);
            delayed.spawn(async move {
                sleep_until(due).await;
                let _ = request.reply.send(answer.reply);
            });
        } else {
            let _ = request.reply.send(answer.reply);
        }
    }
}
