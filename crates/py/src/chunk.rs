//! `knee_chunk`: the knee pipeline (both inclination filters, the calibration, the knee
//! estimator) over one chunk of a long recording, returning with the outputs everything the
//! next chunk needs as JSON text — so that the chunks of one recording can run as separate
//! tasks, on separate machines, and together equal [`crate::knee::knee_angle`] on the whole
//! recording bit for bit (the causal filters only; smoothing needs the whole recording).
//! Also the CSV writers of the inclination and knee outputs (DESIGN §4), as the CLI writes
//! them, with or without the header (for the chunks after the first).

use std::io::Write;
use std::path::PathBuf;

use kneel_ekf::{ChunkState, ChunkedRun, Params};
use kneel_knee::{
    Calibration, CalibrationQuality, FusionParams, ImuCalibParams, KneeEstimator, KneeEstimatorState,
    KneeFusion, KneeFusionState, KneeSample, MountingChecker, MountingState, PaperParams, StaticWindow,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::{Deserialize, Serialize};

use crate::convert::{out1, rows3, vec1};
use crate::ekf::Columns;
use crate::knee::{
    Failure, Incl, KneeSettings, calib_dict, calibration_from, imu, knee_columns, knee_settings,
    fusion_input, incl_pair, recording, run_calibration, static_arg, window,
};
use crate::{errors, json};

/// The format tag of the state text.
const STATE_FORMAT: &str = "kneel-chunk-state/1";

/// The knee estimator's state, by method.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum KneeState {
    Fused(KneeFusionState),
    Paper(KneeEstimatorState),
}

/// Everything carried from one chunk of a recording to the next.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PairState {
    format: String,
    /// Chunks processed so far.
    chunks: u64,
    params: Params,
    fusion: FusionParams,
    paper: PaperParams,
    calibration: Calibration,
    /// The fusion's reference pose window (knee = knee0 there), s.
    reference_s: Option<[f64; 2]>,
    thigh: ChunkState,
    shank: ChunkState,
    knee: KneeState,
    /// The mounting check so far, with the settings it judges by (when the first chunk was
    /// given `mounting_block`).
    #[serde(default)]
    mounting: Option<MountingCarry>,
}

/// The mounting check carried along a chain of chunks.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MountingCarry {
    params: ImuCalibParams,
    state: MountingState,
}

/// The knee estimator being run.
#[allow(clippy::large_enum_variant)] // one per chunk run: boxing would save nothing
enum Estimator {
    Fused(KneeFusion),
    Paper(KneeEstimator),
}

impl Estimator {
    fn state(&self) -> KneeState {
        match self {
            Estimator::Fused(f) => KneeState::Fused(f.snapshot()),
            Estimator::Paper(e) => KneeState::Paper(e.snapshot()),
        }
    }
}

/// Runs the estimator over a chunk; `prev_t_s` is the time of the sample before it (None at
/// the start of the recording).
#[allow(clippy::too_many_arguments)]
fn run_knee(
    est: &mut Estimator,
    reference_s: Option<[f64; 2]>,
    prev_t_s: Option<f64>,
    t: &[f64],
    g1: &[[f64; 3]],
    g2: &[[f64; 3]],
    i1: &Incl,
    i2: &Incl,
) -> Vec<KneeSample> {
    (0..t.len())
        .map(|i| match est {
            Estimator::Fused(f) => {
                let prev = if i == 0 { prev_t_s } else { Some(t[i - 1]) };
                let dt = prev.map_or(0.0, |p| t[i] - p);
                if let Some([a, b]) = reference_s {
                    // As kneel_knee::knee_fused_with_reference.
                    f.set_reference_pose((a..=b).contains(&t[i]));
                }
                f.step(
                    dt,
                    g1[i],
                    g2[i],
                    i1.up[i],
                    i2.up[i],
                    i1.sigma_deg[i],
                    i2.sigma_deg[i],
                )
            }
            Estimator::Paper(e) => {
                e.step_with_sigma(i1.up[i], i2.up[i], i1.sigma_deg[i], i2.sigma_deg[i])
            }
        })
        .collect()
}

pub(crate) fn incl_of(c: &Columns) -> Incl {
    Incl {
        up: c.up.clone(),
        sigma_deg: c.sigma_deg.clone(),
    }
}

