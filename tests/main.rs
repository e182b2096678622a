//! The one integration-test binary of granlab: each area of the crate is a module.
//!
//! - [`physics`]: the DEM core against analytic results and invariants (Hertz impact,
//!   restitution, friction, energy, rotation, pair forces, piles, walls, blow-up,
//!   determinism).
//! - [`protocol`]: the SCPI transports byte for byte (line server, codec, client, telemetry
//!   stream, emulated serial link) with a fake device.

mod physics;
mod protocol;
