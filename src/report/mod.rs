//! Reports of a run or a recording: what `granlab report` turns into files.
//!
//! [`figure`] draws plots (SVG written by hand, PNG rendered from that SVG with an
//! embedded font), so a report looks the same on every machine.

pub mod figure;
