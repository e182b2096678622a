//! The report's figures. Each puts side by side what the comparison is about: one colour per
//! group (shape and pre-strain), every trial drawn thin and, where a group has several, its
//! mean drawn over a band of one standard deviation.

use crate::analysis::trials::monotone_part;
use crate::analysis::{mean_curve, summarize, Histogram};
use crate::math::Real;

use super::analyse::{groups, Groups, RunAnalysis, Structure};
use super::figure::{Axis, Figure, Legend, Rose, RoseSpan, Series};
use super::table::show;

/// A figure of the report, by file stem.
pub enum Plot {
    /// An x-y figure.
    Figure(Figure),
    /// A rose diagram.
    Rose(Rose),
}

impl Plot {
    /// The SVG text.
    pub fn to_svg(&self) -> String {
        match self {
            Plot::Figure(f) => f.to_svg(),
            Plot::Rose(r) => r.to_svg(),
        }
    }

    /// The PNG bytes.
    pub fn to_png(&self) -> Result<Vec<u8>, super::figure::FigureError> {
        match self {
            Plot::Figure(f) => f.to_png(),
            Plot::Rose(r) => r.to_png(),
        }
    }
}

/// A named figure with a caption.
pub struct Named {
    /// File stem, e.g. `compression-stress_strain`.
    pub stem: String,
    /// Caption for the HTML page.
    pub caption: String,
    /// The figure.
    pub plot: Plot,
}

/// Grid points of mean curves.
const GRID: usize = 200;

/// Every figure of a report on `runs`, procedure by procedure.
pub fn figures(runs: &[RunAnalysis]) -> Vec<(String, Vec<Named>)> {
    let mut out = Vec::new();
    for (procedure, list) in groups(runs) {
        let mut figs = Vec::new();
        let named = |name: &str, caption: String, plot: Plot| Named {
            stem: format!("{procedure}-{name}"),
            caption,
            plot,
        };
        if let Some(f) = stress_strain(&list) {
            figs.push(named("stress_strain", "Stress against strain (counted from un-moulding); dashed: the quadratic fit for eps <= 0.05 of each trial.".into(), Plot::Figure(f)));
        }
        if let Some(f) = by_eps0(
            &list,
            "initial_stiffness",
            "Initial stiffness against pre-strain",
            "initial stiffness c1 [kPa]",
            1e-3,
        ) {
            figs.push(named("stiffness", "Initial stiffness (c1 of the quadratic fit) against eps0, mean and standard deviation over trials, per shape.".into(), Plot::Figure(f)));
        }
        if let Some(f) = bending(&list) {
            figs.push(named("bending", "Indenter force against indentation; markers: peak and failure (load back to zero).".into(), Plot::Figure(f)));
        }
        if let Some(f) = vibration(&list) {
            figs.push(named("vibration", "Peak measured table acceleration per drive period (solid) and the schedule's level (dashed); markers: failure.".into(), Plot::Figure(f)));
        }
        if let Some(f) = by_eps0(
            &list,
            "failure_gamma",
            "Gamma at failure against pre-strain",
            "Gamma at failure [g]",
            1.0,
        ) {
            figs.push(named("failure_gamma", "Gamma at failure against eps0, mean and standard deviation over trials, per shape.".into(), Plot::Figure(f)));
        }
        if let Some(f) = pull(&list) {
            figs.push(named(
                "pull",
                "Load on the hook's wire against crosshead extension.".into(),
                Plot::Figure(f),
            ));
        }
        for instant in instants(&list) {
            let tag = instant.replace([' ', '(', ')'], "_").replace("__", "_");
            let tag = tag.trim_matches('_');
            let pick =
                |f: &dyn Fn(&Structure) -> Option<&Histogram>| hist_groups(&list, &instant, f);
            if let Some(f) = hist_figure(
                &format!("P(theta), {instant}"),
                "|cos theta| of the backbone to the vertical [1]",
                "P(|cos theta|) [1]",
                pick(&|s| s.p_theta.as_ref()),
                Some(1.0),
            ) {
                figs.push(named(&format!("p_theta-{tag}"), format!("Distribution of the backbone's polar angle to gravity, {instant}, as a density over |cos theta| (isotropic: flat at 1, dotted)."), Plot::Figure(f)));
            }
            if let Some(f) = hist_figure(
                &format!("P(Omega), {instant}"),
                "|cos| of the particle plane's normal to the vertical [1]",
                "P(|cos Omega|) [1]",
                pick(&|s| s.p_omega.as_ref()),
                Some(1.0),
            ) {
                figs.push(named(
                    &format!("p_omega-{tag}"),
                    format!(
                        "Distribution of the particle plane's normal (planar shapes), {instant}."
                    ),
                    Plot::Figure(f),
                ));
            }
            if let Some(f) = hist_figure(
                &format!("Contact-force directions, {instant}"),
                "|cos| of the contact normal to the vertical [1]",
                "density [1]",
                pick(&|s| s.directions.as_ref().map(|d| &d.force_weighted)),
                Some(1.0),
            ) {
                figs.push(named(&format!("contact_directions-{tag}"), format!("Directions of the contact forces, weighted by the normal force, {instant} (isotropic: 1, dotted). contact_directions.csv also holds the count-weighted density."), Plot::Figure(f)));
            }
            if let Some(r) = rose(&list, &instant) {
                figs.push(named(&format!("rose-{tag}"), format!("Rose of contact-force directions in a vertical plane (vertical = up), {instant}: radius = force-weighted density per solid angle, first group."), Plot::Rose(r)));
            }
            if let Some(f) = p_f(&list, &instant) {
                figs.push(named(&format!("p_f-{tag}"), format!("Distribution of normal forces f = F_n / mean(F_n) between particles, {instant}; the notes give the weak fraction (f < 1)."), Plot::Figure(f)));
            }
            if let Some(f) = locations(&list, &instant) {
                figs.push(named(&format!("contact_locations-{tag}"), format!("Where on the particle contacts occur, {instant}: fraction of contacts per sphere against the position along the particle (0 and 1: the arm tips)."), Plot::Figure(f)));
            }
        }
        if !figs.is_empty() {
            out.push((procedure, figs));
        }
    }
    out
}

