//! The error type of kneel-knee.

use std::path::PathBuf;

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Which body segment (and so which IMU) a message is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Segment {
    /// IMU1, on the thigh.
    Thigh,
    /// IMU2, on the shank.
    Shank,
}

impl std::fmt::Display for Segment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Segment::Thigh => "thigh",
            Segment::Shank => "shank",
        })
    }
}

/// Everything that can go wrong computing a knee angle or a calibration.
///
/// Every variant says where (segment, sample index, time window) and, where it applies, what
/// was expected and what was found.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Two arrays that must be sample-aligned have different lengths.
    #[error("length mismatch: {what} has {found} samples, expected {expected}")]
    LengthMismatch {
        /// Which array.
        what: String,
        /// The length it should have.
        expected: usize,
        /// The length it has.
        found: usize,
    },
    /// The thigh and shank streams are not on one time base.
    #[error(
        "the thigh and shank streams are not on one time base: at sample {index} thigh t = {thigh_s} s, shank t = {shank_s} s (tolerance {tolerance_s} s); resample them onto a common grid first"
    )]
    TimeMismatch {
        /// Sample index of the first disagreement.
        index: usize,
        /// Thigh sample time.
        thigh_s: f64,
        /// Shank sample time.
        shank_s: f64,
        /// The tolerance (half the median sample period).
        tolerance_s: f64,
    },
    /// The thigh and shank streams have different sample rates.
    #[error("sample rates differ: thigh {thigh_hz:.3} Hz, shank {shank_hz:.3} Hz")]
    RateMismatch {
        /// Thigh median sample rate.
        thigh_hz: f64,
        /// Shank median sample rate.
        shank_hz: f64,
    },
    /// A time axis that is not finite and strictly increasing.
    #[error("{segment} time axis: at sample {index} t = {t_s} s does not follow {previous_s} s")]
    NonMonotonicTime {
        /// Which stream.
        segment: Segment,
        /// Sample index.
        index: usize,
        /// The offending time.
        t_s: f64,
        /// The time before it.
        previous_s: f64,
    },
    /// A vector that must have a direction is zero or not finite.
    #[error("{what}: expected a finite non-zero vector, found {found:?}")]
    DegenerateVector {
        /// Which vector.
        what: String,
        /// Its value.
        found: [f64; 3],
    },
    /// A matrix that must be a rotation is not one.
    #[error("m12_0 is not a rotation matrix: {message}")]
    NotARotation {
        /// What is wrong (orthogonality error or determinant).
        message: String,
    },
    /// A time window selects too few samples.
    #[error("{what} window {start_s}..{end_s} s holds {found} samples, need at least {needed}")]
    WindowTooShort {
        /// Which window (static, functional).
        what: String,
        /// Window start.
        start_s: f64,
        /// Window end.
        end_s: f64,
        /// Samples found.
        found: usize,
        /// Samples needed.
        needed: usize,
    },
    /// The calibration window is not still.
    #[error(
        "static window {start_s}..{end_s} s is not still: {segment} {quantity} = {found:.4}, limit {limit:.4}"
    )]
    NotStill {
        /// Which IMU moved.
        segment: Segment,
        /// Which statistic (gyro rate RMS in rad/s, accelerometer norm SD in m/s²).
        quantity: String,
        /// Value found.
        found: f64,
        /// Limit.
        limit: f64,
        /// Window start.
        start_s: f64,
        /// Window end.
        end_s: f64,
    },
    /// No static window could be found in the recording.
    #[error("no standing window found: {message}; give the standing window's times")]
    NoStandingWindow {
        /// What was looked for and what was found.
        message: String,
    },
    /// The functional window does not move the knee enough to identify the hinge axis.
    #[error("the movement{} does not excite the hinge axis: {message}", window_s.map(|w| format!(" in {:.2}..{:.2} s", w[0], w[1])).unwrap_or_default())]
    NotExcited {
        /// The functional window, s, when known.
        window_s: Option<[f64; 2]>,
        /// What was measured against which limit.
        message: String,
    },
    /// A knee series and the shank's samples that are not on one time base: their spans
    /// overlap by less than half the knee's ([`crate::gait_cycles`]).
    #[error(
        "the knee series spans {:.2}–{:.2} s and the shank's samples {:.2}–{:.2} s: they are not on one time base (give the shank stream the knee was computed from)",
        knee_s[0], knee_s[1], shank_s[0], shank_s[1]
    )]
    NotOneTimeBase {
        /// The knee series' first and last time, s.
        knee_s: [f64; 2],
        /// The shank samples' first and last time, s.
        shank_s: [f64; 2],
    },
    /// The two units' samples could not be aligned in time by their motion
    /// ([`crate::motion_clock`]).
    #[error("the units could not be aligned by their motion: {message}")]
    NoMotionSync {
        /// What was looked for and what was found.
        message: String,
    },
    /// The geometry leaves the calibration undetermined (gravity along the hinge axis).
    #[error("degenerate geometry: {message}")]
    DegenerateGeometry {
        /// What is degenerate.
        message: String,
    },
    /// Several calibration windows that do not make parts of one recording.
    #[error("calibration windows: {0}")]
    BadWindows(String),
    /// A parameter is out of its valid range.
    #[error("parameter {name} = {}: {expected}", short(*found))]
    InvalidParameter {
        /// Parameter name.
        name: String,
        /// Its value.
        found: f64,
        /// What is allowed.
        expected: String,
    },
    /// A knee estimator snapshot does not describe an estimator.
    #[error("knee estimator snapshot: {0}")]
    BadSnapshot(String),
    /// A calibration file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A calibration file parsed but holds an invalid calibration.
    #[error("{}: {source}", path.display())]
    InvalidFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with its contents.
        #[source]
        source: Box<Error>,
    },
    /// A calibration JSON could not be parsed.
    #[error("calibration JSON{}: {source}", path.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default())]
    Json {
        /// The file, when read from one.
        path: Option<PathBuf>,
        /// The parser's error (line and column).
        #[source]
        source: serde_json::Error,
    },
}

/// A number for a message: plain when of ordinary size, in exponent form when huge or tiny.
fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&x.abs()) { format!("{x}") } else { format!("{x:e}") }
}

/// The first of `checks` — (name, value, whether it is in range, the range in words) — that is
/// out of range, as an [`Error::InvalidParameter`].
pub(crate) fn check_ranges(checks: &[(&str, f64, bool, &str)]) -> Result<()> {
    match checks.iter().find(|c| !c.2) {
        Some(&(name, found, _, expected)) => Err(Error::InvalidParameter { name: name.into(), found, expected: expected.into() }),
        None => Ok(()),
    }
}

/// Every value positive and finite, else the first that is not, named.
pub(crate) fn check_positive(values: &[(&str, f64)]) -> Result<()> {
    let checks: Vec<_> = values.iter().map(|&(n, v)| (n, v, v > 0.0 && v.is_finite(), "a positive finite number")).collect();
    check_ranges(&checks)
}

/// Every value finite and ≥ 0, else the first that is not, named.
pub(crate) fn check_non_negative(values: &[(&str, f64)]) -> Result<()> {
    let checks: Vec<_> = values.iter().map(|&(n, v)| (n, v, v >= 0.0 && v.is_finite(), "a finite number ≥ 0")).collect();
    check_ranges(&checks)
}
