//! `calibrate` and `knee_angle` (kneel-knee), each running the inclination filter on both
//! IMUs first, as the CLI does.

use kneel_ekf::Params;
use kneel_knee::{
    Calibration, CalibrationQuality, FusionInput, FusionParams, ImuCalibParams, ImuRecording,
    KneeSample, PaperParams, StaticWindow,
};
use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{Rows3, out1, rows3, vec1};
use crate::ekf::Columns;
use crate::{errors, json};

/// Failures inside the GIL-free part, turned into exceptions afterwards.
#[derive(Debug)]
pub(crate) enum Failure {
    Ekf(&'static str, kneel_ekf::Error),
    Knee(kneel_knee::Error),
}

impl Failure {
    pub(crate) fn into_py(self) -> PyErr {
        match self {
            Failure::Ekf(seg, e) => errors::ekf_in(&format!("{seg}: "), e),
            Failure::Knee(e) => errors::knee(e),
        }
    }
}

/// One IMU's arrays as given.
pub(crate) struct Imu<'py> {
    pub(crate) t_s: Vec<f64>,
    pub(crate) gyro: Rows3<'py>,
    pub(crate) accel: Rows3<'py>,
}

pub(crate) fn imu<'py>(
    seg: &str,
    t: &Bound<'py, PyAny>,
    gyr: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
) -> PyResult<Imu<'py>> {
    let gyro = rows3(gyr, &format!("{seg}.gyro_rad_s"))?;
    let accel = rows3(acc, &format!("{seg}.accel_m_s2"))?;
    let t_s = vec1(t, &format!("{seg}.t_s"))?;
    if gyro.len() != t_s.len() || accel.len() != t_s.len() {
        return Err(PyValueError::new_err(format!(
            "{seg}: expected gyro_rad_s and accel_m_s2 with {} samples (the length of t_s), found {} and {}",
            t_s.len(),
            gyro.len(),
            accel.len()
        )));
    }
    Ok(Imu { t_s, gyro, accel })
}

/// Up vectors and σ of one IMU.
pub(crate) struct Incl {
    pub(crate) up: Vec<[f64; 3]>,
    pub(crate) sigma_deg: Vec<f64>,
}

/// What is kept of a filter's outputs, sample by sample: `up` and σ ([`Incl`], what the knee
/// takes), or every column ([`Columns`], what the inclination CSVs hold).
pub(crate) trait Keep: Send {
    fn with_capacity(n: usize) -> Self;
    fn keep(&mut self, o: &kneel_ekf::Output);
}

impl Keep for Incl {
    fn with_capacity(n: usize) -> Self {
        Incl { up: Vec::with_capacity(n), sigma_deg: Vec::with_capacity(n) }
    }
    fn keep(&mut self, o: &kneel_ekf::Output) {
        self.up.push(o.up);
        self.sigma_deg.push(o.sigma_deg);
    }
}

impl Keep for Columns {
    fn with_capacity(n: usize) -> Self {
        Columns::with_capacity(n)
    }
    fn keep(&mut self, o: &kneel_ekf::Output) {
        self.push(o);
    }
}

/// One unit's samples: time, gyro, accelerometer.
pub(crate) type Unit<'a> = (&'a [f64], &'a [[f64; 3]], &'a [[f64; 3]]);

/// [`incl_with`] on the thigh and the shank, one thread each (the two filters are independent,
/// as in the CLI), keeping what `K` keeps of the outputs. With both refused, the thigh's error
/// is the one reported, as when they ran one after the other. The smoothers with a thread
/// budget of one run in one thread's vector lanes instead ([`smooth_pair_in_lanes`]). The
/// same outputs, bit for bit, whichever way they run.
pub(crate) fn incl_pair<K: Keep>(thigh: Unit<'_>, shank: Unit<'_>, p: &Params, smooth: bool) -> Result<(K, K), Failure> {
    if smoothers_in_lanes(smooth) {
        let mut kept = [thigh, shank].map(|u| K::with_capacity(u.0.len()));
        smooth_pair_in_lanes(thigh, shank, p, |k, o| kept[k].keep(&o))?;
        let [i1, i2] = kept;
        return Ok((i1, i2));
    }
    pair_on_threads(
        || incl_with("thigh", thigh.0, thigh.1, thigh.2, p, smooth),
        || incl_with("shank", shank.0, shank.1, shank.2, p, smooth),
    )
}

