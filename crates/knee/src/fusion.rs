//! Gyro-aided knee angle (beyond the paper): a three-state Kalman filter that integrates the
//! knee rate measured by the two gyros and corrects it with the paper's inclination angle,
//! whose slowly varying error it models as a state of its own.

use nalgebra::{Matrix3, RowVector3, Vector3};
use serde::{Deserialize, Serialize};

use crate::calib::Calibration;
use crate::error::{Error, Result, check_non_negative, check_positive, check_ranges};
use crate::hinge::Vec3;
use crate::paper::{HingeModel, KneeFlags, KneeSample, check_len, unwrap_near};

/// State offsets of the fusion filter.
const KNEE: usize = 0;
const BIAS: usize = 1;
const OFFSET: usize = 2;

type State = Vector3<f64>;
type Cov = Matrix3<f64>;

/// Settings of [`KneeFusion`]. Defaults suit body-worn MEMS gyros at 50–200 Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FusionParams {
    /// White noise of the relative rate `h2·ω2 − h1·ω1` as an angle random walk, rad/√s.
    pub angle_random_walk_rad_sqrt_s: f64,
    /// Relative error of the rate (gyro scale factor, axis misalignment, soft tissue), as a
    /// fraction of the segments' rates: adds `(k·(|ω1| + |ω2|)·Δt)²` to the angle's process
    /// variance (misalignment couples each gyro's whole rate into `h·ω`, not only the knee's).
    pub rate_scale_std: f64,
    /// Random walk of the relative gyro bias `h2·b2 − h1·b1`, rad/s/√s.
    pub bias_random_walk_rad_s_sqrt_s: f64,
    /// Initial 1-σ of the relative gyro bias, rad/s.
    pub initial_bias_std_rad_s: f64,
    /// Added in quadrature to the inclination angle's σ: the fast error that the inclination
    /// filters' covariance does not describe (linear accelerations), degrees.
    pub angle_std_floor_deg: f64,
    /// Stationary 1-σ of the inclination angle's slowly varying error (the offset state, a
    /// first-order Gauss–Markov process), degrees. The inclination filters' errors are not
    /// white: accelerometer biases tilt them by a near-constant amount, and linear
    /// accelerations that the filter cannot tell from tilt move them over many strides.
    pub angle_error_std_deg: f64,
    /// Correlation time of the offset state, s.
    pub angle_error_time_s: f64,
    /// 1-σ of the knee angle at the reference pose (see [`KneeFusion::set_reference_pose`]):
    /// `knee = knee0` there by the definition of the calibration, degrees.
    pub reference_std_deg: f64,
    /// Weight of the hinge-model residual ε (eq. 13 at its optimum) in the inclination
    /// angle's variance: `(k_ε·ε)²` is added. Inclination errors normal to the hinge plane show
    /// as ε; those in it, which move the knee angle, come with them.
    pub residual_gain: f64,
    /// Inclination angles whose innovation exceeds this many σ are down-weighted
    /// (their variance scaled so that they sit on the gate).
    pub gate_sigma: f64,
    /// Below this observability A the inclination angle is not used at all; the filter
    /// bridges on the gyros.
    pub min_observability: f64,
    /// Inclination 1-σ used when the caller gives none, degrees.
    pub inclination_sigma_deg: f64,
    /// Ceiling of the inclination angle's σ, degrees.
    pub max_sigma_deg: f64,
    /// Time constant of the measurement-noise adaptation, s (0: off). The inclination
    /// filters' σ sets the relative weight of each sample; one scale factor λ on that
    /// variance is learnt from the innovations (`E[ν²] = H·P·Hᵀ + λ·R`), so that the fusion
    /// follows the inclination angle closely where it is good and leans on the gyros where it
    /// is not.
    pub adapt_time_s: f64,
    /// Range of the adaptive scale λ.
    pub adapt_scale_min: f64,
    /// Range of the adaptive scale λ.
    pub adapt_scale_max: f64,
    /// The gyros' measurement range, °/s: a sample with an axis at or beyond it (or not
    /// finite) on either IMU is not a rate and is treated as missing (flag `INVALID_INPUT`;
    /// the angle's uncertainty grows, the inclination angle carries it). Not read from
    /// configuration files: the CLI and the Python package set it to the inclination filter's
    /// `gyro_range_dps`, which makes the same test. Default 1200, that parameter's default.
    #[serde(skip)]
    pub gyro_range_dps: f64,
    /// What a gyro sample is: the mean rate over the sample period that ends at its time
    /// stamp (true, as real IMUs that low-pass and decimate deliver it), or the instantaneous
    /// rate at its time stamp (false). The step to a sample integrates that sample's rate
    /// alone, or the mean of the two samples around the step. Not read from configuration
    /// files: the CLI and the Python package set it from the inclination filter's
    /// `angle_integration` (`Params::samples_are_means`), which describes the same sensors. Default
    /// true, as that parameter's default.
    #[serde(skip, default = "samples_are_means_default")]
    pub gyro_samples_are_means: bool,
}

fn samples_are_means_default() -> bool {
    true
}

