//! The mock serial link: a `tokio::io::duplex` pipe that delivers bytes at a baud rate and
//! after a latency, as an RS-232 cable to a bench instrument would.
//!
//! [`serial_link`] returns the two ends of one cable. Each direction is a wire of its own:
//!
//! - **Baud rate.** With `baud = Some(b)` a byte takes `10 / b` seconds on the wire (8N1
//!   framing: a start bit, 8 data bits, a stop bit). Bytes leave one after another: a byte
//!   written while the wire is busy waits for the ones before it, a byte written to an idle
//!   wire starts at once. Byte `k` of a busy spell that began at `t0` has fully arrived at
//!   `t0 + ceil(k * 10 / b)` (computed in whole nanoseconds from that start, so rounding
//!   never accumulates: at 9600 baud, 96 bytes written together take exactly 0.1 s).
//! - **Latency.** Every byte arrives `latency` after it would have without it (after the
//!   end of its transmission; right after it was written with no baud limit).
//! - **Buffer.** At most `buffer` bytes per direction can be on the wire or arrived and
//!   unread; a writer then waits, as with hardware flow control.
//! - **Pulling the cable.** Dropping (or shutting down) one end gives the other end EOF once
//!   the bytes already on the wire have arrived; writing towards a dropped end fails with
//!   `BrokenPipe`.
//!
//! Delivery is driven by the reading end: it holds back bytes whose arrival instant has not
//! come and sleeps with [`tokio::time`] until it does. No task is spawned, so the link works
//! on any tokio runtime with time enabled, and under paused time
//! (`#[tokio::test(start_paused = true)]`) the instants are exact and the test is instant.
//! Tokio's timer has millisecond resolution: a reader may see a byte up to 1 ms after its
//! arrival instant, never before it.

use std::collections::VecDeque;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, DuplexStream, ReadBuf};
use tokio::time::{Instant, Sleep};

/// Line settings of a [`serial_link`], the same for both directions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkParams {
    /// Baud rate [bit/s] (default: `None`, no limit). With `Some(b)` each byte takes
    /// `10 / b` s (8N1 framing). `Some(0)` is treated as no limit.
    pub baud: Option<u32>,
    /// Delay each byte takes to arrive on top of its transmission time [s]
    /// (default: zero).
    pub latency: Duration,
    /// Bytes that can be in flight or arrived and unread, per direction, before a writer
    /// waits [bytes] (default: 4096). Zero is treated as 1.
    pub buffer: usize,
}

impl Default for LinkParams {
    fn default() -> Self {
        Self {
            baud: None,
            latency: Duration::ZERO,
            buffer: 4096,
        }
    }
}

/// One end of a [`serial_link`]: reads what the other end wrote, after the link's delays.
#[derive(Debug)]
pub struct SerialEnd {
    /// The duplex end: its read side holds bytes from the other end (on the wire or
    /// arrived), its write side feeds the other end.
    io: DuplexStream,
    /// Arrival schedule of the bytes this end writes (shared with the other end's reader).
    outgoing: Arc<Mutex<Wire>>,
    /// Arrival schedule of the bytes this end reads (shared with the other end's writer).
    incoming: Arc<Mutex<Wire>>,
    /// Timer until the next incoming byte arrives, created on first use.
    sleep: Option<Pin<Box<Sleep>>>,
    /// Reusable space for bytes read from the duplex before they are handed out.
    scratch: Vec<u8>,
    /// The link's settings.
    params: LinkParams,
}

/// Both ends of an emulated serial cable with the given settings. Needs no runtime to
/// create; the ends are polled inside a tokio runtime with time enabled (see the
/// [module docs](self)).
///
/// ```
/// use granlab::protocol::{serial_link, LinkParams};
/// use tokio::io::{AsyncReadExt, AsyncWriteExt};
///
/// // Paused time (tokio's `test-util`): the clock jumps to each timer, exactly.
/// # #[tokio::main(flavor = "current_thread", start_paused = true)]
/// # async fn main() {
/// let params = LinkParams { baud: Some(9600), ..LinkParams::default() };
/// let (mut host, mut instrument) = serial_link(params);
/// let start = tokio::time::Instant::now();
/// host.write_all(&[b'x'; 96]).await.unwrap();
/// let mut received = [0u8; 96];
/// instrument.read_exact(&mut received).await.unwrap();
/// assert_eq!(start.elapsed(), std::time::Duration::from_millis(100));
/// # }
/// ```
pub fn serial_link(params: LinkParams) -> (SerialEnd, SerialEnd) {
    let (a, b) = tokio::io::duplex(params.buffer.max(1));
    let a_to_b = Arc::new(Mutex::new(Wire::new(params)));
    let b_to_a = Arc::new(Mutex::new(Wire::new(params)));
    let end_a = SerialEnd {
        io: a,
        outgoing: Arc::clone(&a_to_b),
        incoming: Arc::clone(&b_to_a),
        sleep: None,
        scratch: Vec::new(),
        params,
    };
    let end_b = SerialEnd {
        io: b,
        outgoing: b_to_a,
        incoming: a_to_b,
        sleep: None,
        scratch: Vec::new(),
        params,
    };
    (end_a, end_b)
}

