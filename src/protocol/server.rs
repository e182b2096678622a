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
//! - **Endings.** A connection ends cleanly (`Ok`) at end of stream (a trailing line without
//!   LF is dropped, see [`codec`](super::codec)); with [`ServeError::DeviceGone`] when the
//!   device loop has stopped (its receiver dropped, or a request's reply sender dropped
//!   unanswered); with [`ServeError::Io`] on a transport error.
//!
//! Works over anything `AsyncRead + AsyncWrite + Unpin + Send`: a `tokio::io::duplex`
//! stream, the emulated serial link of [`link`](super::link), a TCP socket.

use std::fmt;

use futures_util::{SinkExt, StreamExt};
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::net::TcpListener;
use tokio::sync::{mpsc, oneshot};
use tokio_util::codec::Framed;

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
}

/// Where a server sends lines: the device loop on the other end answers each request (None =
/// no reply, as for any non-query).
pub type DeviceHandle = mpsc::Sender<DeviceRequest>;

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

/// Serves one connection until end of stream: each line goes to `device` as a
/// [`DeviceRequest`] tagged `client`, and its reply (if any) is written back with LF before
/// the next line is read. A reply holding an LF would be taken for several lines: it is
/// refused and ends the connection with [`ServeError::Io`] (`InvalidInput`).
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
    while let Some(item) = framed.next().await {
        let line = item?;
        let (reply, answer) = oneshot::channel();
        device
            .send(DeviceRequest {
                client,
                line,
                reply,
            })
            .await
            .map_err(|_| ServeError::DeviceGone { client })?;
        let answer = answer
            .await
            .map_err(|_| ServeError::DeviceGone { client })?;
        if let Some(text) = answer {
            // `send` flushes, so the reply is on the wire before the next line is read.
            framed.send(text).await?;
        }
    }
    Ok(())
}

/// Accepts TCP connections forever, serving each on its own task with a fresh [`ClientId`]
/// (1, 2, 3, ... in accept order) and `TCP_NODELAY` set (replies are short lines; Nagle's
/// delay would only slow query round trips).
///
/// Logs nothing: a connection's outcome is dropped with its task (a failure to set
/// `TCP_NODELAY` is ignored too; the connection still works). Returns only an error of
/// `accept`. Must run inside a tokio runtime (it calls `tokio::spawn`); connection tasks
/// outlive an aborted listener until their client hangs up or the device goes.
pub async fn listen_tcp(listener: TcpListener, device: DeviceHandle) -> std::io::Result<()> {
    let mut next_id = 1u64;
    loop {
        let (stream, _peer) = listener.accept().await?;
        let _ = stream.set_nodelay(true);
        let client = ClientId(next_id);
        next_id = next_id.wrapping_add(1);
        let device = device.clone();
        tokio::spawn(async move {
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