impl Default for FusionParams {
    fn default() -> Self {
        FusionParams {
            angle_random_walk_rad_sqrt_s: 0.003,
            rate_scale_std: 0.003,
            bias_random_walk_rad_s_sqrt_s: 0.0005,
            initial_bias_std_rad_s: 0.05,
            angle_std_floor_deg: 0.5,
            angle_error_std_deg: 1.0,
            angle_error_time_s: 300.0,
            reference_std_deg: 0.1,
            residual_gain: 0.0,
            gate_sigma: 3.0,
            min_observability: 0.1,
            inclination_sigma_deg: 1.0,
            max_sigma_deg: 180.0,
            adapt_time_s: 10.0,
            adapt_scale_min: 0.01,
            adapt_scale_max: 100.0,
            gyro_range_dps: 1200.0,
            gyro_samples_are_means: true,
        }
    }
}

impl FusionParams {
    /// Checks every setting's range; the error names the first one out of range.
    pub fn validate(&self) -> Result<()> {
        check_positive(&[
            ("angle_random_walk_rad_sqrt_s", self.angle_random_walk_rad_sqrt_s),
            ("initial_bias_std_rad_s", self.initial_bias_std_rad_s),
            ("angle_std_floor_deg", self.angle_std_floor_deg),
            ("angle_error_std_deg", self.angle_error_std_deg),
            ("angle_error_time_s", self.angle_error_time_s),
            ("reference_std_deg", self.reference_std_deg),
            ("gate_sigma", self.gate_sigma),
            ("inclination_sigma_deg", self.inclination_sigma_deg),
            ("max_sigma_deg", self.max_sigma_deg),
            ("gyro_range_dps", self.gyro_range_dps),
        ])?;
        check_non_negative(&[
            ("rate_scale_std", self.rate_scale_std),
            ("bias_random_walk_rad_s_sqrt_s", self.bias_random_walk_rad_s_sqrt_s),
            ("adapt_time_s", self.adapt_time_s),
            ("residual_gain", self.residual_gain),
        ])?;
        check_ranges(&[
            ("adapt_scale_min", self.adapt_scale_min, self.adapt_scale_min > 0.0 && self.adapt_scale_min <= 1.0, "0 < adapt_scale_min ≤ 1"),
            ("adapt_scale_max", self.adapt_scale_max, self.adapt_scale_max >= 1.0 && self.adapt_scale_max.is_finite(), "1 ≤ adapt_scale_max < ∞"),
            ("min_observability", self.min_observability, (0.0..1.0).contains(&self.min_observability), "0 ≤ A_min < 1"),
        ])
    }
}

/// The gyro-aided knee filter, streaming.
///
/// State `x = (knee, b, o)`: knee angle (rad), relative gyro bias (rad/s) and the slowly
/// varying error of the inclination angle (rad). Prediction over Δt with the knee rate the
/// gyros measure for a hinge (DESIGN §3),
///
/// ```text
/// r = h2·ω2 − h1·ω1,   knee' = knee + (r̄ − b)·Δt,   b' = b,   o' = φ·o,  φ = exp(−Δt/τ_o)
/// ```
///
/// (`r̄` the mean of this and the previous sample's rate, `h1 = M12_0ᵀ·h2`), process noise
/// `q_knee = ARW²·Δt + (k_scale·(|ω1| + |ω2|)·Δt)²`, `q_b = BRW²·Δt`, `q_o = σ_o²·(1 − φ²)`.
/// Update with the paper's angle `z = knee0 − α` (eq. 13 closed form), `z = knee + o + v`,
/// `H = (1, 0, 1)`, variance `R = λ·(σ1²/|u⊥|² + σ2²/|w⊥|² + σ_floor²)` from the inclination
/// filters' σ and the hinge geometry; Joseph-form covariance update. Samples with
/// observability below the limit are not used (bridged on the gyros), outliers beyond the
/// gate are down-weighted. At the reference pose ([`KneeFusion::set_reference_pose`]) a
/// second update `knee0 = knee + v_ref`, `H = (1, 0, 0)`, ties the angle to its definition,
/// which makes the offset `o` observable.
#[derive(Debug, Clone)]
pub struct KneeFusion {
    model: HingeModel,
    params: FusionParams,
    x: State,
    p: Cov,
    initialised: bool,
    previous_rate_rad_s: Option<f64>,
    /// Adaptive scale λ of the measurement variance.
    noise_scale: f64,
    /// Time since the previous update, s (for the adaptation's step).
    since_update_s: f64,
    /// Whether the subject is in the calibration pose (the knee is `knee0`).
    at_reference: bool,
    /// How this sample's prior was made from the previous posterior, kept for the smoother.
    last_prior: Prior,
}

impl KneeFusion {
    /// A filter for `calib` (validated here).
    pub fn new(calib: &Calibration, params: FusionParams) -> Result<Self> {
        params.validate()?;
        let model = HingeModel::new(calib)?;
        Ok(KneeFusion {
            x: State::new(model.knee0_rad, 0.0, 0.0),
            model,
            params,
            p: Cov::zeros(),
            initialised: false,
            previous_rate_rad_s: None,
            noise_scale: 1.0,
            since_update_s: 0.0,
            at_reference: false,
            last_prior: Prior::NONE,
        })
    }

    /// The current adaptive scale λ of the inclination angle's variance.
    pub fn noise_scale(&self) -> f64 {
        self.noise_scale
    }

    /// The current relative gyro-bias estimate `h2·b2 − h1·b1`, rad/s.
    pub fn relative_bias_rad_s(&self) -> f64 {
        self.x[BIAS]
    }

