//! The line server: carries SCPI lines between a transport and a device loop.
//!
//! The server knows nothing about instruments. It cuts the bytes of one connection into
//! lines with [`ScpiLineCodec`], hands each line (or framing error) to the device as a
//! [`DeviceRequest`] on a [`DeviceHandle`], waits for the device's answer and writes it back
//! followed by LF. The device loop on the other end of the channel (a twin behind the lab's
//! clock, or a small fake in tests) owns all state and decides what a line means.
//!
//! - **One connection, strictly in order.** [`serve_connection`] reads a line, sends the
//!   request, awaits its reply, writes `reply + "\n"` if there is one (`None` is "no reply",
//!   as for any command that is not a query), and only then reads the next line. Input that
//!   arrives meanwhile stays buffered (in the codec and the transport), so a client may
//!   pipeline several lines and still gets replies in the order of its queries.
//! - **Several clients at once.** [`listen_tcp`] gives each accepted connection its own task
//!   and a fresh [`ClientId`] (1, 2, 3, ... in accept order). All tasks send to the same
//!   device channel, so the device sees the clients' lines interleaved at line granularity,
//!   in arrival order, each tagged with its client; each reply travels back on the oneshot of
//!   its own request, to the client that asked. A line is never split or merged with
//!   another client's.
//! - **Device clear and hang-up.** While a line is with the device the connection reads
//!   ahead, so that a `*DCL` line or the end of the stream reaches a device that holds one of
//!   its lines (`*OPC?`) at once: the device lets the line go ([`serve_connection`]).
//! - **Endings.** A connection ends cleanly (`Ok`) at end of stream (a trailing line without
//!   LF is dropped, see [`codec`](super::codec)); with [`ServeError::DeviceGone`] when the
//!   device loop has stopped (its receiver dropped, or a request's reply sender dropped
//!   unanswered); with [`ServeError::Io`] on a transport error.
//!
//! Works over anything `AsyncRead + AsyncWrite + Unpin + Send`: a `tokio::io::duplex`
//! stream, the emulated serial link of [`link`](super::link), a TCP socket.

use std::collections::VecDeque;
use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use futures_util::{SinkExt, StreamExt};
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::net::TcpListener;
use tokio::sync::{mpsc, oneshot};
use tokio_util::codec::Framed;

use super::accept::{stderr_log, Acceptor, Closing};
use super::codec::ScpiLineCodec;
use super::framer::FrameError;

/// Identifies one connection to a device (for logs and the recording).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ClientId(pub u64);

impl fmt::Display for ClientId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "client {}", self.0)
    }
}

/// What a connection tells the device about itself while one of its lines is with it: that
/// the client has gone (end of stream) or asked for a device clear (`*DCL`). The device
/// checks it for a line it holds (`*OPC?`, `*WAI`) and lets the line go, answering nothing.
#[derive(Debug, Default)]
pub struct ConnectionWatch {
    gone: AtomicBool,
    clears: AtomicU64,
}

impl ConnectionWatch {
    /// Whether the client's stream has ended.
    pub fn gone(&self) -> bool {
        self.gone.load(Ordering::Acquire)
    }

    /// Device clears asked for so far.
    pub fn clears(&self) -> u64 {
        self.clears.load(Ordering::Acquire)
    }

    /// Whether a line sent when [`ConnectionWatch::clears`] was `clears` is to be let go:
    /// the client has gone, or cleared the device since.
    pub fn released_since(&self, clears: u64) -> bool {
        self.gone() || self.clears() > clears
    }
}

/// One received line (or framing error) for the device, with the way back.
#[derive(Debug)]
pub struct DeviceRequest {
    /// The connection the line came from.
    pub client: ClientId,
    /// The line, terminator stripped, or why the line could not be framed (the device
    /// queues the matching SCPI error, see [`FrameError::scpi_code`]).
    pub line: Result<String, FrameError>,
    /// Where the device sends its answer: `Some(text)` is written back as `text + "\n"`,
    /// `None` writes nothing. Dropping it unanswered ends the connection with
    /// [`ServeError::DeviceGone`].
    pub reply: oneshot::Sender<Option<String>>,
    /// The connection's state: a device that holds the line should let it go (answer
    /// `None`) once [`ConnectionWatch::gone`], or once [`ConnectionWatch::clears`] passes
    /// [`DeviceRequest::clears`].
    pub watch: Arc<ConnectionWatch>,
    /// [`ConnectionWatch::clears`] when the line was sent.
    pub clears: u64,
}

impl DeviceRequest {
    /// Whether the client has gone or cleared the device since the line was sent: a line
    /// held for it should be let go.
    pub fn released(&self) -> bool {
        self.watch.released_since(self.clears)
    }
}

/// Where a server sends lines: the device loop on the other end answers each request (None =
/// no reply, as for any non-query).
pub type DeviceHandle = mpsc::Sender<DeviceRequest>;

