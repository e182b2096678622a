//! Tests of whole figures: the SVG parses, is deterministic and free of NaN on awkward
//! data, and the PNG has the requested size and ink where the data are.

use super::png;
use super::*;
use resvg::usvg;

fn parse(svg: &str) -> usvg::Tree {
    match usvg::Tree::from_str(svg, &png::options()) {
        Ok(t) => t,
        Err(e) => panic!("SVG does not parse: {e}\n{svg}"),
    }
}

/// Width and height from a PNG's IHDR chunk (big-endian u32 at bytes 16 and 20).
fn png_size(png: &[u8]) -> (u32, u32) {
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&png[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([png[i], png[i + 1], png[i + 2], png[i + 3]]);
    (be(16), be(20))
}

fn unit_figure() -> Figure {
    Figure::new(
        "unit",
        Axis::new("x [-]").range(0.0, 1.0),
        Axis::new("y [-]").range(0.0, 1.0),
    )
}

fn every_style(x: Vec<f64>, y: Vec<f64>) -> Vec<Series> {
    let labels: Vec<String> = (0..x.len()).map(|i| format!("p{i} <&>")).collect();
    let lo: Vec<f64> = y.iter().map(|v| v - 1.0).collect();
    let hi: Vec<f64> = y.iter().map(|v| v + 1.0).collect();
    vec![
        Series::line("line", x.clone(), y.clone()),
        Series::points("points", x.clone(), y.clone()),
        Series::line_points("lp", x.clone(), y.clone()).dashed(),
        Series::steps("steps", x.clone(), y.clone()),
        Series::bars("bars", x.clone(), y.clone()),
        Series::band("band", x.clone(), lo.clone(), hi.clone()),
        Series::error_bars("err", x.clone(), y.clone(), lo, hi),
        Series::markers("m", x, y, labels),
    ]
}

#[test]
fn empty_figure_renders() {
    let fig = Figure::new("", Axis::new(""), Axis::new(""));
    parse(&fig.to_svg());
    assert_eq!(png_size(&fig.to_png().unwrap()), (720, 480));
}

#[test]
fn axis_range_min_lands_on_the_plot_edges() {
    let fig = unit_figure();
    let l = fig.layout();
    assert_eq!(l.xs.map(0.0), Some(l.left));
    assert_eq!(l.xs.map(1.0), Some(l.right));
    assert_eq!(l.ys.map(0.0), Some(l.bottom));
    assert_eq!(l.ys.map(1.0), Some(l.top));
    assert!(l.left > 20.0 && l.right < 720.0 && l.top > 0.0 && l.bottom < 480.0);
}

#[test]
fn awkward_data_never_panics_and_stays_valid() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let cases: Vec<(Vec<f64>, Vec<f64>)> = vec![
        (vec![], vec![]),
        (vec![1.0], vec![2.0]),
        (vec![3.0, 3.0, 3.0], vec![7.0, 7.0, 7.0]),
        (vec![0.0, 1.0, 2.0, 3.0, 4.0], vec![1.0, nan, 3.0]),
        (vec![nan, inf, -inf], vec![nan, nan, nan]),
        (vec![-1.0, 0.0, 1.0, 10.0], vec![-5.0, 0.0, 5.0]),
        (vec![0.0, 1e-300, 1e300], vec![f64::MAX, -f64::MAX, 1.0]),
    ];
    for log in [false, true] {
        for (x, y) in &cases {
            let (mut ax, mut ay) = (Axis::new("x"), Axis::new("y"));
            if log {
                ax = ax.log_scale();
                ay = ay.log_scale();
            }
            let mut fig = Figure::new("awkward", ax, ay);
            fig.series = every_style(x.clone(), y.clone());
            fig.note("note");
            let svg = fig.to_svg();
            assert!(!svg.contains("NaN"), "{svg}");
            assert!(!svg.contains("inf"), "{svg}");
            parse(&svg);
        }
    }
}

#[test]
fn nan_breaks_a_line_into_segments() {
    let mut fig = unit_figure();
    fig.push(Series::line(
        "",
        vec![0.1, 0.2, 0.3, 0.4, 0.5],
        vec![0.1, 0.2, f64::NAN, 0.4, 0.5],
    ));
    let svg = fig.to_svg();
    let path = svg
        .lines()
        .find(|l| l.starts_with("<path"))
        .expect("a path");
    assert_eq!(path.matches('M').count(), 2, "{path}");
    assert!(!svg.contains("NaN"));
}

