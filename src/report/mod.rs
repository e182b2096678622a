//! Reports of recorded runs: what `granlab report` turns into files.
//!
//! - [`load`]: a recording read into telemetry columns, marks and DEM snapshots;
//! - [`analyse`]: one run's analyses (from [`crate::analysis`]) at the instants its
//!   procedure marked, and the grouping of runs into trials (shape, pre-strain);
//! - [`results`]: the tests' own results (stress-strain fit, bending peak and failure,
//!   failure Gamma, the pulled cluster);
//! - [`table`], [`tables`]: every quantity as CSV;
//! - [`figure`]: plots (SVG written by hand, PNG rendered from that SVG with an embedded
//!   font), so a report looks the same on every machine; [`plots`]: the report's figures;
//! - [`html`]: the one page that shows them all;
//! - [`write`]: the whole report into a folder.

pub mod analyse;
pub mod figure;
pub mod html;
pub mod load;
pub mod plots;
pub mod results;
pub mod table;
pub mod tables;
pub mod write;

pub use analyse::{analyse, RunAnalysis};
pub use load::{load, LoadError, Run};
pub use write::{write_report, ReportError, ReportSummary};
