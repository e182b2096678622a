//! `granlab report`: analyses of recordings written as CSV, figures and an HTML page.
//!
//! - [`synthetic`]: constructed recordings whose answers are known (an exact quadratic
//!   stress-strain curve, vertical rods, a known force list, a known packing, lost bodies,
//!   two trials averaged), and a bad file refused with its name;
//! - [`results`]: constructed bending, vibration and pull recordings: peak, slope and
//!   failure; failure Gamma and the level in effect; the cluster on the hook;
//! - [`real`]: a report from a real (small) compression run, through the command line.

mod real;
mod results;
mod synthetic;

pub use crate::record::TempDir;