fn instants(list: &Groups<'_>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for (_, runs) in list {
        for r in runs {
            for s in &r.structures {
                if !out.contains(&s.instant) {
                    out.push(s.instant.clone());
                }
            }
        }
    }
    out
}

/// Thin trial curves per group, and for groups of several trials their mean and band.
fn curves(
    fig: &mut Figure,
    list: &Groups<'_>,
    data: impl Fn(&RunAnalysis) -> Option<(Vec<Real>, Vec<Real>)>,
) -> bool {
    let mut any = false;
    for (color, (group, runs)) in list.iter().enumerate() {
        let mut all = Vec::new();
        for (k, r) in runs.iter().enumerate() {
            let Some((x, y)) = data(r) else { continue };
            let label = if k == 0 { group.clone() } else { String::new() };
            fig.push(Series::line(label, x.clone(), y.clone()).color(color));
            all.push(monotone_part(&x, &y));
            any = true;
        }
        if all.len() > 1 {
            if let Ok(m) = mean_curve(&all, GRID) {
                let low: Vec<Real> = m.mean.iter().zip(&m.std).map(|(a, s)| a - s).collect();
                let high: Vec<Real> = m.mean.iter().zip(&m.std).map(|(a, s)| a + s).collect();
                fig.push(Series::band("", m.x.clone(), low, high).color(color));
                fig.push(
                    Series::line(format!("{group}: mean of {}", m.n), m.x, m.mean).color(color),
                );
            }
        }
    }
    any
}

fn stress_strain(list: &Groups<'_>) -> Option<Figure> {
    let mut fig = Figure::new(
        "Uniaxial compression",
        Axis::new("strain [1]"),
        Axis::new("stress [kPa]"),
    );
    fig.legend = Legend::TopLeft;
    let any = curves(&mut fig, list, |r| {
        let c = r.compression.as_ref()?;
        Some((
            c.strain.clone(),
            c.stress.iter().map(|s| s * 1e-3).collect(),
        ))
    });
    for (color, (group, runs)) in list.iter().enumerate() {
        for r in runs {
            let Some(c) = &r.compression else { continue };
            let top = c.fit.stats.x_max;
            let x: Vec<Real> = (0..=50).map(|k| top * k as Real / 50.0).collect();
            let y: Vec<Real> = x.iter().map(|&e| c.fit.eval(e) * 1e-3).collect();
            fig.push(Series::line("", x, y).color(color).dashed());
            fig.note(format!(
                "{} ({group}): c1 = {} kPa, c2 = {} kPa, r^2 = {}",
                r.label,
                show(c.initial_stiffness() * 1e-3),
                show(c.stiffening() * 1e-3),
                show(c.fit.stats.r_squared)
            ));
        }
    }
    any.then_some(fig)
}