/// Which entry of two serialised parameter sets differs (for the error message).
fn first_difference<T: Serialize>(a: &T, b: &T) -> String {
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) =
        (serde_json::to_value(a), serde_json::to_value(b))
    else {
        return "?".into();
    };
    a.iter()
        .find(|(k, v)| b.get(*k) != Some(v))
        .map(|(k, v)| {
            format!(
                "{k} = {v} (the first chunk used {})",
                b.get(k).unwrap_or(&serde_json::Value::Null)
            )
        })
        .unwrap_or_else(|| "?".into())
}

fn check_same<T: Serialize + PartialEq>(what: &str, given: &T, stored: &T) -> PyResult<()> {
    if given != stored {
        return Err(errors::ParameterError::new_err(format!(
            "{what}: {} differs from the settings the recording's first chunk ran with; every chunk must use the same settings",
            first_difference(given, stored)
        )));
    }
    Ok(())
}

fn state_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("state: not a chunk state of kneel: {e}"))
}

/// The knee pipeline over one chunk of a recording (see the module documentation); with
/// `whole=True` the chunk is the whole recording (no state; the calibration may use the
/// default functional window, and `smooth` the offline smoothers: the inclination
/// smoother, and for the fusion its RTS smoother). `reference_s`: a window in the
/// calibration pose (knee = knee0 there) for the fusion, as `kneel batch` gives its static
/// window (kneel_knee::knee_fused_with_reference).
#[pyfunction]
#[pyo3(signature = (thigh_t, thigh_gyr, thigh_acc, shank_t, shank_gyr, shank_acc, state=None, calib=None, static_s=None, functional_s=None, method="fused", params=None, fusion_params=None, paper_params=None, calib_params=None, *, whole=false, smooth=false, reference_s=None, mounting_block=None))]
#[allow(clippy::too_many_arguments)]
pub fn knee_chunk<'py>(
    py: Python<'py>,
    thigh_t: &Bound<'py, PyAny>,
    thigh_gyr: &Bound<'py, PyAny>,
    thigh_acc: &Bound<'py, PyAny>,
    shank_t: &Bound<'py, PyAny>,
    shank_gyr: &Bound<'py, PyAny>,
    shank_acc: &Bound<'py, PyAny>,
    state: Option<&str>,
    calib: Option<&Bound<'py, PyAny>>,
    static_s: Option<&Bound<'py, PyAny>>,
    functional_s: Option<(f64, f64)>,
    method: &str,
    params: Option<&Bound<'py, PyAny>>,
    fusion_params: Option<&Bound<'py, PyAny>>,
    paper_params: Option<&Bound<'py, PyAny>>,
    calib_params: Option<&Bound<'py, PyAny>>,
    whole: bool,
    smooth: bool,
    reference_s: Option<&Bound<'py, PyAny>>,
    mounting_block: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let static_s = static_arg(static_s, "static_s")?;
    // "auto": the standing window that static_s="auto" finds.
    let reference_arg = static_arg(reference_s, "reference_s")?;
    if matches!(reference_arg, Some(StaticWindow::Auto)) && !matches!(static_s, Some(StaticWindow::Auto)) {
        return Err(PyValueError::new_err(
            "reference_s: \"auto\" is the window static_s=\"auto\" finds; give static_s=\"auto\" or the reference window's times",
        ));
    }
    if matches!(static_s, Some(StaticWindow::Auto)) && !whole {
        return Err(PyValueError::new_err(
            "static_s: \"auto\" looks for the standing window in the whole recording (whole=True); for a chain of chunks give its times",
        ));
    }
    let reference = match reference_arg {
        Some(StaticWindow::Range(w)) => Some(w),
        _ => None,
    };
    if whole && state.is_some() {
        return Err(PyTypeError::new_err(
            "whole=True is a recording in one piece: give no state",
        ));
    }
    if smooth && !whole {
        return Err(PyValueError::new_err(
            "smooth: the offline smoother runs forward and backward over the whole recording and cannot be chunked; use whole=True (one chunk) or the causal filter",
        ));
    }
    let settings = knee_settings(method, params, fusion_params, paper_params, calib_params)?;
    let smoothed = settings.estimator(true);
    let KneeSettings { fused, p, fp, pp, cp } = settings;
    let th = imu("thigh", thigh_t, thigh_gyr, thigh_acc)?;
    let sh = imu("shank", shank_t, shank_gyr, shank_acc)?;
    if th.t_s.is_empty() {
        return Err(PyValueError::new_err(
            "thigh.t_s: expected a chunk of at least one sample, found none",
        ));
    }
    let last_t = th.t_s[th.t_s.len() - 1];
    let calib = calib.filter(|c| !c.is_none());

    // The first chunk: how to calibrate; later chunks: the state (which has the calibration).
    let prior: Option<PairState> = match state {
        Some(text) => {
            if calib.is_some()
                || static_s.is_some()
                || functional_s.is_some()
                || reference.is_some()
            {
                return Err(PyTypeError::new_err(
                    "a later chunk takes its calibration and reference window from state: give no calib, static_s, functional_s or reference_s",
                ));
            }
            let s: PairState = serde_json::from_str(text).map_err(state_error)?;
            if s.format != STATE_FORMAT {
                return Err(state_error(format!(
                    "format {:?}, expected {STATE_FORMAT:?}",
                    s.format
                )));
            }
            let stored_fused = matches!(s.knee, KneeState::Fused(_));
            if stored_fused != fused {
                return Err(PyValueError::new_err(format!(
                    "method: the recording's first chunk ran the {} estimator, found {method:?}",
                    if stored_fused { "fused" } else { "paper" }
                )));
            }
            check_same("params", &p, &s.params)?;
            // The fusion's gyro range and sample timing are not stored: they are the
            // inclination filter's.
            let stored = FusionParams {
                gyro_range_dps: s.params.gyro_range_dps,
                gyro_samples_are_means: s.params.samples_are_means(),
                ..s.fusion
            };
            check_same("fusion_params", &fp, &stored)?;
            check_same("paper_params", &pp, &s.paper)?;
            if let Some(m) = &s.mounting {
                check_same("calib_params", &cp, &m.params)?;
            }
            if mounting_block.is_some() {
                return Err(PyTypeError::new_err(
                    "mounting_block: the first chunk starts the mounting check, later ones carry it in state",
                ));
            }
            Some(s)
        }
        None => None,
    };
    if whole && mounting_block.is_some() {
        return Err(PyTypeError::new_err(
            "mounting_block: a whole recording is checked whole (its block is its own); give it to the first of a chain of chunks",
        ));
    }
    let prior_mounting = prior.as_ref().and_then(|s| s.mounting.clone());
    let given = match (&prior, calib, static_s) {
        (Some(_), _, _) => None,
        (None, Some(c), None) => Some(calibration_from(c)?),
        (None, None, Some(_)) => None,
        (None, Some(_), Some(_)) => {
            return Err(PyTypeError::new_err(
                "give either calib or static_s (to calibrate from the IMUs), not both",
            ));
        }
        (None, None, None) => {
            return Err(PyTypeError::new_err(
                "the first chunk needs calib (a Calibration) or static_s (a still standing window, s)",
            ));
        }
    };
    let st = static_s;
    let fw = window(functional_s, "functional_s")?;
    if let (Some(StaticWindow::Range(st)), false) = (st, whole) {
        // The calibration must see exactly the samples it would see in the whole recording.
        let Some(fw) = fw else {
            return Err(PyValueError::new_err(
                "functional_s: calibrating from the first chunk needs an explicit functional window (by default it is everything after the static window, which a chunk cannot see); or give calib",
            ));
        };
        let end = st[1].max(fw[1]);
        if last_t <= end {
            return Err(PyValueError::new_err(format!(
                "first chunk: ends at {last_t} s, before the end of the calibration windows ({end} s); make the first chunk longer"
            )));
        }
    }

    let (t1, g1, a1, t2, g2, a2) = (
        &th.t_s[..],
        th.gyro.rows(),
        th.accel.rows(),
        &sh.t_s[..],
        sh.gyro.rows(),
        sh.accel.rows(),
    );
    type Done = (
        Columns,
        Columns,
        Vec<KneeSample>,
        Calibration,
        Option<CalibrationQuality>,
        Option<PairState>,
        Option<kneel_knee::MountingReport>,
    );
    let r = py.detach(|| -> Result<Done, Failure> {
        let mut c1 = Columns::with_capacity(t1.len());
        let mut c2 = Columns::with_capacity(t2.len());
        let mut reference = prior.as_ref().map_or(reference, |s| s.reference_s);
        let (run1, run2, calibration, quality, mut est, prev_t, chunks) = match prior {
            None => {
                let (run1, run2) = if whole {
                    // The batch filter (or smoother) over the whole recording, as `knee_angle`.
                    (c1, c2) = incl_pair((t1, g1, a1), (t2, g2, a2), &p, smooth)?;
                    (None, None)
                } else {
                    let run1 = ChunkedRun::first(t1, g1, a1, &p, |o| c1.push(&o))
                        .map_err(|e| Failure::Ekf("thigh", e))?;
                    let run2 = ChunkedRun::first(t2, g2, a2, &p, |o| c2.push(&o))
                        .map_err(|e| Failure::Ekf("shank", e))?;
                    (Some(run1), Some(run2))
                };
                let (i1, i2) = (incl_of(&c1), incl_of(&c2));
                let (c, q) = match (&given, st) {
                    (Some(c), _) => (c.clone(), None),
                    (None, Some(st)) => {
                        let (c, q) =
                            run_calibration(t1, g1, a1, &i1, g2, a2, t2, &i2, st, fw, &cp)?;
                        if matches!(reference_arg, Some(StaticWindow::Auto)) {
                            reference = Some(st.reference(&q));
                        }
                        (c, Some(q))
                    }
                    (None, None) => unreachable_calibration()?,
                };
                let est = if fused {
                    Estimator::Fused(KneeFusion::new(&c, fp).map_err(Failure::Knee)?)
                } else {
                    Estimator::Paper(KneeEstimator::new(&c, pp).map_err(Failure::Knee)?)
                };
                (run1, run2, c, q, est, None, 0)
            }
            Some(s) => {
                let rebuild = |seg: &'static str, st: &ChunkState| {
                    ChunkedRun::from_state(p.clone(), st).map_err(|e| Failure::Ekf(seg, e))
                };
                let (mut run1, mut run2) =
                    (rebuild("thigh", &s.thigh)?, rebuild("shank", &s.shank)?);
                run1.next(t1, g1, a1, |o| c1.push(&o))
                    .map_err(|e| Failure::Ekf("thigh", e))?;
                run2.next(t2, g2, a2, |o| c2.push(&o))
                    .map_err(|e| Failure::Ekf("shank", e))?;
                let est = match &s.knee {
                    KneeState::Fused(k) => Estimator::Fused(
                        KneeFusion::from_snapshot(&s.calibration, fp, k).map_err(Failure::Knee)?,
                    ),
                    KneeState::Paper(k) => Estimator::Paper(
                        KneeEstimator::from_snapshot(&s.calibration, pp, k)
                            .map_err(Failure::Knee)?,
                    ),
                };
                (
                    Some(run1),
                    Some(run2),
                    s.calibration,
                    None,
                    est,
                    Some(s.thigh.last_t_s),
                    s.chunks,
                )
            }
        };
        let (i1, i2) = (incl_of(&c1), incl_of(&c2));
        kneel_knee::check_pair(&recording(t1, g1, a1, &i1), &recording(t2, g2, a2, &i2))
            .map_err(Failure::Knee)?;
        let knee = if whole && smooth && fused {
            // The fusion's RTS smoother over the whole recording, as `kneel batch`.
            let input = fusion_input(t1, g1, g2, &i1, &i2);
            smoothed.run(&input, &calibration, reference).map_err(Failure::Knee)?
        } else {
            run_knee(&mut est, reference, prev_t, t1, g1, g2, &i1, &i2)
        };
        // A whole recording is checked as `kneel batch` checks it; a chain of chunks carries
        // the check in its state (from the first chunk's `mounting_block`), to be finished
        // after the last (`mounting_report`).
        let (th_rec, sh_rec) = (recording(t1, g1, a1, &i1), recording(t2, g2, a2, &i2));
        let mut carry = None;
        let mounting = if whole {
            let check = kneel_knee::check_mounting(&th_rec, &sh_rec, &calibration, &cp).map_err(Failure::Knee)?;
            Some(check.report(&cp))
        } else {
            let checker = match (prior_mounting, mounting_block) {
                (Some(m), _) => Some((MountingChecker::from_state(&calibration, &m.params, m.state).map_err(Failure::Knee)?, m.params)),
                (None, Some(block)) if chunks == 0 => Some((MountingChecker::new(&calibration, &cp, block).map_err(Failure::Knee)?, cp)),
                _ => None,
            };
            if let Some((mut c, params)) = checker {
                c.push(&th_rec, &sh_rec);
                carry = Some(MountingCarry { params, state: c.state().clone() });
            }
            None
        };
        let next = match (run1, run2) {
            (Some(run1), Some(run2)) => Some(PairState {
                format: STATE_FORMAT.into(),
                chunks: chunks + 1,
                params: p.clone(),
                fusion: fp,
                paper: pp,
                calibration: calibration.clone(),
                reference_s: reference,
                thigh: run1.state(),
                shank: run2.state(),
                knee: est.state(),
                mounting: carry,
            }),
            _ => None,
        };
        Ok((c1, c2, knee, calibration, quality, next, mounting))
    });
    let (c1, c2, knee, calibration, quality, next, mounting) = r.map_err(Failure::into_py)?;
    let text = match &next {
        Some(n) => Some(
            serde_json::to_string(n)
                .map_err(|e| errors::FilterError::new_err(format!("chunk state: {e}")))?,
        ),
        None => None,
    };
    let d = PyDict::new(py);
    d.set_item("t_s", out1(py, th.t_s.clone()))?;
    d.set_item("thigh", c1.into_dict(py, None)?)?;
    d.set_item("shank", c2.into_dict(py, None)?)?;
    let k = PyDict::new(py);
    knee_columns(py, &k, &knee)?;
    d.set_item("knee", k)?;
    d.set_item("calibration", calib_dict(py, &calibration)?)?;
    d.set_item("quality", quality.map(|q| json::struct_to_py(py, &q)).transpose()?)?;
    d.set_item("mounting", mounting.map(|m| json::struct_to_py(py, &m)).transpose()?)?;
    d.set_item("chunks", next.as_ref().map_or(1, |n| n.chunks))?;
    d.set_item("state", text)?;
    Ok(d)
}