/// Whether the two units' filters take [`smooth_pair_in_lanes`] instead of a thread each:
/// smoothers with a budget of one thread, where the lanes beat one unit after the other (two
/// causal filters gain nothing from them).
pub(crate) fn smoothers_in_lanes(smooth: bool) -> bool {
    smooth && thread_budget() < 2
}

/// The thigh's and the shank's smoothers on this thread, their four filters (each unit's
/// forward and backward) stepped side by side in the vector lanes (`kneel_ekf::smooth_many_into`,
/// the outputs of `smooth_into` bit for bit; `sink(0, …)` the thigh's, `sink(1, …)` the
/// shank's): with one thread for both units, faster than one after the other. The thigh's
/// error wins, as one after the other.
pub(crate) fn smooth_pair_in_lanes(
    thigh: Unit<'_>,
    shank: Unit<'_>,
    p: &Params,
    sink: impl FnMut(usize, kneel_ekf::Output),
) -> Result<(), Failure> {
    let recs = [thigh, shank].map(|(t_s, gyro_rad_s, accel_m_s2)| kneel_ekf::Recording { t_s, gyro_rad_s, accel_m_s2 });
    kneel_ekf::smooth_many_into(&recs, p, sink).map_err(|e| match e {
        kneel_ekf::Error::InRecording { index, source } => Failure::Ekf(if index == 0 { "thigh" } else { "shank" }, *source),
        e => Failure::Ekf("thigh", e),
    })
}

/// `first` on this thread and `second` on another, both to completion; `first`'s error wins.
/// With a thread budget of one (`RAYON_NUM_THREADS=1`, or one core), one after the other.
pub(crate) fn pair_on_threads<A: Send, B: Send>(
    first: impl FnOnce() -> Result<A, Failure>,
    second: impl FnOnce() -> Result<B, Failure> + Send,
) -> Result<(A, B), Failure> {
    if thread_budget() < 2 {
        let a = first()?;
        return Ok((a, second()?));
    }
    std::thread::scope(|s| {
        let other = s.spawn(second);
        let a = first();
        let b = other.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        Ok((a?, b?))
    })
}

/// The threads the package's calls may use: rayon's pool size (`RAYON_NUM_THREADS`, else the
/// machine's cores), which the decoder uses too.
pub(crate) fn thread_budget() -> usize {
    rayon::current_num_threads()
}

/// The offline smoother, its backward and forward filters on two threads at once
/// (`kneel_ekf::smooth_into_two_threads`, the same outputs) when the budget has two for each of
/// the `share` smoothers that run side by side (`kneel_ekf::smoother_threads`), else on this
/// thread.
pub(crate) fn smooth_into(
    t_s: &[f64],
    g: &[[f64; 3]],
    a: &[[f64; 3]],
    p: &Params,
    share: usize,
    sink: impl FnMut(kneel_ekf::Output),
) -> Result<(), kneel_ekf::Error> {
    if kneel_ekf::smoother_threads(thread_budget(), share) == 2 {
        kneel_ekf::smooth_into_two_threads(t_s, g, a, p, sink)
    } else {
        kneel_ekf::smooth_into(t_s, g, a, p, sink)
    }
}

/// The inclination filter, or with `smooth` the offline smoother, reduced to what `K` keeps.
fn incl_with<K: Keep>(
    seg: &'static str,
    t_s: &[f64],
    g: &[[f64; 3]],
    a: &[[f64; 3]],
    p: &Params,
    smooth: bool,
) -> Result<K, Failure> {
    let mut kept = K::with_capacity(t_s.len());
    let sink = |o: kneel_ekf::Output| kept.keep(&o);
    let r = if smooth {
        // Thigh and shank side by side (`incl_pair`).
        smooth_into(t_s, g, a, p, 2, sink)
    } else {
        kneel_ekf::incline_into(t_s, g, a, p, sink)
    };
    r.map_err(|e| Failure::Ekf(seg, e))?;
    Ok(kept)
}

