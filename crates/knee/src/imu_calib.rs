//! IMU-only calibration, the paper's named open problem (§5): the hinge axis in both IMU
//! frames from the gyros during ordinary movement (Seel et al. 2012/2014), its sign from the
//! flexion convention, and `M12_0` from a still standing window.

use nalgebra::{Matrix4, SymmetricEigen, Vector4};
use serde::{Deserialize, Serialize};

use crate::calib::Calibration;
use crate::error::{Error, Result, Segment, check_non_negative, check_positive, check_ranges};
use crate::hinge::{Mat3, Vec3, mat_to_rows, solve_hinge, unit};
use crate::paper::{check_len, unwrap_near};

/// One IMU's recording as the calibration needs it, all arrays sample-aligned with `t_s`.
#[derive(Debug, Clone, Copy)]
pub struct ImuRecording<'a> {
    /// Sample times, s, strictly increasing; both IMUs must share one time base.
    pub t_s: &'a [f64],
    /// Gyro, rad/s, in this IMU's frame.
    pub gyro_rad_s: &'a [[f64; 3]],
    /// Accelerometer (specific force), m/s², in this IMU's frame.
    pub accel_m_s2: &'a [[f64; 3]],
    /// The inclination filter's `up` vectors (used to fix the axes' signs by the flexion
    /// convention over the functional window).
    pub up: &'a [[f64; 3]],
}

impl<'a> ImuRecording<'a> {
    /// The samples `r` of the recording.
    pub fn range(&self, r: std::ops::Range<usize>) -> ImuRecording<'a> {
        ImuRecording { t_s: &self.t_s[r.clone()], gyro_rad_s: &self.gyro_rad_s[r.clone()], accel_m_s2: &self.accel_m_s2[r.clone()], up: &self.up[r] }
    }
}

/// Settings and acceptance limits of [`calibrate_imu_only`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuCalibParams {
    /// Static window: largest RMS of the gyro's deviation from its mean, rad/s.
    pub max_static_gyro_rms_rad_s: f64,
    /// Static window: largest mean gyro rate (a bias larger than this is motion), rad/s.
    pub max_static_gyro_mean_rad_s: f64,
    /// Static window: largest RMS of the accelerometer's deviation from its mean, m/s².
    pub max_static_accel_rms_m_s2: f64,
    /// Fewest samples in the static window.
    pub min_static_samples: usize,
    /// Fewest samples in the functional window.
    pub min_functional_samples: usize,
    /// Functional window: smallest gyro RMS of each IMU, rad/s ("no movement").
    pub min_gyro_rms_rad_s: f64,
    /// Functional window: smallest RMS of the knee rate `h2·ω2 − h1·ω1`, rad/s.
    pub min_knee_rate_rms_rad_s: f64,
    /// Smallest ratio of the least to the largest eigenvalue of the fit's normal matrix; below
    /// it the movement leaves the axes undetermined.
    pub min_conditioning: f64,
    /// Largest hinge residual RMS (`|ω1×h1| − |ω2×h2|`), rad/s: above it the joint does not
    /// behave as a hinge or the two streams are not synchronised.
    pub max_residual_rms_rad_s: f64,
    /// At most this many samples (evenly spaced) enter the axis fit.
    pub max_fit_samples: usize,
    /// Huber threshold in robust standard deviations of the residual.
    pub huber_k: f64,
    /// Levenberg–Marquardt iterations per start.
    pub max_iterations: usize,
    /// Smallest angle between gravity and the hinge axis at standing, degrees.
    pub min_gravity_hinge_angle_deg: f64,
    /// A found static window ([`find_standing`], `--static auto`): the shortest still stretch
    /// taken, s.
    pub auto_static_min_s: f64,
    /// The knee's 1st percentile over the movement, relative to the static window's pose, must
    /// lie in `[standing_knee_min_deg, standing_knee_max_deg]` for that pose to pass as
    /// standing: in gait (and knee bends from standing) the knee comes near full extension, so
    /// a pose it never comes near (sitting, the units lying on a table) was not standing.
    pub standing_knee_min_deg: f64,
    /// Upper end of that range, degrees (running keeps the knee flexed by 10–20° at its most
    /// extended).
    pub standing_knee_max_deg: f64,
    /// Largest `gravity_hinge_mismatch_deg` of a pose that passes as standing, degrees. Gravity
    /// makes one angle with the hinge axis seen from either segment while the leg is whole;
    /// units lying apart (on a table) disagree.
    pub standing_max_mismatch_deg: f64,
    /// Largest angle, degrees, between the thigh's gravity direction in a pose that passes as
    /// standing and its mean over the movement: walking and running keep the thigh within
    /// some 30° of upright, sitting turns it by about 90°.
    pub standing_max_thigh_tilt_deg: f64,
    /// The mounting check ([`crate::check_mounting`]): the length of its windows, s. The hinge
    /// axes are fitted again in each window of movement.
    pub mounting_window_s: f64,
    /// The mounting check: the least share of a window's samples in which the knee moves (its
    /// rate `h2·ω2 − h1·ω1` at least `min_knee_rate_rms_rad_s`) for its axes to be fitted. A
    /// window mostly standing, with a few seconds of gait in it, can fit other axes as well as
    /// the right ones.
    pub mounting_min_moving_fraction: f64,
    /// The mounting check: the largest angle, degrees, between a window's hinge axis and the
    /// calibration's, in either unit's frame, before it warns that the unit may have moved on
    /// its segment.
    pub max_axis_change_deg: f64,
    /// The mounting check: the largest difference, degrees, between the knee angle of a later
    /// still standing pose and the calibration pose's, before it warns (a unit turned about the
    /// knee's axis, which the axes do not show, or a different stance).
    pub max_standing_change_deg: f64,
}

impl Default for ImuCalibParams {
    fn default() -> Self {
        ImuCalibParams {
            max_static_gyro_rms_rad_s: 0.1,
            max_static_gyro_mean_rad_s: 0.3,
            max_static_accel_rms_m_s2: 0.5,
            min_static_samples: 10,
            min_functional_samples: 100,
            min_gyro_rms_rad_s: 0.2,
            min_knee_rate_rms_rad_s: 0.2,
            min_conditioning: 1e-3,
            max_residual_rms_rad_s: 1.0,
            max_fit_samples: 4000,
            huber_k: 2.0,
            max_iterations: 60,
            min_gravity_hinge_angle_deg: 20.0,
            auto_static_min_s: 2.0,
            standing_knee_min_deg: -15.0,
            standing_knee_max_deg: 30.0,
            standing_max_mismatch_deg: 10.0,
            standing_max_thigh_tilt_deg: 45.0,
            mounting_window_s: 30.0,
            mounting_min_moving_fraction: 0.5,
            max_axis_change_deg: 5.0,
            max_standing_change_deg: 5.0,
        }
    }
}

impl ImuCalibParams {
    /// The first of the static window's tests that one unit's statistics over a window fail,
    /// as (what, found, limit), or None when the unit is still there. NaN fails.
    fn static_failure(&self, gyro_rms_dev: f64, gyro_mean: f64, accel_rms_dev: f64) -> Option<(&'static str, f64, f64)> {
        [
            ("gyro RMS deviation (rad/s)", gyro_rms_dev, self.max_static_gyro_rms_rad_s),
            ("mean gyro rate (rad/s)", gyro_mean, self.max_static_gyro_mean_rad_s),
            ("accelerometer RMS deviation (m/s²)", accel_rms_dev, self.max_static_accel_rms_m_s2),
        ]
        .into_iter()
        .find(|&(_, found, limit)| found.is_nan() || found > limit)
    }

