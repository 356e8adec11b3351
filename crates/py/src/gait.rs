//! `gait_cycles` and `strides_from_contacts` (kneel-knee's gait cycles, `kneel gait`): the
//! instrumented leg's strides and the knee angle over each.

use kneel_knee::{GaitCycles, GaitEvents, GaitParams, KneeFlags, KneeSeries, RejectedStride, Stride};
use numpy::PyArray2;
use numpy::ndarray::Array2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::{out1, rows3, vec1, vec3};
use crate::{errors, json};

/// The knee series as given: times, angle and, from the knee's flags, which samples are
/// measurements.
struct Knee {
    t_s: Vec<f64>,
    knee_deg: Vec<f64>,
    valid: Option<Vec<bool>>,
}

impl Knee {
    fn series(&self) -> KneeSeries<'_> {
        KneeSeries { t_s: &self.t_s, knee_deg: &self.knee_deg, valid: self.valid.as_deref() }
    }
}

fn same_length(name: &str, n: usize, of: &str, found: usize) -> PyResult<()> {
    if found != n {
        return Err(PyValueError::new_err(format!("{name}: expected {n} samples (the length of {of}), found {found}")));
    }
    Ok(())
}

/// Times that must be finite and strictly increasing, checked here so that the error names the
/// argument (a `ValueError`, as for every other time axis). Arguments are named as the Python
/// API has them (`knee.t_s`, `shank.gyro_rad_s`, `contacts_s`), as `knee_angle`'s are.
fn increasing(name: &str, what: &str, t: &[f64]) -> PyResult<()> {
    if let Some(i) = t.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}: expected finite, strictly increasing {what}, found {} at index {i}", t[i])));
    }
    for (i, w) in t.windows(2).enumerate() {
        if w[1] <= w[0] {
            return Err(PyValueError::new_err(format!(
                "{name}: expected strictly increasing {what}, found {} s at index {} after {} s at index {i}",
                w[1],
                i + 1,
                w[0]
            )));
        }
    }
    Ok(())
}

fn knee_arg(knee_t: &Bound<'_, PyAny>, knee_deg: &Bound<'_, PyAny>, knee_flags: Option<&Bound<'_, PyAny>>) -> PyResult<Knee> {
    let t_s = vec1(knee_t, "knee.t_s")?;
    let deg = vec1(knee_deg, "knee.knee_deg")?;
    same_length("knee.knee_deg", t_s.len(), "knee.t_s", deg.len())?;
    let valid = match knee_flags.filter(|f| !f.is_none()) {
        Some(f) => {
            let flags = vec1(f, "knee.flags")?;
            same_length("knee.flags", t_s.len(), "knee.t_s", flags.len())?;
            // As `kneel gait` reads the knee CSV's flags column.
            Some(flags.iter().map(|v| !(v.is_finite() && (*v as u32) & KneeFlags::INVALID_INPUT.0 != 0)).collect())
        }
        None => None,
    };
    increasing("knee.t_s", "sample times", &t_s)?;
    Ok(Knee { t_s, knee_deg: deg, valid })
}

/// The gait settings from a mapping of [`GaitParams`] fields (unknown keys and values out of
/// range are a `ParameterError`).
fn params_arg(params: Option<&Bound<'_, PyAny>>) -> PyResult<GaitParams> {
    let p: GaitParams = json::build(&GaitParams::default(), params, None, "params")?;
    p.validate().map_err(|e| errors::ParameterError::new_err(format!("params: {e}")))?;
    Ok(p)
}

/// The shank's samples as given: times, gyro (borrowed from NumPy where it can be) and the
/// accelerometer when given (for `contact = "impact"`), checked for length.
struct Shank<'py> {
    t_s: Vec<f64>,
    gyro: crate::convert::Rows3<'py>,
    accel: Option<Vec<[f64; 3]>>,
}

impl Shank<'_> {
    fn series(&self) -> kneel_knee::ShankSeries<'_> {
        let s = kneel_knee::ShankSeries::new(&self.t_s, self.gyro.rows());
        match &self.accel {
            Some(a) => s.with_accel(a),
            None => s,
        }
    }
}