/// The settings of the knee functions, parsed from their Python arguments.
pub(crate) struct KneeSettings {
    /// The fused estimator (else the paper's).
    pub(crate) fused: bool,
    pub(crate) p: Params,
    pub(crate) fp: FusionParams,
    pub(crate) pp: PaperParams,
    pub(crate) cp: ImuCalibParams,
}

impl KneeSettings {
    /// The knee crate's estimator; `smooth`: the fusion's RTS smoother (the paper estimator
    /// has nothing to smooth).
    pub(crate) fn estimator(&self, smooth: bool) -> kneel_knee::Estimator {
        if self.fused {
            kneel_knee::Estimator::Fused { params: self.fp, smooth }
        } else {
            kneel_knee::Estimator::Paper(self.pp)
        }
    }
}

pub(crate) fn knee_settings(
    method: &str,
    params: Option<&Bound<'_, PyAny>>,
    fusion_params: Option<&Bound<'_, PyAny>>,
    paper_params: Option<&Bound<'_, PyAny>>,
    calib_params: Option<&Bound<'_, PyAny>>,
) -> PyResult<KneeSettings> {
    let fused = match method {
        "fused" => true,
        "paper" => false,
        other => {
            return Err(PyValueError::new_err(format!(
                "method: expected \"fused\" or \"paper\", found {other:?}"
            )));
        }
    };
    let p = crate::ekf::params(params, None)?;
    let mut fp: FusionParams = json::build(
        &FusionParams::default(),
        fusion_params,
        None,
        "fusion_params",
    )?;
    // A gyro sample at or beyond the range is missing for the fusion as for the filter.
    fp.gyro_range_dps = p.gyro_range_dps;
    fp.gyro_samples_are_means = p.samples_are_means();
    let pp: PaperParams = json::build(&PaperParams::default(), paper_params, None, "paper_params")?;
    let cp: ImuCalibParams = json::build(
        &ImuCalibParams::default(),
        calib_params,
        None,
        "calib_params",
    )?;
    Ok(KneeSettings {
        fused,
        p,
        fp,
        pp,
        cp,
    })
}

pub(crate) fn window(w: Option<(f64, f64)>, name: &str) -> PyResult<Option<[f64; 2]>> {
    match w {
        None => Ok(None),
        Some((a, b)) if a.is_finite() && b.is_finite() && a < b => Ok(Some([a, b])),
        Some((a, b)) => Err(PyValueError::new_err(format!(
            "{name}: expected (start_s, end_s) with start < end, found ({a}, {b})"
        ))),
    }
}

/// Read a static window argument (None or Python None: not given).
/// A string is `"auto"` (`kneel_knee::find_standing`, as `kneel calibrate --static auto`), else
/// a `(start_s, end_s)` pair.
pub(crate) fn static_arg(obj: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<StaticWindow>> {
    let Some(o) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    if let Ok(text) = o.extract::<String>() {
        if text.trim().eq_ignore_ascii_case("auto") {
            return Ok(Some(StaticWindow::Auto));
        }
        return Err(PyValueError::new_err(format!(
            "{name}: expected a (start_s, end_s) window or \"auto\", found {text:?}"
        )));
    }
    let w: (f64, f64) = o.extract().map_err(|_| {
        PyTypeError::new_err(format!("{name}: expected a (start_s, end_s) window or \"auto\""))
    })?;
    Ok(window(Some(w), name)?.map(StaticWindow::Range))
}

pub(crate) fn calibration_from(obj: &Bound<'_, PyAny>) -> PyResult<Calibration> {
    let v = json::to_json(obj, "calib")?;
    let c: Calibration = serde_json::from_value(v)
        .map_err(|e| errors::CalibrationError::new_err(format!("calib: {e}")))?;
    c.validate().map_err(errors::knee)?;
    Ok(c)
}

pub(crate) fn calib_dict<'py>(py: Python<'py>, c: &Calibration) -> PyResult<Bound<'py, PyAny>> {
    json::struct_to_py(py, c)
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn run_calibration(
    t1: &[f64],
    g1: &[[f64; 3]],
    a1: &[[f64; 3]],
    up1: &Incl,
    g2: &[[f64; 3]],
    a2: &[[f64; 3]],
    t2: &[f64],
    up2: &Incl,
    static_s: StaticWindow,
    functional_s: Option<[f64; 2]>,
    cp: &ImuCalibParams,
) -> Result<(Calibration, CalibrationQuality), Failure> {
    static_s
        .calibrate(&recording(t1, g1, a1, up1), &recording(t2, g2, a2, up2), functional_s, cp)
        .map_err(Failure::Knee)
}

