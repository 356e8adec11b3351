//! Batch processing over slices, with initialisation from the first still samples.

use nalgebra::Vector3;

use crate::error::{Error, Result};
use crate::filter::{Ekf, Flags, Output};
use crate::params::Params;

/// Initial conditions found at the start of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialConditions {
    /// Index of the first sample with a usable accelerometer vector.
    pub first_valid: usize,
    /// Number of still samples averaged (1 when the start is not still).
    pub still_samples: usize,
    /// Mean accelerometer vector over the still samples, m/s².
    pub accel_m_s2: [f64; 3],
    /// Mean gyro rate over the still samples (the initial bias estimate), rad/s; zero when the
    /// start is not still or the device has no gyro.
    pub gyro_bias_rad_s: [f64; 3],
}

/// Find the initial conditions: from the first usable sample, the longest still run within
/// `init_window_s` (gyro norm below `still_gyro_max_rad_s`, accelerometer norm within
/// `still_accel_tol_m_s2` of gravity). With at least 10 still samples their means give roll,
/// pitch and the gyro bias; otherwise the first usable sample's accelerometer and zero bias.
pub fn initial_conditions(
    t_s: &[f64],
    gyro_rad_s: &[[f64; 3]],
    accel_m_s2: &[[f64; 3]],
    params: &Params,
) -> Result<InitialConditions> {
    initial_conditions_ext(t_s, gyro_rad_s, accel_m_s2, params).map(|(ic, _)| ic)
}

/// [`initial_conditions`], and whether the still run reached the end of the data before the
/// end of the window (so more data could have changed the result).
fn initial_conditions_ext(
    t_s: &[f64],
    gyro_rad_s: &[[f64; 3]],
    accel_m_s2: &[[f64; 3]],
    params: &Params,
) -> Result<(InitialConditions, bool)> {
    let g = params.gravity_m_s2;
    let usable = |a: &[f64; 3]| {
        let n = Vector3::from(*a).norm();
        n.is_finite() && n > 1e-3 * g
    };
    let first = accel_m_s2.iter().position(usable).ok_or(Error::NoValidAccel)?;
    let t0 = t_s[first];
    let mut sum_a = Vector3::zeros();
    let mut sum_w = Vector3::zeros();
    let mut n_w = 0usize;
    let mut n = 0usize;
    let mut ran_out = true;
    for i in first..t_s.len() {
        if t_s[i] - t0 > params.init_window_s {
            ran_out = false;
            break;
        }
        let a = Vector3::from(accel_m_s2[i]);
        let w = Vector3::from(gyro_rad_s[i]);
        let a_still = a.iter().all(|v| v.is_finite()) && (a.norm() - g).abs() <= params.still_accel_tol_m_s2;
        let w_finite = w.iter().all(|v| v.is_finite());
        let w_still = !w_finite || w.norm() <= params.still_gyro_max_rad_s;
        if !(a_still && w_still) {
            ran_out = false;
            break;
        }
        sum_a += a;
        n += 1;
        if w_finite {
            sum_w += w;
            n_w += 1;
        }
    }
    if n >= 10 {
        let a = sum_a / n as f64;
        let w = if n_w >= 10 { sum_w / n_w as f64 } else { Vector3::zeros() };
        Ok((InitialConditions { first_valid: first, still_samples: n, accel_m_s2: a.into(), gyro_bias_rad_s: w.into() }, ran_out))
    } else {
        Ok((InitialConditions { first_valid: first, still_samples: 1, accel_m_s2: accel_m_s2[first], gyro_bias_rad_s: [0.0; 3] }, ran_out))
    }
}

/// Check the batch inputs: equal lengths, time finite and strictly increasing.
pub fn check_inputs(t_s: &[f64], gyro_rad_s: &[[f64; 3]], accel_m_s2: &[[f64; 3]]) -> Result<()> {
    if t_s.len() != gyro_rad_s.len() || t_s.len() != accel_m_s2.len() {
        return Err(Error::LengthMismatch { t: t_s.len(), gyro: gyro_rad_s.len(), accel: accel_m_s2.len() });
    }
    for i in 0..t_s.len() {
        let prev = if i == 0 { f64::NEG_INFINITY } else { t_s[i - 1] };
        if !t_s[i].is_finite() || t_s[i] <= prev {
            return Err(Error::BadTime { index: i, t_s: t_s[i], prev_s: prev });
        }
    }
    Ok(())
}

