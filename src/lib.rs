//! granlab: a virtual materials-testing lab for granular matter.
//!
//! A discrete element engine for rigid clumps of spheres behind software twins of an
//! Instron 5800, a VG-100 shaker and a clamshell mould, driven by procedure scripts on one
//! simulation clock, recorded to MCAP, and analysed into reports.
//!
//! # Layout
//!
//! - [`math`], [`units`]: nalgebra types named once; unit strings parsed at the edges;
//! - [`dem`]: the physics core (shapes, contacts, walls, integrator, contact lists), no I/O;
//! - [`scene`]: input decks (`granlab sim`), benchmark scenes, LAMMPS export;
//! - [`twin`]: the instruments as synchronous state machines; [`protocol`]: SCPI lines,
//!   codecs, servers and clients over any byte stream;
//! - [`lab`]: the bench (one clock for DEM steps and instrument ticks), the rig, the live
//!   server, replay;
//! - [`procedure`]: Rhai procedure scripts run on the bench and recorded;
//! - [`record`]: MCAP writing, reading, recovery; [`validate`]: protocol timing checks;
//! - [`analysis`]: fits and distributions on plain data; [`report`]: recordings loaded,
//!   analysed and written as CSV, SVG/PNG figures and HTML;
//! - [`campaign`]: many runs as one experiment (a grid of parameters), on this machine or
//!   as a Slurm job array, resumable, with a manifest and reports;
//! - [`cli`]: the `granlab` command line, one file per subcommand.
//!
//! `ARCHITECTURE.md` has the file-level map and the direction of dependencies.

pub mod analysis;
pub mod campaign;
pub mod cli;
pub mod dem;
pub mod input;
pub mod lab;
pub mod math;
pub mod procedure;
pub mod protocol;
pub mod record;
pub mod report;
pub mod scene;
pub mod twin;
pub mod units;
pub mod validate;
