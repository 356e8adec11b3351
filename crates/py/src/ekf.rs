//! `incline` and the streaming `Ekf` (kneel-ekf).

use kneel_ekf::{Output, Params};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{out1, out3, rows3, time_axis, vec1};
use crate::{errors, json};

/// The inclination filter's parameters from defaults, a `Params`/mapping and keywords.
pub fn params(
    obj: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Params> {
    let p: Params = json::build(&Params::default(), obj, overrides, "params")?;
    p.validate().map_err(errors::ekf)?;
    Ok(p)
}

/// Columns of a run of the filter (the inclination CSV of DESIGN §4, plus the bias).
#[derive(Debug, Default)]
pub struct Columns {
    pub roll_deg: Vec<f64>,
    pub pitch_deg: Vec<f64>,
    pub seq: Vec<u16>,
    pub up: Vec<[f64; 3]>,
    pub sigma_deg: Vec<f64>,
    pub flags: Vec<u16>,
    pub gyro_bias_rad_s: Vec<[f64; 3]>,
}

impl Columns {
    pub fn with_capacity(n: usize) -> Self {
        Columns {
            roll_deg: Vec::with_capacity(n),
            pitch_deg: Vec::with_capacity(n),
            seq: Vec::with_capacity(n),
            up: Vec::with_capacity(n),
            sigma_deg: Vec::with_capacity(n),
            flags: Vec::with_capacity(n),
            gyro_bias_rad_s: Vec::with_capacity(n),
        }
    }

    pub fn push(&mut self, o: &Output) {
        self.roll_deg.push(o.roll_deg);
        self.pitch_deg.push(o.pitch_deg);
        self.seq.push(o.seq.code());
        self.up.push(o.up);
        self.sigma_deg.push(o.sigma_deg);
        self.flags.push(o.flags.0);
        self.gyro_bias_rad_s.push(o.gyro_bias_rad_s);
    }

    pub fn into_dict<'py>(
        self,
        py: Python<'py>,
        t_s: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        if let Some(t_s) = t_s {
            d.set_item("t_s", out1(py, t_s))?;
        }
        d.set_item("roll_deg", out1(py, self.roll_deg))?;
        d.set_item("pitch_deg", out1(py, self.pitch_deg))?;
        d.set_item("seq", PyArray1::from_vec(py, self.seq))?;
        d.set_item("up", out3(py, self.up)?)?;
        d.set_item("sigma_deg", out1(py, self.sigma_deg))?;
        d.set_item("flags", PyArray1::from_vec(py, self.flags))?;
        d.set_item("gyro_bias_rad_s", out3(py, self.gyro_bias_rad_s)?)?;
        Ok(d)
    }
}

fn check_same_len(gyr: usize, acc: usize) -> PyResult<()> {
    if gyr != acc {
        return Err(PyValueError::new_err(format!(
            "acc: expected {gyr} samples (the length of gyr), found {acc}"
        )));
    }
    Ok(())
}

/// The inclination filter over a whole recording (kneel_ekf::incline).
#[pyfunction]
#[pyo3(signature = (gyr, acc, fs=None, *, t=None, params=None, smooth=false, **overrides))]
#[allow(clippy::too_many_arguments)]
pub fn incline<'py>(
    py: Python<'py>,
    gyr: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    fs: Option<f64>,
    t: Option<&Bound<'py, PyAny>>,
    params: Option<&Bound<'py, PyAny>>,
    smooth: bool,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = self::params(params, overrides)?;
    let g = rows3(gyr, "gyr")?;
    let a = rows3(acc, "acc")?;
    check_same_len(g.len(), a.len())?;
    let t_s = time_axis(t, fs, g.len(), "gyr")?;
    let (gs, as_) = (g.rows(), a.rows());
    let cols = py.detach(|| {
        let mut c = Columns::with_capacity(t_s.len());
        let r = if smooth {
            crate::knee::smooth_into(&t_s, gs, as_, &p, 1, |o| c.push(&o))
        } else {
            kneel_ekf::incline_into(&t_s, gs, as_, &p, |o| c.push(&o))
        };
        r.map(|()| c)
    });
    cols.map_err(errors::ekf)?.into_dict(py, Some(t_s))
}