/// Run the inclination filter over a whole recording.
///
/// `t_s` in s (each sample's own time step is used, never a nominal rate), gyro in rad/s,
/// accelerometer in m/s², all in the sensor frame. The filter starts from
/// [`initial_conditions`] and runs from the first sample (samples before the first usable
/// accelerometer vector are predictions from the initial state). One [`Output`] per sample.
pub fn incline(t_s: &[f64], gyro_rad_s: &[[f64; 3]], accel_m_s2: &[[f64; 3]], params: &Params) -> Result<Vec<Output>> {
    let mut out = Vec::with_capacity(t_s.len());
    incline_into(t_s, gyro_rad_s, accel_m_s2, params, |o| out.push(o))?;
    Ok(out)
}

/// [`incline`], handing each output to `sink` instead of collecting them.
pub fn incline_into(
    t_s: &[f64],
    gyro_rad_s: &[[f64; 3]],
    accel_m_s2: &[[f64; 3]],
    params: &Params,
    mut sink: impl FnMut(Output),
) -> Result<()> {
    check_inputs(t_s, gyro_rad_s, accel_m_s2)?;
    if t_s.is_empty() {
        return Ok(());
    }
    let ic = initial_conditions(t_s, gyro_rad_s, accel_m_s2, params)?;
    let mut ekf = start_filter(&ic, params)?;
    run_from(&mut ekf, None, t_s, gyro_rad_s, accel_m_s2, &mut sink);
    Ok(())
}

pub(crate) fn start_filter(ic: &InitialConditions, params: &Params) -> Result<Ekf> {
    let mut ekf = Ekf::new(params.clone())?;
    if ic.still_samples >= 10 {
        ekf.initialize(ic.accel_m_s2, ic.gyro_bias_rad_s)?;
    } else {
        ekf.initialize_moving(ic.accel_m_s2, ic.gyro_bias_rad_s)?;
    }
    Ok(ekf)
}

/// Run `ekf` over checked, non-empty inputs; `prev_t_s` is the time of the sample before
/// `t_s[0]` (None at the start of a recording).
pub(crate) fn run_from(ekf: &mut Ekf, prev_t_s: Option<f64>, t_s: &[f64], gyro_rad_s: &[[f64; 3]], accel_m_s2: &[[f64; 3]], sink: &mut impl FnMut(Output)) {
    for i in 0..t_s.len() {
        let prev = if i == 0 { prev_t_s } else { Some(t_s[i - 1]) };
        let o = match prev {
            Some(p) => ekf.step(t_s[i] - p, gyro_rad_s[i], accel_m_s2[i]),
            None => first_sample(ekf, gyro_rad_s[0], accel_m_s2[0]),
        };
        sink(o);
    }
}

/// A recording's first sample through a filter started from its initial conditions: an update
/// with no prediction before it, flagged `INIT`.
pub(crate) fn first_sample(ekf: &mut Ekf, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3]) -> Output {
    let mut f = ekf.update(gyro_rad_s, accel_m_s2);
    if ekf.maybe_switch_sequence() {
        f.0 |= Flags::SEQ_SWITCH;
    }
    f.0 |= Flags::INIT;
    ekf.output(f)
}

