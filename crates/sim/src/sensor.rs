//! The sensor error model: scale and misalignment, constant bias plus random walk, white
//! noise, heel-strike vibration bursts, saturation.
//!
//! Per unit and axis, with `S = I + diag(scale) + misalignment` drawn once per unit:
//!
//! ```text
//! gyro  = S_g·ω_b + b_g + w_g(t) + n_g + burst_g(t)
//! accel = S_a·f_b + b_a + w_a(t) + n_a + burst_a(t)
//! ```
//!
//! where `b` is the constant bias, `w(t)` a random walk (`w_k = w_{k−1} + σ_w·√Δt·N(0,1)`,
//! starting at 0), `n` white noise per sample, then each axis is clipped to the range and
//! the sample flagged when it is at or beyond it.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use kneel_sdlog::SampleFlags;

use crate::config::{Bursts, SensorErrors};
use crate::gait::{Schedule, running_fraction};
use crate::jet::Jet;
use crate::model::{LegModel, rng_for, streams};

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

fn normal3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(normal(rng), normal(rng), normal(rng))
}

/// The errors of one unit, drawn once.
#[derive(Debug, Clone)]
pub(crate) struct UnitErrors {
    cfg: SensorErrors,
    gyro_matrix: Matrix3<f64>,
    accel_matrix: Matrix3<f64>,
    gyro_bias_rad_s: Vector3<f64>,
    accel_bias_m_s2: Vector3<f64>,
    gyro_walk_rad_s: Vector3<f64>,
    accel_walk_m_s2: Vector3<f64>,
    noise: ChaCha8Rng,
}

impl UnitErrors {
    pub(crate) fn draw(
        cfg: &SensorErrors,
        params: &mut ChaCha8Rng,
        noise: ChaCha8Rng,
    ) -> UnitErrors {
        let matrix = |rng: &mut ChaCha8Rng| {
            Matrix3::from_fn(|i, j| {
                if i == j {
                    1.0 + cfg.scale_std * normal(rng)
                } else {
                    cfg.misalignment_std_rad * normal(rng)
                }
            })
        };
        let gyro_matrix = matrix(params);
        let accel_matrix = matrix(params);
        let gyro_bias_rad_s = normal3(params) * cfg.gyro_bias_std_rad_s;
        let accel_bias_m_s2 = normal3(params) * cfg.accel_bias_std_m_s2;
        UnitErrors {
            cfg: *cfg,
            gyro_matrix,
            accel_matrix,
            gyro_bias_rad_s,
            accel_bias_m_s2,
            gyro_walk_rad_s: Vector3::zeros(),
            accel_walk_m_s2: Vector3::zeros(),
            noise,
        }
    }

    /// The unit's scale and misalignment matrices (gyro, accelerometer).
    pub(crate) fn sensing(&self) -> Sensing {
        Sensing {
            gyro_matrix: self.gyro_matrix,
            accel_matrix: self.accel_matrix,
        }
    }

    /// One measured sample from the sensed signal (see [`Sensing::sense`]): advance the bias
    /// random walks by `dt_s` (0 for the first sample), add biases and noise, saturate.
    pub(crate) fn measure(
        &mut self,
        dt_s: f64,
        sensed: &Sensed,
    ) -> ([f64; 3], [f64; 3], SampleFlags) {
        let c = &self.cfg;
        let sqrt_dt = dt_s.max(0.0).sqrt();
        if c.gyro_bias_walk_rad_s_per_sqrt_s > 0.0 {
            self.gyro_walk_rad_s +=
                normal3(&mut self.noise) * (c.gyro_bias_walk_rad_s_per_sqrt_s * sqrt_dt);
        }
        if c.accel_bias_walk_m_s2_per_sqrt_s > 0.0 {
            self.accel_walk_m_s2 +=
                normal3(&mut self.noise) * (c.accel_bias_walk_m_s2_per_sqrt_s * sqrt_dt);
        }
        let mut g = sensed.gyro_rad_s + self.gyro_bias_rad_s + self.gyro_walk_rad_s;
        let mut a = sensed.accel_m_s2 + self.accel_bias_m_s2 + self.accel_walk_m_s2;
        if c.gyro_noise_std_rad_s > 0.0 {
            g += normal3(&mut self.noise) * c.gyro_noise_std_rad_s;
        }
        if c.accel_noise_std_m_s2 > 0.0 {
            a += normal3(&mut self.noise) * c.accel_noise_std_m_s2;
        }
        let mut flags = 0u8;
        if c.saturate {
            if clip(&mut g, c.gyro_range_rad_s) {
                flags |= SampleFlags::GYRO_SATURATED;
            }
            if clip(&mut a, c.accel_range_m_s2) {
                flags |= SampleFlags::ACCEL_SATURATED;
            }
        }
        ([g.x, g.y, g.z], [a.x, a.y, a.z], SampleFlags(flags))
    }
}