fn shank_arg<'py>(t: &Bound<'py, PyAny>, gyr: &Bound<'py, PyAny>, acc: Option<&Bound<'py, PyAny>>) -> PyResult<Shank<'py>> {
    let t_s = vec1(t, "shank.t_s")?;
    let gyro = rows3(gyr, "shank.gyro_rad_s")?;
    same_length("shank.gyro_rad_s", t_s.len(), "shank.t_s", gyro.len())?;
    let accel = match acc.filter(|a| !a.is_none()) {
        Some(a) => {
            let rows = rows3(a, "shank.accel_m_s2")?;
            same_length("shank.accel_m_s2", t_s.len(), "shank.t_s", rows.len())?;
            Some(rows.rows().to_vec())
        }
        None => None,
    };
    Ok(Shank { t_s, gyro, accel })
}

/// A column of the strides table: its name (the strides CSV's, `kneel gait -o`) and value.
type Column = (&'static str, fn(&Stride) -> f64);

/// The strides CSV's columns but `stride` (the row number).
const STRIDE_COLUMNS: [Column; 13] = [
    ("start_s", |s| s.start_s),
    ("end_s", |s| s.end_s),
    ("duration_s", |s| s.duration_s),
    ("cadence_spm", |s| 120.0 / s.duration_s),
    ("knee_contact_deg", |s| s.knee_contact_deg),
    ("stance_peak_deg", |s| s.stance_peak_deg),
    ("stance_peak_pct", |s| s.stance_peak_pct),
    ("stance_min_deg", |s| s.stance_min_deg),
    ("stance_min_pct", |s| s.stance_min_pct),
    ("swing_peak_deg", |s| s.swing_peak_deg),
    ("swing_peak_pct", |s| s.swing_peak_pct),
    ("rom_deg", |s| s.rom_deg),
    ("swing_rate_rad_s", |s| s.swing_rate_rad_s),
];

/// The strides, the events and the summary as a dict of NumPy arrays (see `kneel.GaitCycles`).
fn cycles_dict<'py>(py: Python<'py>, c: &GaitCycles, p: &GaitParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let strides = PyDict::new(py);
    for (name, f) in STRIDE_COLUMNS {
        strides.set_item(name, out1(py, c.strides.iter().map(f).collect()))?;
    }
    d.set_item("strides", strides)?;
    let n = p.cycle_points;
    let flat: Vec<f64> = c.strides.iter().flat_map(|s| s.cycle_deg.iter().copied()).collect();
    let cycles = Array2::from_shape_vec((c.strides.len(), n), flat).map_err(|e| PyValueError::new_err(e.to_string()))?;
    d.set_item("cycles", PyArray2::from_owned_array(py, cycles))?;
    d.set_item("percent", out1(py, (0..n).map(|q| 100.0 * q as f64 / (n - 1) as f64).collect()))?;
    let rejected = PyList::empty(py);
    for RejectedStride { start_s, end_s, reason } in &c.rejected {
        let r = PyDict::new(py);
        r.set_item("start_s", start_s)?;
        r.set_item("end_s", end_s)?;
        r.set_item("reason", reason)?;
        rejected.append(r)?;
    }
    d.set_item("rejected", rejected)?;
    let events = PyDict::new(py);
    let GaitEvents { mid_swing_s, swing_rate_rad_s, contact_s, .. } = &c.events;
    events.set_item("mid_swing_s", out1(py, mid_swing_s.clone()))?;
    events.set_item("swing_rate_rad_s", out1(py, swing_rate_rad_s.clone()))?;
    events.set_item("contact_s", out1(py, contact_s.clone()))?;
    events.set_item("contact_by_impact", numpy::PyArray1::from_vec(py, c.events.contact_by_impact.clone()))?;
    d.set_item("events", events)?;
    let summary = kneel_knee::summarize_strides(&c.strides).map(|s| json::struct_to_py(py, &s)).transpose()?;
    d.set_item("summary", summary)?;
    d.set_item("warning", kneel_knee::implausible_cycle(&c.strides))?;
    Ok(d)
}

/// The instrumented leg's strides and the knee over each (`kneel gait --shank --calib`):
/// initial contacts from the shank unit's gyro (`shank_t`, `shank_gyr`, rad/s) and the
/// calibration's hinge axis in the shank frame (`hinge_shank`), the knee series (`knee_t`,
/// `knee_deg`; `knee_flags`, the knee's flags: samples held over an invalid input leave their
/// stride out) cut at them. `params`: a mapping of `GaitParams` fields.
#[pyfunction]
#[pyo3(signature = (shank_t, shank_gyr, hinge_shank, knee_t, knee_deg, knee_flags=None, params=None, shank_acc=None))]
#[allow(clippy::too_many_arguments)]
pub fn gait_cycles<'py>(
    py: Python<'py>,
    shank_t: &Bound<'py, PyAny>,
    shank_gyr: &Bound<'py, PyAny>,
    hinge_shank: &Bound<'py, PyAny>,
    knee_t: &Bound<'py, PyAny>,
    knee_deg: &Bound<'py, PyAny>,
    knee_flags: Option<&Bound<'py, PyAny>>,
    params: Option<&Bound<'py, PyAny>>,
    shank_acc: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params_arg(params)?;
    let h = vec3(hinge_shank, "calib.hinge_shank")?;
    let shank = shank_arg(shank_t, shank_gyr, shank_acc)?;
    let knee = knee_arg(knee_t, knee_deg, knee_flags)?;
    let series = shank.series();
    let c = py.detach(|| kneel_knee::gait_cycles(&series, h, &knee.series(), &p)).map_err(errors::knee)?;
    cycles_dict(py, &c, &p)
}

