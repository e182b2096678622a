//! A table written as CSV (RFC 4180: comma-separated, CRLF-free, fields quoted when they hold
//! a comma, a quote or a line break) and shown as HTML.

use std::fmt::Write as _;

use crate::math::Real;

/// A table: a header and rows of text fields.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// The file's name, e.g. `runs.csv`.
    pub name: String,
    /// What the table holds (shown in the HTML page).
    pub title: String,
    /// Column names, with units in brackets, e.g. `stress [Pa]`.
    pub header: Vec<String>,
    /// The rows; each as long as the header.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// An empty table with `header`.
    pub fn new(name: &str, title: &str, header: &[&str]) -> Table {
        Table {
            name: name.to_string(),
            title: title.to_string(),
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Adds a row.
    pub fn push(&mut self, row: Vec<String>) {
        self.rows.push(row);
    }

    /// The table as CSV text.
    pub fn to_csv(&self) -> String {
        let mut out = String::new();
        for row in std::iter::once(&self.header).chain(&self.rows) {
            let fields: Vec<String> = row.iter().map(|f| quote(f)).collect();
            out.push_str(&fields.join(","));
            out.push('\n');
        }
        out
    }
}

fn quote(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

/// A number as a CSV field: the shortest text that reads back to the same value, empty for
/// NaN (a missing value).
pub fn num(v: Real) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

/// A number for people: four significant digits (scientific notation when very large or
/// small), `-` for NaN.
pub fn show(v: Real) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "-".into()
        } else {
            format!("{v}")
        };
    }
    let a = v.abs();
    let mut s = String::new();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        let _ = write!(s, "{v:.3e}");
    } else {
        let digits = if a == 0.0 {
            0
        } else {
            (3 - a.log10().floor() as i32).clamp(0, 7) as usize
        };
        let _ = write!(s, "{v:.digits$}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_with_commas_or_quotes_are_quoted() {
        let mut t = Table::new("a.csv", "A", &["run", "value [Pa]"]);
        t.push(vec!["a,b".into(), num(1.5)]);
        t.push(vec!["say \"hi\"".into(), num(f64::NAN)]);
        assert_eq!(
            t.to_csv(),
            "run,value [Pa]\n\"a,b\",1.5\n\"say \"\"hi\"\"\",\n"
        );
    }

    #[test]
    fn numbers_read_back_exactly_and_show_four_digits() {
        let v = 0.1 + 0.2;
        assert_eq!(num(v).parse::<f64>().unwrap(), v);
        assert_eq!(show(1234.5678), "1235");
        assert_eq!(show(0.012346), "0.01235");
        assert_eq!(show(2.0e-5), "2.000e-5");
        assert_eq!(show(0.0), "0");
        assert_eq!(show(f64::NAN), "-");
    }
}