/// The signal a unit's transducers see before bias and noise: `S·x + burst`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sensed {
    pub(crate) gyro_rad_s: Vector3<f64>,
    pub(crate) accel_m_s2: Vector3<f64>,
}

impl Sensed {
    /// `s·x`.
    pub(crate) fn scaled(x: &Sensed, s: f64) -> Sensed {
        Sensed { gyro_rad_s: x.gyro_rad_s * s, accel_m_s2: x.accel_m_s2 * s }
    }

    /// `self += s·x`.
    pub(crate) fn add_scaled(&mut self, x: &Sensed, s: f64) {
        self.gyro_rad_s += x.gyro_rad_s * s;
        self.accel_m_s2 += x.accel_m_s2 * s;
    }
}

/// Scale and misalignment of one unit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sensing {
    gyro_matrix: Matrix3<f64>,
    accel_matrix: Matrix3<f64>,
}

impl Sensing {
    /// `S_g·ω + burst_g`, `S_a·f + burst_a`.
    pub(crate) fn sense(
        &self,
        gyro_rad_s: &Vector3<f64>,
        accel_m_s2: &Vector3<f64>,
        burst: &(Vector3<f64>, Vector3<f64>),
    ) -> Sensed {
        Sensed {
            gyro_rad_s: self.gyro_matrix * gyro_rad_s + burst.1,
            accel_m_s2: self.accel_matrix * accel_m_s2 + burst.0,
        }
    }
}

/// The anti-aliasing filter: a 2nd-order Butterworth low-pass on all six channels,
/// `ÿ + 2ζω·ẏ + ω²·y = ω²·u` (ω = 2π·f_c, ζ = 1/√2), integrated by RK4 on the internal step
/// with the input evaluated at the start, middle and end of each step.
#[derive(Debug, Clone)]
pub(crate) struct AntiAlias {
    omega: f64,
    y: [Vector3<f64>; 2],
    v: [Vector3<f64>; 2],
}

impl AntiAlias {
    /// A filter at rest on the input `u` (its output equals `u`).
    pub(crate) fn at_rest(cutoff_hz: f64, u: &Sensed) -> AntiAlias {
        AntiAlias {
            omega: std::f64::consts::TAU * cutoff_hz,
            y: [u.gyro_rad_s, u.accel_m_s2],
            v: [Vector3::zeros(); 2],
        }
    }

    /// The current output.
    pub(crate) fn output(&self) -> Sensed {
        Sensed {
            gyro_rad_s: self.y[0],
            accel_m_s2: self.y[1],
        }
    }

    /// One RK4 step of length `h_s` with the input at the start, middle and end of the step.
    pub(crate) fn step(&mut self, h_s: f64, u0: &Sensed, um: &Sensed, u1: &Sensed) {
        let w = self.omega;
        let damping = 2.0 * std::f64::consts::FRAC_1_SQRT_2 * w;
        let f = |y: Vector3<f64>, v: Vector3<f64>, u: Vector3<f64>| {
            (v, (u - y) * (w * w) - v * damping)
        };
        for ch in 0..2 {
            let pick = |s: &Sensed| if ch == 0 { s.gyro_rad_s } else { s.accel_m_s2 };
            let (a, b, c) = (pick(u0), pick(um), pick(u1));
            let (y, v) = (self.y[ch], self.v[ch]);
            let (k1y, k1v) = f(y, v, a);
            let (k2y, k2v) = f(y + k1y * (h_s / 2.0), v + k1v * (h_s / 2.0), b);
            let (k3y, k3v) = f(y + k2y * (h_s / 2.0), v + k2v * (h_s / 2.0), b);
            let (k4y, k4v) = f(y + k3y * h_s, v + k3v * h_s, c);
            self.y[ch] = y + (k1y + k2y * 2.0 + k3y * 2.0 + k4y) * (h_s / 6.0);
            self.v[ch] = v + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h_s / 6.0);
        }
    }
}

