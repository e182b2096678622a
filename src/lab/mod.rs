//! The lab: the bench that runs the DEM and the instruments on one simulation clock, the rig
//! they act on, and the server that puts the instruments on the network.
//!
//! - [`bench`]: the simulation clock; control ticks, DEM steps and samples interleaved;
//! - [`recording`]: the bench written to an MCAP recording;
//! - [`replay`]: a recording's telemetry and replies re-served on the instruments' ports;
//! - [`rig`]: the physical layout (floor, clamshell halves, platen, indenter) as a DEM world;
//! - [`server`]: every instrument on its TCP ports, the bench paced to the wall clock;
//! - [`setup`]: the standard lab, the rig with the three twins on a bench.

pub mod bench;
pub mod recording;
pub mod replay;
pub mod rig;
pub mod server;
pub mod setup;

pub use bench::{
    Bench, BenchObserver, BenchParams, Completion, InstrumentId, NoObserver, RequestId,
    INTERNAL_REQUESTS,
};
pub use rig::{Rig, RigParams};
