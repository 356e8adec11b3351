//! `read_log` / `read_logs` (kneel-sdlog): IMUL v1, Axivity CWA and IMU CSV, with multi-unit
//! alignment onto the first log's clock.

use std::collections::BTreeMap;
use std::path::PathBuf;

use kneel_sdlog::{AccelUnit, CsvColumns, CsvUnits, DecodeOptions, GyroUnit, ImuStream, Mode, TimeUnit};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::{out1, out3, rows3, vec1};
use crate::{errors, json};

/// An IMU stream as a dict of arrays (`label`, `t_s`, `gyro_rad_s`, `accel_m_s2`, `flags`).
pub fn stream_dict<'py>(py: Python<'py>, s: ImuStream) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("label", s.label)?;
    d.set_item("t_s", out1(py, s.t_s))?;
    d.set_item("gyro_rad_s", out3(py, s.gyro_rad_s)?)?;
    d.set_item("accel_m_s2", out3(py, s.accel_m_s2)?)?;
    d.set_item(
        "flags",
        PyArray1::from_vec(py, s.flags.into_iter().map(|f| f.0).collect::<Vec<u8>>()),
    )?;
    Ok(d)
}

fn time_unit(unit: &str) -> PyResult<TimeUnit> {
    TimeUnit::ALL.into_iter().find(|u| u.symbol() == unit).ok_or_else(|| {
        PyValueError::new_err(format!(
            "time_unit: expected \"s\", \"ms\", \"us\" or \"ns\", found {unit:?}"
        ))
    })
}

fn units(gyro_unit: &str, acc_unit: &str, time_unit_: &str) -> PyResult<CsvUnits> {
    let gyro = match gyro_unit {
        "rad" | "rad/s" => GyroUnit::Rad,
        "dps" | "deg/s" => GyroUnit::Dps,
        other => {
            return Err(PyValueError::new_err(format!(
                "gyro_unit: expected \"rad\" or \"dps\", found {other:?}"
            )));
        }
    };
    let accel = match acc_unit {
        "ms2" | "m/s2" | "m/s^2" => AccelUnit::Ms2,
        "g" => AccelUnit::G,
        other => {
            return Err(PyValueError::new_err(format!(
                "acc_unit: expected \"ms2\" or \"g\", found {other:?}"
            )));
        }
    };
    Ok(CsvUnits { gyro, accel, time: time_unit(time_unit_)? })
}

/// A CSV column map checked: unknown keys, keys given twice, empty names and one name for two
/// columns are ValueErrors naming `columns`.
fn column_map(m: BTreeMap<String, String>) -> PyResult<CsvColumns> {
    CsvColumns::try_from(m).map_err(|e| PyValueError::new_err(format!("columns: {e}")))
}

/// Check a CSV column map (`{"gx": "Gyr_X", ...}`) and return its renamed columns (keys and
/// names trimmed; those given their own names left out).
#[pyfunction]
pub fn csv_columns(columns: BTreeMap<String, String>) -> PyResult<BTreeMap<String, String>> {
    Ok(column_map(columns)?.into())
}

#[allow(clippy::too_many_arguments)]
fn options(
    strict: bool,
    rate_hz: Option<f64>,
    align_by_start_time: bool,
    gyro_unit: &str,
    acc_unit: &str,
    time_unit: &str,
    columns: Option<BTreeMap<String, String>>,
) -> PyResult<DecodeOptions> {
    let csv_units = units(gyro_unit, acc_unit, time_unit)?;
    let csv_columns = match columns {
        Some(m) => column_map(m)?,
        None => CsvColumns::default(),
    };
    Ok(DecodeOptions {
        mode: if strict { Mode::Strict } else { Mode::Lossy },
        rate_hz,
        align_by_start_time,
        csv_units,
        csv_columns,
        clock_maps: Vec::new(),
    })
}

