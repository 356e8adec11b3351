//! The exception hierarchy and the mapping of each library's errors onto it.
//!
//! `KneelError` is the base of everything kneel raises for a problem in the data or the
//! configuration: `DecodeError` (logs and IMU files), `CalibrationError` (hinge calibration),
//! `FilterError` (the inclination and knee filters), `ParameterError` (a parameter out of
//! range or unknown) and `SimulationError`. Input of the wrong shape, length or time axis is a
//! plain `ValueError`; a file that cannot be opened is an `OSError` of the usual kind.

use pyo3::create_exception;
use pyo3::exceptions::{
    PyException, PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError,
    PyValueError,
};
use pyo3::prelude::*;

create_exception!(
    kneel,
    KneelError,
    PyException,
    "Base of the errors kneel raises about data or configuration."
);
create_exception!(
    kneel,
    DecodeError,
    KneelError,
    "A log or IMU file could not be decoded (format, CRC, alignment)."
);
create_exception!(
    kneel,
    CalibrationError,
    KneelError,
    "The hinge calibration could not be made or read."
);
create_exception!(
    kneel,
    FilterError,
    KneelError,
    "The inclination or knee filter could not run on this input."
);
create_exception!(
    kneel,
    ParameterError,
    KneelError,
    "A parameter is unknown or out of its valid range."
);
create_exception!(
    kneel,
    SimulationError,
    KneelError,
    "The simulator could not run or write its files."
);

/// An `OSError` of the kind Python users expect (`FileNotFoundError`, ...), with the path.
pub fn io_error(path: &std::path::Path, e: &std::io::Error) -> PyErr {
    let msg = format!("{}: {e}", path.display());
    match e.kind() {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
        std::io::ErrorKind::IsADirectory => PyIsADirectoryError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

/// The inclination filter's errors.
pub fn ekf(e: kneel_ekf::Error) -> PyErr {
    ekf_in("", e)
}

/// The inclination filter's errors, the message prefixed with where (`"thigh: "`).
pub fn ekf_in(prefix: &str, e: kneel_ekf::Error) -> PyErr {
    use kneel_ekf::Error as E;
    let msg = format!("{prefix}{e}");
    let kind = match &e {
        E::InRecording { source, .. } => &**source,
        other => other,
    };
    match kind {
        E::InvalidParameter { .. } | E::ParseParams(_) => ParameterError::new_err(msg),
        E::LengthMismatch { .. } | E::BadTime { .. } => PyValueError::new_err(msg),
        _ => FilterError::new_err(msg),
    }
}

/// The knee crate's errors.
pub fn knee(e: kneel_knee::Error) -> PyErr {
    use kneel_knee::Error as E;
    match &e {
        E::LengthMismatch { .. }
        | E::TimeMismatch { .. }
        | E::RateMismatch { .. }
        | E::NonMonotonicTime { .. }
        | E::NotOneTimeBase { .. }
        | E::BadWindows(_) => PyValueError::new_err(e.to_string()),
        E::InvalidParameter { .. } => ParameterError::new_err(e.to_string()),
        E::Io { path, source } => io_error(path, source),
        _ => CalibrationError::new_err(e.to_string()),
    }
}

/// The log readers' errors.
pub fn sdlog(e: kneel_sdlog::Error) -> PyErr {
    use kneel_sdlog::Error as E;
    match &e {
        E::Io { path, source } => io_error(path, source),
        E::InFile { source, .. } if matches!(**source, E::Io { .. }) => match &**source {
            E::Io { path, source } => io_error(path, source),
            _ => DecodeError::new_err(e.to_string()),
        },
        E::Option { .. } => ParameterError::new_err(e.to_string()),
        _ => DecodeError::new_err(e.to_string()),
    }
}

/// The simulator's errors.
pub fn sim(e: kneel_sim::Error) -> PyErr {
    use kneel_sim::Error as E;
    match &e {
        E::InvalidConfig { .. } => ParameterError::new_err(e.to_string()),
        E::Io { path, source } => io_error(path, source),
        _ => SimulationError::new_err(e.to_string()),
    }
}