/// Clip each axis to ±range; whether any axis was at or beyond it.
fn clip(v: &mut Vector3<f64>, range: f64) -> bool {
    let mut hit = false;
    for x in v.iter_mut() {
        if x.abs() >= range {
            hit = true;
            *x = x.clamp(-range, range);
        }
    }
    hit
}

/// One heel strike: its true time and the burst it causes on each segment.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Strike {
    pub(crate) t_s: f64,
    /// Accelerometer amplitude and direction (segment frame), thigh then shank.
    accel: [(f64, Vector3<f64>); 2],
    /// Gyro direction (segment frame), thigh then shank.
    gyro_dir: [Vector3<f64>; 2],
}

/// Segment index in [`Strike`] arrays.
pub(crate) const THIGH: usize = 0;
pub(crate) const SHANK: usize = 1;

/// Heel strikes of the instrumented leg: the instants where the stride phase crosses an
/// integer, found on a 1 kHz scan and refined by bisection to 1 ns.
pub(crate) fn heel_strikes(
    sched: &Schedule,
    end_s: f64,
    bursts: &Bursts,
    seed: u64,
) -> Vec<Strike> {
    let mut rng = rng_for(seed, streams::BURSTS);
    let dt_s = 1e-3;
    let mut out = Vec::new();
    let mut t0 = sched.standing_end_s();
    let mut n0 = sched.at(t0).phase.v.floor();
    while t0 < end_s {
        let t1 = (t0 + dt_s).min(end_s);
        let n1 = sched.at(t1).phase.v.floor();
        if n1 > n0 {
            let (mut lo, mut hi) = (t0, t1);
            while hi - lo > 1e-9 {
                let mid = 0.5 * (lo + hi);
                if sched.at(mid).phase.v >= n1 {
                    hi = mid
                } else {
                    lo = mid
                }
            }
            let s = sched.at(hi);
            let run = running_fraction(Jet::constant(s.speed_mph.v)).v;
            let base = bursts.shank_accel_m_s2
                * (s.speed_mph.v / 3.0)
                * (1.0 + (bursts.running_gain - 1.0) * run)
                * s.amplitude.v;
            let mut accel = [(0.0, Vector3::zeros()); 2];
            let mut gyro_dir = [Vector3::zeros(); 2];
            for seg in [THIGH, SHANK] {
                let factor = 1.0 + bursts.amplitude_spread * (2.0 * rng.random::<f64>() - 1.0);
                let amp = base
                    * factor
                    * if seg == THIGH {
                        bursts.thigh_ratio
                    } else {
                        1.0
                    };
                // The shock travels along the segment, with some spread.
                let dir = (Vector3::z() + normal3(&mut rng) * 0.3).normalize();
                accel[seg] = (amp, dir);
                gyro_dir[seg] = normal3(&mut rng).normalize();
            }
            out.push(Strike {
                t_s: hi,
                accel,
                gyro_dir,
            });
        }
        t0 = t1;
        n0 = n1;
    }
    out
}

/// The shape of one burst, τ ≥ 0 after its strike: `e^(−τ/d)·(cos ωτ − sin ωτ/(ω d))`,
/// ω = 2πf, d the decay. It is the derivative of the damped oscillation `e^(−τ/d)·sin ωτ / ω`
/// of the sensor about its rest position on the segment, so its integral over the burst is
/// zero: the tissue rings and brings the sensor back, and a burst leaves no net rotation in the
/// gyro and no net velocity in the accelerometer. (A damped sine `e^(−τ/d)·sin ωτ` as the
/// rate itself would turn the sensor by `A·ω/(ω² + 1/d²)` at every strike, 0.3° for the
/// shank's 1 rad/s when running, which no vibration does and the truth would not show.)
/// It starts at 1, the strike's jolt, and swings back at the vibration's frequency.
pub(crate) fn burst_shape(tau_s: f64, freq_hz: f64, decay_s: f64) -> f64 {
    let om = std::f64::consts::TAU * freq_hz;
    let (sin, cos) = (om * tau_s).sin_cos();
    (-tau_s / decay_s).exp() * (cos - sin / (om * decay_s))
}

/// A burst is cut off this many decay times after its strike (e^(−8) ≈ 3·10⁻⁴ of its start).
pub(crate) const BURST_HORIZON_DECAYS: f64 = 8.0;

