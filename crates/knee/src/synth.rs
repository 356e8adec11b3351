//! Small synthetic hinge recordings for the unit tests: a thigh and a shank joined by an exact
//! hinge, moving in a gait-like pattern with some out-of-plane rotation, sensors at random
//! mountings. Independent of the crate's estimators (orientations are built directly).

use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::calib::Calibration;
use crate::hinge::{Mat3, Vec3, mat_to_rows};

pub(crate) struct Synth {
    pub t_s: Vec<f64>,
    pub gyro1: Vec<[f64; 3]>,
    pub gyro2: Vec<[f64; 3]>,
    pub acc1: Vec<[f64; 3]>,
    pub acc2: Vec<[f64; 3]>,
    /// `up` with the given inclination error pattern added.
    pub up1: Vec<[f64; 3]>,
    pub up2: Vec<[f64; 3]>,
    pub knee_deg: Vec<f64>,
    pub truth: Calibration,
}

pub(crate) struct SynthOptions {
    pub seed: u64,
    pub fs_hz: f64,
    pub standing_s: f64,
    pub moving_s: f64,
    /// Knee swing amplitude (deg); 0 for a rigid leg.
    pub knee_amp_deg: f64,
    /// Amplitude of out-of-plane thigh rotation (abduction, internal rotation), deg.
    pub out_of_plane_deg: f64,
    /// Slow turning rate, rad/s.
    pub turn_rad_s: f64,
    /// Amplitude of a gait-locked inclination error on each `up`, deg (linear accelerations).
    pub incl_error_deg: f64,
    /// White noise on `up`, deg.
    pub up_noise_deg: f64,
    pub gyro_noise_rad_s: f64,
    pub gyro_bias_rad_s: f64,
    /// Roll the whole leg 90° onto its side (hinge vertical) between these times, s.
    pub lie_on_side_s: Option<(f64, f64)>,
    /// Slow variation of the stride frequency, as a fraction of it (two slow sinusoids); 0:
    /// strictly periodic.
    pub stride_variation: f64,
    /// Amplitude of an internal-rotation term at the stride frequency, deg (0: the out-of-plane
    /// rates repeat every half stride up to sign).
    pub odd_rotation_deg: f64,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            seed: 1,
            fs_hz: 100.0,
            standing_s: 3.0,
            moving_s: 20.0,
            knee_amp_deg: 30.0,
            out_of_plane_deg: 6.0,
            turn_rad_s: 0.1,
            incl_error_deg: 0.0,
            up_noise_deg: 0.2,
            gyro_noise_rad_s: 0.01,
            gyro_bias_rad_s: 0.02,
            lie_on_side_s: None,
            stride_variation: 0.0,
            odd_rotation_deg: 0.0,
        }
    }
}

pub(crate) fn rot(axis: Vec3, a: f64) -> Mat3 {
    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), a).into_inner()
}

fn random_rotation(rng: &mut ChaCha8Rng) -> Mat3 {
    let axis = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
    rot(axis, rng.random_range(-3.0..3.0))
}

