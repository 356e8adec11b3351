//! kneel's Python bindings: the native module `kneel._core` behind the Python package
//! `kneel` (see `python/kneel/__init__.py` for the public API and `docs/python.md`).
//!
//! Thin wrappers: arguments are converted (NumPy arrays read in place where their layout
//! allows), the GIL is released around the library call (`Python::detach`), and results come
//! back as dicts of NumPy arrays that the Python layer wraps in small typed result classes.
//! Library errors become the `kneel.KneelError` hierarchy ([`errors`]).

pub mod chunk;
pub mod config;
pub mod convert;
pub mod ekf;
pub mod errors;
pub mod gait;
pub mod json;
pub mod knee;
pub mod sdlog;
pub mod sim;

use pyo3::prelude::*;

/// Native part of kneel (private; use the `kneel` package).
#[pymodule]
mod _core {
    #[pymodule_export]
    use crate::errors::{
        CalibrationError, DecodeError, FilterError, KneelError, ParameterError, SimulationError,
    };

    #[pymodule_export]
    use crate::ekf::{
        PyEkf, PySample, check_params, default_params, incline, incline_many, params_from_toml,
        params_to_toml,
    };

    #[pymodule_export]
    use crate::chunk::{knee_chunk, mounting_block, mounting_report, parse_toml, write_inclination_csv, write_knee_csv};

    #[pymodule_export]
    use crate::config::{check_config, config_from_toml, config_to_toml, default_config};

    #[pymodule_export]
    use crate::gait::{default_gait_params, gait_cycles, gait_outputs, strides_from_contacts, write_cycles_csv, write_strides_csv};

    #[pymodule_export]
    use crate::knee::{
        calibrate, calibration_from_json, calibration_to_json, check_calibration, check_mounting,
        default_knee_params, hinge_angle, knee_angle, not_standing, standing_warning,
    };

    #[pymodule_export]
    use crate::sdlog::{csv_columns, read_logs, time_finding, unit_findings, write_imu_csv};

    #[pymodule_export]
    use crate::sim::{default_sim_config, simulate};

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        Ok(())
    }
}