/// One IMU's samples with its inclination, as the knee crate takes them.
pub(crate) fn recording<'a>(
    t: &'a [f64],
    g: &'a [[f64; 3]],
    a: &'a [[f64; 3]],
    inc: &'a Incl,
) -> ImuRecording<'a> {
    ImuRecording {
        t_s: t,
        gyro_rad_s: g,
        accel_m_s2: a,
        up: &inc.up,
    }
}

/// The fusion's input: the thigh's time axis, both gyros, both inclinations with their σ.
pub(crate) fn fusion_input<'a>(
    t: &'a [f64],
    g1: &'a [[f64; 3]],
    g2: &'a [[f64; 3]],
    i1: &'a Incl,
    i2: &'a Incl,
) -> FusionInput<'a> {
    FusionInput {
        t_s: t,
        gyro_thigh_rad_s: g1,
        gyro_shank_rad_s: g2,
        up_thigh: &i1.up,
        up_shank: &i2.up,
        sigma_thigh_deg: Some(&i1.sigma_deg),
        sigma_shank_deg: Some(&i2.sigma_deg),
    }
}

/// The hinge calibration from the IMUs alone (kneel_knee::calibrate_imu_only).
#[pyfunction]
#[pyo3(signature = (thigh_t, thigh_gyr, thigh_acc, shank_t, shank_gyr, shank_acc, static_s, functional_s=None, params=None, calib_params=None))]
#[allow(clippy::too_many_arguments)]
pub fn calibrate<'py>(
    py: Python<'py>,
    thigh_t: &Bound<'py, PyAny>,
    thigh_gyr: &Bound<'py, PyAny>,
    thigh_acc: &Bound<'py, PyAny>,
    shank_t: &Bound<'py, PyAny>,
    shank_gyr: &Bound<'py, PyAny>,
    shank_acc: &Bound<'py, PyAny>,
    static_s: &Bound<'py, PyAny>,
    functional_s: Option<(f64, f64)>,
    params: Option<&Bound<'py, PyAny>>,
    calib_params: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let p = crate::ekf::params(params, None)?;
    let cp: ImuCalibParams = json::build(
        &ImuCalibParams::default(),
        calib_params,
        None,
        "calib_params",
    )?;
    let st = static_arg(Some(static_s), "static_s")?.ok_or_else(|| {
        PyTypeError::new_err("static_s: expected a (start_s, end_s) window or \"auto\", found None")
    })?;
    let fw = window(functional_s, "functional_s")?;
    let th = imu("thigh", thigh_t, thigh_gyr, thigh_acc)?;
    let sh = imu("shank", shank_t, shank_gyr, shank_acc)?;
    let (t1, g1, a1, t2, g2, a2) = (
        &th.t_s[..],
        th.gyro.rows(),
        th.accel.rows(),
        &sh.t_s[..],
        sh.gyro.rows(),
        sh.accel.rows(),
    );
    let r = py.detach(|| {
        let (i1, i2) = incl_pair((t1, g1, a1), (t2, g2, a2), &p, false)?;
        run_calibration(t1, g1, a1, &i1, g2, a2, t2, &i2, st, fw, &cp)
    });
    let (c, q) = r.map_err(Failure::into_py)?;
    Ok((calib_dict(py, &c)?, json::struct_to_py(py, &q)?))
}

