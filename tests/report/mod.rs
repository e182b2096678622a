//! `granlab report`: analyses of recordings written as CSV, figures and an HTML page.
//!
//! - [`synthetic`]: constructed recordings whose answers are known (an exact quadratic
//!   stress-strain curve, vertical rods, a known force list, a known packing, lost bodies,
//!   two trials averaged), and a bad file refused with its name;
//! - [`real`]: a report from a real (small) compression run, through the command line.

mod real;
mod synthetic;

pub use crate::record::TempDir;