pub(crate) fn synth(o: &SynthOptions) -> Synth {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let (m1, m2) = (random_rotation(&mut rng), random_rotation(&mut rng)); // imu → segment
    let (x, y, z) = (Vec3::x(), Vec3::y(), Vec3::z());
    let f = 0.9; // stride frequency, Hz
    let two_pi = std::f64::consts::TAU;
    // Segment orientations (segment → world): hinge along segment y (subject's left).
    let pose = |t: f64| -> (Mat3, Mat3, f64) {
        let tm = (t - o.standing_s).max(0.0);
        let ramp = (tm / 1.0).min(1.0); // ease into the movement
        let (n1, n2) = (two_pi * 0.071, two_pi * 0.023);
        let wobble = o.stride_variation * (((n1 * tm + 0.4).sin() - 0.4f64.sin()) / n1 + ((n2 * tm + 1.3).sin() - 1.3f64.sin()) / n2);
        let ph = two_pi * f * (tm + wobble);
        let knee = o.knee_amp_deg.to_radians() * ramp * (1.0 - (ph - 0.8).cos()); // ≥ 0
        let hip = 25f64.to_radians() * ramp * ph.sin();
        let abd = o.out_of_plane_deg.to_radians() * ramp * (ph + 0.5).sin();
        let int = o.out_of_plane_deg.to_radians() * ramp * (2.0 * ph).sin() + o.odd_rotation_deg.to_radians() * ramp * (ph + 1.1).sin();
        let yaw = o.turn_rad_s * tm;
        let side = match o.lie_on_side_s {
            Some((a, b)) if t > a - 1.0 && t < b + 1.0 => {
                let s = ((t - (a - 1.0)).min(1.0)).min((b + 1.0 - t).min(1.0)).max(0.0);
                std::f64::consts::FRAC_PI_2 * (0.5 - 0.5 * (std::f64::consts::PI * s).cos())
            }
            _ => 0.0,
        };
        let thigh = rot(z, yaw) * rot(x, side) * rot(x, abd) * rot(z, int) * rot(y, -hip);
        let shank = thigh * rot(y, knee);
        (thigh, shank, knee)
    };
    let n_up = Normal::new(0.0, o.up_noise_deg.to_radians().max(1e-12)).expect("valid sd");
    let n_g = Normal::new(0.0, o.gyro_noise_rad_s.max(1e-12)).expect("valid sd");
    let bias1 = Vec3::new(1.0, -0.5, 0.7).normalize() * o.gyro_bias_rad_s;
    let bias2 = Vec3::new(-0.3, 0.8, 0.4).normalize() * o.gyro_bias_rad_s;
    let n = ((o.standing_s + o.moving_s) * o.fs_hz) as usize;
    let h = 1e-4;
    let mut s = Synth { t_s: vec![], gyro1: vec![], gyro2: vec![], acc1: vec![], acc2: vec![], up1: vec![], up2: vec![], knee_deg: vec![], truth: Calibration { hinge_thigh: (m1.transpose() * y).into(), hinge_shank: (m2.transpose() * y).into(), m12_0: mat_to_rows(&(m2.transpose() * m1)), knee0_deg: 0.0 } };
    let body_rate = |ra: &Mat3, rb: &Mat3| -> Vec3 {
        let d = Rotation3::from_matrix_unchecked(ra.transpose() * rb);
        d.scaled_axis() / (2.0 * h)
    };
    for i in 0..n {
        let t = i as f64 / o.fs_hz;
        let (th, sh, knee) = pose(t);
        let (tha, sha, _) = pose(t - h);
        let (thb, shb, _) = pose(t + h);
        let (r1, r2) = (th * m1, sh * m2); // imu → world
        let w1 = body_rate(&(tha * m1), &(thb * m1)) + bias1;
        let w2 = body_rate(&(sha * m2), &(shb * m2)) + bias2;
        let noisy = |v: Vec3, rng: &mut ChaCha8Rng| v + Vector3::new(n_g.sample(rng), n_g.sample(rng), n_g.sample(rng));
        let u1 = r1.transpose() * z;
        let u2 = r2.transpose() * z;
        // Gait-locked inclination error about a sensor axis (what linear accelerations cause).
        let e = o.incl_error_deg.to_radians() * (two_pi * 2.0 * f * t).sin();
        let perturb = |u: Vec3, e: f64, rng: &mut ChaCha8Rng| {
            let ax = u.cross(&Vec3::new(0.3, 0.5, 0.8)).normalize();
            let ax2 = u.cross(&ax).normalize();
            rot(ax, e + n_up.sample(rng)) * rot(ax2, n_up.sample(rng)) * u
        };
        s.t_s.push(t);
        s.gyro1.push(noisy(w1, &mut rng).into());
        s.gyro2.push(noisy(w2, &mut rng).into());
        s.acc1.push((u1 * 9.80665 + Vector3::new(n_g.sample(&mut rng), n_g.sample(&mut rng), n_g.sample(&mut rng)) * 3.0).into());
        s.acc2.push((u2 * 9.80665 + Vector3::new(n_g.sample(&mut rng), n_g.sample(&mut rng), n_g.sample(&mut rng)) * 3.0).into());
        s.up1.push(perturb(u1, e, &mut rng).into());
        s.up2.push(perturb(u2, -0.7 * e, &mut rng).into());
        s.knee_deg.push(knee.to_degrees());
    }
    s
}

pub(crate) fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let (a, b) = (Vec3::from(a).normalize(), Vec3::from(b).normalize());
    a.cross(&b).norm().atan2(a.dot(&b)).to_degrees()
}

pub(crate) fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}