/// One part of a knee-angle result with its own calibration.
struct PartOut {
    range: std::ops::Range<usize>,
    calib: Calibration,
    quality: Option<CalibrationQuality>,
    mounting: kneel_knee::MountingReport,
}

/// A part to compute: its samples, calibration, quality (IMU-only) and reference window.
type PartPlan = (std::ops::Range<usize>, Calibration, Option<CalibrationQuality>, Option<[f64; 2]>);

/// The knee angle, paper estimator or gyro-aided fusion. `static_windows` (with
/// `functional_windows`, one per window, or None): several standing windows, each calibrating
/// the part of the recording from its start to the next one's (`kneel angle --static A:B
/// --static C:D`, kneel_knee::calibration_parts). `inclinations`: also every column of both
/// units' inclination outputs (`thigh`, `shank`), as `kneel batch` writes them.
#[pyfunction]
#[pyo3(signature = (thigh_t, thigh_gyr, thigh_acc, shank_t, shank_gyr, shank_acc, calib=None, static_s=None, functional_s=None, method="fused", params=None, fusion_params=None, paper_params=None, calib_params=None, smooth=true, *, static_windows=None, functional_windows=None, inclinations=false))]
#[allow(clippy::too_many_arguments)]
pub fn knee_angle<'py>(
    py: Python<'py>,
    thigh_t: &Bound<'py, PyAny>,
    thigh_gyr: &Bound<'py, PyAny>,
    thigh_acc: &Bound<'py, PyAny>,
    shank_t: &Bound<'py, PyAny>,
    shank_gyr: &Bound<'py, PyAny>,
    shank_acc: &Bound<'py, PyAny>,
    calib: Option<&Bound<'py, PyAny>>,
    static_s: Option<&Bound<'py, PyAny>>,
    functional_s: Option<(f64, f64)>,
    method: &str,
    params: Option<&Bound<'py, PyAny>>,
    fusion_params: Option<&Bound<'py, PyAny>>,
    paper_params: Option<&Bound<'py, PyAny>>,
    calib_params: Option<&Bound<'py, PyAny>>,
    smooth: bool,
    static_windows: Option<Vec<(f64, f64)>>,
    functional_windows: Option<Vec<(f64, f64)>>,
    inclinations: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let static_s = static_arg(static_s, "static_s")?;
    let settings = knee_settings(method, params, fusion_params, paper_params, calib_params)?;
    let estimator = settings.estimator(smooth);
    let (p, cp) = (settings.p, settings.cp);
    let calib = calib.filter(|c| !c.is_none());
    if static_windows.is_some() && (calib.is_some() || static_s.is_some() || functional_s.is_some()) {
        return Err(PyTypeError::new_err(
            "static_windows: several standing windows calibrate the recording part by part; give no calib, static_s or functional_s with them",
        ));
    }
    if functional_windows.is_some() && static_windows.is_none() {
        return Err(PyTypeError::new_err("functional_windows: only with static_windows"));
    }
    let windows: Option<Vec<[f64; 2]>> = static_windows.map(|w| w.into_iter().map(|(a, b)| [a, b]).collect());
    let functionals: Option<Vec<[f64; 2]>> = functional_windows.map(|w| w.into_iter().map(|(a, b)| [a, b]).collect());
    let given = match (calib, static_s, &windows) {
        (Some(c), None, None) => Some(calibration_from(c)?),
        (None, Some(_), None) | (None, None, Some(_)) => None,
        (Some(_), Some(_), _) => {
            return Err(PyTypeError::new_err(
                "give either calib or static_s (to calibrate from the IMUs), not both",
            ));
        }
        _ => {
            return Err(PyTypeError::new_err(
                "give calib (a Calibration) or static_s (a still standing window, s)",
            ));
        }
    };
    let st = static_s;
    let fw = window(functional_s, "functional_s")?;
    let th = imu("thigh", thigh_t, thigh_gyr, thigh_acc)?;
    let sh = imu("shank", shank_t, shank_gyr, shank_acc)?;
    let (t1, g1, a1, t2, g2, a2) = (
        &th.t_s[..],
        th.gyro.rows(),
        th.accel.rows(),
        &sh.t_s[..],
        sh.gyro.rows(),
        sh.accel.rows(),
    );
    type Done = (Vec<KneeSample>, Vec<PartOut>, Option<(Columns, Columns)>);
    let r = py.detach(|| -> Result<Done, Failure> {
        let plan = match &windows {
            Some(w) => Some(kneel_knee::calibration_parts(t1, w, functionals.as_deref()).map_err(Failure::Knee)?),
            None => None,
        };
        // Every column when asked for (the same filters, the same bits), else `up` and σ.
        let columns: Option<(Columns, Columns)> = if inclinations { Some(incl_pair((t1, g1, a1), (t2, g2, a2), &p, smooth)?) } else { None };
        let (i1, i2): (Incl, Incl) = match &columns {
            Some((c1, c2)) => (crate::chunk::incl_of(c1), crate::chunk::incl_of(c2)),
            None => incl_pair((t1, g1, a1), (t2, g2, a2), &p, smooth)?,
        };
        // Both streams must be on one time base (resampled by read_logs when they are not).
        let (rec1, rec2) = (recording(t1, g1, a1, &i1), recording(t2, g2, a2, &i2));
        kneel_knee::check_pair(&rec1, &rec2).map_err(Failure::Knee)?;
        // As `kneel angle`: the standing window of an IMU-only calibration (given or found)
        // is also the fusion's reference pose; with several, each part has its own.
        let mut parts: Vec<PartPlan> = Vec::new();
        match (&given, st, plan) {
            (Some(c), _, _) => parts.push((0..t1.len(), c.clone(), None, None)),
            (None, _, Some(plan)) => {
                for part in plan {
                    let w = StaticWindow::Range(part.static_s);
                    let (c, q) = run_calibration(t1, g1, a1, &i1, g2, a2, t2, &i2, w, Some(part.functional_s), &cp)?;
                    parts.push((part.range, c, Some(q), Some(part.static_s)));
                }
            }
            (None, Some(st), None) => {
                let (c, q) = run_calibration(t1, g1, a1, &i1, g2, a2, t2, &i2, st, fw, &cp)?;
                let reference = st.reference(&q);
                parts.push((0..t1.len(), c, Some(q), Some(reference)));
            }
            (None, None, None) => unreachable_calibration()?,
        }
        let mut samples = Vec::with_capacity(t1.len());
        let mut out = Vec::new();
        let n = parts.len();
        let input = fusion_input(t1, g1, g2, &i1, &i2);
        for (k, (r, c, q, reference)) in parts.into_iter().enumerate() {
            let (p1, p2) = (rec1.range(r.clone()), rec2.range(r.clone()));
            samples.extend(estimator.run(&input.range(r.clone()), &c, reference).map_err(Failure::Knee)?);
            // As `kneel angle`: the mounting check on the same inclinations.
            let check = kneel_knee::check_mounting(&p1, &p2, &c, &cp).map_err(Failure::Knee)?;
            // As `kneel angle` with several windows: each warning names its calibration.
            let report = check.report(&cp);
            let mounting = if n > 1 { report.with_label(&kneel_knee::part_label(k, n)) } else { report };
            out.push(PartOut { range: r, calib: c, quality: q, mounting });
        }
        Ok((samples, out, columns))
    });
    let (samples, parts, columns) = r.map_err(Failure::into_py)?;
    let d = PyDict::new(py);
    d.set_item("t_s", out1(py, th.t_s.clone()))?;
    if let Some((c1, c2)) = columns {
        d.set_item("thigh", c1.into_dict(py, None)?)?;
        d.set_item("shank", c2.into_dict(py, None)?)?;
    }
    knee_columns(py, &d, &samples)?;
    let list = pyo3::types::PyList::empty(py);
    for part in &parts {
        let e = PyDict::new(py);
        e.set_item("start", part.range.start)?;
        e.set_item("end", part.range.end)?;
        e.set_item("calibration", calib_dict(py, &part.calib)?)?;
        e.set_item("quality", part.quality.map(|q| json::struct_to_py(py, &q)).transpose()?)?;
        e.set_item("mounting", json::struct_to_py(py, &part.mounting)?)?;
        list.append(e)?;
    }
    // The first part's, as a single calibration gives them.
    let first = list.get_item(0)?;
    for key in ["calibration", "quality", "mounting"] {
        d.set_item(key, first.get_item(key)?)?;
    }
    d.set_item("parts", list)?;
    Ok(d)
}