/// A scalar against eps0, one series per shape, mean and standard deviation over trials.
fn by_eps0(list: &Groups<'_>, key: &str, title: &str, y: &str, scale: Real) -> Option<Figure> {
    // Per shape: (eps0, mean, std) points.
    type Points = Vec<(Real, Real, Real)>;
    let mut shapes: Vec<(String, Points)> = Vec::new();
    for (_, runs) in list {
        let Some(eps0) = runs[0].eps0 else { continue };
        let values: Vec<Real> = runs.iter().filter_map(|r| r.scalar(key)).collect();
        let Ok(s) = summarize(&values) else { continue };
        let std = if s.std.is_finite() { s.std } else { 0.0 };
        let shape = runs[0].shape.clone();
        let point = (eps0, s.mean * scale, std * scale);
        match shapes.iter_mut().find(|(n, _)| *n == shape) {
            Some((_, pts)) => pts.push(point),
            None => shapes.push((shape, vec![point])),
        }
    }
    if shapes.is_empty() {
        return None;
    }
    let mut fig = Figure::new(title, Axis::new("pre-strain eps0 [1]"), Axis::new(y));
    for (color, (shape, mut pts)) in shapes.into_iter().enumerate() {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let x: Vec<Real> = pts.iter().map(|p| p.0).collect();
        let m: Vec<Real> = pts.iter().map(|p| p.1).collect();
        let lo: Vec<Real> = pts.iter().map(|p| p.1 - p.2).collect();
        let hi: Vec<Real> = pts.iter().map(|p| p.1 + p.2).collect();
        fig.push(Series::error_bars(shape, x.clone(), m.clone(), lo, hi).color(color));
        if x.len() > 1 {
            fig.push(Series::line("", x, m).color(color));
        }
    }
    Some(fig)
}

fn bending(list: &Groups<'_>) -> Option<Figure> {
    let mut fig = Figure::new(
        "Three-point bending",
        Axis::new("indentation [mm]"),
        Axis::new("force [N]"),
    );
    let any = curves(&mut fig, list, |r| {
        let b = r.bending.as_ref()?;
        Some((
            b.indentation.iter().map(|d| d * 1e3).collect(),
            b.force.clone(),
        ))
    });
    for (color, (_, runs)) in list.iter().enumerate() {
        for r in runs {
            let Some(b) = &r.bending else { continue };
            let (mut x, mut y, mut l) = (
                vec![b.peak_indentation * 1e3],
                vec![b.peak_force],
                vec!["peak".to_string()],
            );
            if let Some(f) = &b.failure {
                x.push(f.indentation * 1e3);
                y.push(f.force);
                l.push("failure".into());
            }
            fig.push(Series::markers("", x, y, l).color(color));
            fig.note(format!(
                "{}: peak {} N at {} mm; {}",
                r.label,
                show(b.peak_force),
                show(b.peak_indentation * 1e3),
                match &b.failure {
                    Some(f) => format!("failure at {} mm", show(f.indentation * 1e3)),
                    None => "no failure before the end of the test".into(),
                }
            ));
        }
    }
    any.then_some(fig)
}

