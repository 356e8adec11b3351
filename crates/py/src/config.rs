//! The parameter file of the command line (`kneel config`, `--config`): one TOML document with
//! a section per library. Same layout and defaults as the CLI's, so that one file serves both.

use kneel_knee::{FusionParams, GaitParams, ImuCalibParams, PaperParams};
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{errors, json};

/// Every tunable, by library; missing sections and keys take their defaults, unknown ones are
/// errors.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// The inclination filter.
    pub ekf: kneel_ekf::Params,
    /// The paper's knee estimator.
    pub knee: PaperParams,
    /// The gyro-aided knee fusion.
    pub fusion: FusionParams,
    /// The IMU-only calibration.
    pub calibrate: ImuCalibParams,
    /// The gait cycles (`kneel gait`).
    pub gait: GaitParams,
}

fn checked(c: Config) -> PyResult<Config> {
    c.ekf.validate().map_err(|e| errors::ekf_in("[ekf] ", e))?;
    Ok(c)
}

/// The default configuration as a dict of sections.
#[pyfunction]
pub fn default_config(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    json::struct_to_py(py, &Config::default())
}

/// Parse the parameter file's TOML text into a dict of sections.
#[pyfunction]
pub fn config_from_toml<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    let c: Config = toml::from_str(text)
        .map_err(|e| errors::ParameterError::new_err(format!("parameter file: {e}")))?;
    json::struct_to_py(py, &checked(c)?)
}

/// A dict of sections (missing ones default) as the parameter file's TOML text.
#[pyfunction]
#[pyo3(signature = (config=None))]
pub fn config_to_toml(config: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
    let c = checked(json::build(&Config::default(), config, None, "config")?)?;
    toml::to_string(&c).map_err(|e| errors::ParameterError::new_err(e.to_string()))
}

/// Check a dict of sections; returns it complete (defaults filled in).
#[pyfunction]
pub fn check_config<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let c = checked(json::build(
        &Config::default(),
        Some(config),
        None,
        "config",
    )?)?;
    json::struct_to_py(py, &c)
}