impl SerialEnd {
    /// The settings of the link this end belongs to.
    pub fn params(&self) -> LinkParams {
        self.params
    }
}

/// Locks a wire schedule. The schedule is consistent between any two statements that hold
/// the lock, so a poisoned lock (a panic elsewhere) is safe to keep using.
fn lock(wire: &Mutex<Wire>) -> MutexGuard<'_, Wire> {
    wire.lock().unwrap_or_else(PoisonError::into_inner)
}

impl AsyncRead for SerialEnd {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        if buf.remaining() == 0 {
            return Poll::Ready(Ok(()));
        }
        loop {
            // The lock is held while reading the duplex: the writer also holds it while it
            // writes there and schedules the bytes, so the duplex never holds unscheduled
            // bytes (which this read would otherwise deliver early).
            let mut wire = lock(&this.incoming);
            let now = Instant::now();
            let arrived = wire.arrived(now);
            if arrived > 0 {
                // Read into scratch space so no more than the arrived bytes can come out.
                let limit = arrived.min(buf.remaining());
                this.scratch.resize(limit, 0);
                let mut part = ReadBuf::new(&mut this.scratch[..limit]);
                let polled = Pin::new(&mut this.io).poll_read(cx, &mut part);
                if let Poll::Ready(Ok(())) = polled {
                    let n = part.filled().len();
                    buf.put_slice(part.filled());
                    wire.consume(n);
                }
                return polled;
            }
            let Some(next) = wire.next_arrival() else {
                // Nothing on the wire: wait for the writer (the duplex wakes us) or EOF.
                return Pin::new(&mut this.io).poll_read(cx, buf);
            };
            drop(wire);
            // Arrivals only move later, so the earliest pending one is the deadline; newer
            // bytes need no extra wake-up.
            let sleep = match &mut this.sleep {
                Some(sleep) => {
                    sleep.as_mut().reset(next);
                    sleep
                }
                None => this.sleep.insert(Box::pin(tokio::time::sleep_until(next))),
            };
            if sleep.as_mut().poll(cx).is_pending() {
                return Poll::Pending;
            }
        }
    }
}

impl AsyncWrite for SerialEnd {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        data: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        let mut wire = lock(&this.outgoing);
        let polled = Pin::new(&mut this.io).poll_write(cx, data);
        if let Poll::Ready(Ok(n)) = polled {
            wire.send(Instant::now(), n);
        }
        polled
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().io).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().io).poll_shutdown(cx)
    }
}

/// Nanoseconds per second, for the exact byte-time arithmetic.
const NANOS_PER_SECOND: u128 = 1_000_000_000;

/// Bits on the wire per byte with 8N1 framing (start, 8 data, stop).
const BITS_PER_BYTE: u128 = 10;

/// One direction of the cable: when the wire is free again and when each byte written but
/// not yet read arrives.
#[derive(Debug)]
struct Wire {
    /// Baud rate [bit/s], `None` for no limit.
    baud: Option<u32>,
    /// Extra delay per byte [s].
    latency: Duration,
    /// When the current busy spell began (the first byte written to an idle wire).
    spell_start: Instant,
    /// Bytes put on the wire since `spell_start`.
    spell_bytes: u64,
    /// Bytes written and not yet read, oldest first, as runs of consecutive bytes.
    pending: VecDeque<Run>,
}

/// Consecutive bytes of one busy spell, written by one `poll_write`.
#[derive(Debug, Clone, Copy)]
struct Run {
    /// The spell they belong to.
    spell_start: Instant,
    /// Index within the spell of the first byte still unread (1-based: byte `k` has fully
    /// left the transmitter `ceil(k * 10 / baud)` after the spell started).
    first: u64,
    /// Bytes of the run still unread.
    count: usize,
}

impl Wire {
    fn new(params: LinkParams) -> Self {
        Self {
            baud: params.baud.filter(|&b| b > 0),
            latency: params.latency,
            spell_start: Instant::now(),
            spell_bytes: 0,
            pending: VecDeque::new(),
        }
    }