fn vibration(list: &Groups<'_>) -> Option<Figure> {
    let mut fig = Figure::new(
        "Vibration at a rising level",
        Axis::new("time [s]"),
        Axis::new("acceleration [g]"),
    );
    fig.legend = Legend::TopLeft;
    let mut any = false;
    for (color, (group, runs)) in list.iter().enumerate() {
        for (k, r) in runs.iter().enumerate() {
            let Some(v) = &r.vibration else { continue };
            any = true;
            let label = if k == 0 { group.clone() } else { String::new() };
            let (t, a): (Vec<Real>, Vec<Real>) = v.envelope.iter().copied().unzip();
            fig.push(Series::line(label, t, a).color(color));
            // The level as steps: each value held until the next change.
            let mut lx = Vec::new();
            let mut ly = Vec::new();
            for (i, &(t, l)) in v.levels.iter().enumerate() {
                let next = v
                    .levels
                    .get(i + 1)
                    .map_or_else(|| v.envelope.last().map_or(t, |e| e.0), |n| n.0);
                lx.extend([t, next]);
                ly.extend([l, l]);
            }
            fig.push(Series::line("", lx, ly).color(color).dashed());
            match (v.failure_time, v.failure_g) {
                (Some(t), Some(g)) => {
                    fig.push(
                        Series::markers(
                            "",
                            vec![t],
                            vec![g],
                            vec![format!("failure, {} g", show(g))],
                        )
                        .color(color),
                    );
                    fig.note(format!(
                        "{}: failure at Gamma = {} g, t = {} s",
                        r.label,
                        show(g),
                        show(t)
                    ));
                }
                _ if v.survived => {
                    fig.note(format!(
                        "{}: no failure up to the schedule's maximum",
                        r.label
                    ));
                }
                _ => {
                    fig.note(format!("{}: the test did not end", r.label));
                }
            }
        }
    }
    any.then_some(fig)
}

fn pull(list: &Groups<'_>) -> Option<Figure> {
    let mut fig = Figure::new(
        "Pull test",
        Axis::new("extension [mm]"),
        Axis::new("load [N]"),
    );
    let any = curves(&mut fig, list, |r| {
        let p = r.pull.as_ref()?;
        (!p.curve.is_empty()).then(|| p.curve.iter().map(|(e, l)| (e * 1e3, *l)).unzip())
    });
    for (_, runs) in list {
        for r in runs {
            if let Some(p) = &r.pull {
                fig.note(format!(
                    "{}: {} bodies lifted above the bed, largest cluster with the hook {}",
                    r.label,
                    p.lifted.map_or("-".into(), |n| n.to_string()),
                    p.cluster.map_or("-".into(), |n| n.to_string())
                ));
            }
        }
    }
    any.then_some(fig)
}

/// Per group, the histograms `pick` gives for `instant` (one per trial that has it).
fn hist_groups<'a>(
    list: &Groups<'a>,
    instant: &str,
    pick: &dyn Fn(&'a Structure) -> Option<&'a Histogram>,
) -> Vec<(String, Vec<&'a Histogram>)> {
    list.iter()
        .map(|(g, runs)| {
            let hs = runs
                .iter()
                .filter_map(|r| r.structures.iter().find(|s| s.instant == instant))
                .filter_map(pick)
                .collect();
            (g.clone(), hs)
        })
        .collect()
}

/// The mean density of histograms with the same edges, and its spread.
fn mean_density(hs: &[&Histogram]) -> Option<(Vec<Real>, Vec<Real>, Vec<Real>)> {
    let first = hs.first()?;
    let same: Vec<&&Histogram> = hs.iter().filter(|h| h.edges == first.edges).collect();
    let n = first.counts.len();
    let mut mean = vec![0.0; n];
    let mut std = vec![0.0; n];
    let ds: Vec<Vec<Real>> = same.iter().map(|h| h.density()).collect();
    for k in 0..n {
        let v: Vec<Real> = ds.iter().map(|d| d[k]).collect();
        if let Ok(s) = summarize(&v) {
            mean[k] = s.mean;
            std[k] = if s.std.is_finite() { s.std } else { 0.0 };
        }
    }
    Some((first.edges.clone(), mean, std))
}