    /// The current estimate of the inclination angle's slowly varying error, degrees (what the
    /// filter subtracts from the paper's angle).
    pub fn inclination_offset_deg(&self) -> f64 {
        self.x[OFFSET].to_degrees()
    }

    /// Declares whether the following samples are in the calibration pose (typically the
    /// still standing window the calibration was taken in), where the knee is `knee0` by the
    /// calibration's definition. While set, every sample also updates the filter with
    /// `knee = knee0` (σ `reference_std_deg`), so that the inclination angle's offset there
    /// is learnt and carried into the movement that follows.
    pub fn set_reference_pose(&mut self, at_reference: bool) {
        self.at_reference = at_reference;
    }

    /// Whether the filter is told that the subject is in the calibration pose.
    pub fn at_reference_pose(&self) -> bool {
        self.at_reference
    }

    /// One sample: `dt_s` since the previous sample (ignored on the first), both gyro rates,
    /// both `up` vectors and the inclination filters' 1-σ (degrees; NaN for the default).
    /// A NaN gyro sample, or one at or beyond [`FusionParams::gyro_range_dps`], skips the
    /// prediction; a NaN `up` skips the update; both are flagged.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        dt_s: f64,
        gyro_thigh_rad_s: [f64; 3],
        gyro_shank_rad_s: [f64; 3],
        up_thigh: [f64; 3],
        up_shank: [f64; 3],
        sigma_thigh_deg: f64,
        sigma_shank_deg: f64,
    ) -> KneeSample {
        let mut flags = KneeFlags::NONE;
        self.last_prior = Prior::NONE;
        let (w1, w2) = (Vec3::from(gyro_thigh_rad_s), Vec3::from(gyro_shank_rad_s));
        let range = self.params.gyro_range_dps.to_radians();
        let in_range = w1.iter().chain(w2.iter()).all(|v| v.abs() < range);
        let rate = {
            let r = self.model.h2.dot(&w2) - self.model.h1.dot(&w1);
            (in_range && r.is_finite()).then_some(r)
        };
        let magnitude_rad_s = w1.norm() + w2.norm();
        if rate.is_none() {
            flags.insert(KneeFlags::INVALID_INPUT);
        }
        if self.initialised {
            match (rate, dt_s.is_finite() && dt_s > 0.0) {
                (Some(r), true) => {
                    let r_mean = match self.previous_rate_rad_s {
                        Some(p) if !self.params.gyro_samples_are_means => 0.5 * (p + r),
                        _ => r,
                    };
                    self.last_prior = self.predict(dt_s, r_mean, magnitude_rad_s);
                    self.since_update_s += dt_s;
                }
                (_, false) => flags.insert(KneeFlags::INVALID_INPUT),
                (None, true) => {
                    // No rate: only let the uncertainty grow, as for an unmodelled motion.
                    let q = (self.params.max_sigma_deg.to_radians() * 0.01).powi(2);
                    self.last_prior = Prior { q: [q, 0.0, 0.0], ..Prior::NONE };
                    self.p = self.last_prior.covariance(&self.p);
                }
            }
        }
        self.previous_rate_rad_s = rate;

        let pick = |s: f64| if s.is_finite() && s > 0.0 { s } else { self.params.inclination_sigma_deg };
        let raw = self.model.raw(
            up_thigh,
            up_shank,
            pick(sigma_thigh_deg).to_radians(),
            pick(sigma_shank_deg).to_radians(),
            self.params.max_sigma_deg.to_radians(),
        );
        let observability = raw.map_or(0.0, |r| r.amplitude);
        match raw {
            None => flags.insert(KneeFlags::INVALID_INPUT | KneeFlags::BRIDGED),
            Some(raw) if raw.amplitude < self.params.min_observability => {
                flags.insert(KneeFlags::LOW_OBSERVABILITY | KneeFlags::BRIDGED);
            }
            Some(raw) => {
                let var = raw.sigma_rad.powi(2)
                    + self.params.angle_std_floor_deg.to_radians().powi(2)
                    + (self.params.residual_gain * raw.residual_rad).powi(2);
                if self.initialised {
                    let z = unwrap_near(raw.knee_rad, self.x[KNEE] + self.x[OFFSET]);
                    if self.update(z, var) {
                        flags.insert(KneeFlags::DOWNWEIGHTED);
                    }
                } else {
                    // knee = z − o − v with o ~ N(0, σ_o²): Var(knee) = R + σ_o², Cov(knee, o) = −σ_o².
                    let so2 = self.params.angle_error_std_deg.to_radians().powi(2);
                    self.x = State::new(raw.knee_rad, 0.0, 0.0);
                    self.p = Cov::new(var + so2, 0.0, -so2, 0.0, self.params.initial_bias_std_rad_s.powi(2), 0.0, -so2, 0.0, so2);
                    self.initialised = true;
                }
            }
        }
        if self.initialised && self.at_reference {
            self.update_reference();
        }
        if !self.initialised {
            flags.insert(KneeFlags::BRIDGED);
            return KneeSample { knee_deg: self.x[KNEE].to_degrees(), sigma_deg: self.params.max_sigma_deg, observability, flags };
        }
        KneeSample { knee_deg: self.x[KNEE].to_degrees(), sigma_deg: self.p[(KNEE, KNEE)].max(0.0).sqrt().to_degrees(), observability, flags }
    }

    /// `x' = F·x + (r̄·Δt, 0, 0)`, `F = [[1, −Δt, 0], [0, 1, 0], [0, 0, φ]]`, `P' = F·P·Fᵀ + Q`;
    /// returns what made the prior.
    fn predict(&mut self, dt_s: f64, rate_rad_s: f64, magnitude_rad_s: f64) -> Prior {
        let phi = (-dt_s / self.params.angle_error_time_s).exp();
        let q_knee = self.params.angle_random_walk_rad_sqrt_s.powi(2) * dt_s + (self.params.rate_scale_std * magnitude_rad_s * dt_s).powi(2);
        let q_bias = self.params.bias_random_walk_rad_s_sqrt_s.powi(2) * dt_s;
        let q_offset = self.params.angle_error_std_deg.to_radians().powi(2) * (1.0 - phi * phi);
        let prior = Prior { dt_s, phi, u: rate_rad_s * dt_s, q: [q_knee, q_bias, q_offset] };
        self.x = prior.state(&self.x);
        self.p = prior.covariance(&self.p);
        prior
    }

    /// Scalar Joseph-form update with measurement row `h`, innovation `nu`, variance `var`.
    fn apply(&mut self, h: RowVector3<f64>, nu: f64, var: f64) {
        let ph: State = self.p * h.transpose();
        let s = (h * ph)[0] + var;
        let k: State = ph / s;
        self.x += k * nu;
        let i_kh = Cov::identity() - k * h;
        self.p = i_kh * self.p * i_kh.transpose() + k * k.transpose() * var;
        self.p = 0.5 * (self.p + self.p.transpose());
    }

    /// Update with the inclination angle `z = knee + o` of nominal variance `var` (scaled by
    /// the adaptive λ); returns whether it was down-weighted.
    fn update(&mut self, z: f64, var: f64) -> bool {
        let h = RowVector3::new(1.0, 0.0, 1.0);
        let nu = z - self.x[KNEE] - self.x[OFFSET];
        let hph = (h * self.p * h.transpose())[0];
        if self.params.adapt_time_s > 0.0 {
            // λ̂ = (ν² − HPHᵀ)/R from this innovation, clipped at the gate so that one impact
            // cannot swing it; exponential average over adapt_time_s.
            let observed = ((nu * nu - hph) / var).clamp(0.0, self.params.gate_sigma.powi(2) * self.noise_scale.max(1.0));
            let a = (self.since_update_s / self.params.adapt_time_s).min(1.0);
            self.noise_scale = (self.noise_scale + a * (observed - self.noise_scale)).clamp(self.params.adapt_scale_min, self.params.adapt_scale_max);
        }
        self.since_update_s = 0.0;
        let var = var * self.noise_scale;
        let gate2 = self.params.gate_sigma.powi(2) * (hph + var);
        // Huber-like: an outlier keeps a bounded pull of gate·σ instead of being dropped, so
        // that a filter which has drifted is still brought back.
        let (var, down) = if nu * nu > gate2 { (var * (nu * nu / gate2), true) } else { (var, false) };
        self.apply(h, nu, var);
        down
    }

    /// The reference-pose update `knee0 = knee + v`, `H = (1, 0, 0)`.
    fn update_reference(&mut self) {
        let nu = self.model.knee0_rad - self.x[KNEE];
        self.apply(RowVector3::new(1.0, 0.0, 0.0), nu, self.params.reference_std_deg.to_radians().powi(2));
    }
}

