//! Accepting connections without ever giving up: a listener that survives its errors.
//!
//! `accept` fails for reasons that pass: the process is out of file descriptors (`EMFILE`,
//! `ENFILE`: 120 clients at once under `prlimit --nofile=64`), the kernel is short of
//! memory, a client reset its connection before it was taken. A listener that returned on
//! the first error would leave its port refusing everyone for good while the others go on.
//! [`Acceptor::accept`] instead reports the error, waits (10 ms, doubling to 1 s while the
//! errors go on, so a full descriptor table is not spun on) and tries again; the first
//! success after a run of failures is reported too, with how many there were. What it
//! reports goes to a [`PortLog`] (the lab's log and stderr); the counts stay readable in
//! [`PortHealth`].

use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tokio::net::{TcpListener, TcpStream};

/// Where a listener's messages go: `(port name, message)`.
pub type PortLog = Arc<dyn Fn(&str, &str) + Send + Sync>;

/// A [`PortLog`] that prints `granlab: <port>: <message>` on stderr.
pub fn stderr_log() -> PortLog {
    Arc::new(|port, message| eprintln!("granlab: {port}: {message}"))
}

/// What a port has seen, counted as it goes (shared with whoever reports the lab's health).
#[derive(Debug, Default)]
pub struct PortHealth {
    /// Connections accepted.
    pub accepted: AtomicU64,
    /// Connections served to their end.
    pub closed: AtomicU64,
    /// Failed accepts.
    pub failed: AtomicU64,
}

impl PortHealth {
    /// Connections open now.
    pub fn open(&self) -> u64 {
        self.accepted
            .load(Ordering::Relaxed)
            .saturating_sub(self.closed.load(Ordering::Relaxed))
    }
}

impl fmt::Display for PortHealth {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} open, {} accepted, {} failed accepts",
            self.open(),
            self.accepted.load(Ordering::Relaxed),
            self.failed.load(Ordering::Relaxed)
        )
    }
}

/// First wait after a failed accept.
const FIRST_BACKOFF: Duration = Duration::from_millis(10);
/// Longest wait between tries.
const MAX_BACKOFF: Duration = Duration::from_secs(1);

/// A listener with its name, its log and its counts. See the module docs.
pub struct Acceptor {
    listener: TcpListener,
    name: String,
    log: PortLog,
    health: Arc<PortHealth>,
    /// Failed accepts since the last success.
    failing: u64,
}

impl Acceptor {
    /// Wraps `listener`, naming it `name` in what it reports (`instron command port
    /// 127.0.0.1:5025`).
    pub fn new(listener: TcpListener, name: impl Into<String>, log: PortLog) -> Acceptor {
        Acceptor {
            listener,
            name: name.into(),
            log,
            health: Arc::new(PortHealth::default()),
            failing: 0,
        }
    }

    /// The counts (a handle that stays valid after the acceptor is gone).
    pub fn health(&self) -> Arc<PortHealth> {
        self.health.clone()
    }

    /// The next connection, with `TCP_NODELAY` set (replies and samples are short lines).
    /// Never fails: an error is reported and the accept retried after a back-off.
    pub async fn accept(&mut self) -> TcpStream {
        let mut backoff = FIRST_BACKOFF;
        loop {
            match self.listener.accept().await {
                Ok((stream, _peer)) => {
                    if self.failing > 0 {
                        (self.log)(
                            &self.name,
                            &format!(
                                "accepting again after {} failed accepts ({})",
                                self.failing, self.health
                            ),
                        );
                        self.failing = 0;
                    }
                    self.health.accepted.fetch_add(1, Ordering::Relaxed);
                    // A failure here leaves Nagle on; the connection still works.
                    let _ = stream.set_nodelay(true);
                    return stream;
                }
                Err(error) => {
                    self.health.failed.fetch_add(1, Ordering::Relaxed);
                    if self.failing == 0 {
                        (self.log)(
                            &self.name,
                            &format!(
                                "accept failed: {error} ({}); retrying, waiting up to {} ms \
                                 between tries",
                                self.health,
                                MAX_BACKOFF.as_millis()
                            ),
                        );
                    }
                    self.failing += 1;
                    tokio::time::sleep(backoff).await;
                    backoff = (backoff * 2).min(MAX_BACKOFF);
                }
            }
        }
    }
}

/// Counts a connection's end when dropped (however its task ends).
pub struct Closing(pub Arc<PortHealth>);

impl Drop for Closing {
    fn drop(&mut self) {
        self.0.closed.fetch_add(1, Ordering::Relaxed);
    }
}