/// The filter over several recordings at once (kneel_ekf::incline_many, smooth_many): each item
/// of `recordings` is `(gyr, acc, t)`, `t` None for `k / fs`. The outputs of each equal
/// `incline`'s.
#[pyfunction]
#[pyo3(signature = (recordings, fs=None, *, params=None, smooth=false, **overrides))]
pub fn incline_many<'py>(
    py: Python<'py>,
    recordings: &Bound<'py, PyAny>,
    fs: Option<f64>,
    params: Option<&Bound<'py, PyAny>>,
    smooth: bool,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let p = self::params(params, overrides)?;
    let mut inputs = Vec::new();
    for (k, item) in recordings.try_iter()?.enumerate() {
        let item = item?;
        let at = |e: PyErr| {
            let msg = format!("recording {k}: {}", e.value(py));
            if e.is_instance_of::<pyo3::exceptions::PyTypeError>(py) {
                pyo3::exceptions::PyTypeError::new_err(msg)
            } else {
                PyValueError::new_err(msg)
            }
        };
        let (gyr, acc, t): (Bound<'py, PyAny>, Bound<'py, PyAny>, Option<Bound<'py, PyAny>>) =
            item.extract().map_err(|_| at(pyo3::exceptions::PyTypeError::new_err("expected a tuple (gyr, acc, t)")))?;
        let g = rows3(&gyr, "gyr").map_err(at)?;
        let a = rows3(&acc, "acc").map_err(at)?;
        check_same_len(g.len(), a.len()).map_err(at)?;
        let t_s = time_axis(t.as_ref(), if t.is_some() { None } else { fs }, g.len(), "gyr").map_err(at)?;
        inputs.push((g, a, t_s));
    }
    let recs: Vec<kneel_ekf::Recording<'_>> = inputs
        .iter()
        .map(|(g, a, t)| kneel_ekf::Recording { t_s: t, gyro_rad_s: g.rows(), accel_m_s2: a.rows() })
        .collect();
    let cols = py.detach(|| {
        let mut cols: Vec<Columns> = recs.iter().map(|r| Columns::with_capacity(r.t_s.len())).collect();
        let r = if smooth {
            kneel_ekf::smooth_many_into(&recs, &p, |k, o| cols[k].push(&o))
        } else {
            kneel_ekf::incline_many_into(&recs, &p, |k, o| cols[k].push(&o))
        };
        r.map(|()| cols)
    });
    let cols = cols.map_err(errors::ekf)?;
    drop(recs);
    cols.into_iter().zip(inputs).map(|(c, (_, _, t))| c.into_dict(py, Some(t))).collect()
}

/// Check a parameter mapping: raises `ParameterError` naming the bad entry.
#[pyfunction]
#[pyo3(signature = (params=None, **overrides))]
pub fn check_params(
    params: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<()> {
    self::params(params, overrides).map(|_| ())
}

/// The default parameters as a dict.
#[pyfunction]
pub fn default_params(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    json::struct_to_py(py, &Params::default())
}

/// Parameters as TOML text (the CLI's `--config` format).
#[pyfunction]
#[pyo3(signature = (params=None, **overrides))]
pub fn params_to_toml(
    params: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    Ok(self::params(params, overrides)?.to_toml_string())
}

/// Parameters from TOML text, as a dict (missing keys take their defaults).
#[pyfunction]
pub fn params_from_toml<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    let p = Params::from_toml_str(text).map_err(errors::ekf)?;
    json::struct_to_py(py, &p)
}

/// One sample's estimate from the streaming filter.
#[pyclass(name = "InclinationSample", module = "kneel", frozen)]
#[derive(Debug, Clone)]
pub struct PySample {
    /// Roll in the current Euler sequence, degrees.
    #[pyo3(get)]
    roll_deg: f64,
    /// Pitch in the current Euler sequence, degrees.
    #[pyo3(get)]
    pitch_deg: f64,
    /// The Euler sequence of roll and pitch: 321 or 312.
    #[pyo3(get)]
    seq: u16,
    /// The inertial z axis in the sensor frame (unit vector).
    #[pyo3(get)]
    up: (f64, f64, f64),
    /// 1-σ inclination uncertainty, degrees.
    #[pyo3(get)]
    sigma_deg: f64,
    /// Flags (bit set, see `kneel.EkfFlags`).
    #[pyo3(get)]
    flags: u16,
    /// Estimated gyro bias, rad/s.
    #[pyo3(get)]
    gyro_bias_rad_s: (f64, f64, f64),
}

fn tuple3(v: [f64; 3]) -> (f64, f64, f64) {
    (v[0], v[1], v[2])
}

impl From<&Output> for PySample {
    fn from(o: &Output) -> Self {
        PySample {
            roll_deg: o.roll_deg,
            pitch_deg: o.pitch_deg,
            seq: o.seq.code(),
            up: tuple3(o.up),
            sigma_deg: o.sigma_deg,
            flags: o.flags.0,
            gyro_bias_rad_s: tuple3(o.gyro_bias_rad_s),
        }
    }
}

#[pymethods]
impl PySample {
    fn __repr__(&self) -> String {
        format!(
            "InclinationSample(roll_deg={}, pitch_deg={}, seq={}, up=({}, {}, {}), sigma_deg={}, flags={})",
            self.roll_deg,
            self.pitch_deg,
            self.seq,
            self.up.0,
            self.up.1,
            self.up.2,
            self.sigma_deg,
            self.flags
        )
    }
}