/// The mounting check of a chain of chunks, finished after its last chunk: the report (as
/// `kneel batch` writes it) from the last chunk's `state`, or None when its first chunk was
/// given no `mounting_block`.
#[pyfunction]
pub fn mounting_report<'py>(py: Python<'py>, state: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    let s: PairState = serde_json::from_str(state).map_err(state_error)?;
    let Some(m) = s.mounting else { return Ok(None) };
    let checker = MountingChecker::from_state(&s.calibration, &m.params, m.state).map_err(errors::knee)?;
    let report = py.detach(|| checker.finish().report(&m.params));
    json::struct_to_py(py, &report).map(Some)
}

/// The block of the mounting check's still stretches for a recording's sample times `t_s`
/// (half a second at its median step), to give the first of its chunks (`mounting_block`).
#[pyfunction]
pub fn mounting_block(t_s: &Bound<'_, PyAny>) -> PyResult<usize> {
    let t = vec1(t_s, "t_s")?;
    Ok(kneel_knee::still_block(&t))
}

/// Checked before the GIL is released: the first chunk has a calibration or a static window.
fn unreachable_calibration<T>() -> Result<T, Failure> {
    Err(Failure::Knee(kneel_knee::Error::InvalidParameter {
        name: "static_s".into(),
        found: f64::NAN,
        expected: "a still standing window when no calibration is given".into(),
    }))
}

