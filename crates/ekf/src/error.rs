//! The error type of kneel-ekf.

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What can go wrong configuring or running the inclination filter.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is out of its valid range.
    #[error("parameter `{name}`: expected {expected}, found {found}")]
    InvalidParameter {
        /// The parameter's name as in the TOML file.
        name: &'static str,
        /// What is allowed.
        expected: &'static str,
        /// The value given.
        found: f64,
    },
    /// A parameter file could not be parsed.
    #[error("parameters: {0}")]
    ParseParams(String),
    /// The input arrays do not have the same length.
    #[error("input lengths differ: t has {t}, gyro {gyro}, accel {accel} samples")]
    LengthMismatch {
        /// Samples in the time array.
        t: usize,
        /// Samples in the gyro array.
        gyro: usize,
        /// Samples in the accelerometer array.
        accel: usize,
    },
    /// The time axis is not finite and strictly increasing.
    #[error("sample {index}: time must be finite and strictly increasing, found t = {t_s} s after {prev_s} s")]
    BadTime {
        /// Index of the offending sample.
        index: usize,
        /// Its time, s.
        t_s: f64,
        /// The previous sample's time, s.
        prev_s: f64,
    },
    /// No sample had a usable accelerometer vector to initialise from.
    #[error("no sample with a finite, non-zero accelerometer vector to initialise the filter from")]
    NoValidAccel,
    /// A filter snapshot does not describe a filter.
    #[error("filter snapshot: {0}")]
    BadSnapshot(String),
    /// The first chunk of a chunked run is too short to find the initial conditions the whole
    /// recording would give.
    #[error("first chunk: its still start runs to its end after {span_s} s, shorter than `init_window_s` = {window_s} s; make the first chunk longer")]
    ChunkTooShort {
        /// The chunk's time span from its first usable sample, s.
        span_s: f64,
        /// `init_window_s`, s.
        window_s: f64,
    },
    /// A chunk does not start after the previous chunk's last sample.
    #[error("chunk starts at t = {t_s} s, not after the previous chunk's last sample at {prev_s} s")]
    ChunkOrder {
        /// The chunk's first time, s.
        t_s: f64,
        /// The previous chunk's last time, s.
        prev_s: f64,
    },
    /// One recording of a batch of several failed.
    #[error("recording {index}: {source}")]
    InRecording {
        /// Its position in the batch, from 0.
        index: usize,
        /// What went wrong with it.
        source: Box<Error>,
    },
}
