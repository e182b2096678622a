//! Campaigns: many runs as one experiment, on this machine or on a Slurm cluster.
//!
//! A campaign file ([`file`]) names procedures, a grid of their parameters, what each run
//! may use and the reports to make at the end. [`plan`] expands it into runs, each with a
//! stable id derived from its parameters; [`layout`] says where each run's files go in the
//! campaign's folder (its own recording, log and result: two runs never write the same
//! file). One run is made by [`task`], the same way by both engines: [`local`] (several at
//! once on this machine) and [`slurm`] (one job array, submitted with `sbatch`, followed
//! with `squeue` and `sacct`). [`manifest`] gathers what became of each run (status,
//! reason, wall time, state hash, recording hash), [`report`] makes the reports and
//! [`status`] says where a campaign stands. [`run`] ties it together, and resumes: the
//! same command again keeps what is done and makes the rest.
//!
//! A run is deterministic: the same parameters give the same DEM state hash and the same
//! recorded telemetry alone, in a local campaign or as a Slurm task, with any number of
//! threads (`state_hash` on `granlab run`'s last line, and the recording's `final` mark).

mod error;
pub mod file;
pub mod layout;
pub mod local;
pub mod manifest;
pub mod plan;
pub mod report;
pub mod run;
pub mod slurm;
pub mod status;
pub mod task;

pub use error::CampaignError;
pub use layout::Layout;
pub use manifest::{Manifest, RunResult, Status};
pub use plan::{Plan, RunSpec};
pub use run::{CampaignOptions, Engine, Outcome};
