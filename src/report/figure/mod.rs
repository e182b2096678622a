//! Figures for reports: a small plotting library that writes SVG itself and renders PNG
//! from that same SVG with resvg and an embedded font.
//!
//! A [`Figure`] is an x-y plot of [`Series`] (lines, points, histograms, bands, error
//! bars, labelled markers) on linear or log [`Axis`]es, with ticks at 1, 2, 5 x 10^k, a
//! grid, a [`Legend`] and notes; a [`Rose`] is a polar histogram of directions (contact
//! normals, force directions). Colours come from the colour-blind-safe Okabe-Ito
//! [`PALETTE`].
//!
//! Any data can be drawn: NaN and infinite values are skipped (and break lines),
//! non-positive values are skipped on log axes, mismatched lengths use the common part,
//! empty and constant data get a sensible range. Output is deterministic: the same
//! figure gives the same SVG bytes and the same PNG pixels, whatever fonts the machine
//! has. Only the PNG methods ([`Figure::to_png`] and its kin) return a `Result`.
//!
//! ```
//! use granlab::report::figure::{Axis, Figure, Series};
//!
//! let strain = vec![0.0, 0.01, 0.02, 0.03];
//! let mut fig = Figure::new("Stress-strain", Axis::new("strain [-]"), Axis::new("stress [Pa]"));
//! fig.push(Series::band("±σ", strain.clone(), vec![0.0, 3e4, 4e4, 4e4], vec![0.0, 5e4, 6e4, 5e4]).color(0))
//!     .push(Series::line("mean", strain, vec![0.0, 4e4, 5e4, 4.5e4]).color(0));
//! let svg = fig.to_svg();
//! assert!(svg.contains("stress [Pa]"));
//! ```

mod axis;
mod draw;
#[allow(clippy::module_inception)]
mod figure;
mod legend;
mod palette;
mod png;
mod rose;
mod series;
mod svg;
mod ticks;

#[cfg(test)]
mod tests;

pub use axis::Axis;
pub use figure::{Figure, SIZE_LIMITS};
pub use legend::Legend;
pub use palette::PALETTE;
pub use png::FigureError;
pub use rose::{Rose, RoseSpan};
pub use series::{Series, Style};
pub use svg::escape;
pub use ticks::{format_tick, linear_step, linear_ticks, log_ticks, nice_step};
