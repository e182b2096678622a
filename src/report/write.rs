//! A report on recordings, written into a folder: `index.html`, one CSV per quantity, and
//! every figure as SVG and PNG.
//!
//! All recordings are read and analysed before anything is written, so a bad file stops the
//! report with its name and leaves the folder as it was.

use std::path::{Path, PathBuf};

use super::analyse::{analyse, RunAnalysis};
use super::load::{load, LoadError};
use super::{html, plots, tables};

/// What went wrong writing a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// No recording was given.
    #[error("no recordings given: name one or more .mcap files made by `granlab run`")]
    NoInput,
    /// A recording could not be read.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// A figure could not be rendered.
    #[error("figure {stem}: {message}")]
    Figure {
        /// The figure's file stem.
        stem: String,
        /// What failed.
        message: String,
    },
    /// Writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

/// What a report wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReportSummary {
    /// The folder.
    pub dir: PathBuf,
    /// The page.
    pub index: PathBuf,
    /// Files written, in order (page, tables, figures).
    pub files: Vec<PathBuf>,
    /// Runs read.
    pub runs: usize,
    /// Notes on what could not be computed, `run: note`.
    pub notes: Vec<String>,
}

/// Reads and analyses the recordings at `paths`.
pub fn analyse_files(paths: &[PathBuf]) -> Result<Vec<RunAnalysis>, ReportError> {
    if paths.is_empty() {
        return Err(ReportError::NoInput);
    }
    paths.iter().map(|p| Ok(analyse(&load(p)?))).collect()
}

/// Writes the report on the recordings at `paths` into `dir` (created if need be).
pub fn write_report(paths: &[PathBuf], dir: &Path) -> Result<ReportSummary, ReportError> {
    let runs = analyse_files(paths)?;
    write_analyses(&runs, dir)
}

/// Writes the report on analysed `runs` into `dir`.
pub fn write_analyses(runs: &[RunAnalysis], dir: &Path) -> Result<ReportSummary, ReportError> {
    let tables = tables::tables(runs);
    let figures = plots::figures(runs);
    // Render everything before the first write.
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let page = html::page(runs, &figures, &tables);
    files.push((dir.join("index.html"), page.into_bytes()));
    for t in &tables {
        files.push((dir.join(&t.name), t.to_csv().into_bytes()));
    }
    for (_, list) in &figures {
        for f in list {
            let png = f.plot.to_png().map_err(|e| ReportError::Figure {
                stem: f.stem.clone(),
                message: e.to_string(),
            })?;
            files.push((
                dir.join(format!("{}.svg", f.stem)),
                f.plot.to_svg().into_bytes(),
            ));
            files.push((dir.join(format!("{}.png", f.stem)), png));
        }
    }
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.into(),
        source,
    })?;
    for (path, bytes) in &files {
        std::fs::write(path, bytes).map_err(|source| ReportError::Io {
            path: path.clone(),
            source,
        })?;
    }
    Ok(ReportSummary {
        dir: dir.into(),
        index: dir.join("index.html"),
        files: files.into_iter().map(|(p, _)| p).collect(),
        runs: runs.len(),
        notes: runs
            .iter()
            .flat_map(|r| r.notes.iter().map(move |n| format!("{}: {n}", r.label)))
            .collect(),
    })
}
