//! The physics core: rigid multi-sphere bodies, Hertz-Mindlin contacts, walls, the
//! integrator and the step pipeline. No tokio, no I/O, no MCAP: a world steps in a plain loop.
//!
//! - [`shape`]: particle shapes (Z family, rod, sphere, user lists);
//! - [`mass`]: exact mass properties of sphere unions, and body templates;
//! - [`material`], [`restitution`], [`contact`]: materials, pair coefficients and the
//!   contact law;
//! - [`kernel`]: the sphere-pair law for a batch of pairs, in SIMD lanes;
//! - [`contact_list`]: the touching contacts of a world at one instant, with their forces;
//! - [`wall`]: planes, disks, cylinders and mould halves with prescribed motion;
//! - [`world`]: the state (bodies, spheres, walls, contacts, clock);
//! - [`flex`]: flexible particles, beads held in their shape by bonds that bend;
//! - [`neighbor`]: cell grid and Verlet list with tangential history;
//! - [`pipeline`]: one step (velocity Verlet + symplectic rotation), in parallel,
//!   deterministic;
//! - [`timestep`]: Rayleigh time and analytic Hertz impact;
//! - [`pour`]: random packings, settling, packing fraction;
//! - [`rest`]: a world in static equilibrium skips its steps until something comes near;
//! - [`error`]: how a blow-up is reported.

pub mod contact;
pub mod contact_list;
pub mod error;
pub mod flex;
pub(crate) mod kernel;
pub(crate) mod lanes;
pub mod mass;
pub mod material;
pub mod neighbor;
pub mod pipeline;
pub mod pour;
pub mod rest;
pub mod restitution;
pub mod shape;
pub mod tether;
pub mod timestep;
pub mod wall;
pub mod world;

pub use contact_list::{contact_list, ContactInfo, ContactPartner};
pub use error::BlowUp;
pub use flex::{FlexError, FlexSet};
pub use material::{Material, MaterialId, MaterialSet, PairCoeffs};
pub use pipeline::{EngineStats, PhaseTimes, Pipeline};
pub use pour::{pour, settle, CylinderRegion, PourParams, SettleParams};
pub use rest::{RestParams, RestWatch};
pub use shape::{BodyTemplate, Shape, SphereSpec};
pub use tether::Tether;
pub use wall::{Wall, WallId, WallMotion, WallShape};
pub use world::{BodyId, BodyState, ParticleRef, SphereId, TemplateId, World, WorldParams};
