//! Synthetic IMU signals with exact truth, independent of the filter's Euler code: the
//! orientation is integrated from a body rate with the exact exponential map.

#![allow(dead_code)] // each test binary uses part of it
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub const G: f64 = 9.80665;

pub struct Synth {
    pub t_s: Vec<f64>,
    pub gyro_rad_s: Vec<[f64; 3]>,
    pub accel_m_s2: Vec<[f64; 3]>,
    pub up_true: Vec<[f64; 3]>,
}

/// Sample a motion: `rate(t)` is the body angular rate (rad/s), `lin_acc(t)` the inertial
/// linear acceleration (m/s²). Integrated on a 10× finer step; noise std in SI units; a constant
/// gyro bias added.
#[allow(clippy::too_many_arguments)] // one argument per property of the motion
pub fn make(
    r0: Matrix3<f64>,
    duration_s: f64,
    fs_hz: f64,
    rate: impl Fn(f64) -> Vector3<f64>,
    lin_acc: impl Fn(f64) -> Vector3<f64>,
    gyro_noise: f64,
    accel_noise: f64,
    bias: [f64; 3],
    seed: u64,
) -> Synth {
    make_sampled(r0, duration_s, fs_hz, rate, lin_acc, gyro_noise, accel_noise, bias, seed, false)
}

/// [`make`] with a choice of sampling: `average` makes each gyro and accelerometer sample (after
/// the first) the mean over the sample period that ends at its time stamp (the mean of the
/// sub-steps' midpoint values) instead of the value at the time stamp.
#[allow(clippy::too_many_arguments)]
pub fn make_sampled(
    r0: Matrix3<f64>,
    duration_s: f64,
    fs_hz: f64,
    rate: impl Fn(f64) -> Vector3<f64>,
    lin_acc: impl Fn(f64) -> Vector3<f64>,
    gyro_noise: f64,
    accel_noise: f64,
    bias: [f64; 3],
    seed: u64,
    average: bool,
) -> Synth {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let ng = Normal::new(0.0, gyro_noise.max(1e-300)).unwrap();
    let na = Normal::new(0.0, accel_noise.max(1e-300)).unwrap();
    let n = (duration_s * fs_hz).round() as usize;
    let sub = 10;
    let h = 1.0 / (fs_hz * sub as f64);
    let mut r = Rotation3::from_matrix_unchecked(r0);
    let mut s = Synth { t_s: vec![], gyro_rad_s: vec![], accel_m_s2: vec![], up_true: vec![] };
    let mut t = 0.0;
    for k in 0..n {
        let tk = k as f64 / fs_hz;
        let (mut w_sum, mut f_sum, mut m) = (Vector3::zeros(), Vector3::zeros(), 0usize);
        while t < tk - 1e-12 {
            // Midpoint rate over the sub-step: exact for rates that are linear over it.
            let w = rate(t + 0.5 * h);
            let half = r * Rotation3::from_scaled_axis(w * (0.5 * h));
            w_sum += w;
            f_sum += half.inverse() * (lin_acc(t + 0.5 * h) + Vector3::z() * G);
            m += 1;
            r *= Rotation3::from_scaled_axis(w * h);
            t += h;
        }
        let (w, f) = if average && m > 0 {
            (w_sum / m as f64, f_sum / m as f64)
        } else {
            (rate(tk), r.inverse() * (lin_acc(tk) + Vector3::z() * G))
        };
        let up = r.inverse() * Vector3::z();
        let gn = if gyro_noise > 0.0 { [ng.sample(&mut rng), ng.sample(&mut rng), ng.sample(&mut rng)] } else { [0.0; 3] };
        let an = if accel_noise > 0.0 { [na.sample(&mut rng), na.sample(&mut rng), na.sample(&mut rng)] } else { [0.0; 3] };
        s.t_s.push(tk);
        s.gyro_rad_s.push([w.x + bias[0] + gn[0], w.y + bias[1] + gn[1], w.z + bias[2] + gn[2]]);
        s.accel_m_s2.push([f.x + an[0], f.y + an[1], f.z + an[2]]);
        s.up_true.push([up.x, up.y, up.z]);
    }
    s
}

/// The body rate of the tumbling runs: still for 2 s, then rates about all three axes that take
/// the sensor through both Euler singularities (`phase` shifts the first axis).
pub fn tumbling_rate(t: f64, phase: f64) -> Vector3<f64> {
    if t < 2.0 {
        Vector3::zeros()
    } else {
        Vector3::new(1.3 * (0.9 * t + phase).sin(), 2.1 * (0.37 * t).cos(), 0.8 * (1.7 * t).sin())
    }
}

/// The linear acceleration of the tumbling runs, with a 60 m/s² knock every 7 s.
pub fn tumbling_acc(t: f64) -> Vector3<f64> {
    let knock = if (t % 7.0) < 0.03 { 60.0 } else { 0.0 };
    if t < 2.0 {
        Vector3::zeros()
    } else {
        Vector3::new(3.0 * (5.0 * t).sin() + knock, 2.0 * (3.1 * t).cos(), 4.0 * (7.0 * t).sin())
    }
}

pub fn err_deg(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    kneel_ekf::inclination_error_deg(a, b)
}