/// Sample-aligned inputs of [`knee_fused`]: one time axis, both IMUs' gyro rates and `up`
/// vectors, and optionally the inclination filters' 1-σ per sample.
#[derive(Debug, Clone, Copy)]
pub struct FusionInput<'a> {
    /// Sample times, s, strictly increasing.
    pub t_s: &'a [f64],
    /// Thigh gyro, rad/s, thigh-IMU frame.
    pub gyro_thigh_rad_s: &'a [[f64; 3]],
    /// Shank gyro, rad/s, shank-IMU frame.
    pub gyro_shank_rad_s: &'a [[f64; 3]],
    /// Thigh `up`.
    pub up_thigh: &'a [[f64; 3]],
    /// Shank `up`.
    pub up_shank: &'a [[f64; 3]],
    /// Thigh inclination 1-σ, degrees.
    pub sigma_thigh_deg: Option<&'a [f64]>,
    /// Shank inclination 1-σ, degrees.
    pub sigma_shank_deg: Option<&'a [f64]>,
}

/// Batch form of [`KneeFusion`] (forward filter, causal); every array must have the length
/// of `t_s`, and `t_s` must increase.
pub fn knee_fused(input: &FusionInput<'_>, calib: &Calibration, params: FusionParams) -> Result<Vec<KneeSample>> {
    knee_fused_run(input, None, false, calib, params)
}

/// [`knee_fused`] with a reference window: the samples with `t` in `reference_s = [a, b]`
/// (s, on `t_s`'s axis) are in the calibration pose, `knee = knee0`
/// ([`KneeFusion::set_reference_pose`]). Give the still standing window the calibration was
/// taken in (or, with a calibration from elsewhere, a still standing window in its pose).
pub fn knee_fused_with_reference(input: &FusionInput<'_>, reference_s: [f64; 2], calib: &Calibration, params: FusionParams) -> Result<Vec<KneeSample>> {
    knee_fused_run(input, Some(reference_s), false, calib, params)
}