fn hist_figure(
    title: &str,
    x: &str,
    y: &str,
    groups: Vec<(String, Vec<&Histogram>)>,
    reference: Option<Real>,
) -> Option<Figure> {
    let mut fig = Figure::new(title, Axis::new(x), Axis::new(y));
    let mut any = false;
    for (color, (group, hs)) in groups.iter().enumerate() {
        let Some((edges, mean, std)) = mean_density(hs) else {
            continue;
        };
        any = true;
        if hs.len() > 1 {
            let centres: Vec<Real> = edges.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
            let lo = mean.iter().zip(&std).map(|(m, s)| m - s).collect();
            let hi = mean.iter().zip(&std).map(|(m, s)| m + s).collect();
            fig.push(Series::error_bars("", centres, mean.clone(), lo, hi).color(color));
        }
        let label = if hs.len() > 1 {
            format!("{group} (mean of {})", hs.len())
        } else {
            group.clone()
        };
        fig.push(Series::steps(label, edges, mean).color(color));
    }
    if let (true, Some(level)) = (any, reference) {
        let (lo, hi) = groups
            .iter()
            .flat_map(|(_, hs)| hs.iter())
            .map(|h| (h.lo(), h.hi()))
            .next()
            .unwrap_or((0.0, 1.0));
        fig.push(
            Series::line("isotropic", vec![lo, hi], vec![level, level])
                .color(6)
                .dashed(),
        );
    }
    any.then_some(fig)
}

fn p_f(list: &Groups<'_>, instant: &str) -> Option<Figure> {
    let groups = hist_groups(list, instant, &|s| s.forces.as_ref().map(|f| &f.histogram));
    let mut fig = hist_figure(
        &format!("P(f), {instant}"),
        "f = F_n / mean(F_n) [1]",
        "P(f) [1]",
        groups,
        None,
    )?;
    fig.y = Axis::new("P(f) [1]").log_scale();
    for (_, runs) in list {
        for r in runs {
            let Some(f) = r
                .structures
                .iter()
                .find(|s| s.instant == instant)
                .and_then(|s| s.forces.as_ref())
            else {
                continue;
            };
            fig.note(format!(
                "{}: {} contacts, mean F_n = {} N, weak fraction (f < 1) = {}, carrying {} of the force",
                r.label,
                f.n,
                show(f.mean_force),
                show(f.weak_fraction),
                show(f.weak_force_share)
            ));
        }
    }
    Some(fig)
}

fn locations(list: &Groups<'_>, instant: &str) -> Option<Figure> {
    let mut fig = Figure::new(
        format!("Contact locations, {instant}"),
        Axis::new("position along the particle s [1] (0, 1: arm tips)"),
        Axis::new("fraction of contacts per sphere [1]"),
    );
    let mut any = false;
    for (color, (group, runs)) in list.iter().enumerate() {
        for (k, r) in runs.iter().enumerate() {
            let Some(s) = r.structures.iter().find(|s| s.instant == instant) else {
                continue;
            };
            for l in &s.locations {
                let Some(arc) = &l.arc else { continue };
                let label = if k == 0 {
                    format!("{group} ({})", l.shape)
                } else {
                    String::new()
                };
                let (x, y): (Vec<Real>, Vec<Real>) = arc.iter().copied().unzip();
                fig.push(Series::line_points(label, x, y).color(color));
                any = true;
            }
        }
    }
    any.then_some(fig)
}

/// Rose of the first group's force-weighted contact directions (the first trial).
fn rose(list: &Groups<'_>, instant: &str) -> Option<Rose> {
    let (group, runs) = list.first()?;
    let s = runs
        .iter()
        .find_map(|r| r.structures.iter().find(|s| s.instant == instant))?;
    let d = s.directions.as_ref()?;
    let h = &d.force_weighted;
    let density = h.density();
    // Wedge k of 18 over [0, pi] (angle phi from the horizontal): its direction makes
    // |cos| = sin(phi) with the vertical, so its radius is the density at that |cos|.
    let bins: Vec<Real> = (0..18)
        .map(|k| {
            let phi = (k as Real + 0.5) * std::f64::consts::PI / 18.0;
            h.bin_of(phi.sin()).map_or(0.0, |b| density[b])
        })
        .collect();
    let mut r = Rose::new(
        format!("Contact-force directions, {instant}: {group}"),
        bins,
        RoseSpan::Half,
    )
    .label("force-weighted density per solid angle [1] (isotropic: 1)");
    r.notes.push(format!(
        "fabric anisotropy {} (count), {} (force-weighted)",
        show(d.fabric.anisotropy),
        d.force_fabric
            .as_ref()
            .map_or("-".into(), |t| show(t.anisotropy))
    ));
    Some(r)
}