/// One IMU's inclination filter, fed sample by sample (kneel_ekf::Ekf).
#[pyclass(name = "Ekf", module = "kneel")]
#[derive(Debug)]
pub struct PyEkf {
    inner: kneel_ekf::Ekf,
}

#[pymethods]
impl PyEkf {
    #[new]
    #[pyo3(signature = (params=None, **overrides))]
    fn new(
        params: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let p = self::params(params, overrides)?;
        Ok(PyEkf {
            inner: kneel_ekf::Ekf::new(p).map_err(errors::ekf)?,
        })
    }

    /// Start from a (mean, still) accelerometer vector, m/s², and a gyro bias, rad/s. With
    /// `moving=True` the sample may be taken in motion: the angles start with the wider
    /// `init_moving_angle_std_deg`, as the batch filter does when a recording does not start still.
    #[pyo3(signature = (accel_m_s2, gyro_bias_rad_s=None, *, moving=false))]
    fn initialize(
        &mut self,
        accel_m_s2: &Bound<'_, PyAny>,
        gyro_bias_rad_s: Option<&Bound<'_, PyAny>>,
        moving: bool,
    ) -> PyResult<()> {
        let a = crate::convert::vec3(accel_m_s2, "accel_m_s2")?;
        let b = match gyro_bias_rad_s {
            Some(b) => crate::convert::vec3(b, "gyro_bias_rad_s")?,
            None => [0.0; 3],
        };
        if moving {
            self.inner.initialize_moving(a, b).map_err(errors::ekf)
        } else {
            self.inner.initialize(a, b).map_err(errors::ekf)
        }
    }

    /// One sample: predict over `dt_s` (s), update with the gyro (rad/s) and accelerometer
    /// (m/s²). NaN components are missing.
    fn step(
        &mut self,
        dt_s: &Bound<'_, PyAny>,
        gyro_rad_s: &Bound<'_, PyAny>,
        accel_m_s2: &Bound<'_, PyAny>,
    ) -> PyResult<PySample> {
        let dt: f64 = dt_s.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "dt_s: expected a number of seconds, found {}",
                dt_s.get_type().name().map(|n| n.to_string()).unwrap_or_default()
            ))
        })?;
        let g = crate::convert::vec3(gyro_rad_s, "gyro_rad_s")?;
        let a = crate::convert::vec3(accel_m_s2, "accel_m_s2")?;
        Ok(PySample::from(&self.inner.step(dt, g, a)))
    }

    /// Many samples; `dt_s` is one step for all or one per sample (s).
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        gyr: &Bound<'py, PyAny>,
        acc: &Bound<'py, PyAny>,
        dt_s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let g = rows3(gyr, "gyr")?;
        let a = rows3(acc, "acc")?;
        check_same_len(g.len(), a.len())?;
        let n = g.len();
        let dts: Vec<f64> = match dt_s.extract::<f64>() {
            Ok(d) => vec![d; n],
            Err(_) => {
                let v = vec1(dt_s, "dt_s")?;
                if v.len() != n {
                    return Err(PyValueError::new_err(format!(
                        "dt_s: expected a number or {n} samples (the length of gyr), found {}",
                        v.len()
                    )));
                }
                v
            }
        };
        let (gs, as_) = (g.rows(), a.rows());
        let inner = &mut self.inner;
        let cols = py.detach(|| {
            let mut c = Columns::with_capacity(n);
            for i in 0..n {
                c.push(&inner.step(dts[i], gs[i], as_[i]));
            }
            c
        });
        cols.into_dict(py, None)
    }

    /// Whether the filter has been initialised.
    #[getter]
    fn initialized(&self) -> bool {
        self.inner.is_initialized()
    }

    /// The current Euler sequence: 321 or 312.
    #[getter]
    fn sequence(&self) -> u16 {
        self.inner.sequence().code()
    }

    /// The current `up` estimate.
    #[getter]
    fn up(&self) -> (f64, f64, f64) {
        let u = self.inner.up();
        (u.x, u.y, u.z)
    }

    /// The 14-entry state `(v_p, a_p, ω_b, b_g, φ, θ)`, SI units.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        out1(py, self.inner.state().iter().copied().collect())
    }

    /// The 14×14 state covariance.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let p = self.inner.covariance();
        let rows: Vec<Vec<f64>> = (0..kneel_ekf::N_STATES)
            .map(|i| (0..kneel_ekf::N_STATES).map(|j| p[(i, j)]).collect())
            .collect();
        numpy::PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The parameters in use, as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json::struct_to_py(py, self.inner.params())
    }

    fn __repr__(&self) -> String {
        format!(
            "Ekf(initialized={}, sequence={})",
            self.inner.is_initialized(),
            self.inner.sequence().code()
        )
    }
}
