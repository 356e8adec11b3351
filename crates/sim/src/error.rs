//! The error type of kneel-sim.

use std::path::PathBuf;

/// Everything that can go wrong configuring a simulation or writing its files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration value is out of its valid range.
    #[error("invalid simulation config: `{field}`: expected {expected}, found {found}")]
    InvalidConfig {
        /// The field, as a path into [`crate::SimConfig`] (e.g. `segments[2].duration_s`).
        field: String,
        /// What the field must be.
        expected: String,
        /// The value given.
        found: String,
    },
    /// An operating-system error on a file or folder.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Serialising the calibration or the config failed.
    #[error("{what}: {source}")]
    Json {
        /// What was being written.
        what: String,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// The logger model of kneel-sdlog rejected the simulated stream.
    #[error("logger model: {0}")]
    Sdlog(#[from] kneel_sdlog::Error),
}

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn invalid(
    field: impl Into<String>,
    expected: impl Into<String>,
    found: impl std::fmt::Display,
) -> Error {
    Error::InvalidConfig {
        field: field.into(),
        expected: expected.into(),
        found: found.to_string(),
    }
}