/// Burst (accelerometer, gyro) in the sensor frame of segment `seg` at `t_s`.
pub(crate) fn burst_at(
    strikes: &[Strike],
    bursts: &Bursts,
    seg: usize,
    mount: &Matrix3<f64>,
    t_s: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let freq_hz = if seg == THIGH {
        bursts.thigh_frequency_hz
    } else {
        bursts.shank_frequency_hz
    };
    let horizon_s = BURST_HORIZON_DECAYS * bursts.decay_s;
    let mut acc = Vector3::zeros();
    let mut gyr = Vector3::zeros();
    let end = strikes.partition_point(|s| s.t_s <= t_s);
    for s in strikes[..end].iter().rev() {
        let tau = t_s - s.t_s;
        if tau >= horizon_s {
            break;
        }
        let (amp, dir) = s.accel[seg];
        let w = amp * burst_shape(tau, freq_hz, bursts.decay_s);
        acc += dir * w;
        gyr += s.gyro_dir[seg] * (w * bursts.gyro_rad_s_per_m_s2);
    }
    (mount.transpose() * acc, mount.transpose() * gyr)
}

/// Both mountings of a model, indexed like [`Strike`] arrays.
pub(crate) fn mounts(model: &LegModel) -> [Matrix3<f64>; 2] {
    [model.mount_thigh(), model.mount_shank()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_burst_leaves_no_net_rotation_or_velocity() {
        // ∫ shape dτ over the burst's horizon is 0 (to e^(−8)/(ω d) of the shape's scale d),
        // while the shape itself is of order one: a vibration, not a turn or a kick.
        for (f_hz, d_s) in [(28.0, 0.025), (18.0, 0.025), (40.0, 0.01)] {
            let h = 1e-6;
            let n = (BURST_HORIZON_DECAYS * d_s / h) as usize;
            let (mut integral, mut abs_integral) = (0.0, 0.0);
            for k in 0..n {
                let v = burst_shape((k as f64 + 0.5) * h, f_hz, d_s);
                integral += v * h;
                abs_integral += v.abs() * h;
            }
            assert!(integral.abs() < 1e-3 * d_s, "{f_hz} Hz: ∫ = {integral}");
            assert!(abs_integral > 0.2 * d_s, "{f_hz} Hz: ∫|·| = {abs_integral}");
            assert_eq!(burst_shape(0.0, f_hz, d_s), 1.0);
        }
        // The damped sine this replaced turned the sensor at every strike.
        let (om, d) = (std::f64::consts::TAU * 28.0, 0.025);
        let old: f64 = (0..200_000).map(|k| {
            let t = (k as f64 + 0.5) * 1e-6;
            (-t / d).exp() * (om * t).sin() * 1e-6
        }).sum();
        assert!(old > 0.005, "{old}");
    }

    fn sine(t: f64, f_hz: f64) -> Sensed {
        let s = (std::f64::consts::TAU * f_hz * t).sin();
        Sensed {
            gyro_rad_s: Vector3::new(s, 0.0, 0.0),
            accel_m_s2: Vector3::new(0.0, 0.0, 2.0 * s),
        }
    }

    /// Steady-state amplitude of the filter's response to a unit sine.
    fn gain(cutoff_hz: f64, f_hz: f64) -> f64 {
        let zero = Sensed {
            gyro_rad_s: Vector3::zeros(),
            accel_m_s2: Vector3::zeros(),
        };
        let mut filter = AntiAlias::at_rest(cutoff_hz, &zero);
        let h_s = 1e-4;
        let mut peak = 0.0_f64;
        for k in 0..200_000 {
            let t = k as f64 * h_s;
            filter.step(
                h_s,
                &sine(t, f_hz),
                &sine(t + 0.5 * h_s, f_hz),
                &sine(t + h_s, f_hz),
            );
            if t > 10.0 {
                peak = peak.max(filter.output().gyro_rad_s.x.abs());
                // Both channels see the same filter.
                assert!(
                    (filter.output().accel_m_s2.z - 2.0 * filter.output().gyro_rad_s.x).abs()
                        < 1e-12
                );
            }
        }
        peak
    }

    #[test]
    fn anti_alias_filter_is_a_second_order_butterworth() {
        // |H(f)| = 1 / √(1 + (f/f_c)⁴).
        for f_hz in [5.0, 20.0, 60.0] {
            let expected = 1.0 / (1.0 + (f_hz / 20.0_f64).powi(4)).sqrt();
            let g = gain(20.0, f_hz);
            assert!(
                (g - expected).abs() < 2e-3,
                "gain at {f_hz} Hz: {g}, expected {expected}"
            );
        }
    }
}