/// The strides between initial contacts found otherwise (`kneel gait --contacts`): `contacts_t`
/// (s, increasing, on the knee's time base; a foot switch's, a force plate's), the knee series
/// as in [`gait_cycles`]. The strides' `swing_rate_rad_s` is NaN; `events` has the contacts
/// only.
#[pyfunction]
#[pyo3(signature = (contacts_t, knee_t, knee_deg, knee_flags=None, params=None))]
pub fn strides_from_contacts<'py>(
    py: Python<'py>,
    contacts_t: &Bound<'py, PyAny>,
    knee_t: &Bound<'py, PyAny>,
    knee_deg: &Bound<'py, PyAny>,
    knee_flags: Option<&Bound<'py, PyAny>>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params_arg(params)?;
    let contacts = vec1(contacts_t, "contacts_s")?;
    increasing("contacts_s", "contact times", &contacts)?;
    let knee = knee_arg(knee_t, knee_deg, knee_flags)?;
    let (strides, rejected) = py.detach(|| kneel_knee::strides_from_contacts(&contacts, &knee.series(), &p)).map_err(errors::knee)?;
    // As `kneel gait --contacts`: the events are the contacts given.
    let events = GaitEvents { contact_s: contacts, ..GaitEvents::default() };
    cycles_dict(py, &GaitCycles { events, strides, rejected }, &p)
}

/// The default gait settings (`[gait]` of the parameter file) as a dict.
#[pyfunction]
pub fn default_gait_params(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    json::struct_to_py(py, &GaitParams::default())
}

/// A stride with only the given fields (the rest NaN), for the writers.
fn blank_stride() -> Stride {
    Stride {
        start_s: f64::NAN,
        end_s: f64::NAN,
        duration_s: f64::NAN,
        knee_contact_deg: f64::NAN,
        stance_peak_deg: f64::NAN,
        stance_peak_pct: f64::NAN,
        stance_min_deg: f64::NAN,
        stance_min_pct: f64::NAN,
        swing_peak_deg: f64::NAN,
        swing_peak_pct: f64::NAN,
        rom_deg: f64::NAN,
        swing_rate_rad_s: f64::NAN,
        cycle_deg: Vec::new(),
    }
}

/// Write the strides CSV of `kneel gait -o` (the same bytes): `strides`, a mapping of the
/// columns as `gait_cycles` returns them (`cadence_spm` is derived from `duration_s`, as the
/// command line derives it).
#[pyfunction]
pub fn write_strides_csv(py: Python<'_>, path: std::path::PathBuf, strides: &Bound<'_, PyDict>) -> PyResult<()> {
    let col = |name: &str| -> PyResult<Vec<f64>> {
        let v = strides.get_item(name)?.ok_or_else(|| PyValueError::new_err(format!("strides: no column {name:?}")))?;
        vec1(&v, &format!("strides[{name:?}]"))
    };
    let start = col("start_s")?;
    let n = start.len();
    let mut rows: Vec<Stride> = start.iter().map(|&s| Stride { start_s: s, ..blank_stride() }).collect();
    type Set = fn(&mut Stride, f64);
    let fields: [(&str, Set); 11] = [
        ("end_s", |s, v| s.end_s = v),
        ("duration_s", |s, v| s.duration_s = v),
        ("knee_contact_deg", |s, v| s.knee_contact_deg = v),
        ("stance_peak_deg", |s, v| s.stance_peak_deg = v),
        ("stance_peak_pct", |s, v| s.stance_peak_pct = v),
        ("stance_min_deg", |s, v| s.stance_min_deg = v),
        ("stance_min_pct", |s, v| s.stance_min_pct = v),
        ("swing_peak_deg", |s, v| s.swing_peak_deg = v),
        ("swing_peak_pct", |s, v| s.swing_peak_pct = v),
        ("rom_deg", |s, v| s.rom_deg = v),
        ("swing_rate_rad_s", |s, v| s.swing_rate_rad_s = v),
    ];
    for (name, set) in fields {
        let v = col(name)?;
        same_length(&format!("strides[{name:?}]"), n, "strides[\"start_s\"]", v.len())?;
        for (row, x) in rows.iter_mut().zip(v) {
            set(row, x);
        }
    }
    crate::chunk::write_file(py, path, move |w| kneel_knee::write_strides_csv(w, &rows))
}

