//! The one integration-test binary of granlab: each area of the crate is a module.
//!
//! - [`campaign`]: `granlab campaign` on small campaigns: local runs, resume, failures, a
//!   killed run recovered, bad files; the same campaign through Slurm and locally.
//! - [`physics`]: the DEM core against analytic results and invariants (Hertz impact,
//!   restitution, friction, energy, rotation, pair forces, piles, walls, blow-up,
//!   determinism).
//! - [`protocol`]: the SCPI transports byte for byte (line server, codec, client, telemetry
//!   stream, emulated serial link) with a fake device.
//! - [`clients`]: real clients (PyVISA) against the twins over TCP, and against a replay.
//! - [`twins`]: every command of every twin over the mock serial link, byte-level
//!   exchanges, the shipped definitions and the generated reference.
//! - [`record`]: MCAP recordings written, read back, killed, damaged and recovered, each
//!   file checked by the official Python reader and an independent walk of the format; and
//!   validated against their protocol's timing (`granlab validate`).
//! - [`replay`]: `granlab replay` run as a user runs it, with a viewer and a client over TCP.
//! - [`report`]: `granlab report` on constructed recordings with known answers and on a
//!   real run.

mod campaign;
mod clients;
mod physics;
mod procedure;
mod protocol;
mod record;
mod replay;
mod report;
mod twins;
