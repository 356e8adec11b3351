//! Axivity CWA (AX3 / AX6) reader. (Being written.)

/// Errors of the CWA reader.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CwaError {
    /// Placeholder until the reader lands.
    #[error("CWA reader not built yet")]
    NotBuilt,
}