/// Integers of a 1-D array (through `tolist`).
fn ints<T: TryFrom<u64>>(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<T>> {
    let plain = if obj.hasattr("tolist")? {
        obj.call_method0("tolist")?
    } else {
        obj.clone()
    };
    let bad = || {
        PyTypeError::new_err(format!(
            "{name}: expected a 1-D array of non-negative integers of at most {} bits",
            8 * std::mem::size_of::<T>()
        ))
    };
    let wide: Vec<u64> = plain.extract().map_err(|_| bad())?;
    let v: Vec<T> = wide
        .into_iter()
        .map(T::try_from)
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    if v.len() != n {
        return Err(PyValueError::new_err(format!(
            "{name}: expected {n} samples (the length of t_s), found {}",
            v.len()
        )));
    }
    Ok(v)
}

fn floats(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let v = vec1(obj, name)?;
    if v.len() != n {
        return Err(PyValueError::new_err(format!(
            "{name}: expected {n} samples (the length of t_s), found {}",
            v.len()
        )));
    }
    Ok(v)
}

pub(crate) fn write_file(
    py: Python<'_>,
    path: PathBuf,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()> + Send,
) -> PyResult<()> {
    py.detach(|| {
        let file = std::fs::File::create(&path)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 16, file);
        body(&mut w)?;
        w.flush()
    })
    .map_err(|e| errors::io_error(&path, &e))
}

