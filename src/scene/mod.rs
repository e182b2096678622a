//! Scenes: declarative input decks (TOML) turned into worlds, their CSV outputs, the
//! built-in benchmark scenes, snapshots and LAMMPS export.

pub mod bench;
pub mod build;
pub mod file;
pub mod lammps;
pub mod output;
pub mod plan;
pub mod run;
pub mod snapshot;