/// The line that asks for a device clear, taken by the connection itself, at once, even
/// while one of its lines waits (see [`serve_connection`]).
pub const DEVICE_CLEAR: &str = "*DCL";

/// Lines read ahead while one waits; past this, the client's bytes wait in the transport.
const READ_AHEAD: usize = 64;

/// Why a connection ended other than by a clean end of stream.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The device loop stopped: its request channel is closed, or it dropped a request's
    /// reply sender without answering.
    #[error("device gone while serving {client}")]
    DeviceGone {
        /// The connection that found the device gone.
        client: ClientId,
    },
    /// Reading from or writing to the transport failed.
    #[error("transport error: {0}")]
    Io(#[from] std::io::Error),
}

fn is_device_clear(item: &Result<String, FrameError>) -> bool {
    matches!(item, Ok(line) if line.trim().eq_ignore_ascii_case(DEVICE_CLEAR))
}

/// Serves one connection until end of stream: each line goes to `device` as a
/// [`DeviceRequest`] tagged `client`, and its reply (if any) is written back with LF before
/// the next line is sent. A reply holding an LF would be taken for several lines: it is
/// refused and ends the connection with [`ServeError::Io`] (`InvalidInput`).
///
/// While a line is with the device, the connection reads on (up to 64 lines ahead, in
/// order) so that it sees two things at once:
///
/// - **Device clear.** A line `*DCL` (granlab's in-band stand-in for IEEE 488.1's Device
///   Clear, which a raw socket has no channel for) is taken by the connection as it
///   arrives: the lines read ahead are discarded, and a line the device holds for this
///   client (`*OPC?`, `*WAI`) is let go unanswered, the rest of it not executed. The
///   instrument's operations go on (`ABORt` stops them). `*DCL` never reaches the device
///   and gets no reply.
/// - **End of stream.** The client is taken to have gone: a line the device holds for it
///   is let go, so a client that hangs up in `*OPC?` holds nothing. Lines it sent before
///   the end and that are not held are still served, in order (a client may write its
///   lines, shut its side and read the replies).
///
/// ```
/// use granlab::protocol::{serve_connection, ClientId, DeviceRequest};
/// use tokio::io::{AsyncReadExt, AsyncWriteExt};
///
/// # #[tokio::main(flavor = "current_thread")]
/// # async fn main() {
/// let (device, mut requests) = tokio::sync::mpsc::channel::<DeviceRequest>(8);
/// tokio::spawn(async move {
///     while let Some(req) = requests.recv().await {
///         let reply = (req.line == Ok("*IDN?".to_string())).then(|| "ACME,1".to_string());
///         let _ = req.reply.send(reply);
///     }
/// });
/// let (mut client, server) = tokio::io::duplex(64);
/// let served = tokio::spawn(serve_connection(server, ClientId(1), device));
/// client.write_all(b"*RST\n*IDN?\n").await.unwrap();
/// client.shutdown().await.unwrap();
/// let mut bytes = Vec::new();
/// client.read_to_end(&mut bytes).await.unwrap();
/// assert_eq!(bytes, b"ACME,1\n");
/// assert!(served.await.unwrap().is_ok());
/// # }
/// ```
pub async fn serve_connection<T>(
    io: T,
    client: ClientId,
    device: DeviceHandle,
) -> Result<(), ServeError>
where
    T: AsyncRead + AsyncWrite + Unpin + Send,
{
    let mut framed = Framed::new(io, ScpiLineCodec::new());
    let watch = Arc::new(ConnectionWatch::default());
    // Marks the client gone however this ends, so nothing stays held for it.
    struct Gone(Arc<ConnectionWatch>);
    impl Drop for Gone {
        fn drop(&mut self) {
            self.0.gone.store(true, Ordering::Release);
        }
    }
    let _gone = Gone(watch.clone());
    let mut ahead: VecDeque<Result<String, FrameError>> = VecDeque::new();
    let mut ended = false;
    loop {
        let line = match ahead.pop_front() {
            Some(line) => line,
            None if ended => break,
            None => match framed.next().await {
                Some(item) => item?,
                None => break,
            },
        };
        if is_device_clear(&line) {
            watch.clears.fetch_add(1, Ordering::AcqRel);
            continue;
        }
        let (reply, mut answer) = oneshot::channel();
        device
            .send(DeviceRequest {
                client,
                line,
                reply,
                watch: watch.clone(),
                clears: watch.clears(),
            })
            .await
            .map_err(|_| ServeError::DeviceGone { client })?;
        let answer = loop {
            tokio::select! {
                biased;
                answer = &mut answer => {
                    break answer.map_err(|_| ServeError::DeviceGone { client })?;
                }
                item = framed.next(), if !ended && ahead.len() < READ_AHEAD => match item {
                    Some(item) => {
                        let item = item?;
                        if is_device_clear(&item) {
                            ahead.clear();
                            watch.clears.fetch_add(1, Ordering::AcqRel);
                        } else {
                            ahead.push_back(item);
                        }
                    }
                    None => {
                        ended = true;
                        watch.gone.store(true, Ordering::Release);
                    }
                },
            }
        };
        if let Some(text) = answer {
            // `send` flushes, so the reply is on the wire before the next line is sent.
            framed.send(text).await?;
        }
    }
    Ok(())
}