/// Write an inclination CSV (`t,roll_deg,pitch_deg,seq,up_x,up_y,up_z,sigma_deg,flags`, to the
/// precision `kneel incline` prints); `header=False` for a continuation.
#[pyfunction]
#[pyo3(signature = (path, t_s, roll_deg, pitch_deg, seq, up, sigma_deg, flags, *, header=true))]
#[allow(clippy::too_many_arguments)]
pub fn write_inclination_csv(
    py: Python<'_>,
    path: PathBuf,
    t_s: &Bound<'_, PyAny>,
    roll_deg: &Bound<'_, PyAny>,
    pitch_deg: &Bound<'_, PyAny>,
    seq: &Bound<'_, PyAny>,
    up: &Bound<'_, PyAny>,
    sigma_deg: &Bound<'_, PyAny>,
    flags: &Bound<'_, PyAny>,
    header: bool,
) -> PyResult<()> {
    let t = vec1(t_s, "t_s")?;
    let n = t.len();
    let roll = floats(roll_deg, "roll_deg", n)?;
    let pitch = floats(pitch_deg, "pitch_deg", n)?;
    let seq: Vec<u16> = ints(seq, "seq", n)?;
    let up = rows3(up, "up")?;
    if up.len() != n {
        return Err(PyValueError::new_err(format!(
            "up: expected {n} samples (the length of t_s), found {}",
            up.len()
        )));
    }
    let sigma = floats(sigma_deg, "sigma_deg", n)?;
    let flags: Vec<u16> = ints(flags, "flags", n)?;
    let up = up.rows();
    write_file(py, path, |w| {
        if header {
            writeln!(w, "t,roll_deg,pitch_deg,seq,up_x,up_y,up_z,sigma_deg,flags")?;
        }
        // Rows formatted into a block of our own, handed on 64 KiB at a time (as `kneel incline`).
        let f = kneel_knee::Fixed;
        let mut block = Vec::with_capacity((1 << 16) + 256);
        for i in 0..n {
            let u = up[i];
            writeln!(
                block,
                "{},{},{},{},{},{},{},{},{}",
                f(t[i], 6), f(roll[i], 5), f(pitch[i], 5), seq[i], f(u[0], 8), f(u[1], 8), f(u[2], 8), f(sigma[i], 5), flags[i]
            )?;
            if block.len() >= 1 << 16 {
                w.write_all(&block)?;
                block.clear();
            }
        }
        w.write_all(&block)
    })
}

