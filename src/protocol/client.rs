//! A small async SCPI client: send lines, ask queries, read replies, over any transport.
//!
//! [`ScpiClient`] wraps an `AsyncRead + AsyncWrite` (a TCP socket, a [`serial_link`] end, a
//! `tokio::io::duplex` stream) in the same [`ScpiLineCodec`] as the server, so it writes
//! exactly `line + "\n"` and reads LF-terminated replies (a CR before the LF stripped). It
//! is what tests and procedures use to talk to a twin.
//!
//! SCPI replies carry no request id: the n-th reply answers the n-th query. The client
//! therefore keeps no state between calls, and the caller keeps queries and reads in step.
//! With [`with_timeout`](ScpiClient::with_timeout) a query that gets no reply in time fails
//! with [`ClientError::Timeout`] naming the command; its reply may still come later and
//! would then be read as the answer to the next query, so after a timeout the caller should
//! resynchronise (reconnect, or `*CLS` and read until a known reply).
//!
//! [`serial_link`]: super::link::serial_link

use std::io;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use tokio::io::{AsyncRead, AsyncWrite};
use tokio_util::codec::Framed;

use super::codec::ScpiLineCodec;
use super::framer::FrameError;

/// Why a query or read got no reply line.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// No complete reply line came within the client's timeout.
    #[error("{}", describe_timeout(.command.as_deref(), *.after))]
    Timeout {
        /// The query that got no reply (`None` for a bare [`ScpiClient::read_line`]).
        command: Option<String>,
        /// The timeout that ran out.
        after: Duration,
    },
    /// The other end closed the connection before a complete line (a partial line at the
    /// end is dropped, as SCPI requires its terminator).
    #[error("connection closed before a reply line")]
    Closed,
    /// The reply line could not be framed (too long or not ASCII); the next line is
    /// readable.
    #[error("bad reply line: {0}")]
    Frame(#[from] FrameError),
    /// Reading from or writing to the transport failed.
    #[error("transport error: {0}")]
    Io(#[from] io::Error),
}

/// The text of [`ClientError::Timeout`].
fn describe_timeout(command: Option<&str>, after: Duration) -> String {
    match command {
        Some(command) => format!("no reply to `{command}` within {after:?}"),
        None => format!("no line within {after:?}"),
    }
}

/// An SCPI client over one transport.
///
/// ```
/// use granlab::protocol::ScpiClient;
/// use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
///
/// # #[tokio::main(flavor = "current_thread")]
/// # async fn main() {
/// let (io, instrument) = tokio::io::duplex(64);
/// tokio::spawn(async move {
///     // A one-line instrument: answers the first line it gets.
///     let mut instrument = BufReader::new(instrument);
///     let mut line = String::new();
///     instrument.read_line(&mut line).await.unwrap();
///     assert_eq!(line, "*IDN?\n");
///     instrument.write_all(b"ACME,LF-10,0,1.0\r\n").await.unwrap();
/// });
/// let mut client = ScpiClient::new(io).with_timeout(std::time::Duration::from_secs(1));
/// assert_eq!(client.query("*IDN?").await.unwrap(), "ACME,LF-10,0,1.0");
/// # }
/// ```
#[derive(Debug)]
pub struct ScpiClient<T> {
    /// The transport behind the line codec.
    framed: Framed<T, ScpiLineCodec>,
    /// Limit on each query and read (default: none).
    timeout: Option<Duration>,
}

impl<T: AsyncRead + AsyncWrite + Unpin> ScpiClient<T> {
    /// A client over `io`, with no timeout and the default maximum reply length (1024 bytes).
    pub fn new(io: T) -> Self {
        Self {
            framed: Framed::new(io, ScpiLineCodec::new()),
            timeout: None,
        }
    }

    /// Limits each [`query`](Self::query) (send and reply together) and each
    /// [`read_line`](Self::read_line) to `timeout` (default: no limit); measured with
    /// `tokio::time`, so paused test time applies.
    pub fn with_timeout(mut self, timeout: Duration) -> Self {
        self.timeout = Some(timeout);
        self
    }

    /// The limit on each query and read, if any.
    pub fn timeout(&self) -> Option<Duration> {
        self.timeout
    }

    /// Writes `line` and LF, and flushes. A line holding an LF is refused with
    /// `io::ErrorKind::InvalidInput` (it would be taken for several lines). Not limited by
    /// the timeout.
    pub async fn send(&mut self, line: &str) -> io::Result<()> {
        self.framed.send(line).await
    }

    /// Sends `line` and reads one reply line (terminator stripped).
    pub async fn query(&mut self, line: &str) -> Result<String, ClientError> {
        let exchange = async {
            self.framed.send(line).await?;
            next_line(&mut self.framed).await
        };
        match self.timeout {
            None => exchange.await,
            Some(after) => tokio::time::timeout(after, exchange)
                .await
                .unwrap_or_else(|_| {
                    Err(ClientError::Timeout {
                        command: Some(line.to_string()),
                        after,
                    })
                }),
        }
    }

    /// Reads the next line (terminator stripped), within the timeout if one is set.
    pub async fn read_line(&mut self) -> Result<String, ClientError> {
        match self.timeout {
            None => next_line(&mut self.framed).await,
            Some(after) => tokio::time::timeout(after, next_line(&mut self.framed))
                .await
                .unwrap_or(Err(ClientError::Timeout {
                    command: None,
                    after,
                })),
        }
    }

    /// The transport, for reading or writing past the client (bytes the client has
    /// buffered are not included).
    pub fn get_mut(&mut self) -> &mut T {
        self.framed.get_mut()
    }

    /// Gives the transport back; bytes received but not yet read as lines are lost.
    pub fn into_inner(self) -> T {
        self.framed.into_inner()
    }
}

/// The next decoded line, or why there is none.
async fn next_line<T: AsyncRead + AsyncWrite + Unpin>(
    framed: &mut Framed<T, ScpiLineCodec>,
) -> Result<String, ClientError> {
    match framed.next().await {
        Some(Ok(Ok(line))) => Ok(line),
        Some(Ok(Err(frame))) => Err(ClientError::Frame(frame)),
        Some(Err(io)) => Err(ClientError::Io(io)),
        None => Err(ClientError::Closed),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    #[tokio::test]
    async fn send_writes_line_and_lf() {
        let (io, mut far) = tokio::io::duplex(64);
        let mut client = ScpiClient::new(io);
        client.send("*RST").await.unwrap();
        client.send("SOUR:FREQ 20 HZ;*OPC?").await.unwrap();
        drop(client);
        let mut bytes = Vec::new();
        far.read_to_end(&mut bytes).await.unwrap();
        assert_eq!(bytes, b"*RST\nSOUR:FREQ 20 HZ;*OPC?\n");
    }

    #[tokio::test]
    async fn send_refuses_embedded_lf() {
        let (io, _far) = tokio::io::duplex(64);
        let mut client = ScpiClient::new(io);
        let err = client.send("*RST\n*IDN?").await.unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }

    #[tokio::test(start_paused = true)]
    async fn query_times_out_naming_the_command() {
        let (io, _silent) = tokio::io::duplex(64);
        let mut client = ScpiClient::new(io).with_timeout(Duration::from_millis(250));
        assert_eq!(client.timeout(), Some(Duration::from_millis(250)));
        let start = tokio::time::Instant::now();
        let err = client.query("MEAS:FORC?").await.unwrap_err();
        assert_eq!(start.elapsed(), Duration::from_millis(250));
        assert!(
            matches!(&err, ClientError::Timeout { command: Some(c), .. } if c == "MEAS:FORC?"),
            "{err:?}"
        );
        assert_eq!(err.to_string(), "no reply to `MEAS:FORC?` within 250ms");
        let err = client.read_line().await.unwrap_err();
        assert_eq!(err.to_string(), "no line within 250ms");
    }

    #[tokio::test]
    async fn bad_reply_then_good_reply() {
        let (io, mut far) = tokio::io::duplex(4096);
        let mut client = ScpiClient::new(io);
        far.write_all(&[b'9'; 1100]).await.unwrap();
        far.write_all(b"\n1.5\n").await.unwrap();
        assert!(matches!(
            client.read_line().await,
            Err(ClientError::Frame(FrameError::TooLong { .. }))
        ));
        assert_eq!(client.read_line().await.unwrap(), "1.5");
    }

    #[tokio::test]
    async fn closed_connection() {
        let (io, mut far) = tokio::io::duplex(64);
        let mut client = ScpiClient::new(io);
        far.write_all(b"partial").await.unwrap();
        drop(far);
        assert!(matches!(
            client.query("*IDN?").await,
            Err(ClientError::Io(_))
        ));
        assert!(matches!(client.read_line().await, Err(ClientError::Closed)));
    }
}