/// Batch form with a Rauch–Tung–Striebel backward pass over the forward filter (offline use:
/// each sample then uses the whole recording):
///
/// ```text
/// C_k = P_k · F_{k+1}ᵀ · (P⁻_{k+1})⁻¹
/// x̂_k = x_k + C_k · (x̂_{k+1} − x⁻_{k+1}),   P̂_k = P_k + C_k · (P̂_{k+1} − P⁻_{k+1}) · C_kᵀ
/// ```
///
/// Samples before the filter's first inclination angle keep their forward output.
pub fn knee_fused_smoothed(input: &FusionInput<'_>, calib: &Calibration, params: FusionParams) -> Result<Vec<KneeSample>> {
    knee_fused_run(input, None, true, calib, params)
}

/// [`knee_fused_smoothed`] with a reference window, as in [`knee_fused_with_reference`]: the
/// offset learnt there reaches the samples before and after it.
pub fn knee_fused_smoothed_with_reference(input: &FusionInput<'_>, reference_s: [f64; 2], calib: &Calibration, params: FusionParams) -> Result<Vec<KneeSample>> {
    knee_fused_run(input, Some(reference_s), true, calib, params)
}

/// The fused estimator chosen at run time: causal ([`knee_fused`]) or smoothed
/// ([`knee_fused_smoothed`]), with a reference window ([`knee_fused_with_reference`]) or without.
pub fn knee_fused_run(input: &FusionInput<'_>, reference_s: Option<[f64; 2]>, smooth_it: bool, calib: &Calibration, params: FusionParams) -> Result<Vec<KneeSample>> {
    if let Some(w) = reference_s {
        check_window(w)?;
    }
    if smooth_it {
        smooth(run_forward(input, reference_s, calib, params)?)
    } else {
        forward_samples(input, reference_s, calib, params)
    }
}

fn check_window(w: [f64; 2]) -> Result<()> {
    if !(w[0].is_finite() && w[1].is_finite() && w[0] < w[1]) {
        return Err(Error::InvalidParameter { name: "reference_s".into(), found: w[0], expected: format!("a finite window a < b, found b {}", w[1]) });
    }
    Ok(())
}

fn smooth(fwd: Vec<ForwardRecord>) -> Result<Vec<KneeSample>> {
    let mut out: Vec<KneeSample> = fwd.iter().map(|r| r.sample).collect();
    let Some(first) = fwd.iter().position(|r| r.initialised) else { return Ok(out) };
    let n = fwd.len();
    let (mut xs, mut ps) = (State::from(fwd[n - 1].x), unpack(&fwd[n - 1].p));
    for k in (first..n - 1).rev() {
        let (x, p) = (State::from(fwd[k].x), unpack(&fwd[k].p));
        // The prior of sample k + 1, made again from this posterior exactly as the forward
        // filter made it (the same operations on the same numbers).
        let prior = &fwd[k + 1].prior;
        let (f, x_prior, p_prior) = (prior.transition(), prior.state(&x), prior.covariance(&p));
        // P⁻ is 3×3 and positive definite after any prediction; solve instead of inverting.
        let Some(chol) = p_prior.cholesky() else {
            xs = x;
            ps = p;
            continue;
        };
        let c: Cov = chol.solve(&(f * p)).transpose();
        xs = x + c * (xs - x_prior);
        ps = p + c * (ps - p_prior) * c.transpose();
        ps = 0.5 * (ps + ps.transpose());
        out[k].knee_deg = xs[KNEE].to_degrees();
        out[k].sigma_deg = ps[(KNEE, KNEE)].max(0.0).sqrt().to_degrees();
    }
    Ok(out)
}

/// How a sample's prior `(x⁻, P⁻)` is made from the previous posterior `(x, P)`:
/// `x⁻ = F·x + (u, 0, 0)`, `P⁻ = F·P·Fᵀ + diag(q)` (symmetrised), with
/// `F = [[1, −Δt, 0], [0, 1, 0], [0, 0, φ]]`. No prediction is `F = I`, `u = 0`, `q = 0`.
#[derive(Debug, Clone, Copy)]
struct Prior {
    dt_s: f64,
    phi: f64,
    u: f64,
    q: [f64; 3],
}

impl Prior {
    const NONE: Prior = Prior { dt_s: 0.0, phi: 1.0, u: 0.0, q: [0.0; 3] };

    fn transition(&self) -> Cov {
        Cov::new(1.0, -self.dt_s, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, self.phi)
    }

    fn state(&self, x: &State) -> State {
        self.transition() * x + State::new(self.u, 0.0, 0.0)
    }

    fn covariance(&self, p: &Cov) -> Cov {
        let f = self.transition();
        let p = f * p * f.transpose() + Cov::from_diagonal(&State::from(self.q));
        0.5 * (p + p.transpose())
    }
}

/// The lower triangle of a symmetric 3×3 matrix, row by row.
fn pack(p: &Cov) -> [f64; 6] {
    [p[(0, 0)], p[(1, 0)], p[(1, 1)], p[(2, 0)], p[(2, 1)], p[(2, 2)]]
}