/// The batch filter over a recording that arrives in consecutive chunks (a very long
/// recording, or one split across processes): the outputs equal [`incline`] over the whole
/// recording, bit for bit.
///
/// ```
/// # use kneel_ekf::{batch::ChunkedRun, incline, Params};
/// let n = 500;
/// let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
/// let g: Vec<[f64; 3]> = (0..n).map(|i| [0.0, (i as f64 * 0.02).sin(), 0.0]).collect();
/// let a: Vec<[f64; 3]> = vec![[0.0, 0.0, 9.80665]; n];
/// let p = Params::default();
/// let whole = incline(&t, &g, &a, &p).unwrap();
/// let mut out = Vec::new();
/// let mut run = ChunkedRun::first(&t[..200], &g[..200], &a[..200], &p, |o| out.push(o)).unwrap();
/// let state = serde_json::to_string(&run.state()).unwrap();           // carry it anywhere
/// let mut run = ChunkedRun::from_state(p.clone(), &serde_json::from_str(&state).unwrap()).unwrap();
/// run.next(&t[200..], &g[200..], &a[200..], |o| out.push(o)).unwrap();
/// assert_eq!(out, whole);
/// ```
#[derive(Debug, Clone)]
pub struct ChunkedRun {
    ekf: Ekf,
    last_t_s: f64,
    samples: u64,
}

/// What a [`ChunkedRun`] carries between chunks, as plain (serde) data.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChunkState {
    /// The filter.
    pub filter: crate::filter::EkfState,
    /// The time of the last sample processed, s.
    pub last_t_s: f64,
    /// Samples processed so far.
    pub samples: u64,
}

impl ChunkedRun {
    /// Start on the first chunk, handing each output to `sink`. The initial conditions are
    /// found in this chunk, so it must hold the recording's whole initial still window (up to
    /// `init_window_s`); when its still start runs to its last sample before that, the result
    /// could differ from the unchunked run and this is [`Error::ChunkTooShort`]. An empty chunk
    /// is [`Error::NoValidAccel`].
    pub fn first(t_s: &[f64], gyro_rad_s: &[[f64; 3]], accel_m_s2: &[[f64; 3]], params: &Params, mut sink: impl FnMut(Output)) -> Result<ChunkedRun> {
        check_inputs(t_s, gyro_rad_s, accel_m_s2)?;
        let (ic, ran_out) = initial_conditions_ext(t_s, gyro_rad_s, accel_m_s2, params)?;
        let span_s = t_s[t_s.len() - 1] - t_s[ic.first_valid];
        if ran_out && span_s <= params.init_window_s {
            return Err(Error::ChunkTooShort { span_s, window_s: params.init_window_s });
        }
        let mut ekf = start_filter(&ic, params)?;
        run_from(&mut ekf, None, t_s, gyro_rad_s, accel_m_s2, &mut sink);
        Ok(ChunkedRun { ekf, last_t_s: t_s[t_s.len() - 1], samples: t_s.len() as u64 })
    }

    /// Continue with the next chunk; its first time must be after the last chunk's last.
    pub fn next(&mut self, t_s: &[f64], gyro_rad_s: &[[f64; 3]], accel_m_s2: &[[f64; 3]], mut sink: impl FnMut(Output)) -> Result<()> {
        check_inputs(t_s, gyro_rad_s, accel_m_s2)?;
        if t_s.is_empty() {
            return Ok(());
        }
        if t_s[0] <= self.last_t_s {
            return Err(Error::ChunkOrder { t_s: t_s[0], prev_s: self.last_t_s });
        }
        run_from(&mut self.ekf, Some(self.last_t_s), t_s, gyro_rad_s, accel_m_s2, &mut sink);
        self.last_t_s = t_s[t_s.len() - 1];
        self.samples += t_s.len() as u64;
        Ok(())
    }

    /// The state to carry to the next chunk.
    pub fn state(&self) -> ChunkState {
        ChunkState { filter: self.ekf.snapshot(), last_t_s: self.last_t_s, samples: self.samples }
    }

    /// Rebuild a run from `params` (the ones it started with) and a [`ChunkedRun::state`].
    pub fn from_state(params: Params, state: &ChunkState) -> Result<ChunkedRun> {
        if !state.last_t_s.is_finite() {
            return Err(Error::BadSnapshot("last time is not finite".into()));
        }
        Ok(ChunkedRun { ekf: Ekf::from_snapshot(params, &state.filter)?, last_t_s: state.last_t_s, samples: state.samples })
    }

    /// Samples processed so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The filter.
    pub fn filter(&self) -> &Ekf {
        &self.ekf
    }
}
