//! Protocol tests ([`granlab::protocol`]): byte-level exchanges over in-memory transports
//! (`tokio::io::duplex`, the emulated serial link) and loopback TCP, with a small fake
//! device on the far side of the line server. Every assertion is on exact bytes, exact lines
//! the device received, or exact instants of paused tokio time; none sleeps on the wall
//! clock or uses a fixed port.

mod transport;