fn unpack(t: &[f64; 6]) -> Cov {
    Cov::new(t[0], t[1], t[3], t[1], t[2], t[4], t[3], t[4], t[5])
}

/// One forward step's output and what the smoother needs: the posterior (P exactly symmetric,
/// so its lower triangle) and how the step's prior was made, 160 bytes a sample. The prior
/// itself is made again in the backward pass.
struct ForwardRecord {
    sample: KneeSample,
    x: [f64; 3],
    p: [f64; 6],
    prior: Prior,
    initialised: bool,
}

/// The forward filter's samples alone (the causal estimator keeps nothing else per sample).
fn forward_samples(input: &FusionInput<'_>, reference_s: Option<[f64; 2]>, calib: &Calibration, params: FusionParams) -> Result<Vec<KneeSample>> {
    let mut out = Vec::with_capacity(input.t_s.len());
    forward_into(input, reference_s, calib, params, |_, sample| out.push(sample))?;
    Ok(out)
}

/// The forward filter with everything the smoother needs per sample.
fn run_forward(input: &FusionInput<'_>, reference_s: Option<[f64; 2]>, calib: &Calibration, params: FusionParams) -> Result<Vec<ForwardRecord>> {
    let mut out = Vec::with_capacity(input.t_s.len());
    forward_into(input, reference_s, calib, params, |f, sample| {
        out.push(ForwardRecord { sample, initialised: f.initialised, x: f.x.into(), p: pack(&f.p), prior: f.last_prior })
    })?;
    Ok(out)
}

fn forward_into(input: &FusionInput<'_>, reference_s: Option<[f64; 2]>, calib: &Calibration, params: FusionParams, mut sink: impl FnMut(&KneeFusion, KneeSample)) -> Result<()> {
    let n = input.t_s.len();
    check_len("gyro_thigh_rad_s", n, input.gyro_thigh_rad_s.len())?;
    check_len("gyro_shank_rad_s", n, input.gyro_shank_rad_s.len())?;
    check_len("up_thigh", n, input.up_thigh.len())?;
    check_len("up_shank", n, input.up_shank.len())?;
    if let Some(s) = input.sigma_thigh_deg {
        check_len("sigma_thigh_deg", n, s.len())?;
    }
    if let Some(s) = input.sigma_shank_deg {
        check_len("sigma_shank_deg", n, s.len())?;
    }
    crate::imu_calib::check_time_axis(crate::error::Segment::Thigh, input.t_s)?;
    let mut filter = KneeFusion::new(calib, params)?;
    for i in 0..n {
        let dt_s = if i == 0 { 0.0 } else { input.t_s[i] - input.t_s[i - 1] };
        let s1 = input.sigma_thigh_deg.map_or(f64::NAN, |s| s[i]);
        let s2 = input.sigma_shank_deg.map_or(f64::NAN, |s| s[i]);
        if let Some([a, b]) = reference_s {
            filter.set_reference_pose((a..=b).contains(&input.t_s[i]));
        }
        let sample = filter.step(dt_s, input.gyro_thigh_rad_s[i], input.gyro_shank_rad_s[i], input.up_thigh[i], input.up_shank[i], s1, s2);
        sink(&filter, sample);
    }
    Ok(())
}

// Snapshots for chunked runs (the state structs and their checks are in `crate::snapshot`).
impl KneeFusion {
    /// What this filter carries to the next sample, as plain data (see [`crate::snapshot`]).
    pub fn snapshot(&self) -> crate::KneeFusionState {
        let mut p = [0.0; 9];
        for (i, v) in p.iter_mut().enumerate() {
            *v = self.p[(i / 3, i % 3)];
        }
        crate::KneeFusionState {
            x: [self.x[KNEE], self.x[BIAS], self.x[OFFSET]],
            p,
            initialised: self.initialised,
            previous_rate_rad_s: self.previous_rate_rad_s,
            noise_scale: self.noise_scale,
            since_update_s: self.since_update_s,
            at_reference: self.at_reference,
        }
    }