/// The mounting check (kneel_knee::check_mounting, `kneel check`) of a calibration over a
/// recording, on the causal inclinations: the report as a dict.
#[pyfunction]
#[pyo3(signature = (thigh_t, thigh_gyr, thigh_acc, shank_t, shank_gyr, shank_acc, calib, params=None, calib_params=None))]
#[allow(clippy::too_many_arguments)]
pub fn check_mounting<'py>(
    py: Python<'py>,
    thigh_t: &Bound<'py, PyAny>,
    thigh_gyr: &Bound<'py, PyAny>,
    thigh_acc: &Bound<'py, PyAny>,
    shank_t: &Bound<'py, PyAny>,
    shank_gyr: &Bound<'py, PyAny>,
    shank_acc: &Bound<'py, PyAny>,
    calib: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
    calib_params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let KneeSettings { p, cp, .. } = knee_settings("fused", params, None, None, calib_params)?;
    let c = calibration_from(calib)?;
    let th = imu("thigh", thigh_t, thigh_gyr, thigh_acc)?;
    let sh = imu("shank", shank_t, shank_gyr, shank_acc)?;
    let (t1, g1, a1, t2, g2, a2) = (&th.t_s[..], th.gyro.rows(), th.accel.rows(), &sh.t_s[..], sh.gyro.rows(), sh.accel.rows());
    let r = py.detach(|| -> Result<kneel_knee::MountingReport, Failure> {
        let (i1, i2) = incl_pair((t1, g1, a1), (t2, g2, a2), &p, false)?;
        let check = kneel_knee::check_mounting(&recording(t1, g1, a1, &i1), &recording(t2, g2, a2, &i2), &c, &cp)
            .map_err(Failure::Knee)?;
        Ok(check.report(&cp))
    });
    json::struct_to_py(py, &r.map_err(Failure::into_py)?)
}

