//! Errors of wingstrike: every one names what was wrong and where.

use std::path::PathBuf;

/// An input that cannot be used: names the source (file or CLI option), the field and the reason.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{source_name}: field `{field}`: {reason}")]
    Invalid {
        source_name: String,
        field: String,
        reason: String,
    },
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("{0}")]
    Other(String),
    /// The reader of stdout went away (`… | head`): a quiet exit, as Unix tools make.
    #[error("stdout closed by its reader")]
    BrokenPipe,
}

impl Error {
    pub fn invalid(
        source: impl Into<String>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Error::Invalid {
            source_name: source.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }
    pub fn file(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::File {
            path: path.into(),
            reason: reason.into(),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