    /// Checks every setting's range; the error names the first one out of range.
    pub fn validate(&self) -> Result<()> {
        check_positive(&[
            ("max_static_gyro_rms_rad_s", self.max_static_gyro_rms_rad_s),
            ("max_static_gyro_mean_rad_s", self.max_static_gyro_mean_rad_s),
            ("max_static_accel_rms_m_s2", self.max_static_accel_rms_m_s2),
            ("max_residual_rms_rad_s", self.max_residual_rms_rad_s),
            ("huber_k", self.huber_k),
            ("auto_static_min_s", self.auto_static_min_s),
            ("standing_max_mismatch_deg", self.standing_max_mismatch_deg),
            ("standing_max_thigh_tilt_deg", self.standing_max_thigh_tilt_deg),
            ("mounting_window_s", self.mounting_window_s),
            ("max_axis_change_deg", self.max_axis_change_deg),
            ("max_standing_change_deg", self.max_standing_change_deg),
        ])?;
        check_non_negative(&[("min_gyro_rms_rad_s", self.min_gyro_rms_rad_s), ("min_knee_rate_rms_rad_s", self.min_knee_rate_rms_rad_s)])?;
        check_ranges(&[
            ("min_conditioning", self.min_conditioning, (0.0..1.0).contains(&self.min_conditioning), "0 ≤ min_conditioning < 1"),
            ("min_gravity_hinge_angle_deg", self.min_gravity_hinge_angle_deg, (0.0..90.0).contains(&self.min_gravity_hinge_angle_deg), "an angle in [0, 90)"),
            ("standing_knee_min_deg", self.standing_knee_min_deg, self.standing_knee_min_deg.is_finite() && self.standing_knee_min_deg <= 0.0, "a finite angle ≤ 0"),
            ("standing_knee_max_deg", self.standing_knee_max_deg, self.standing_knee_max_deg.is_finite() && self.standing_knee_max_deg >= 0.0, "a finite angle ≥ 0"),
            ("mounting_min_moving_fraction", self.mounting_min_moving_fraction, (0.0..=1.0).contains(&self.mounting_min_moving_fraction), "a fraction in [0, 1]"),
        ])?;
        let counts = [
            ("min_static_samples", self.min_static_samples, 2),
            ("min_functional_samples", self.min_functional_samples, 10),
            ("max_fit_samples", self.max_fit_samples, 10),
            ("max_iterations", self.max_iterations, 1),
        ];
        for (name, found, least) in counts {
            if found < least {
                return Err(Error::InvalidParameter { name: name.into(), found: found as f64, expected: format!("at least {least}") });
            }
        }
        Ok(())
    }
}

/// How good an IMU-only calibration is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationQuality {
    /// RMS of the hinge residual `|ω1×h1| − |ω2×h2|` over the fit samples, rad/s.
    pub hinge_residual_rms_rad_s: f64,
    /// Least/largest eigenvalue ratio of the axis fit's normal matrix (1 is ideal, 0 is an
    /// undetermined axis).
    pub conditioning: f64,
    /// Samples that entered the axis fit.
    pub fit_samples: usize,
    /// RMS of the knee rate `h2·ω2 − h1·ω1` over the functional window, rad/s.
    pub knee_rate_rms_rad_s: f64,
    /// `Σ knee / Σ |knee|` over the functional window for the chosen axis signs (1 when the
    /// knee only flexes, relative to standing).
    pub flexion_asymmetry: f64,
    /// The same for the other relative sign of the two axes (the rejected alternative).
    pub alternative_asymmetry: f64,
    /// Gravity–hinge angle at standing, degrees (mean of both frames).
    pub gravity_hinge_angle_deg: f64,
    /// Difference of that angle between the thigh and the shank frame, degrees; the axes are
    /// each moved by half of it so that the calibration is consistent (`M12_0·h1 = h2`).
    pub gravity_hinge_mismatch_deg: f64,
    /// Static window gyro RMS deviation, thigh and shank, rad/s.
    pub static_gyro_rms_rad_s: [f64; 2],
    /// Static window accelerometer RMS deviation, thigh and shank, m/s².
    pub static_accel_rms_m_s2: [f64; 2],
    /// Static window used, s.
    pub static_window_s: [f64; 2],
    /// Functional window used, s.
    pub functional_window_s: [f64; 2],
    /// 1st percentile of the knee angle (the paper's, chosen signs) over the functional
    /// window, degrees relative to the static window's pose: near 0 (or up to 10–20° for
    /// running) when that pose was standing ([`CalibrationQuality::looks_standing`]).
    #[serde(default)]
    pub knee_p1_deg: f64,
    /// Angle between the thigh's gravity direction over the static window and its mean `up`
    /// over the functional window, degrees: small when the static pose was standing.
    #[serde(default)]
    pub thigh_tilt_deg: f64,
}

impl CalibrationQuality {
    /// Why the static window's pose does not pass as standing, or None when it does: gravity's
    /// angle with the hinge axis must agree between the two frames (within
    /// `standing_max_mismatch_deg`), the thigh must be near its mean attitude over the movement
    /// (within `standing_max_thigh_tilt_deg`), and the knee's 1st percentile over the movement
    /// must lie in `standing_knee_min_deg` … `standing_knee_max_deg` of `params`.
    pub fn not_standing(&self, params: &ImuCalibParams) -> Option<String> {
        if self.gravity_hinge_mismatch_deg.is_nan() || self.gravity_hinge_mismatch_deg > params.standing_max_mismatch_deg {
            return Some(format!(
                "gravity's angle with the hinge axis differs by {:.1}° between the thigh and the shank frame (a whole leg: ≤ {}°)",
                self.gravity_hinge_mismatch_deg, params.standing_max_mismatch_deg
            ));
        }
        if self.thigh_tilt_deg.is_nan() || self.thigh_tilt_deg > params.standing_max_thigh_tilt_deg {
            return Some(format!(
                "the thigh is {:.1}° from its mean attitude over the movement (standing: ≤ {}°; sitting turns it by about 90°)",
                self.thigh_tilt_deg, params.standing_max_thigh_tilt_deg
            ));
        }
        if !(params.standing_knee_min_deg..=params.standing_knee_max_deg).contains(&self.knee_p1_deg) {
            return Some(format!(
                "over the movement the knee's 1st percentile is {:.1}° from that pose (standing: {}..{}°)",
                self.knee_p1_deg, params.standing_knee_min_deg, params.standing_knee_max_deg
            ));
        }
        None
    }

    /// The warning for a calibration whose static pose does not pass as standing (None when
    /// it does), as the CLI and the Python package give it.
    pub fn standing_warning(&self, params: &ImuCalibParams) -> Option<String> {
        let [a, b] = self.static_window_s;
        self.not_standing(params).map(|why| {
            format!("the static window {a:.2}..{b:.2} s may not be standing: {why}; the knee angle is relative to that pose")
        })
    }

    /// Whether the static window's pose passes as standing ([`CalibrationQuality::not_standing`]).
    pub fn looks_standing(&self, params: &ImuCalibParams) -> bool {
        self.not_standing(params).is_none()
    }
}

/// Result of the joint-axis fit: the hinge axis in each frame, each up to sign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFit {
    /// Axis in the thigh frame (unit).
    pub hinge_thigh: [f64; 3],
    /// Axis in the shank frame (unit).
    pub hinge_shank: [f64; 3],
    /// RMS residual, rad/s.
    pub residual_rms_rad_s: f64,
    /// Least/largest eigenvalue ratio of the normal matrix at the solution.
    pub conditioning: f64,
    /// Samples used.
    pub samples: usize,
}

/// Checks that a time axis is finite and strictly increasing.
pub(crate) fn check_time_axis(segment: Segment, t_s: &[f64]) -> Result<()> {
    for (i, w) in t_s.windows(2).enumerate() {
        if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) || !w[1].is_finite() || !w[0].is_finite() {
            return Err(Error::NonMonotonicTime { segment, index: i + 1, t_s: w[1], previous_s: w[0] });
        }
    }
    Ok(())
}