/// Write a knee CSV (`t,knee_deg,sigma_deg,observability,flags`, to the precision
/// `kneel angle` prints); `header=False` for a continuation.
#[pyfunction]
#[pyo3(signature = (path, t_s, knee_deg, sigma_deg, observability, flags, *, header=true))]
#[allow(clippy::too_many_arguments)]
pub fn write_knee_csv(
    py: Python<'_>,
    path: PathBuf,
    t_s: &Bound<'_, PyAny>,
    knee_deg: &Bound<'_, PyAny>,
    sigma_deg: &Bound<'_, PyAny>,
    observability: &Bound<'_, PyAny>,
    flags: &Bound<'_, PyAny>,
    header: bool,
) -> PyResult<()> {
    let t = vec1(t_s, "t_s")?;
    let n = t.len();
    let knee = floats(knee_deg, "knee_deg", n)?;
    let sigma = floats(sigma_deg, "sigma_deg", n)?;
    let obs = floats(observability, "observability", n)?;
    let flags: Vec<u32> = ints(flags, "flags", n)?;
    // The rows as the CLI writes them (one formatter for both).
    let samples: Vec<kneel_knee::KneeSample> = (0..n)
        .map(|i| kneel_knee::KneeSample {
            knee_deg: knee[i],
            sigma_deg: sigma[i],
            observability: obs[i],
            flags: kneel_knee::KneeFlags(flags[i]),
        })
        .collect();
    write_file(py, path, |w| {
        if header {
            writeln!(w, "{}", kneel_knee::KNEE_CSV_HEADER)?;
        }
        kneel_knee::write_knee_rows(w, &t, &samples).map_err(std::io::Error::other)
    })
}

/// Parse TOML text (a `kneel.toml` recording manifest) into plain Python values.
#[pyfunction]
pub fn parse_toml<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    let v: toml::Value = toml::from_str(text).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let j = serde_json::to_value(v).map_err(|e| PyValueError::new_err(e.to_string()))?;
    json::to_py(py, &j)
}
