//! How a campaign fails (as opposed to how one of its runs does: see
//! [`super::manifest::Status`]).

use std::path::Path;

use crate::input::InputError;

/// A campaign that could not be run.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The campaign file is wrong: file, line, key, value and what is allowed.
    #[error("{0}")]
    File(#[from] InputError),
    /// A flag is wrong.
    #[error("{0}")]
    Flag(String),
    /// A file of the campaign folder could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The campaign folder is not what a campaign writes.
    #[error("{path}: {message}")]
    Folder {
        /// The file.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// Another process runs this run now (its log is locked).
    #[error("run {id} is running in another process (its log is locked)")]
    Busy {
        /// The run.
        id: String,
    },
    /// A Slurm command failed or is missing.
    #[error("{0}")]
    Slurm(String),
}

impl CampaignError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, e: impl std::fmt::Display) -> CampaignError {
        CampaignError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }

    /// Whether it is the user's input that is wrong.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            CampaignError::File(_) | CampaignError::Flag(_) | CampaignError::Folder { .. }
        )
    }
}
