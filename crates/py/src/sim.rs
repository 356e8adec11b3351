//! `simulate` (kneel-sim).

use std::path::PathBuf;

use kneel_sim::{ImulOptions, SimConfig};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{out1, out3};
use crate::sdlog::stream_dict;
use crate::{errors, json};

/// Simulate a recording: `config` overrides the paper protocol's `SimConfig` (nested mappings
/// merge), then `ideal_sensors` / `random_mountings` apply. With `out_dir`, also write the
/// files of `kneel simulate`: the IMU CSVs, truth CSV, calibration and config JSON, and for
/// `format="imul"` the two units' IMUL logs (clocks, sync pulses and faults by `imul_options`).
#[pyfunction]
#[pyo3(signature = (config=None, *, ideal_sensors=false, random_mountings=false, out_dir=None, format="csv", imul_options=None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    ideal_sensors: bool,
    random_mountings: bool,
    out_dir: Option<PathBuf>,
    format: &str,
    imul_options: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut cfg: SimConfig = json::build(&SimConfig::default(), config, None, "config")?;
    if ideal_sensors {
        cfg = cfg.with_ideal_sensors();
    }
    if random_mountings {
        cfg = cfg.with_random_mountings();
    }
    let imul: Option<ImulOptions> = match format {
        "csv" => None,
        "imul" => Some(json::build(
            &ImulOptions::default(),
            imul_options,
            None,
            "imul_options",
        )?),
        other => {
            return Err(PyValueError::new_err(format!(
                "format: expected \"csv\" or \"imul\", found {other:?}"
            )));
        }
    };
    let rec = py
        .detach(|| {
            let rec = kneel_sim::simulate(&cfg)?;
            if let Some(dir) = &out_dir {
                kneel_sim::write_recording(&rec, dir)?;
                if let Some(opts) = &imul {
                    kneel_sim::write_imul(&rec, opts, dir)?;
                }
            }
            Ok::<_, kneel_sim::Error>(rec)
        })
        .map_err(errors::sim)?;
    let d = PyDict::new(py);
    let truth = PyDict::new(py);
    let t = rec.truth;
    truth.set_item("t_s", out1(py, t.t_s))?;
    truth.set_item("knee_deg", out1(py, t.knee_deg))?;
    truth.set_item("speed_mph", out1(py, t.speed_mph))?;
    truth.set_item("belt_speed_mph", out1(py, t.belt_speed_mph))?;
    truth.set_item("segment", numpy::PyArray1::from_vec(py, t.segment))?;
    truth.set_item("up_thigh", out3(py, t.up_thigh)?)?;
    truth.set_item("up_shank", out3(py, t.up_shank)?)?;
    truth.set_item("gyro_thigh_rad_s", out3(py, t.gyro_thigh_rad_s)?)?;
    truth.set_item("gyro_shank_rad_s", out3(py, t.gyro_shank_rad_s)?)?;
    truth.set_item("accel_thigh_m_s2", out3(py, t.accel_thigh_m_s2)?)?;
    truth.set_item("accel_shank_m_s2", out3(py, t.accel_shank_m_s2)?)?;
    d.set_item("thigh", stream_dict(py, rec.thigh)?)?;
    d.set_item("shank", stream_dict(py, rec.shank)?)?;
    d.set_item("truth", truth)?;
    d.set_item("calibration", json::struct_to_py(py, &rec.calibration)?)?;
    d.set_item("standing_window_s", rec.standing_window_s)?;
    d.set_item("heel_strikes_s", out1(py, rec.heel_strikes_s))?;
    d.set_item("config", json::struct_to_py(py, &rec.config)?)?;
    Ok(d)
}

/// The default simulator config (the paper's protocol) as a dict.
#[pyfunction]
pub fn default_sim_config(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    json::struct_to_py(py, &SimConfig::default())
}