pub(crate) fn median_dt(t_s: &[f64]) -> f64 {
    let mut d: Vec<f64> = t_s.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return f64::NAN;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Checks that the two IMUs' streams are complete and on one time base: equal lengths,
/// equal rates, and sample times that agree to half a sample period.
pub fn check_pair(thigh: &ImuRecording<'_>, shank: &ImuRecording<'_>) -> Result<()> {
    for (seg, r) in [(Segment::Thigh, thigh), (Segment::Shank, shank)] {
        let n = r.t_s.len();
        check_len(&format!("{seg} gyro"), n, r.gyro_rad_s.len())?;
        check_len(&format!("{seg} accelerometer"), n, r.accel_m_s2.len())?;
        check_len(&format!("{seg} up"), n, r.up.len())?;
        check_time_axis(seg, r.t_s)?;
    }
    let (d1, d2) = (median_dt(thigh.t_s), median_dt(shank.t_s));
    if d1.is_finite() && d2.is_finite() && ((d1 - d2) / d1).abs() > 0.01 {
        return Err(Error::RateMismatch { thigh_hz: 1.0 / d1, shank_hz: 1.0 / d2 });
    }
    check_len("shank stream (thigh and shank sample counts)", thigh.t_s.len(), shank.t_s.len())?;
    let tolerance_s = if d1.is_finite() { 0.5 * d1 } else { 0.0 };
    for (i, (a, b)) in thigh.t_s.iter().zip(shank.t_s).enumerate() {
        if (a - b).abs() > tolerance_s {
            return Err(Error::TimeMismatch { index: i, thigh_s: *a, shank_s: *b, tolerance_s });
        }
    }
    Ok(())
}

/// Residual `|ω1×j1| − |ω2×j2|` and its gradient rows with respect to the tangent-plane
/// coordinates of `j1` (basis `b1`) and `j2` (basis `b2`).
fn residual_row(w1: &Vec3, w2: &Vec3, j1: &Vec3, j2: &Vec3, b1: &[Vec3; 2], b2: &[Vec3; 2]) -> (f64, Vector4<f64>) {
    // d|ω×j|/dj = (ω×j)×ω / |ω×j|; zero where ω ∥ j (the kink of the norm).
    let grad = |w: &Vec3, j: &Vec3| {
        let v = w.cross(j);
        let n = v.norm();
        (n, if n > 1e-12 { v.cross(w) / n } else { Vec3::zeros() })
    };
    let (n1, g1) = grad(w1, j1);
    let (n2, g2) = grad(w2, j2);
    (n1 - n2, Vector4::new(g1.dot(&b1[0]), g1.dot(&b1[1]), -g2.dot(&b2[0]), -g2.dot(&b2[1])))
}

fn tangent_basis(j: &Vec3) -> [Vec3; 2] {
    let a = if j.x.abs() < 0.6 { Vec3::x() } else if j.y.abs() < 0.6 { Vec3::y() } else { Vec3::z() };
    let e1 = (a - j * j.dot(&a)).normalize();
    [e1, j.cross(&e1)]
}

fn huber(r: f64, c: f64) -> f64 {
    if r.abs() <= c { 0.5 * r * r } else { c * r.abs() - 0.5 * c * c }
}

fn robust_scale(r: &[f64]) -> f64 {
    let mut a: Vec<f64> = r.iter().map(|x| x.abs()).collect();
    a.sort_by(f64::total_cmp);
    (1.4826 * a.get(a.len() / 2).copied().unwrap_or(0.0)).max(1e-6)
}

/// Mean of the smallest 90 % of the squared residuals.
pub(crate) fn trimmed_mean_square(r: &[f64]) -> f64 {
    let mut sq: Vec<f64> = r.iter().map(|x| x * x).collect();
    sq.sort_by(f64::total_cmp);
    let keep = (sq.len() * 9).div_ceil(10).max(1).min(sq.len());
    sq[..keep].iter().sum::<f64>() / keep.max(1) as f64
}

pub(crate) fn residuals(w1: &[Vec3], w2: &[Vec3], j1: &Vec3, j2: &Vec3) -> Vec<f64> {
    w1.iter().zip(w2).map(|(a, b)| a.cross(j1).norm() - b.cross(j2).norm()).collect()
}

/// Robust Levenberg–Marquardt from one start; returns the axes and their trimmed mean square
/// residual (comparable between starts, unlike Huber costs with different thresholds).
pub(crate) fn fit_from(w1: &[Vec3], w2: &[Vec3], mut j1: Vec3, mut j2: Vec3, params: &ImuCalibParams) -> (Vec3, Vec3, f64) {
    let mut lambda = 1e-3;
    let mut r = residuals(w1, w2, &j1, &j2);
    for _ in 0..params.max_iterations {
        let c = params.huber_k * robust_scale(&r);
        let cost: f64 = r.iter().map(|&x| huber(x, c)).sum();
        let (b1, b2) = (tangent_basis(&j1), tangent_basis(&j2));
        let mut a = Matrix4::<f64>::zeros();
        let mut g = Vector4::<f64>::zeros();
        for (p, q) in w1.iter().zip(w2) {
            let (ri, row) = residual_row(p, q, &j1, &j2, &b1, &b2);
            let wt = if ri.abs() <= c { 1.0 } else { c / ri.abs() };
            a += wt * row * row.transpose();
            g += wt * ri * row;
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut damped = a;
            for k in 0..4 {
                damped[(k, k)] += lambda * a[(k, k)].max(1e-12);
            }
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let d = chol.solve(&(-g));
            let t1 = (j1 + b1[0] * d[0] + b1[1] * d[1]).normalize();
            let t2 = (j2 + b2[0] * d[2] + b2[1] * d[3]).normalize();
            let rt = residuals(w1, w2, &t1, &t2);
            let cost_t: f64 = rt.iter().map(|&x| huber(x, c)).sum();
            if cost_t < cost {
                j1 = t1;
                j2 = t2;
                r = rt;
                lambda = (lambda / 3.0).max(1e-9);
                improved = d.norm() > 1e-10;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (j1, j2, trimmed_mean_square(&r))
}

/// The dominant eigenvector of `Σ ω ωᵀ` and the other two: starts for the fit (for a planar
/// movement the dominant one is the hinge axis).
fn principal_axes(w: &[Vec3]) -> [Vec3; 3] {
    let mut s = Mat3::zeros();
    for v in w {
        s += v * v.transpose();
    }
    let eig = SymmetricEigen::new(s);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    idx.map(|i| eig.eigenvectors.column(i).into_owned())
}

/// The hinge axis in both IMU frames from the two gyros during movement (Seel et al.): for a
/// hinge the rotation rates off the axis are the same in both segments,
///
/// ```text
/// |ω1 × j1| = |ω2 × j2|   at every sample,
/// ```
///
/// solved for the unit vectors `j1`, `j2` by Levenberg–Marquardt on their tangent planes with
/// Huber weights (iteratively reweighted), from several starts (the principal axes of each
/// gyro's rates). The signs are not fixed here. Errors when either gyro barely moves or the
/// solution is undetermined (a knee that did not bend).
pub fn fit_hinge_axes(gyro_thigh_rad_s: &[[f64; 3]], gyro_shank_rad_s: &[[f64; 3]], params: &ImuCalibParams) -> Result<AxisFit> {
    let (w1, w2) = fit_samples(gyro_thigh_rad_s, gyro_shank_rad_s, params)?;
    let (j1, j2) = best_of_starts(&w1, &w2, params)?;
    finish_fit(&w1, &w2, j1, j2, params)
}

/// The fit's samples (at most `max_fit_samples`, evenly spaced, both gyros finite), or the
/// error when there are too few or either gyro barely moves.
pub(crate) fn fit_samples(gyro_thigh_rad_s: &[[f64; 3]], gyro_shank_rad_s: &[[f64; 3]], params: &ImuCalibParams) -> Result<(Vec<Vec3>, Vec<Vec3>)> {
    let n = gyro_thigh_rad_s.len();
    check_len("shank gyro", n, gyro_shank_rad_s.len())?;
    let stride = n.div_ceil(params.max_fit_samples.max(1)).max(1);
    let (mut w1, mut w2) = (Vec::new(), Vec::new());
    for i in (0..n).step_by(stride) {
        let (a, b) = (Vec3::from(gyro_thigh_rad_s[i]), Vec3::from(gyro_shank_rad_s[i]));
        if a.iter().chain(b.iter()).all(|x| x.is_finite()) {
            w1.push(a);
            w2.push(b);
        }
    }
    if w1.len() < params.min_functional_samples.max(4) {
        return Err(not_excited(format!("{} usable gyro samples, need {}", w1.len(), params.min_functional_samples.max(4))));
    }
    let rms = |w: &[Vec3]| (w.iter().map(|v| v.norm_squared()).sum::<f64>() / w.len() as f64).sqrt();
    let (rms1, rms2) = (rms(&w1), rms(&w2));
    if rms1 < params.min_gyro_rms_rad_s || rms2 < params.min_gyro_rms_rad_s {
        return Err(not_excited(format!(
            "no movement: gyro RMS thigh {rms1:.3} rad/s, shank {rms2:.3} rad/s, need at least {} rad/s in each",
            params.min_gyro_rms_rad_s
        )));
    }
    Ok((w1, w2))
}

fn not_excited(message: String) -> Error {
    Error::NotExcited { window_s: None, message }
}

/// The fit from several starts (the principal axes of each gyro's rates), the best by its
/// trimmed mean square residual.
pub(crate) fn best_of_starts(w1: &[Vec3], w2: &[Vec3], params: &ImuCalibParams) -> Result<(Vec3, Vec3)> {
    let (p1, p2) = (principal_axes(w1), principal_axes(w2));
    let mut best: Option<(Vec3, Vec3, f64)> = None;
    for (a, b) in [(0, 0), (0, 1), (1, 0), (1, 1), (0, 2), (2, 0), (2, 2), (1, 2), (2, 1)] {
        let (j1, j2, cost) = fit_from(w1, w2, p1[a], p2[b], params);
        if best.is_none_or(|(_, _, c)| cost < c) {
            best = Some((j1, j2, cost));
        }
    }
    best.map(|(j1, j2, _)| (j1, j2)).ok_or_else(|| not_excited("the axis fit found no solution".into()))
}

/// The fit's residual RMS and conditioning at the axes `j1`, `j2`; the error when the
/// movement leaves them undetermined.
pub(crate) fn finish_fit(w1: &[Vec3], w2: &[Vec3], j1: Vec3, j2: Vec3, params: &ImuCalibParams) -> Result<AxisFit> {
    let r = residuals(w1, w2, &j1, &j2);
    let residual_rms_rad_s = (r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64).sqrt();
    let (b1, b2) = (tangent_basis(&j1), tangent_basis(&j2));
    let mut a = Matrix4::<f64>::zeros();
    for (p, q) in w1.iter().zip(w2) {
        let (_, row) = residual_row(p, q, &j1, &j2, &b1, &b2);
        a += row * row.transpose();
    }
    let ev = SymmetricEigen::new(a).eigenvalues;
    let (lo, hi) = (ev.min(), ev.max());
    let conditioning = if hi > 0.0 { (lo / hi).max(0.0) } else { 0.0 };
    if conditioning < params.min_conditioning {
        return Err(not_excited(format!(
            "the hinge axes are undetermined (normal-matrix conditioning {conditioning:.2e}, need ≥ {:.1e}): the knee must bend during the window",
            params.min_conditioning
        )));
    }
    Ok(AxisFit { hinge_thigh: j1.into(), hinge_shank: j2.into(), residual_rms_rad_s, conditioning, samples: w1.len() })
}

/// `M12_0` from two vectors known in both frames (TRIAD with gravity as the exact vector):
/// gravity `g1`, `g2` and the hinge axis `h1`, `h2`. First the gravity–hinge angle is made
/// equal in both frames (each axis turned, in its plane with gravity, to the mean angle), so
/// that the result maps both exactly: `M·g1 = g2`, `M·h1' = h2'`. Returns `(M, h1', h2')`.
pub fn m12_from_gravity_and_hinge(g1: [f64; 3], h1: [f64; 3], g2: [f64; 3], h2: [f64; 3]) -> Result<(Mat3, Vec3, Vec3)> {
    let (g1, h1, g2, h2) = (unit(g1, "thigh gravity")?, unit(h1, "thigh hinge")?, unit(g2, "shank gravity")?, unit(h2, "shank hinge")?);
    let perp = |g: &Vec3, h: &Vec3, seg: &str| {
        let p = h - g * g.dot(h);
        if p.norm() < 1e-6 {
            Err(Error::DegenerateGeometry { message: format!("gravity is along the hinge axis in the {seg} frame: the rotation about it is undetermined") })
        } else {
            Ok(p.normalize())
        }
    };
    let (p1, p2) = (perp(&g1, &h1, "thigh")?, perp(&g2, &h2, "shank")?);
    let beta = 0.5 * (g1.dot(&h1).clamp(-1.0, 1.0).acos() + g2.dot(&h2).clamp(-1.0, 1.0).acos());
    let t1 = Mat3::from_columns(&[g1, p1, g1.cross(&p1)]);
    let t2 = Mat3::from_columns(&[g2, p2, g2.cross(&p2)]);
    let m = t2 * t1.transpose();
    let (c, s) = (beta.cos(), beta.sin());
    Ok((m, g1 * c + p1 * s, g2 * c + p2 * s))
}

pub(crate) fn window(t_s: &[f64], range_s: [f64; 2]) -> std::ops::Range<usize> {
    let start = t_s.partition_point(|&t| t < range_s[0]);
    let end = t_s.partition_point(|&t| t <= range_s[1]);
    start..end.max(start)
}

fn mean3(v: &[[f64; 3]]) -> Vec3 {
    v.iter().fold(Vec3::zeros(), |acc, x| acc + Vec3::from(*x)) / v.len().max(1) as f64
}

fn rms_dev(v: &[[f64; 3]]) -> f64 {
    let m = mean3(v);
    (v.iter().map(|x| (Vec3::from(*x) - m).norm_squared()).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// Calibration from the IMUs alone.
///
/// 1. The hinge axis in each frame from the gyros over `functional_s` (default: everything
///    after the static window), less the gyro biases measured over the static window, by
///    [`fit_hinge_axes`].
/// 2. Gravity in each frame from the mean accelerometer over the still `static_s` window
///    (standing, knee angle 0 by definition); `M12_0` by [`m12_from_gravity_and_hinge`].
/// 3. The signs: of the four sign choices, the paper's angle over the functional window is
///    computed for each, and the one whose knee angle lies most to one side of standing and
///    on the positive side (`Σ knee / Σ |knee|` largest) is kept: the knee flexes, it does not
///    hyperextend (DESIGN §3). A wrong relative sign mixes in the thigh's own swing, which
///    goes both ways.
///
/// Errors: streams that do not fit together, a window that is too short, a static window
/// that is not still, a functional window with no knee movement, gravity along the hinge.
pub fn calibrate_imu_only(
    thigh: &ImuRecording<'_>,
    shank: &ImuRecording<'_>,
    static_s: [f64; 2],
    functional_s: Option<[f64; 2]>,
    params: &ImuCalibParams,
) -> Result<(Calibration, CalibrationQuality)> {
    params.validate()?;
    check_pair(thigh, shank)?;
    let t = thigh.t_s;
    let st = window(t, static_s);
    let needed = params.min_static_samples.max(2);
    if st.len() < needed {
        return Err(Error::WindowTooShort { what: "static".into(), start_s: static_s[0], end_s: static_s[1], found: st.len(), needed });
    }
    let mut static_gyro = [0.0; 2];
    let mut static_acc = [0.0; 2];
    let mut gravity = [Vec3::zeros(); 2];
    let mut bias = [Vec3::zeros(); 2];
    for (k, (seg, r)) in [(Segment::Thigh, thigh), (Segment::Shank, shank)].into_iter().enumerate() {
        let gyro = &r.gyro_rad_s[st.clone()];
        let acc = &r.accel_m_s2[st.clone()];
        let g_rms = rms_dev(gyro);
        let a_rms = rms_dev(acc);
        if let Some((quantity, found, limit)) = params.static_failure(g_rms, mean3(gyro).norm(), a_rms) {
            return Err(Error::NotStill { segment: seg, quantity: quantity.into(), found, limit, start_s: static_s[0], end_s: static_s[1] });
        }
        static_gyro[k] = g_rms;
        bias[k] = mean3(gyro);
        static_acc[k] = a_rms;
        gravity[k] = unit(mean3(acc).into(), &format!("{seg} mean accelerometer over the static window"))?;
    }

    let fw = functional_s.unwrap_or([t[st.end.saturating_sub(1)], f64::INFINITY]);
    let fr = window(t, fw);
    let functional_window_s = [t.get(fr.start).copied().unwrap_or(fw[0]), t.get(fr.end.saturating_sub(1)).copied().unwrap_or(fw[1])];
    let needed = params.min_functional_samples.max(4);
    if fr.len() < needed {
        return Err(Error::WindowTooShort { what: "functional".into(), start_s: fw[0], end_s: fw[1], found: fr.len(), needed });
    }
    let with_window = |e: Error| match e {
        Error::NotExcited { message, .. } => Error::NotExcited { window_s: Some(functional_window_s), message },
        other => other,
    };
    // The still window's mean rate is the gyro bias; a bias breaks |ω1×j1| = |ω2×j2|.
    let debias = |g: &[[f64; 3]], b: Vec3| -> Vec<[f64; 3]> { g.iter().map(|w| (Vec3::from(*w) - b).into()).collect() };
    let gyro1 = debias(&thigh.gyro_rad_s[fr.clone()], bias[0]);
    let gyro2 = debias(&shank.gyro_rad_s[fr.clone()], bias[1]);
    let fit = fit_hinge_axes(&gyro1, &gyro2, params).map_err(with_window)?;
    if fit.residual_rms_rad_s.is_nan() || fit.residual_rms_rad_s > params.max_residual_rms_rad_s {
        return Err(with_window(Error::NotExcited {
            window_s: None,
            message: format!(
                "the movement does not fit a hinge: residual RMS {:.3} rad/s, limit {} rad/s (are the streams synchronised?)",
                fit.residual_rms_rad_s, params.max_residual_rms_rad_s
            ),
        }));
    }
    let (j1, j2) = (Vec3::from(fit.hinge_thigh), Vec3::from(fit.hinge_shank));
    let (g1, g2) = (gravity[0], gravity[1]);
    let angle = |g: &Vec3, h: &Vec3| g.dot(h).clamp(-1.0, 1.0).acos().to_degrees();
    for (g, h, seg) in [(&g1, &j1, Segment::Thigh), (&g2, &j2, Segment::Shank)] {
        let a = angle(g, h);
        let off = a.min(180.0 - a);
        if off < params.min_gravity_hinge_angle_deg {
            return Err(Error::DegenerateGeometry {
                message: format!(
                    "gravity is {off:.1}° from the hinge axis in the {seg} frame during the static window (need ≥ {}°): the rotation about it is undetermined",
                    params.min_gravity_hinge_angle_deg
                ),
            });
        }
    }

    // Sign choice by the flexion convention.
    let step = fr.len().div_ceil(params.max_fit_samples.max(1)).max(1);
    let mut candidates = Vec::new();
    for (s1, s2) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let (m, h1, h2) = m12_from_gravity_and_hinge(g1.into(), (j1 * s1).into(), g2.into(), (j2 * s2).into())?;
        let (mut sum, mut sum_abs, mut prev) = (0.0, 0.0, 0.0);
        let mut knees = Vec::new();
        for i in fr.clone().step_by(step) {
            let (Ok(u), Ok(w)) = (unit(thigh.up[i], "up"), unit(shank.up[i], "up")) else { continue };
            let sol = solve_hinge(&h2, &(m * u), &w);
            let knee = unwrap_near(-sol.alpha_rad, prev);
            prev = knee;
            sum += knee;
            sum_abs += knee.abs();
            knees.push(knee);
        }
        let asym = if sum_abs > 0.0 { sum / sum_abs } else { 0.0 };
        candidates.push((asym, m, h1, h2, s1 * s2, knees));
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (flexion_asymmetry, m, h1, h2, relative, ref mut knees) = candidates[0];
    let knee_p1_deg = percentile(knees, 0.01).to_degrees();
    let alternative_asymmetry = candidates.iter().filter(|c| c.4 != relative).map(|c| c.0).fold(f64::NEG_INFINITY, f64::max);
    let mean_up = fr.clone().filter_map(|i| unit(thigh.up[i], "up").ok()).fold(Vec3::zeros(), |a, u| a + u);
    let thigh_tilt_deg = if mean_up.norm() > 0.0 { angle(&g1, &mean_up.normalize()) } else { f64::NAN };

    let mut rate_sq = 0.0;
    let mut count = 0usize;
    for (w1, w2) in gyro1.iter().zip(&gyro2) {
        let r = h2.dot(&Vec3::from(*w2)) - h1.dot(&Vec3::from(*w1));
        if r.is_finite() {
            rate_sq += r * r;
            count += 1;
        }
    }
    let knee_rate_rms_rad_s = (rate_sq / count.max(1) as f64).sqrt();
    if knee_rate_rms_rad_s < params.min_knee_rate_rms_rad_s {
        return Err(with_window(Error::NotExcited {
            window_s: None,
            message: format!("the knee barely moves: knee-rate RMS {knee_rate_rms_rad_s:.3} rad/s, need ≥ {} rad/s", params.min_knee_rate_rms_rad_s),
        }));
    }

    let calib = Calibration { hinge_thigh: h1.into(), hinge_shank: h2.into(), m12_0: mat_to_rows(&m), knee0_deg: 0.0 };
    let quality = CalibrationQuality {
        hinge_residual_rms_rad_s: fit.residual_rms_rad_s,
        conditioning: fit.conditioning,
        fit_samples: fit.samples,
        knee_rate_rms_rad_s,
        flexion_asymmetry,
        alternative_asymmetry,
        gravity_hinge_angle_deg: 0.5 * (angle(&g1, &h1) + angle(&g2, &h2)),
        gravity_hinge_mismatch_deg: (angle(&g1, &j1) - angle(&g2, &(j2 * relative))).abs(),
        static_gyro_rms_rad_s: static_gyro,
        static_accel_rms_m_s2: static_acc,
        static_window_s: [t[st.start], t[st.end - 1]],
        functional_window_s,
        knee_p1_deg,
        thigh_tilt_deg,
    };
    Ok((calib, quality))
}

/// The `q` quantile (0–1) of `v` by the nearest rank (NaN for none); reorders `v`.
fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = ((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1);
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Running sums of one channel (a unit's gyro or accelerometer) over a stretch, for its mean
/// and RMS deviation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct Sums {
    n: f64,
    s1: [f64; 3],
    s2: f64,
}

impl Sums {
    fn push(&mut self, x: [f64; 3]) {
        let x = Vec3::from(x);
        self.n += 1.0;
        self.s1 = (Vec3::from(self.s1) + x).into();
        self.s2 += x.norm_squared();
    }
    fn add(self, o: Sums) -> Sums {
        Sums { n: self.n + o.n, s1: (Vec3::from(self.s1) + Vec3::from(o.s1)).into(), s2: self.s2 + o.s2 }
    }
    fn mean(&self) -> Vec3 {
        Vec3::from(self.s1) / self.n.max(1.0)
    }
    fn rms_dev(&self) -> f64 {
        (self.s2 / self.n.max(1.0) - self.mean().norm_squared()).max(0.0).sqrt()
    }
}

/// Both units' (gyro, accelerometer) sums over a stretch.
type PairSums = [(Sums, Sums); 2];

/// The samples in a block of [`still_windows`]: 0.5 s at the median sample step of `t_s`.
pub fn still_block(t_s: &[f64]) -> usize {
    ((0.5 / median_dt(t_s)).round() as usize).max(2)
}

/// A still stretch that has ended, as [`StillFinder::push`] reports it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Closed {
    /// The stretch's first and last sample time, s, or None when it is too short (after the
    /// trimming) to count.
    pub window_s: Option<[f64; 2]>,
    /// The blocks kept, as positions among the run's blocks (its first is 0).
    pub kept: std::ops::Range<usize>,
}

/// What the end of a block meant.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BlockEnd {
    /// Whether the block is part of a still run now (the first of a new one, or one more).
    pub still: bool,
    /// The run that ended with it (before it: a block that moves, or one in another pose).
    pub closed: Option<Closed>,
}

/// The run of still blocks being grown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Run {
    /// Each block's first and last sample time, s.
    blocks: Vec<[f64; 2]>,
    sums: PairSums,
    /// Whether movement came before it (its first block is then left out).
    moved_before: bool,
}

/// [`still_windows`] fed sample by sample, to run over a recording in pieces (its state is
/// serde data): the same stretches for the same samples however they are split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct StillFinder {
    /// Samples per block ([`still_block`] of the whole recording).
    block: usize,
    /// The block being filled: its samples, first and last time, sums.
    filled: usize,
    first_t: f64,
    last_t: f64,
    sums: PairSums,
    /// Whether the block holds a missing (non-finite) value: it is not still.
    missing: bool,
    run: Option<Run>,
    after_motion: bool,
}

impl StillFinder {
    pub fn new(block: usize) -> StillFinder {
        StillFinder { block: block.max(2), filled: 0, first_t: 0.0, last_t: 0.0, sums: PairSums::default(), missing: false, run: None, after_motion: false }
    }

    /// One sample pair (thigh gyro, accelerometer, shank gyro, accelerometer) at `t`; at the
    /// end of a block, what it meant.
    pub fn push(&mut self, t: f64, units: [([f64; 3], [f64; 3]); 2], params: &ImuCalibParams) -> Option<BlockEnd> {
        if self.filled == 0 {
            self.first_t = t;
        }
        self.last_t = t;
        if units.iter().all(|(g, a)| g.iter().chain(a).all(|x| x.is_finite())) {
            for (k, (g, a)) in units.into_iter().enumerate() {
                self.sums[k].0.push(g);
                self.sums[k].1.push(a);
            }
        } else {
            // (The sums are left finite, to stay plain data.)
            self.missing = true;
        }
        self.filled += 1;
        if self.filled < self.block {
            return None;
        }
        let (s, times) = (std::mem::take(&mut self.sums), [self.first_t, self.last_t]);
        let missing = std::mem::take(&mut self.missing);
        self.filled = 0;
        let still = |s: &PairSums| s.iter().all(|(g, a)| params.static_failure(g.rms_dev(), g.mean().norm(), a.rms_dev()).is_none());
        if missing || !still(&s) {
            let closed = self.run.take().map(|r| self.close(r, true, params));
            self.after_motion = true;
            return Some(BlockEnd { still: false, closed });
        }
        let new_run = |moved_before: bool| Run { blocks: vec![times], sums: s, moved_before };
        let (run, closed) = match self.run.take() {
            None => (new_run(self.after_motion), None),
            Some(mut r) => {
                let grown = [0, 1].map(|k| (r.sums[k].0.add(s[k].0), r.sums[k].1.add(s[k].1)));
                if still(&grown) {
                    r.sums = grown;
                    r.blocks.push(times);
                    (r, None)
                } else {
                    // Another still pose: the run ends here, untrimmed, and the next begins.
                    (new_run(false), Some(self.close(r, false, params)))
                }
            }
        };
        self.run = Some(run);
        Some(BlockEnd { still: true, closed })
    }

    /// The end of the recording: the run in progress, if any (a partial block is left out).
    pub fn finish(&mut self, params: &ImuCalibParams) -> Option<Closed> {
        self.run.take().map(|r| self.close(r, false, params))
    }

    /// A run ends: it loses its first block when movement came before it, and its last when
    /// movement ends it (a block that passes as still may hold the first or last moments of a
    /// movement); what is left counts when long enough.
    fn close(&self, r: Run, moved_after: bool, params: &ImuCalibParams) -> Closed {
        let start = usize::from(r.moved_before);
        let end = r.blocks.len().saturating_sub(usize::from(moved_after)).max(start);
        let kept = start..end;
        let window_s = (!kept.is_empty())
            .then(|| [r.blocks[kept.start][0], r.blocks[kept.end - 1][1]])
            .filter(|w| kept.len() * self.block >= params.min_static_samples && w[1] - w[0] >= params.auto_static_min_s);
        Closed { window_s, kept }
    }
}

/// The stretches, in time order, where both IMUs are still for at least
/// `params.auto_static_min_s`, each `[first, last]` sample time, s. A stretch grows by 0.5-s
/// blocks while, over all of it, both units pass the static window's tests of
/// [`calibrate_imu_only`] (gyro RMS deviation, mean gyro rate, accelerometer RMS deviation):
/// a block that moves ends it, and so does one in another still pose (the units put down
/// differently), which starts the next. The block at either end of a stretch next to
/// movement is left out.
pub fn still_windows(thigh: &ImuRecording<'_>, shank: &ImuRecording<'_>, params: &ImuCalibParams) -> Result<Vec<[f64; 2]>> {
    params.validate()?;
    check_pair(thigh, shank)?;
    let t = thigh.t_s;
    if t.len() < 2 {
        return Ok(Vec::new());
    }
    let mut finder = StillFinder::new(still_block(t));
    let mut out = Vec::new();
    for (i, &ti) in t.iter().enumerate() {
        let units = [(thigh.gyro_rad_s[i], thigh.accel_m_s2[i]), (shank.gyro_rad_s[i], shank.accel_m_s2[i])];
        if let Some(BlockEnd { closed: Some(c), .. }) = finder.push(ti, units, params) {
            out.extend(c.window_s);
        }
    }
    out.extend(finder.finish(params).and_then(|c| c.window_s));
    Ok(out)
}

/// One part of a recording with a calibration of its own ([`calibration_parts`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationPart {
    /// Its samples.
    pub range: std::ops::Range<usize>,
    /// Its standing window, s.
    pub static_s: [f64; 2],
    /// Its movement window, s.
    pub functional_s: [f64; 2],
}

/// The parts of a recording with sample times `t_s` that are calibrated again on each of
/// `windows` (standing windows, in time order): a unit strapped on again, or moved, while the
/// subject stood. Each part runs from its window's start (the first from the recording's) to
/// the next window's start; its movement window is `functional[k]`, or by default the movement
/// after its standing window up to the next one. Errors when the windows overlap or are out of
/// order, when a later one has no finite start, or when `functional` has another count.
pub fn calibration_parts(t_s: &[f64], windows: &[[f64; 2]], functional: Option<&[[f64; 2]]>) -> Result<Vec<CalibrationPart>> {
    let bad = |m: String| Err(Error::BadWindows(m));
    if windows.is_empty() {
        return bad("no standing window given".into());
    }
    if let Some(f) = functional {
        if f.len() != windows.len() {
            return bad(format!("give one movement window per standing window ({} given for {} windows), or none", f.len(), windows.len()));
        }
    }
    for (k, w) in windows.iter().enumerate() {
        if w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less) || (k > 0 && !w[0].is_finite()) {
            return bad(format!("standing window {}..{} s: expected a start before its end{}", w[0], w[1], if k > 0 { ", both finite" } else { "" }));
        }
        if k > 0 && w[0] < windows[k - 1][1] {
            return bad(format!("the standing windows must follow one another in time, found {}..{} s after {}..{} s", w[0], w[1], windows[k - 1][0], windows[k - 1][1]));
        }
    }
    Ok(windows
        .iter()
        .enumerate()
        .map(|(k, w)| {
            let from = if k == 0 { 0 } else { t_s.partition_point(|&x| x < w[0]) };
            let to_s = windows.get(k + 1).map_or(f64::INFINITY, |n| n[0]);
            let to = t_s.partition_point(|&x| x < to_s);
            let functional_s = functional.map_or([w[1], to_s], |f| f[k]);
            CalibrationPart { range: from..to.max(from), static_s: *w, functional_s }
        })
        .collect())
}

/// The still standing window of an IMU-only calibration: given, or to be found in the
/// recording ([`find_standing`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StaticWindow {
    /// `[start, end]`, s.
    Range([f64; 2]),
    /// Found by [`find_standing`].
    Auto,
}