/// Decode logs (any mix of IMUL, CWA and CSV) and align them on the first one's clock.
#[pyfunction]
#[pyo3(signature = (paths, *, rate_hz=None, align_by_start_time=false, align_by_motion=false, max_lag_s=5.0, strict=false, gyro_unit="rad", acc_unit="ms2", time_unit="s", columns=None))]
#[allow(clippy::too_many_arguments)]
pub fn read_logs<'py>(
    py: Python<'py>,
    paths: Vec<PathBuf>,
    rate_hz: Option<f64>,
    align_by_start_time: bool,
    align_by_motion: bool,
    max_lag_s: f64,
    strict: bool,
    gyro_unit: &str,
    acc_unit: &str,
    time_unit: &str,
    columns: Option<BTreeMap<String, String>>,
) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyAny>)> {
    if paths.is_empty() {
        return Err(PyValueError::new_err(
            "paths: expected at least one log file, found none",
        ));
    }
    let opts = options(strict, rate_hz, align_by_start_time, gyro_unit, acc_unit, time_unit, columns)?;
    let aligned = if align_by_motion {
        if paths.len() != 2 {
            return Err(PyValueError::new_err(format!(
                "align_by_motion: aligns two units joined by a knee (the thigh, then the shank), found {} path{}",
                paths.len(),
                if paths.len() == 1 { "" } else { "s" }
            )));
        }
        if !(max_lag_s.is_finite() && max_lag_s > 0.0) {
            return Err(PyValueError::new_err(format!("max_lag_s: expected a finite time > 0 s, found {max_lag_s}")));
        }
        py.detach(|| by_motion(&paths, &opts, max_lag_s)).map_err(errors::sdlog)?
    } else {
        py.detach(|| kneel_sdlog::decode_files(&paths, &opts)).map_err(errors::sdlog)?
    };
    let list = PyList::empty(py);
    for s in aligned.streams {
        list.append(stream_dict(py, s)?)?;
    }
    Ok((list, json::struct_to_py(py, &aligned.report)?))
}

/// Two logs, the second aligned to the first by their sync pulses or else by the knee's
/// motion (`kneel_knee::motion_clock`), as the CLI's `--align-by-motion`.
fn by_motion(paths: &[PathBuf], opts: &DecodeOptions, max_lag_s: f64) -> kneel_sdlog::Result<kneel_sdlog::Aligned> {
    let bytes = paths.iter().map(|p| kneel_sdlog::FileBytes::open(p)).collect::<kneel_sdlog::Result<Vec<_>>>()?;
    let names: Vec<String> = paths.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let inputs: Vec<kneel_sdlog::LogInput<'_>> =
        names.iter().zip(&bytes).map(|(file, b)| kneel_sdlog::LogInput { file, bytes: &b[..] }).collect();
    let params = kneel_knee::MotionSyncParams { max_lag_s, ..Default::default() };
    let (aligned, _) = kneel_sdlog::decode_logs_realigned(&inputs, opts, |thigh, shank| {
        let c = kneel_knee::motion_clock(&thigh.t_s, &thigh.gyro_rad_s, &shank.gyro_rad_s, &kneel_knee::ImuCalibParams::default(), &params)
            .map_err(|e| format!("aligning it to {} by the knee's motion: {e}", names[0]))?;
        Ok(kneel_sdlog::LagLine { lag_s: c.lag_s, drift_ppm: c.drift_ppm, residual_rms_ms: c.residual_rms_ms })
    })?;
    Ok(aligned)
}

/// Write an IMU CSV (DESIGN §4; SI units, with a `flags` column).
#[pyfunction]
#[pyo3(signature = (path, t_s, gyro_rad_s, accel_m_s2, flags=None))]
pub fn write_imu_csv(
    py: Python<'_>,
    path: PathBuf,
    t_s: &Bound<'_, PyAny>,
    gyro_rad_s: &Bound<'_, PyAny>,
    accel_m_s2: &Bound<'_, PyAny>,
    flags: Option<&Bound<'_, PyAny>>,
) -> PyResult<()> {
    let t = vec1(t_s, "t_s")?;
    let g = rows3(gyro_rad_s, "gyro_rad_s")?;
    let a = rows3(accel_m_s2, "accel_m_s2")?;
    let n = t.len();
    if g.len() != n || a.len() != n {
        return Err(PyValueError::new_err(format!(
            "expected gyro_rad_s and accel_m_s2 with {n} samples (the length of t_s), found {} and {}",
            g.len(),
            a.len()
        )));
    }
    let f: Vec<u8> = match flags {
        Some(f) if !f.is_none() => {
            let v: Vec<u8> = f
                .call_method0("tolist")?
                .extract()
                .or_else(|_| f.extract())?;
            if v.len() != n {
                return Err(PyValueError::new_err(format!(
                    "flags: expected {n} samples, found {}",
                    v.len()
                )));
            }
            v
        }
        _ => vec![0; n],
    };
    let label = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut s = ImuStream::new(label);
    for i in 0..n {
        s.push(
            t[i],
            g.rows()[i],
            a.rows()[i],
            kneel_sdlog::SampleFlags(f[i]),
        );
    }
    s.validate().map_err(errors::sdlog)?;
    py.detach(|| {
        let file = std::fs::File::create(&path).map_err(|e| (path.clone(), e))?;
        s.write_csv_to(file).map_err(|e| (path.clone(), e))
    })
    .map_err(|(p, e)| errors::io_error(&p, &e))
}

