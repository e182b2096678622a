//! The validator's answer: one [`Check`] per row, and the [`Report`] that holds them.

use std::fmt;
use std::path::PathBuf;

use serde::Serialize;

/// The verdict of one check.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// The recording meets the protocol here.
    Pass,
    /// It does not; the check's `reason` says where and why.
    Fail,
    /// Not applicable: the recording has no such instrument, topic or mark.
    Skip,
    /// Reported, neither passed nor failed (a time-compressed protocol).
    Info,
}

impl Status {
    /// The word in the table: `PASS`, `FAIL`, `SKIP`, `INFO`.
    pub fn word(self) -> &'static str {
        match self {
            Status::Pass => "PASS",
            Status::Fail => "FAIL",
            Status::Skip => "SKIP",
            Status::Info => "INFO",
        }
    }
}

/// One row of the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// What is checked, e.g. `jitter`, `schedule timing`, `end of test`.
    pub name: String,
    /// Where: a topic (`/instron/telemetry`) or a mark (`/procedure/mark prestrain`).
    pub subject: String,
    /// The verdict.
    pub status: Status,
    /// What the recording shows, e.g. `max 9.8 us, rms 5.1 us over 3999 intervals`.
    pub measured: String,
    /// What the protocol asks, with its tolerance, e.g. `|dev| < dt = 10 us`.
    pub expected: String,
    /// Why it failed or was skipped, or a note (empty when there is nothing to add).
    pub reason: String,
}

impl Check {
    /// A row with empty texts.
    pub(crate) fn new(name: &str, subject: &str, status: Status) -> Check {
        Check {
            name: name.to_string(),
            subject: subject.to_string(),
            status,
            measured: String::new(),
            expected: String::new(),
            reason: String::new(),
        }
    }

    /// A [`Status::Skip`] row saying why.
    pub(crate) fn skip(name: &str, subject: &str, why: impl Into<String>) -> Check {
        Check {
            reason: why.into(),
            ..Check::new(name, subject, Status::Skip)
        }
    }

    /// Sets what was measured.
    pub(crate) fn measured(mut self, text: impl Into<String>) -> Check {
        self.measured = text.into();
        self
    }

    /// Sets what was expected.
    pub(crate) fn expected(mut self, text: impl Into<String>) -> Check {
        self.expected = text.into();
        self
    }

    /// Sets the reason or note.
    pub(crate) fn reason(mut self, text: impl Into<String>) -> Check {
        self.reason = text.into();
        self
    }

    /// Pass, or fail with `why` when `why` is `Some`.
    pub(crate) fn verdict(mut self, why: Option<String>) -> Check {
        match why {
            Some(why) => {
                self.status = Status::Fail;
                self.reason = why;
            }
            None => self.status = Status::Pass,
        }
        self
    }
}

/// What [`validate_recording`](super::validate_recording) found: the checks in the order
/// they ran (per telemetry topic, then replies, the shaker's schedule and frequency, the
/// procedure's pre-strain and end of test, the time scale).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// The recording.
    pub file: PathBuf,
    /// The rows.
    pub checks: Vec<Check>,
}

impl Report {
    /// Whether no check failed (skipped and info rows do not count against it).
    pub fn passed(&self) -> bool {
        self.failures().next().is_none()
    }

    /// The failed rows.
    pub fn failures(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| c.status == Status::Fail)
    }

    /// The rows called `name`.
    pub fn named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Check> {
        self.checks.iter().filter(move |c| c.name == name)
    }

    /// How many rows have `status`.
    pub fn count(&self, status: Status) -> usize {
        self.checks.iter().filter(|c| c.status == status).count()
    }

    /// The closing line: `23 checks: 20 passed, 1 failed, 1 skipped, 1 info`.
    pub fn summary(&self) -> String {
        format!(
            "{} checks: {} passed, {} failed, {} skipped, {} info",
            self.checks.len(),
            self.count(Status::Pass),
            self.count(Status::Fail),
            self.count(Status::Skip),
            self.count(Status::Info)
        )
    }
}

/// The table: one aligned row per check (status, check, subject, measured, expected, note),
/// a header line, then the summary.
impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let head = ["status", "check", "subject", "measured", "expected", "note"];
        let rows: Vec<[&str; 6]> = self
            .checks
            .iter()
            .map(|c| {
                [
                    c.status.word(),
                    c.name.as_str(),
                    c.subject.as_str(),
                    c.measured.as_str(),
                    c.expected.as_str(),
                    c.reason.as_str(),
                ]
            })
            .collect();
        let mut width = head.map(|h| h.chars().count());
        for row in &rows {
            for (w, cell) in width.iter_mut().zip(row) {
                *w = (*w).max(cell.chars().count());
            }
        }
        let line = |f: &mut fmt::Formatter<'_>, cells: &[&str; 6]| -> fmt::Result {
            let mut text = String::new();
            for (k, (cell, w)) in cells.iter().zip(width).enumerate() {
                if k + 1 == cells.len() {
                    text.push_str(cell);
                } else {
                    text.push_str(&format!("{cell:<w$}  "));
                }
            }
            writeln!(f, "{}", text.trim_end())
        };
        line(f, &head)?;
        for row in &rows {
            line(f, row)?;
        }
        write!(f, "{}: {}", self.file.display(), self.summary())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_aligns_its_columns_and_ends_with_the_summary() {
        let report = Report {
            file: "run.mcap".into(),
            checks: vec![
                Check::new("rate", "/instron/telemetry", Status::Pass)
                    .measured("100 Hz")
                    .expected("100 Hz"),
                Check::new("missed samples", "/shaker/telemetry", Status::Pass)
                    .verdict(Some("seq 4 -> 6 at t = 0.003 s".into())),
                Check::skip("pre-strain", "/procedure/mark", "no prestrain mark"),
            ],
        };
        let text = report.to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 5);
        let at = |l: &str| l.find("/").unwrap();
        assert_eq!(at(lines[1]), at(lines[2]));
        assert!(
            lines[2].starts_with("FAIL    missed samples  "),
            "{}",
            lines[2]
        );
        assert!(lines[2].ends_with("seq 4 -> 6 at t = 0.003 s"));
        assert_eq!(
            lines[4],
            "run.mcap: 3 checks: 1 passed, 1 failed, 1 skipped, 0 info"
        );
        assert!(!report.passed());
        assert_eq!(report.failures().count(), 1);
    }
}