/// Checked before the GIL is released: either a calibration or a static window is given.
fn unreachable_calibration<T>() -> Result<T, Failure> {
    Err(Failure::Knee(kneel_knee::Error::InvalidParameter {
        name: "static_s".into(),
        found: f64::NAN,
        expected: "a still standing window when no calibration is given".into(),
    }))
}

/// Why a calibration's static window does not pass as standing (None when it does), from its
/// quality report and the calibration settings (`CalibrationQuality::not_standing`).
#[pyfunction]
#[pyo3(signature = (quality, calib_params=None))]
pub fn not_standing(quality: &Bound<'_, PyAny>, calib_params: Option<&Bound<'_, PyAny>>) -> PyResult<Option<String>> {
    let (q, cp) = quality_and_params(quality, calib_params)?;
    Ok(q.not_standing(&cp))
}

/// The warning for a calibration whose static window may not be standing (None when it
/// passes), as the CLI prints it (`CalibrationQuality::standing_warning`).
#[pyfunction]
#[pyo3(signature = (quality, calib_params=None))]
pub fn standing_warning(quality: &Bound<'_, PyAny>, calib_params: Option<&Bound<'_, PyAny>>) -> PyResult<Option<String>> {
    let (q, cp) = quality_and_params(quality, calib_params)?;
    Ok(q.standing_warning(&cp))
}

/// A quality report and the calibration settings from Python.
fn quality_and_params(quality: &Bound<'_, PyAny>, calib_params: Option<&Bound<'_, PyAny>>) -> PyResult<(CalibrationQuality, ImuCalibParams)> {
    let cp: ImuCalibParams = json::build(&ImuCalibParams::default(), calib_params, None, "calib_params")?;
    let q: CalibrationQuality = serde_json::from_value(json::to_json(quality, "quality")?)
        .map_err(|e| PyValueError::new_err(format!("quality: {e}")))?;
    Ok((q, cp))
}

