//! The error type of kneel-sdlog.

use std::path::PathBuf;

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong reading or writing IMU logs and streams.
///
/// Every variant says where (file, line, byte offset or sample) and, where it applies, what was
/// expected and what was found.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An operating-system error on a file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file could not be parsed.
    #[error("{path}: line {line}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: u64,
        /// What was expected and what was found.
        message: String,
    },
    /// A stream's arrays do not fit together or its time axis is unusable.
    #[error("{what}: {message}")]
    InvalidStream {
        /// Which stream (label or file).
        what: String,
        /// What is wrong.
        message: String,
    },
    /// An Axivity CWA file could not be read.
    #[error(transparent)]
    Cwa(#[from] crate::cwa::CwaError),
}