/// What the magnitudes of a stream (rad/s and m/s², converted from the stated units) say about
/// its units, by `kneel_sdlog::unit_findings` (the CLI's check): a list of
/// `(kind, value, accel_norm_sd_m_s2)`, kind one of `"gyro_looks_dps"`, `"gyro_looks_rad"`,
/// `"acc_looks_g"`, `"acc_looks_ms2"`, `"acc_far_from_gravity"`; value the gyro norm's 99th
/// percentile (rad/s) or the accelerometer norm's median (m/s²); the SD only for
/// `"gyro_looks_rad"` (else NaN).
#[pyfunction]
#[pyo3(signature = (gyro_rad_s, accel_m_s2, *, gyro_unit="rad", acc_unit="ms2"))]
pub fn unit_findings(
    gyro_rad_s: &Bound<'_, PyAny>,
    accel_m_s2: &Bound<'_, PyAny>,
    gyro_unit: &str,
    acc_unit: &str,
) -> PyResult<Vec<(&'static str, f64, f64)>> {
    let u = units(gyro_unit, acc_unit, "s")?;
    let (g, a) = (rows3(gyro_rad_s, "gyro_rad_s")?, rows3(accel_m_s2, "accel_m_s2")?);
    use kneel_sdlog::UnitFinding as F;
    Ok(kneel_sdlog::unit_findings(g.rows(), a.rows(), u.gyro, u.accel)
        .into_iter()
        .map(|f| match f {
            F::GyroLooksDps { p99_rad_s } => ("gyro_looks_dps", p99_rad_s, f64::NAN),
            F::GyroLooksRad { p99_rad_s, accel_norm_sd_m_s2 } => ("gyro_looks_rad", p99_rad_s, accel_norm_sd_m_s2),
            F::AccelLooksG { median_m_s2 } => ("acc_looks_g", median_m_s2, f64::NAN),
            F::AccelLooksMs2 { median_m_s2 } => ("acc_looks_ms2", median_m_s2, f64::NAN),
            F::AccelFarFromGravity { median_m_s2 } => ("acc_far_from_gravity", median_m_s2, f64::NAN),
        })
        .collect())
}

/// What sample times (s, converted from `time_unit`) say about their unit, by
/// `kneel_sdlog::time_finding` (the CLI's check): None when the median interval is plausible
/// for a body-worn IMU (0.1 ms – 0.5 s), else `(median_interval_s, looks_like, name,
/// per_second)`: the unit the times look like as its symbol (`"s"`, `"ms"`, `"us"`, `"ns"`), in
/// words (`"milliseconds"`), and how many of it make a second (`kneel_sdlog::TimeUnit`).
#[pyfunction]
#[pyo3(signature = (t_s, *, time_unit="s"))]
pub fn time_finding(t_s: &Bound<'_, PyAny>, time_unit: &str) -> PyResult<Option<(f64, &'static str, &'static str, f64)>> {
    let unit = self::time_unit(time_unit)?;
    let t = vec1(t_s, "t_s")?;
    Ok(kneel_sdlog::time_finding(&t, unit).map(|f| {
        let u = f.looks_like;
        (f.median_interval_s, u.symbol(), u.name(), u.per_second())
    }))
}
