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
    for i in first..t_s.len() {
        if t_s[i] - t0 > params.init_window_s {
            break;
        }
        let a = Vector3::from(accel_m_s2[i]);
        let w = Vector3::from(gyro_rad_s[i]);
        let a_still = a.iter().all(|v| v.is_finite()) && (a.norm() - g).abs() <= params.still_accel_tol_m_s2;
        let w_finite = w.iter().all(|v| v.is_finite());
        let w_still = !w_finite || w.norm() <= params.still_gyro_max_rad_s;
        if !(a_still && w_still) {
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
        Ok(InitialConditions { first_valid: first, still_samples: n, accel_m_s2: a.into(), gyro_bias_rad_s: w.into() })
    } else {
        Ok(InitialConditions { first_valid: first, still_samples: 1, accel_m_s2: accel_m_s2[first], gyro_bias_rad_s: [0.0; 3] })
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
    let mut ekf = Ekf::new(params.clone())?;
    if ic.still_samples >= 10 {
        ekf.initialize(ic.accel_m_s2, ic.gyro_bias_rad_s)?;
    } else {
        ekf.initialize_moving(ic.accel_m_s2, ic.gyro_bias_rad_s)?;
    }
    for i in 0..t_s.len() {
        let dt = if i == 0 { 0.0 } else { t_s[i] - t_s[i - 1] };
        let mut o = if i == 0 {
            let f = ekf.update(gyro_rad_s[0], accel_m_s2[0]);
            let mut f = f;
            if ekf.maybe_switch_sequence() {
                f.0 |= Flags::SEQ_SWITCH;
            }
            ekf.output(f)
        } else {
            ekf.step(dt, gyro_rad_s[i], accel_m_s2[i])
        };
        if i == 0 {
            o.flags.0 |= Flags::INIT;
        }
        sink(o);
    }
    Ok(())
}