/// Write the cycles CSV of `kneel gait --cycles` (the same bytes): each stride's start and
/// duration, s, and its knee at `points` points of the cycle (`cycles`, the rows flattened).
#[pyfunction]
pub fn write_cycles_csv(py: Python<'_>, path: std::path::PathBuf, start_s: &Bound<'_, PyAny>, duration_s: &Bound<'_, PyAny>, cycles: &Bound<'_, PyAny>, points: usize) -> PyResult<()> {
    let start = vec1(start_s, "start_s")?;
    let dur = vec1(duration_s, "duration_s")?;
    let flat = vec1(cycles, "cycles")?;
    same_length("duration_s", start.len(), "start_s", dur.len())?;
    same_length("cycles", start.len() * points, "start_s times points", flat.len())?;
    let rows: Vec<Stride> = (0..start.len())
        .map(|k| Stride { start_s: start[k], duration_s: dur[k], cycle_deg: flat[k * points..(k + 1) * points].to_vec(), ..blank_stride() })
        .collect();
    crate::chunk::write_file(py, path, move |w| kneel_knee::write_cycles_csv(w, &rows))
}

/// The gait files of a `kneel batch` recording, as texts (the same bytes): `strides.csv`,
/// `cycles.csv` and `gait.json`, and the warning the batch puts in the recording's message
/// (`implausible_cycle`). Each calibration part from `part_starts[k]` (s) to the next with its
/// hinge axis `part_hinges[k]`.
#[pyfunction]
#[pyo3(signature = (shank_t, shank_gyr, part_starts, part_hinges, knee_t, knee_deg, knee_flags=None, params=None, shank_acc=None))]
#[allow(clippy::too_many_arguments)]
pub fn gait_outputs<'py>(
    py: Python<'py>,
    shank_t: &Bound<'py, PyAny>,
    shank_gyr: &Bound<'py, PyAny>,
    part_starts: Vec<f64>,
    part_hinges: Vec<[f64; 3]>,
    knee_t: &Bound<'py, PyAny>,
    knee_deg: &Bound<'py, PyAny>,
    knee_flags: Option<&Bound<'py, PyAny>>,
    params: Option<&Bound<'py, PyAny>>,
    shank_acc: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params_arg(params)?;
    let shank = shank_arg(shank_t, shank_gyr, shank_acc)?;
    let knee = knee_arg(knee_t, knee_deg, knee_flags)?;
    let series = shank.series();
    if part_starts.len() != part_hinges.len() {
        return Err(PyValueError::new_err(format!("part_hinges: expected {} axes (one per part start), found {}", part_starts.len(), part_hinges.len())));
    }
    let parts: Vec<(f64, [f64; 3])> = part_starts.into_iter().zip(part_hinges).collect();
    let (c, texts) = py
        .detach(|| -> kneel_knee::Result<_> {
            let c = kneel_knee::gait_cycles_in_parts(&series, &parts, &knee.series(), &p)?;
            let mut strides = Vec::new();
            let mut cycles = Vec::new();
            kneel_knee::write_strides_csv(&mut strides, &c.strides).map_err(|source| kneel_knee::Error::Io { path: "strides.csv".into(), source })?;
            kneel_knee::write_cycles_csv(&mut cycles, &c.strides).map_err(|source| kneel_knee::Error::Io { path: "cycles.csv".into(), source })?;
            let json = kneel_knee::gait_report_text(&c, &p);
            Ok((c, (strides, cycles, json)))
        })
        .map_err(errors::knee)?;
    let d = PyDict::new(py);
    d.set_item("strides_csv", String::from_utf8_lossy(&texts.0).into_owned())?;
    d.set_item("cycles_csv", String::from_utf8_lossy(&texts.1).into_owned())?;
    d.set_item("json", texts.2)?;
    d.set_item("warning", kneel_knee::implausible_cycle(&c.strides))?;
    Ok(d)
}