#[test]
fn text_is_escaped() {
    let mut fig = Figure::new("a < b & \"c\"", Axis::new("σ' [Pa]"), Axis::new("<y>"));
    fig.push(Series::line("fit & data", vec![0.0, 1.0], vec![0.0, 1.0]));
    fig.note("R² > 0.99\u{7}");
    let svg = fig.to_svg();
    assert!(svg.contains("a &lt; b &amp; &quot;c&quot;"));
    assert!(svg.contains("σ&apos; [Pa]"));
    assert!(svg.contains("fit &amp; data"));
    assert!(!svg.contains('\u{7}'));
    parse(&svg);
}

#[test]
fn output_is_deterministic() {
    let make = || {
        let mut fig = unit_figure();
        fig.series = every_style(vec![0.1, 0.5, 0.9], vec![0.2, 0.8, 0.4]);
        fig
    };
    assert_eq!(make().to_svg(), make().to_svg());
    assert_eq!(make().to_png().unwrap(), make().to_png().unwrap());
}

#[test]
fn legend_lists_labelled_series_only() {
    let mut fig = unit_figure();
    fig.push(Series::line("shown", vec![0.0, 1.0], vec![0.0, 1.0]))
        .push(Series::line("", vec![0.0, 1.0], vec![1.0, 0.0]));
    let svg = fig.to_svg();
    assert_eq!(svg.matches(">shown</text>").count(), 1);
    fig.legend = Legend::Hidden;
    assert!(!fig.to_svg().contains(">shown</text>"));
}

#[test]
fn auto_legend_avoids_the_data() {
    // A curve rising to the upper right: the legend goes to the upper left.
    let mut fig = unit_figure();
    fig.push(Series::line(
        "rising",
        vec![0.0, 0.5, 1.0],
        vec![0.0, 0.9, 1.0],
    ));
    let x_of_box = |svg: &str| -> f64 {
        let line = svg
            .lines()
            .find(|l| l.contains("fill-opacity=\"0.85\""))
            .expect("legend box");
        let x = line
            .split("x=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        x.parse().unwrap()
    };
    let left = fig.layout().left;
    assert!(x_of_box(&fig.to_svg()) < left + 20.0);
    fig.legend = Legend::TopRight;
    assert!(x_of_box(&fig.to_svg()) > left + 200.0);
}

#[test]
fn log_axis_has_decade_labels() {
    let mut fig = Figure::new(
        "",
        Axis::new("t [s]").log_scale(),
        Axis::new("E [J]").log_scale(),
    );
    fig.push(Series::line(
        "",
        vec![1e-4, 1e-1, 10.0, 1e3],
        vec![1.0, 0.0, -1.0, 1e6],
    ));
    let svg = fig.to_svg();
    for label in [">0.001<", ">0.01<", ">1e-4<", ">1<", ">1000<", ">1e6<"] {
        assert!(svg.contains(label), "{label} missing");
    }
    parse(&svg);
}

#[test]
fn png_has_the_requested_size() {
    let mut fig = unit_figure();
    fig.width = 400;
    fig.height = 300;
    assert_eq!(png_size(&fig.to_png().unwrap()), (400, 300));
    assert_eq!(png_size(&fig.to_png_scaled(2.0).unwrap()), (800, 600));
    fig.width = 0;
    assert_eq!(png_size(&fig.to_png().unwrap()).0, SIZE_LIMITS.0);
}

#[test]
fn ink_lands_where_the_data_are() {
    let mut fig = unit_figure();
    fig.push(Series::line("", vec![0.0, 1.0], vec![0.5, 0.5]))
        .push(Series::bars("", vec![0.6, 0.8], vec![0.3]).color(1));
    let layout = fig.layout();
    let pix = png::render(&fig.to_svg(), 1.0).unwrap();
    let rgb = |x: f64, y: f64| {
        let p = pix.pixel(x.round() as u32, y.round() as u32).unwrap();
        let c = p.demultiply();
        (c.red(), c.green(), c.blue())
    };
    let white = (255, 255, 255);
    let (px, py) = (layout.xs.map(0.3).unwrap(), layout.ys.map(0.5).unwrap());
    // The line (palette blue, #0072B2) crosses the middle of the plot ...
    let (r, _, b) = rgb(px, py);
    assert!(r < 100 && b > 120, "line pixel is {:?}", rgb(px, py));
    // ... and not the space above it (0.7 is no grid line: ticks are at 0.2 steps).
    assert_eq!(rgb(px, layout.ys.map(0.7).unwrap()), white);
    // The bar (vermillion, #D55E00) fills its bin.
    let (r, _, b) = rgb(layout.xs.map(0.7).unwrap(), layout.ys.map(0.15).unwrap());
    assert!(r > 200 && b < 180, "bar pixel is {r}, {b}");
    // Outside the plot area, nothing but the white background and text.
    assert_eq!(rgb(2.0, 2.0), white);
}