/// Accepts TCP connections forever, serving each on its own task with a fresh [`ClientId`]
/// (1, 2, 3, ... in accept order) and `TCP_NODELAY` set (replies are short lines; Nagle's
/// delay would only slow query round trips). An accept that fails (out of file
/// descriptors) is reported to stderr and retried ([`Acceptor`]): the port never closes
/// by itself. Same as [`serve_accepted`] with an acceptor named after the address.
///
/// Must run inside a tokio runtime (it calls `tokio::spawn`); connection tasks outlive an
/// aborted listener until their client hangs up or the device goes.
pub async fn listen_tcp(listener: TcpListener, device: DeviceHandle) -> std::io::Result<()> {
    let name = match listener.local_addr() {
        Ok(addr) => format!("command port {addr}"),
        Err(_) => "command port".to_string(),
    };
    serve_accepted(Acceptor::new(listener, name, stderr_log()), device).await
}

/// Serves every connection `acceptor` takes (see [`listen_tcp`]); never returns.
pub async fn serve_accepted(mut acceptor: Acceptor, device: DeviceHandle) -> ! {
    let mut next_id = 1u64;
    let health = acceptor.health();
    loop {
        let stream = acceptor.accept().await;
        let client = ClientId(next_id);
        next_id = next_id.wrapping_add(1);
        let device = device.clone();
        let closing = Closing(health.clone());
        tokio::spawn(async move {
            let _closing = closing;
            let _ = serve_connection(stream, client, device).await;
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    /// What the echo device saw: each request's client and line.
    type Seen = Vec<(ClientId, Result<String, FrameError>)>;

    /// Answers every query (a line ending in `?`) with `ok <line>`, recording all requests.
    fn echo_device() -> (DeviceHandle, tokio::task::JoinHandle<Seen>) {
        let (tx, mut rx) = mpsc::channel::<DeviceRequest>(4);
        let task = tokio::spawn(async move {
            let mut seen = Vec::new();
            while let Some(req) = rx.recv().await {
                let reply = match &req.line {
                    Ok(line) if line.ends_with('?') => Some(format!("ok {line}")),
                    _ => None,
                };
                seen.push((req.client, req.line));
                let _ = req.reply.send(reply);
            }
            seen
        });
        (tx, task)
    }

    #[test]
    fn client_id_display() {
        assert_eq!(ClientId(7).to_string(), "client 7");
    }

    #[tokio::test]
    async fn pipelined_lines_get_replies_in_order() {
        let (device, seen) = echo_device();
        let (mut client, server) = tokio::io::duplex(16);
        let served = tokio::spawn(serve_connection(server, ClientId(3), device));
        client.write_all(b"A?\nB\nC?\n").await.unwrap();
        client.shutdown().await.unwrap();
        let mut bytes = Vec::new();
        client.read_to_end(&mut bytes).await.unwrap();
        assert_eq!(bytes, b"ok A?\nok C?\n");
        served.await.unwrap().unwrap();
        let seen = seen.await.unwrap();
        let lines: Vec<_> = seen.iter().map(|(c, l)| (c.0, l.clone())).collect();
        assert_eq!(
            lines,
            vec![
                (3, Ok("A?".to_string())),
                (3, Ok("B".to_string())),
                (3, Ok("C?".to_string()))
            ]
        );
    }

    #[tokio::test]
    async fn dropped_reply_sender_is_device_gone() {
        let (device, mut rx) = mpsc::channel::<DeviceRequest>(1);
        tokio::spawn(async move {
            // Takes requests but never answers them.
            while let Some(req) = rx.recv().await {
                drop(req.reply);
            }
        });
        let (mut client, server) = tokio::io::duplex(16);
        let served = tokio::spawn(serve_connection(server, ClientId(1), device));
        client.write_all(b"*IDN?\n").await.unwrap();
        let err = served.await.unwrap().unwrap_err();
        assert!(
            matches!(
                err,
                ServeError::DeviceGone {
                    client: ClientId(1)
                }
            ),
            "{err:?}"
        );
        assert_eq!(err.to_string(), "device gone while serving client 1");
    }

    #[tokio::test]
    async fn write_to_vanished_peer_is_io_error() {
        let (device, _seen) = echo_device();
        let (mut client, server) = tokio::io::duplex(16);
        client.write_all(b"X?\n").await.unwrap();
        drop(client);
        let err = serve_connection(server, ClientId(1), device)
            .await
            .unwrap_err();
        assert!(matches!(err, ServeError::Io(_)), "{err:?}");
    }
}