    /// Time from a spell's start until byte `index` of it (1-based) has been transmitted.
    fn transmitted_after(&self, index: u64) -> Duration {
        match self.baud {
            None => Duration::ZERO,
            Some(baud) => {
                let nanos = (u128::from(index) * BITS_PER_BYTE * NANOS_PER_SECOND)
                    .div_ceil(u128::from(baud));
                Duration::from_nanos(u64::try_from(nanos).unwrap_or(u64::MAX))
            }
        }
    }

    /// When byte `index` of the spell that began at `spell_start` arrives at the far end.
    /// An instant past the clock's range (centuries of wire time away) is replaced by one
    /// a day from now, so a reader re-checks rather than spins or panics.
    fn arrival(&self, spell_start: Instant, index: u64) -> Instant {
        spell_start
            .checked_add(self.transmitted_after(index))
            .and_then(|t| t.checked_add(self.latency))
            .unwrap_or_else(|| Instant::now() + Duration::from_secs(86_400))
    }

    /// Schedules `n` bytes written at `now`.
    fn send(&mut self, now: Instant, n: usize) {
        if n == 0 {
            return;
        }
        let wire_free = self
            .spell_start
            .checked_add(self.transmitted_after(self.spell_bytes))
            .unwrap_or(now);
        if self.spell_bytes == 0 || now >= wire_free || self.baud.is_none() {
            self.spell_start = now;
            self.spell_bytes = 0;
        }
        self.pending.push_back(Run {
            spell_start: self.spell_start,
            first: self.spell_bytes.saturating_add(1),
            count: n,
        });
        self.spell_bytes = self.spell_bytes.saturating_add(n as u64);
    }

    /// How many of the pending bytes, oldest first, have arrived by `now`.
    fn arrived(&self, now: Instant) -> usize {
        let mut total = 0;
        for run in &self.pending {
            let in_run = self.arrived_in_run(run, now);
            total += in_run;
            if in_run < run.count {
                break;
            }
        }
        total
    }

    /// How many bytes of `run`, from its first, have arrived by `now`.
    fn arrived_in_run(&self, run: &Run, now: Instant) -> usize {
        let Some(on_wire) = now
            .checked_duration_since(run.spell_start)
            .and_then(|d| d.checked_sub(self.latency))
        else {
            return 0;
        };
        let last = match self.baud {
            None => return run.count,
            // Byte k is through once ceil(k * 10e9 / baud) <= elapsed nanoseconds, that is
            // k <= elapsed * baud / 10e9 (elapsed being a whole number of nanoseconds).
            Some(baud) => {
                on_wire.as_nanos() * u128::from(baud) / (BITS_PER_BYTE * NANOS_PER_SECOND)
            }
        };
        let through = last.saturating_sub(u128::from(run.first) - 1);
        usize::try_from(through).map_or(run.count, |t| t.min(run.count))
    }

    /// When the oldest pending byte arrives, or `None` if nothing is pending.
    fn next_arrival(&self) -> Option<Instant> {
        let run = self.pending.front()?;
        Some(self.arrival(run.spell_start, run.first))
    }