impl StaticWindow {
    /// The calibration on this window: [`calibrate_imu_only`] on the range, or
    /// [`find_standing`].
    pub fn calibrate(
        self,
        thigh: &ImuRecording<'_>,
        shank: &ImuRecording<'_>,
        functional_s: Option<[f64; 2]>,
        params: &ImuCalibParams,
    ) -> Result<(Calibration, CalibrationQuality)> {
        match self {
            StaticWindow::Range(w) => calibrate_imu_only(thigh, shank, w, functional_s, params),
            StaticWindow::Auto => find_standing(thigh, shank, functional_s, params),
        }
    }

    /// The standing pose's window after that calibration (the fusion's reference pose): the
    /// range as given, or the window found.
    pub fn reference(self, quality: &CalibrationQuality) -> [f64; 2] {
        match self {
            StaticWindow::Range(w) => w,
            StaticWindow::Auto => quality.static_window_s,
        }
    }
}

/// [`calibrate_imu_only`] on a static window found in the recording: the first still stretch
/// ([`still_windows`]) whose pose passes as standing ([`CalibrationQuality::looks_standing`])
/// with a calibration that succeeds. Without `functional_s`, the movement after the stretch
/// is the functional window, or the movement before it when too little follows (a recording
/// that ends standing). The error lists the stretches tried and why each was not
/// taken, or says that there is none.
pub fn find_standing(
    thigh: &ImuRecording<'_>,
    shank: &ImuRecording<'_>,
    functional_s: Option<[f64; 2]>,
    params: &ImuCalibParams,
) -> Result<(Calibration, CalibrationQuality)> {
    let windows = still_windows(thigh, shank, params)?;
    let t = thigh.t_s;
    let mut tried = Vec::new();
    for w in &windows {
        // Without a functional window the movement after the stretch is used, as by
        // `calibrate_imu_only`; when too little follows it (a recording that ends standing),
        // the movement before it.
        let fw = functional_s.or_else(|| {
            let after = t.len() - t.partition_point(|&x| x <= w[1]);
            let before = t.partition_point(|&x| x < w[0]);
            (after < params.min_functional_samples.max(4) && before >= params.min_functional_samples.max(4)).then(|| [t[0], w[0]])
        });
        match calibrate_imu_only(thigh, shank, *w, fw, params) {
            Ok((c, q)) => match q.not_standing(params) {
                None => return Ok((c, q)),
                Some(why) => tried.push(format!("{:.2}..{:.2} s: not standing: {why}", w[0], w[1])),
            },
            Err(e) => tried.push(format!("{:.2}..{:.2} s: {e}", w[0], w[1])),
        }
    }
    let message = if tried.is_empty() {
        format!(
            "no stretch of at least {} s in which both units are still (gyro RMS deviation ≤ {} rad/s, mean rate ≤ {} rad/s, accelerometer RMS deviation ≤ {} m/s²)",
            params.auto_static_min_s, params.max_static_gyro_rms_rad_s, params.max_static_gyro_mean_rad_s, params.max_static_accel_rms_m_s2
        )
    } else {
        format!("no still stretch passes as standing: {}", tried.join("; "))
    };
    Err(Error::NoStandingWindow { message })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{Synth, SynthOptions, angle_deg, rot, synth};

    fn rec(s: &Synth, thigh: bool) -> ImuRecording<'_> {
        if thigh {
            ImuRecording { t_s: &s.t_s, gyro_rad_s: &s.gyro1, accel_m_s2: &s.acc1, up: &s.up1 }
        } else {
            ImuRecording { t_s: &s.t_s, gyro_rad_s: &s.gyro2, accel_m_s2: &s.acc2, up: &s.up2 }
        }
    }

    fn calibrate(s: &Synth) -> Result<(Calibration, CalibrationQuality)> {
        calibrate_imu_only(&rec(s, true), &rec(s, false), [0.2, 2.8], None, &ImuCalibParams::default())
    }

    fn check_against_truth(s: &Synth, c: &Calibration, tol_deg: f64) {
        // Signed angles: the sign convention must come out right, not just the line.
        let e1 = angle_deg(c.hinge_thigh, s.truth.hinge_thigh);
        let e2 = angle_deg(c.hinge_shank, s.truth.hinge_shank);
        assert!(e1 < tol_deg && e2 < tol_deg, "hinge errors {e1:.3}°, {e2:.3}°");
        let (m, mt) = (c.m12().unwrap(), s.truth.m12().unwrap());
        let d = nalgebra::Rotation3::from_matrix_unchecked(m * mt.transpose()).angle().to_degrees();
        assert!(d < tol_deg, "M12_0 error {d:.3}°");
    }

    #[test]
    fn recovers_axes_signs_and_m12_at_random_mountings() {
        for seed in 1..=6 {
            let s = synth(&SynthOptions { seed, ..Default::default() });
            let (c, q) = calibrate(&s).unwrap();
            check_against_truth(&s, &c, 1.0);
            assert!(q.hinge_residual_rms_rad_s < 0.05, "{q:?}");
            assert!(q.flexion_asymmetry > 0.8 && q.alternative_asymmetry < q.flexion_asymmetry, "{q:?}");
            assert!(c.axis_inconsistency_deg().unwrap() < 1e-9);
        }
    }

    #[test]
    fn planar_movement_without_turning_still_recovers_the_axes() {
        let s = synth(&SynthOptions { seed: 11, out_of_plane_deg: 0.0, turn_rad_s: 0.0, ..Default::default() });
        let (c, _) = calibrate(&s).unwrap();
        check_against_truth(&s, &c, 1.0);
    }

    #[test]
    fn a_window_that_is_not_still_is_an_error() {
        let s = synth(&SynthOptions { seed: 2, ..Default::default() });
        let e = calibrate_imu_only(&rec(&s, true), &rec(&s, false), [2.0, 6.0], Some([6.0, 20.0]), &ImuCalibParams::default()).unwrap_err();
        assert!(matches!(e, Error::NotStill { .. }), "{e}");
        assert!(e.to_string().contains("not still"), "{e}");
    }

    #[test]
    fn no_movement_and_a_rigid_leg_are_not_excited() {
        let s = synth(&SynthOptions { seed: 3, ..Default::default() });
        let e = calibrate_imu_only(&rec(&s, true), &rec(&s, false), [0.2, 1.0], Some([1.0, 2.9]), &ImuCalibParams::default()).unwrap_err();
        assert!(matches!(e, Error::NotExcited { .. }), "{e}");
        assert!(e.to_string().contains("no movement"), "{e}");
        let rigid = synth(&SynthOptions { seed: 3, knee_amp_deg: 0.0, ..Default::default() });
        let e = calibrate(&rigid).unwrap_err();
        assert!(matches!(e, Error::NotExcited { .. }), "{e}");
    }

    #[test]
    fn gravity_along_the_hinge_at_calibration_is_an_error() {
        let e = m12_from_gravity_and_hinge([0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap_err();
        assert!(matches!(e, Error::DegenerateGeometry { .. }), "{e}");
        // Lying still on the side for the static window (gravity along the knee axis), then
        // getting up and walking.
        let s = synth(&SynthOptions { seed: 4, standing_s: 5.0, lie_on_side_s: Some((-10.0, 2.5)), ..Default::default() });
        let e = calibrate_imu_only(&rec(&s, true), &rec(&s, false), [0.2, 1.4], Some([5.0, 20.0]), &ImuCalibParams::default()).unwrap_err();
        assert!(matches!(e, Error::DegenerateGeometry { .. }), "{e}");
        assert!(e.to_string().contains("hinge axis"), "{e}");
    }

    #[test]
    fn mismatched_streams_are_errors() {
        let s = synth(&SynthOptions { seed: 5, moving_s: 5.0, ..Default::default() });
        let p = ImuCalibParams::default();
        let short = ImuRecording { t_s: &s.t_s[1..], gyro_rad_s: &s.gyro2[1..], accel_m_s2: &s.acc2[1..], up: &s.up2[1..] };
        let e = calibrate_imu_only(&rec(&s, true), &short, [0.2, 2.8], None, &p).unwrap_err();
        assert!(matches!(e, Error::LengthMismatch { .. }), "{e}");
        let bad_gyro = ImuRecording { gyro_rad_s: &s.gyro2[1..], ..rec(&s, false) };
        assert!(matches!(calibrate_imu_only(&rec(&s, true), &bad_gyro, [0.2, 2.8], None, &p), Err(Error::LengthMismatch { .. })));
        let t_fast: Vec<f64> = s.t_s.iter().map(|t| t * 0.5).collect();
        let fast = ImuRecording { t_s: &t_fast, ..rec(&s, false) };
        let e = calibrate_imu_only(&rec(&s, true), &fast, [0.2, 2.8], None, &p).unwrap_err();
        assert!(matches!(e, Error::RateMismatch { .. }), "{e}");
        let t_late: Vec<f64> = s.t_s.iter().map(|t| t + 0.2).collect();
        let late = ImuRecording { t_s: &t_late, ..rec(&s, false) };
        let e = calibrate_imu_only(&rec(&s, true), &late, [0.2, 2.8], None, &p).unwrap_err();
        assert!(matches!(e, Error::TimeMismatch { index: 0, .. }), "{e}");
        let mut t_back = s.t_s.clone();
        t_back[7] = t_back[5];
        let back = ImuRecording { t_s: &t_back, ..rec(&s, false) };
        assert!(matches!(calibrate_imu_only(&rec(&s, true), &back, [0.2, 2.8], None, &p), Err(Error::NonMonotonicTime { index: 7, .. })));
        let e = calibrate_imu_only(&rec(&s, true), &rec(&s, false), [0.2, 0.25], None, &p).unwrap_err();
        assert!(matches!(e, Error::WindowTooShort { .. }), "{e}");
    }

    /// `s` with `lead_s` of the units lying still in other poses (their standing samples
    /// turned by `r1`, `r2`) before it, the rest shifted by `lead_s`.
    fn with_table_pose(s: &Synth, lead_s: f64, r1: Mat3, r2: Mat3) -> Synth {
        let n = (lead_s * 100.0).round() as usize;
        let turn = |r: &Mat3, v: &[f64; 3]| -> [f64; 3] { (r * Vec3::from(*v)).into() };
        let mut o = Synth {
            t_s: Vec::new(),
            gyro1: Vec::new(),
            gyro2: Vec::new(),
            acc1: Vec::new(),
            acc2: Vec::new(),
            up1: Vec::new(),
            up2: Vec::new(),
            knee_deg: Vec::new(),
            truth: s.truth.clone(),
        };
        for i in 0..n {
            let k = i % 100; // standing samples
            o.t_s.push(i as f64 / 100.0);
            o.gyro1.push(turn(&r1, &s.gyro1[k]));
            o.gyro2.push(turn(&r2, &s.gyro2[k]));
            o.acc1.push(turn(&r1, &s.acc1[k]));
            o.acc2.push(turn(&r2, &s.acc2[k]));
            o.up1.push(turn(&r1, &s.up1[k]));
            o.up2.push(turn(&r2, &s.up2[k]));
            o.knee_deg.push(f64::NAN);
        }
        for i in 0..s.t_s.len() {
            o.t_s.push(s.t_s[i] + n as f64 / 100.0);
            o.gyro1.push(s.gyro1[i]);
            o.gyro2.push(s.gyro2[i]);
            o.acc1.push(s.acc1[i]);
            o.acc2.push(s.acc2[i]);
            o.up1.push(s.up1[i]);
            o.up2.push(s.up2[i]);
            o.knee_deg.push(s.knee_deg[i]);
        }
        o
    }

    #[test]
    fn the_standing_window_is_found_and_a_table_pose_before_it_is_passed_over() {
        let p = ImuCalibParams::default();
        for seed in 1..=4 {
            let s = synth(&SynthOptions { seed, ..Default::default() });
            let (c, q) = find_standing(&rec(&s, true), &rec(&s, false), None, &p).unwrap();
            let w = q.static_window_s;
            assert!(w[0] >= 0.0 && w[1] <= 3.0 && w[1] - w[0] >= 2.0, "seed {seed}: {w:?}");
            assert!(q.looks_standing(&p) && q.knee_p1_deg.abs() < 5.0, "seed {seed}: {q:?}");
            // The same as calibrating on that window by hand.
            let (c2, q2) = calibrate_imu_only(&rec(&s, true), &rec(&s, false), w, None, &p).unwrap();
            assert_eq!((&c, q), (&c2, q2));
            check_against_truth(&s, &c, 1.0);

            // The units lay still on a table, then were strapped on: the table pose is a
            // still stretch of its own, before the standing one, and is not taken.
            let r1 = rot(Vec3::new(1.0, 0.3, 0.0), 1.9);
            let r2 = rot(Vec3::new(0.2, -1.0, 0.4), -1.2);
            let t = with_table_pose(&s, 4.0, r1, r2);
            let found = still_windows(&rec(&t, true), &rec(&t, false), &p).unwrap();
            assert!(found.len() >= 2 && found[0][1] < 4.0 && found[1][0] >= 4.0, "seed {seed}: {found:?}");
            let (c, q) = find_standing(&rec(&t, true), &rec(&t, false), None, &p).unwrap();
            assert!(q.static_window_s[0] >= 4.0 && q.static_window_s[1] <= 7.0, "seed {seed}: {q:?}");
            check_against_truth(&t, &c, 1.0);
            // On the table pose by hand: a calibration, but not of standing.
            let (_, q) = calibrate_imu_only(&rec(&t, true), &rec(&t, false), found[0], Some([7.0, 23.0]), &p).unwrap();
            assert!(!q.looks_standing(&p), "seed {seed}: {q:?}");
        }
    }

    #[test]
    fn no_still_stretch_is_an_error_that_says_what_was_looked_for() {
        let s = synth(&SynthOptions { seed: 5, standing_s: 1.0, ..Default::default() });
        let e = find_standing(&rec(&s, true), &rec(&s, false), None, &ImuCalibParams::default()).unwrap_err();
        assert!(matches!(e, Error::NoStandingWindow { .. }), "{e}");
        let msg = e.to_string();
        assert!(msg.contains("no stretch of at least 2 s") && msg.contains("both units are still"), "{msg}");
        // With a shorter minimum, the second of standing is found (less its last half second,
        // which movement adjoins).
        let p = ImuCalibParams { auto_static_min_s: 0.4, ..Default::default() };
        let (_, q) = find_standing(&rec(&s, true), &rec(&s, false), None, &p).unwrap();
        assert!(q.static_window_s[1] <= 1.0, "{q:?}");
    }

    #[test]
    fn a_pose_the_knee_never_comes_near_or_units_apart_do_not_pass_as_standing() {
        let s = synth(&SynthOptions { seed: 7, ..Default::default() });
        let p = ImuCalibParams::default();
        let (_, q) = calibrate(&s).unwrap();
        assert_eq!(q.not_standing(&p), None, "{q:?}");
        // Seated (the knee 80° from that pose at its most extended) and lying apart.
        let seated = CalibrationQuality { knee_p1_deg: -80.0, ..q };
        assert!(seated.not_standing(&p).unwrap().contains("1st percentile is -80.0°"));
        let running = CalibrationQuality { knee_p1_deg: 18.0, ..q };
        assert!(running.looks_standing(&p));
        let apart = CalibrationQuality { gravity_hinge_mismatch_deg: 35.0, ..q };
        assert!(apart.not_standing(&p).unwrap().contains("differs by 35.0°"));
        let sitting = CalibrationQuality { thigh_tilt_deg: 88.0, ..q };
        assert!(sitting.not_standing(&p).unwrap().contains("the thigh is 88.0°"));
        assert!(q.thigh_tilt_deg < 20.0, "{q:?}");
    }

    #[test]
    fn a_recording_that_ends_standing_is_calibrated_on_the_movement_before() {
        // The synthetic recording with its standing moved to the end.
        let s = synth(&SynthOptions { seed: 8, ..Default::default() });
        let n0 = 300; // 3 s of standing at 100 Hz
        let n = s.t_s.len();
        let order: Vec<usize> = (n0..n).chain(0..n0).collect();
        let pick = |v: &[[f64; 3]]| order.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let e = Synth {
            t_s: s.t_s.clone(),
            gyro1: pick(&s.gyro1),
            gyro2: pick(&s.gyro2),
            acc1: pick(&s.acc1),
            acc2: pick(&s.acc2),
            up1: pick(&s.up1),
            up2: pick(&s.up2),
            knee_deg: order.iter().map(|&i| s.knee_deg[i]).collect(),
            truth: s.truth.clone(),
        };
        let p = ImuCalibParams::default();
        let (c, q) = find_standing(&rec(&e, true), &rec(&e, false), None, &p).unwrap_or_else(|err| panic!("{err}"));
        let end = e.t_s[n - 1];
        assert!(q.static_window_s[0] >= end - 3.0 && q.static_window_s[1] - q.static_window_s[0] >= 2.0, "{q:?}");
        assert!(q.functional_window_s[1] <= q.static_window_s[0], "{q:?}");
        check_against_truth(&e, &c, 1.0);
    }

    #[test]
    fn calibration_parts_split_at_each_standing_window() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.1).collect();
        let p = calibration_parts(&t, &[[1.0, 9.0], [40.0, 50.0], [70.0, 75.0]], None).unwrap();
        assert_eq!(p.iter().map(|p| p.range.clone()).collect::<Vec<_>>(), vec![0..400, 400..700, 700..1000]);
        assert_eq!(p[0].functional_s, [9.0, 40.0]);
        assert_eq!(p[2].functional_s, [75.0, f64::INFINITY]);
        let f = [[10.0, 30.0], [51.0, 60.0], [76.0, 90.0]];
        let p = calibration_parts(&t, &[[1.0, 9.0], [40.0, 50.0], [70.0, 75.0]], Some(&f)).unwrap();
        assert_eq!(p[1].functional_s, [51.0, 60.0]);
        let one = calibration_parts(&t, &[[f64::NEG_INFINITY, 9.0]], None).unwrap();
        assert_eq!(one[0].range, 0..1000);
        for (w, f, says) in [
            (&[[1.0, 9.0], [5.0, 20.0]][..], None, "follow one another"),
            (&[[40.0, 50.0], [1.0, 9.0]], None, "follow one another"),
            (&[[1.0, 9.0], [f64::NEG_INFINITY, 20.0]], None, "both finite"),
            (&[[1.0, 9.0], [20.0, 30.0]], Some(&f[..1]), "one movement window per standing window"),
            (&[], None, "no standing window"),
        ] {
            let e = calibration_parts(&t, w, f).unwrap_err();
            assert!(matches!(e, Error::BadWindows(_)) && e.to_string().contains(says), "{w:?}: {e}");
        }
    }
}