    /// Rebuild a filter from the calibration and settings it was built with and a
    /// [`KneeFusion::snapshot`]; it continues bit for bit as the original would have.
    pub fn from_snapshot(calib: &Calibration, params: FusionParams, state: &crate::KneeFusionState) -> Result<Self> {
        state.check()?;
        let mut f = KneeFusion::new(calib, params)?;
        f.x = State::from(state.x);
        f.p = Cov::from_row_slice(&state.p);
        f.initialised = state.initialised;
        f.previous_rate_rad_s = state.previous_rate_rad_s;
        f.noise_scale = state.noise_scale;
        f.since_update_s = state.since_update_s;
        f.at_reference = state.at_reference;
        Ok(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::knee_paper;
    use crate::synth::{Synth, SynthOptions, rms, synth};

    /// The synthetic recordings' gyro rates are instantaneous values at the time stamps.
    fn instantaneous() -> FusionParams {
        FusionParams { gyro_samples_are_means: false, ..FusionParams::default() }
    }

    #[test]
    fn smoother_records_are_compact_and_remake_the_prior_exactly() {
        // 160 bytes a sample: an hour of 100 Hz is 58 MB of records, not the 110 MB that
        // keeping the prior's matrices took.
        assert!(std::mem::size_of::<ForwardRecord>() <= 160, "{} bytes", std::mem::size_of::<ForwardRecord>());
        let s = synth(&SynthOptions::default());
        let mut f = KneeFusion::new(&s.truth, instantaneous()).unwrap();
        for i in 0..200 {
            f.step(0.01, s.gyro1[i], s.gyro2[i], s.up1[i], s.up2[i], f64::NAN, f64::NAN);
        }
        let (x, p) = (f.x, f.p);
        let prior = f.predict(0.01, 0.3, 2.0);
        // Bit for bit: the backward pass makes the prior again from the stored posterior.
        assert_eq!(prior.state(&x), f.x);
        assert_eq!(prior.covariance(&unpack(&pack(&p))), f.p);
        assert_eq!(unpack(&pack(&f.p)), f.p);
        assert_eq!(Prior::NONE.state(&x), x);
        assert_eq!(Prior::NONE.covariance(&p), p);
    }

    fn fused(s: &Synth, p: FusionParams) -> Vec<KneeSample> {
        let input = FusionInput { t_s: &s.t_s, gyro_thigh_rad_s: &s.gyro1, gyro_shank_rad_s: &s.gyro2, up_thigh: &s.up1, up_shank: &s.up2, sigma_thigh_deg: None, sigma_shank_deg: None };
        knee_fused(&input, &s.truth, p).unwrap()
    }

    fn err_rms(est: &[KneeSample], s: &Synth, range: std::ops::Range<usize>) -> f64 {
        rms(range.map(|i| est[i].knee_deg - s.knee_deg[i]))
    }

    #[test]
    fn fusion_removes_gait_locked_inclination_error() {
        let s = synth(&SynthOptions { seed: 7, moving_s: 40.0, incl_error_deg: 6.0, ..Default::default() });
        let paper = knee_paper(&s.up1, &s.up2, &s.truth).unwrap();
        let fused = fused(&s, instantaneous());
        let after = 1000..s.t_s.len(); // once the bias has converged
        let (ep, ef) = (err_rms(&paper, &s, after.clone()), err_rms(&fused, &s, after));
        assert!(ep > 1.5, "the test needs a visible inclination error: {ep}");
        assert!(ef < 0.5 * ep, "fused {ef:.3}° vs paper {ep:.3}°");
    }

    #[test]
    fn smoothing_improves_on_the_forward_filter() {
        let s = synth(&SynthOptions { seed: 12, moving_s: 30.0, incl_error_deg: 6.0, up_noise_deg: 1.0, ..Default::default() });
        let input = FusionInput { t_s: &s.t_s, gyro_thigh_rad_s: &s.gyro1, gyro_shank_rad_s: &s.gyro2, up_thigh: &s.up1, up_shank: &s.up2, sigma_thigh_deg: None, sigma_shank_deg: None };
        let fwd = knee_fused(&input, &s.truth, instantaneous()).unwrap();
        let smooth = knee_fused_smoothed(&input, &s.truth, instantaneous()).unwrap();
        let all = 0..s.t_s.len();
        let (ef, es) = (err_rms(&fwd, &s, all.clone()), err_rms(&smooth, &s, all));
        assert!(es < ef, "smoothed {es:.3}° vs forward {ef:.3}°");
        assert!(smooth.iter().zip(&fwd).skip(10).all(|(a, b)| a.sigma_deg <= b.sigma_deg + 1e-9));
    }

    #[test]
    fn fusion_is_not_worse_on_clean_inclinations_and_finds_the_bias() {
        let s = synth(&SynthOptions { seed: 8, moving_s: 40.0, ..Default::default() });
        let paper = knee_paper(&s.up1, &s.up2, &s.truth).unwrap();
        let input = FusionInput { t_s: &s.t_s, gyro_thigh_rad_s: &s.gyro1, gyro_shank_rad_s: &s.gyro2, up_thigh: &s.up1, up_shank: &s.up2, sigma_thigh_deg: None, sigma_shank_deg: None };
        let mut f = KneeFusion::new(&s.truth, instantaneous()).unwrap();
        let mut out = Vec::new();
        for i in 0..s.t_s.len() {
            let dt = if i == 0 { 0.0 } else { s.t_s[i] - s.t_s[i - 1] };
            out.push(f.step(dt, input.gyro_thigh_rad_s[i], input.gyro_shank_rad_s[i], s.up1[i], s.up2[i], f64::NAN, f64::NAN));
        }
        let all = 0..s.t_s.len();
        let (ep, ef) = (err_rms(&paper, &s, all.clone()), err_rms(&out, &s, all));
        assert!(ef <= ep, "fused {ef:.3}° vs paper {ep:.3}°");
        // The synthetic biases: thigh 0.02·(1,−0.5,0.7)/|.|, shank 0.02·(−0.3,0.8,0.4)/|.|.
        let b1 = Vec3::new(1.0, -0.5, 0.7).normalize() * 0.02;
        let b2 = Vec3::new(-0.3, 0.8, 0.4).normalize() * 0.02;
        let h2 = Vec3::from(s.truth.hinge_shank);
        let h1 = Vec3::from(s.truth.hinge_thigh);
        let expected = h2.dot(&b2) - h1.dot(&b1);
        assert!((f.relative_bias_rad_s() - expected).abs() < 0.004, "bias {} vs {expected}", f.relative_bias_rad_s());
    }

    #[test]
    fn fusion_bridges_when_gravity_is_along_the_hinge() {
        let s = synth(&SynthOptions { seed: 9, moving_s: 40.0, lie_on_side_s: Some((25.0, 29.0)), ..Default::default() });
        let paper = knee_paper(&s.up1, &s.up2, &s.truth).unwrap();
        let fused = fused(&s, instantaneous());
        let side = 2550..2850;
        assert!(side.clone().all(|i| paper[i].flags.contains(KneeFlags::LOW_OBSERVABILITY)));
        assert!(side.clone().all(|i| fused[i].flags.contains(KneeFlags::BRIDGED)));
        let (ep, ef) = (err_rms(&paper, &s, side.clone()), err_rms(&fused, &s, side.clone()));
        assert!(ef < 2.0 && ef < 0.2 * ep, "bridged {ef:.3}° vs paper {ep:.3}°");
        // σ grows while bridging.
        assert!(fused[2849].sigma_deg > fused[2550].sigma_deg);
    }

    /// A constant error of the inclination angle (both `up` turned about the hinge by a fixed
    /// angle in the shank frame, as an accelerometer bias does): the paper's angle and the
    /// fusion without a reference carry it; with the standing window as reference pose the
    /// fusion learns it there and removes it from the movement that follows.
    #[test]
    fn reference_pose_removes_a_constant_inclination_offset() {
        let mut s = synth(&SynthOptions { seed: 14, moving_s: 40.0, ..Default::default() });
        let h2 = Vec3::from(s.truth.hinge_shank);
        let turn = crate::hinge::axis_angle(&h2, 1.5f64.to_radians());
        for u in &mut s.up2 {
            *u = (turn * Vec3::from(*u)).into();
        }
        let input = FusionInput { t_s: &s.t_s, gyro_thigh_rad_s: &s.gyro1, gyro_shank_rad_s: &s.gyro2, up_thigh: &s.up1, up_shank: &s.up2, sigma_thigh_deg: None, sigma_shank_deg: None };
        let reference = [0.5, 2.5]; // inside the synthetic standing window (3 s)
        let paper = knee_paper(&s.up1, &s.up2, &s.truth).unwrap();
        let plain = knee_fused(&input, &s.truth, instantaneous()).unwrap();
        let referenced = knee_fused_with_reference(&input, reference, &s.truth, instantaneous()).unwrap();
        let smoothed = knee_fused_smoothed_with_reference(&input, reference, &s.truth, instantaneous()).unwrap();
        let moving = 400..s.t_s.len();
        let (ep, ef, er, es) = (err_rms(&paper, &s, moving.clone()), err_rms(&plain, &s, moving.clone()), err_rms(&referenced, &s, moving.clone()), err_rms(&smoothed, &s, moving));
        assert!(ep > 1.4 && ef > 1.2, "the offset should show without a reference: paper {ep:.3}°, fused {ef:.3}°");
        assert!(er < 0.3 && es < 0.3, "with the reference pose: forward {er:.3}°, smoothed {es:.3}°");
        // The streaming filter reports what it learnt.
        let mut f = KneeFusion::new(&s.truth, instantaneous()).unwrap();
        for i in 0..s.t_s.len() {
            f.set_reference_pose((reference[0]..=reference[1]).contains(&s.t_s[i]));
            let dt = if i == 0 { 0.0 } else { s.t_s[i] - s.t_s[i - 1] };
            f.step(dt, s.gyro1[i], s.gyro2[i], s.up1[i], s.up2[i], f64::NAN, f64::NAN);
        }
        assert!(!f.at_reference_pose());
        assert!((f.inclination_offset_deg().abs() - 1.5).abs() < 0.3, "offset {}°", f.inclination_offset_deg());
        assert!(matches!(knee_fused_with_reference(&input, [2.0, 1.0], &s.truth, instantaneous()), Err(Error::InvalidParameter { .. })));
    }

    #[test]
    fn bad_samples_and_parameters() {
        let s = synth(&SynthOptions { seed: 10, moving_s: 2.0, ..Default::default() });
        let mut f = KneeFusion::new(&s.truth, instantaneous()).unwrap();
        let a = f.step(0.0, s.gyro1[0], s.gyro2[0], s.up1[0], s.up2[0], 1.0, 1.0);
        let b = f.step(0.01, [f64::NAN; 3], s.gyro2[1], [f64::NAN; 3], s.up2[1], 1.0, 1.0);
        assert!(b.flags.contains(KneeFlags::INVALID_INPUT) && b.flags.contains(KneeFlags::BRIDGED));
        assert!(b.knee_deg.is_finite() && b.sigma_deg >= a.sigma_deg);
        let p = FusionParams { gate_sigma: -1.0, ..Default::default() };
        assert!(matches!(KneeFusion::new(&s.truth, p), Err(Error::InvalidParameter { .. })));
        let input = FusionInput { t_s: &s.t_s[1..], gyro_thigh_rad_s: &s.gyro1, gyro_shank_rad_s: &s.gyro2, up_thigh: &s.up1, up_shank: &s.up2, sigma_thigh_deg: None, sigma_shank_deg: None };
        assert!(matches!(knee_fused(&input, &s.truth, instantaneous()), Err(Error::LengthMismatch { .. })));
    }
}