    /// Drops the `n` oldest pending bytes (they have been read).
    fn consume(&mut self, mut n: usize) {
        while n > 0 {
            let Some(run) = self.pending.front_mut() else {
                return;
            };
            let taken = n.min(run.count);
            run.count -= taken;
            run.first += taken as u64;
            n -= taken;
            if run.count == 0 {
                self.pending.pop_front();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    fn baud(baud: u32, latency_ms: u64) -> LinkParams {
        LinkParams {
            baud: Some(baud),
            latency: Duration::from_millis(latency_ms),
            ..LinkParams::default()
        }
    }

    /// Reads `n` bytes and returns them with the time taken.
    async fn read_n(end: &mut SerialEnd, n: usize) -> (Vec<u8>, Duration) {
        let start = Instant::now();
        let mut bytes = vec![0; n];
        end.read_exact(&mut bytes).await.unwrap();
        (bytes, start.elapsed())
    }

    #[test]
    fn default_params() {
        let params = LinkParams::default();
        assert_eq!(params.baud, None);
        assert_eq!(params.latency, Duration::ZERO);
        assert_eq!(params.buffer, 4096);
    }

    #[tokio::test(start_paused = true)]
    async fn unlimited_link_is_instant() {
        let (mut a, mut b) = serial_link(LinkParams::default());
        a.write_all(b"*IDN?\n").await.unwrap();
        let (bytes, took) = read_n(&mut b, 6).await;
        assert_eq!(bytes, b"*IDN?\n");
        assert_eq!(took, Duration::ZERO);
    }

    #[tokio::test(start_paused = true)]
    async fn baud_rate_96_bytes_at_9600_take_a_tenth_of_a_second() {
        let (mut a, mut b) = serial_link(baud(9600, 0));
        let data: Vec<u8> = (0..96).collect();
        a.write_all(&data).await.unwrap();
        let (bytes, took) = read_n(&mut b, 96).await;
        assert_eq!(bytes, data);
        assert_eq!(took, Duration::from_millis(100));
    }

    #[tokio::test(start_paused = true)]
    async fn last_byte_is_not_early() {
        let (mut a, mut b) = serial_link(baud(9600, 0));
        a.write_all(&[0; 96]).await.unwrap();
        let start = Instant::now();
        read_n(&mut b, 95).await;
        // Byte 95 arrived at 98.96 ms, seen at the 99 ms tick; byte 96 is due at 100 ms.
        assert_eq!(start.elapsed(), Duration::from_millis(99));
        let early = tokio::time::timeout(Duration::ZERO, b.read_u8()).await;
        assert!(early.is_err(), "the 96th byte came before 100 ms");
        read_n(&mut b, 1).await;
        assert_eq!(start.elapsed(), Duration::from_millis(100));
    }

    #[tokio::test(start_paused = true)]
    async fn latency_adds_exactly_its_value() {
        let (mut a, mut b) = serial_link(baud(9600, 5));
        a.write_all(&[7; 96]).await.unwrap();
        assert_eq!(read_n(&mut b, 96).await.1, Duration::from_millis(105));

        let (mut a, mut b) = serial_link(LinkParams {
            latency: Duration::from_millis(20),
            ..LinkParams::default()
        });
        a.write_all(b"x").await.unwrap();
        assert_eq!(read_n(&mut b, 1).await.1, Duration::from_millis(20));
    }

    #[tokio::test(start_paused = true)]
    async fn bytes_queue_behind_a_busy_wire_and_an_idle_wire_restarts() {
        let (mut a, mut b) = serial_link(baud(9600, 0));
        let start = Instant::now();
        a.write_all(&[1; 48]).await.unwrap(); // on the wire until 50 ms
        tokio::time::sleep(Duration::from_millis(10)).await;
        a.write_all(&[2; 48]).await.unwrap(); // queued behind: through at 100 ms
        read_n(&mut b, 96).await;
        assert_eq!(start.elapsed(), Duration::from_millis(100));

        tokio::time::sleep(Duration::from_millis(60)).await; // the wire is idle again
        let restart = Instant::now();
        a.write_all(&[3; 48]).await.unwrap();
        read_n(&mut b, 48).await;
        assert_eq!(restart.elapsed(), Duration::from_millis(50));
    }

    #[tokio::test(start_paused = true)]
    async fn directions_are_independent() {
        let (mut a, mut b) = serial_link(baud(9600, 0));
        a.write_all(&[1; 96]).await.unwrap();
        b.write_all(&[2; 96]).await.unwrap();
        let (from_a, took) = read_n(&mut b, 96).await;
        assert_eq!((from_a, took), (vec![1; 96], Duration::from_millis(100)));
        let (from_b, took) = read_n(&mut a, 96).await;
        assert_eq!((from_b, took), (vec![2; 96], Duration::ZERO));
    }

    #[tokio::test(start_paused = true)]
    async fn pulled_cable_gives_eof_after_bytes_in_flight() {
        let (mut a, mut b) = serial_link(baud(9600, 0));
        a.write_all(&[9; 96]).await.unwrap();
        drop(a);
        let start = Instant::now();
        let mut all = Vec::new();
        b.read_to_end(&mut all).await.unwrap();
        assert_eq!(all, vec![9; 96]);
        assert_eq!(start.elapsed(), Duration::from_millis(100));
        let err = b.write_all(b"anyone?").await.unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::BrokenPipe);
    }

    #[tokio::test(start_paused = true)]
    async fn full_buffer_makes_the_writer_wait() {
        let (mut a, mut b) = serial_link(LinkParams {
            baud: Some(9600),
            latency: Duration::ZERO,
            buffer: 16,
        });
        let writer = tokio::spawn(async move {
            a.write_all(&[5; 32]).await.unwrap();
            a
        });
        let (bytes, took) = read_n(&mut b, 32).await;
        assert_eq!(bytes, vec![5; 32]);
        // 32 bytes at 1.0417 ms each, plus the ms ticks the writer waited for room.
        assert!(
            took >= Duration::from_micros(33_333) && took <= Duration::from_millis(35),
            "{took:?}"
        );
        drop(writer.await.unwrap());
    }
}
