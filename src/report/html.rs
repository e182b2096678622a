//! The report's one HTML page: the recordings read, per procedure the trial averages, the
//! figures (SVG, each linked to its PNG) and the runs, then the notes and the CSV files.
//! Self-contained apart from the figure files beside it; no scripts.

use std::fmt::Write as _;

use super::analyse::{groups, scalar_keys, RunAnalysis};
use super::figure::escape;
use super::plots::Named;
use super::table::{show, Table};
use super::tables::status;

const STYLE: &str = "body{font-family:DejaVu Sans,Verdana,sans-serif;margin:2em;max-width:1100px;color:#222}\
table{border-collapse:collapse;margin:0.5em 0 1.5em;font-size:90%}\
td,th{border:1px solid #ccc;padding:0.2em 0.5em;text-align:right}th{background:#f0f0f0}\
td.l,th.l{text-align:left}figure{margin:1em 0 2em}figcaption{font-size:90%;color:#444;max-width:720px}\
img{max-width:100%;border:1px solid #eee}.err{color:#a00}code{font-size:95%}";

/// The page for `runs` with `figures` (per procedure) and `tables`.
pub fn page(runs: &[RunAnalysis], figures: &[(String, Vec<Named>)], tables: &[Table]) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>granlab report</title>\n<style>{STYLE}</style>\n</head>\n<body>\n\
         <h1>granlab report</h1>\n<p>{} recording{} read by <code>granlab report</code> (granlab {}).</p>\n",
        runs.len(),
        if runs.len() == 1 { "" } else { "s" },
        env!("CARGO_PKG_VERSION")
    );
    h.push_str("<table>\n<tr><th class=\"l\">run</th><th class=\"l\">procedure</th><th class=\"l\">shape</th><th>eps0</th><th>seed</th><th class=\"l\">status</th></tr>\n");
    for r in runs {
        let st = status(r);
        let class = if r.errors.is_empty() { "l" } else { "l err" };
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td class=\"{class}\">{}</td></tr>",
            escape(&r.label),
            escape(&r.procedure),
            escape(&r.shape),
            r.eps0.map_or("-".into(), show),
            r.seed.map_or("-".into(), show),
            escape(&st)
        );
    }
    h.push_str("</table>\n");
    for (procedure, list) in groups(runs) {
        let _ = writeln!(h, "<h2>{}</h2>", escape(&procedure));
        h.push_str("<h3>Results, trials averaged</h3>\n<table>\n<tr><th class=\"l\">group</th><th class=\"l\">quantity</th><th>unit</th><th>n</th><th>mean</th><th>std</th><th>min</th><th>max</th><th class=\"l\">what it is</th></tr>\n");
        for (group, members) in &list {
            for (key, unit, doc) in scalar_keys(members) {
                let values: Vec<f64> = members
                    .iter()
                    .map(|r| r.scalar(key).unwrap_or(f64::NAN))
                    .collect();
                let Ok(s) = crate::analysis::summarize(&values) else {
                    continue;
                };
                let _ = writeln!(
                    h,
                    "<tr><td class=\"l\">{}</td><td class=\"l\">{key}</td><td>{unit}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>",
                    escape(group),
                    s.n,
                    show(s.mean),
                    show(s.std),
                    show(s.min),
                    show(s.max),
                    escape(doc)
                );
            }
        }
        h.push_str("</table>\n");
        if let Some((_, figs)) = figures.iter().find(|(p, _)| *p == procedure) {
            for f in figs {
                let _ = writeln!(
                    h,
                    "<figure><a href=\"{0}.png\"><img src=\"{0}.svg\" alt=\"{1}\"></a><figcaption>{1} (<a href=\"{0}.svg\">SVG</a>, <a href=\"{0}.png\">PNG</a>)</figcaption></figure>",
                    escape(&f.stem),
                    escape(&f.caption)
                );
            }
        }
        let notes: Vec<(&str, &str)> = list
            .iter()
            .flat_map(|(_, m)| m.iter())
            .flat_map(|r| r.notes.iter().map(|n| (r.label.as_str(), n.as_str())))
            .collect();
        if !notes.is_empty() {
            h.push_str("<h3>Not computed</h3>\n<ul>\n");
            for (run, n) in notes {
                let _ = writeln!(h, "<li>{}: {}</li>", escape(run), escape(n));
            }
            h.push_str("</ul>\n");
        }
    }
    h.push_str("<h2>Data</h2>\n<ul>\n");
    for t in tables {
        let _ = writeln!(
            h,
            "<li><a href=\"{0}\">{0}</a>: {1} ({2} rows)</li>",
            escape(&t.name),
            escape(&t.title),
            t.rows.len()
        );
    }
    h.push_str("</ul>\n</body>\n</html>\n");
    h
}