/// Check a calibration mapping; returns it normalised (as the library reads it).
#[pyfunction]
pub fn check_calibration<'py>(
    py: Python<'py>,
    calib: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    calib_dict(py, &calibration_from(calib)?)
}

/// Parse calibration JSON text (DESIGN §3) into a dict.
#[pyfunction]
pub fn calibration_from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    calib_dict(py, &Calibration::from_json_str(text).map_err(errors::knee)?)
}

/// Calibration JSON text (DESIGN §3) from a mapping.
#[pyfunction]
pub fn calibration_to_json(calib: &Bound<'_, PyAny>) -> PyResult<String> {
    calibration_from(calib)?
        .to_json_string()
        .map_err(errors::knee)
}

/// The default settings of the knee estimators and the IMU-only calibration, as dicts.
#[pyfunction]
pub fn default_knee_params(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("fusion", json::struct_to_py(py, &FusionParams::default())?)?;
    d.set_item("paper", json::struct_to_py(py, &PaperParams::default())?)?;
    d.set_item(
        "calibration",
        json::struct_to_py(py, &ImuCalibParams::default())?,
    )?;
    Ok(d)
}

/// The knee CSV's columns (`knee_deg`, `sigma_deg`, `observability`, `flags`) into `d`.
pub(crate) fn knee_columns(
    py: Python<'_>,
    d: &Bound<'_, PyDict>,
    samples: &[KneeSample],
) -> PyResult<()> {
    d.set_item(
        "knee_deg",
        out1(py, samples.iter().map(|s| s.knee_deg).collect()),
    )?;
    d.set_item(
        "sigma_deg",
        out1(py, samples.iter().map(|s| s.sigma_deg).collect()),
    )?;
    d.set_item(
        "observability",
        out1(py, samples.iter().map(|s| s.observability).collect()),
    )?;
    d.set_item(
        "flags",
        PyArray1::from_vec(py, samples.iter().map(|s| s.flags.0).collect::<Vec<u32>>()),
    )?;
    Ok(())
}

/// The paper's hinge estimator on given inclinations (`up` vectors from any filter, e.g. to
/// compare another filter's inclinations through the same estimator).
#[pyfunction]
#[pyo3(signature = (up_thigh, up_shank, calib, sigma_thigh_deg=None, sigma_shank_deg=None, paper_params=None))]
pub fn hinge_angle<'py>(
    py: Python<'py>,
    up_thigh: &Bound<'py, PyAny>,
    up_shank: &Bound<'py, PyAny>,
    calib: &Bound<'py, PyAny>,
    sigma_thigh_deg: Option<&Bound<'py, PyAny>>,
    sigma_shank_deg: Option<&Bound<'py, PyAny>>,
    paper_params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let u1 = rows3(up_thigh, "up_thigh")?;
    let u2 = rows3(up_shank, "up_shank")?;
    let c = calibration_from(calib)?;
    let pp: PaperParams = json::build(&PaperParams::default(), paper_params, None, "paper_params")?;
    let sig = match (sigma_thigh_deg, sigma_shank_deg) {
        (None, None) => None,
        (Some(a), Some(b)) => Some((vec1(a, "sigma_thigh_deg")?, vec1(b, "sigma_shank_deg")?)),
        _ => {
            return Err(PyTypeError::new_err(
                "give both sigma_thigh_deg and sigma_shank_deg, or neither",
            ));
        }
    };
    let (r1, r2) = (u1.rows(), u2.rows());
    let samples = py
        .detach(|| {
            kneel_knee::knee_paper_with(r1, r2, sig.as_ref().map(|(a, b)| (&a[..], &b[..])), &c, pp)
        })
        .map_err(errors::knee)?;
    let d = PyDict::new(py);
    knee_columns(py, &d, &samples)?;
    Ok(d)
}
