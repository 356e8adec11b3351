//! The 14-state inclination EKF (paper §2.1, eqs. 1–10; Appendices A–B; DESIGN §2).

use nalgebra::{Matrix2, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::euler::{self, Sequence};
use crate::params::{AngleIntegration, Params};

/// Number of filter states (paper eq. 1).
pub const N_STATES: usize = 14;
/// The state vector `s = (v_p, a_p, ω_b, b_g, φ, θ)`.
pub type StateVector = SVector<f64, N_STATES>;
/// The state covariance.
pub type Covariance = SMatrix<f64, N_STATES, N_STATES>;

/// Named offsets into the state vector (never bare indices).
pub mod idx {
    /// Velocity, pseudo-inertial frame (3).
    pub const VEL: usize = 0;
    /// Acceleration, pseudo-inertial frame (3).
    pub const ACC: usize = 3;
    /// Angular rate, body frame (3).
    pub const RATE: usize = 6;
    /// Gyro bias, body frame (3).
    pub const BIAS: usize = 9;
    /// Roll φ.
    pub const ROLL: usize = 12;
    /// Pitch θ.
    pub const PITCH: usize = 13;
}

/// Per-sample flags (bit set): what the filter did with this sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Flags(pub u16);

impl Flags {
    /// The filter was (re-)initialised on this sample from its accelerometer.
    pub const INIT: u16 = 1 << 0;
    /// The Euler sequence was switched on this sample (Appendix A).
    pub const SEQ_SWITCH: u16 = 1 << 1;
    /// At least one accelerometer component was missing (NaN) and not used.
    pub const ACCEL_MISSING: u16 = 1 << 2;
    /// At least one gyro component was missing (NaN) and not used.
    pub const GYRO_MISSING: u16 = 1 << 3;
    /// At least one accelerometer component was at its range and not used.
    pub const ACCEL_SATURATED: u16 = 1 << 4;
    /// At least one gyro component was at its range and not used.
    pub const GYRO_SATURATED: u16 = 1 << 5;
    /// The accelerometer vector was zero or absurd and not used.
    pub const ACCEL_INVALID: u16 = 1 << 6;
    /// An accelerometer innovation was an outlier and was down-weighted.
    pub const OUTLIER_DOWNWEIGHTED: u16 = 1 << 7;
    /// An accelerometer innovation was far outside its covariance and was rejected.
    pub const OUTLIER_REJECTED: u16 = 1 << 8;
    /// The covariance stopped being positive definite and was repaired.
    pub const COV_REPAIRED: u16 = 1 << 9;
    /// The time step was not finite or not positive: no prediction was made.
    pub const BAD_DT: u16 = 1 << 10;
    /// The sensor was detected at rest: a zero-rate pseudo-measurement was applied.
    pub const REST: u16 = 1 << 12;
    /// The estimate is smoothed: it combines the forward and the backward filter.
    pub const SMOOTHED: u16 = 1 << 13;
    /// The time step was longer than `max_step_s` (a gap): propagated in sub-steps, or the
    /// filter re-initialised when longer than `max_gap_s`.
    pub const GAP: u16 = 1 << 11;

    /// Whether every bit of `mask` is set.
    pub fn contains(self, mask: u16) -> bool {
        self.0 & mask == mask
    }
    /// Whether any bit of `mask` is set.
    pub fn any(self, mask: u16) -> bool {
        self.0 & mask != 0
    }
}

/// The filter's estimate after one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// Roll φ in the current sequence, degrees.
    pub roll_deg: f64,
    /// Pitch θ in the current sequence, degrees.
    pub pitch_deg: f64,
    /// The Euler sequence of `roll_deg` and `pitch_deg`.
    pub seq: Sequence,
    /// The inertial z axis in the sensor frame (unit vector), sequence-free.
    pub up: [f64; 3],
    /// 1σ inclination uncertainty from the covariance, degrees.
    pub sigma_deg: f64,
    /// What happened on this sample.
    pub flags: Flags,
    /// Estimated gyro bias, body frame, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Estimated angular rate, body frame, rad/s.
    pub rate_rad_s: [f64; 3],
    /// Yaw ψ̂ relative to the pseudo-inertial frame (drifts; not an azimuth), degrees.
    pub yaw_deg: f64,
}

/// Values derived once from the parameters.
#[derive(Debug, Clone)]
pub(crate) struct Derived {
    pub(crate) gyro_range_rad_s: f64,
    pub(crate) accel_range_m_s2: f64,
    pub(crate) switch_rad: f64,
    pub(crate) accel_var: f64,
    pub(crate) gyro_var: f64,
    pub(crate) p0: Covariance,
}

impl Derived {
    fn new(p: &Params) -> Derived {
        let mut d = StateVector::zeros();
        for k in 0..3 {
            d[idx::VEL + k] = p.init_velocity_std_m_s.powi(2);
            d[idx::ACC + k] = p.init_accel_std_m_s2.powi(2);
            d[idx::RATE + k] = p.init_rate_std_rad_s.powi(2);
            d[idx::BIAS + k] = p.init_bias_std_rad_s.powi(2);
        }
        d[idx::ROLL] = p.init_angle_std_deg.to_radians().powi(2);
        d[idx::PITCH] = d[idx::ROLL];
        Derived {
            gyro_range_rad_s: p.gyro_range_rad_s(),
            accel_range_m_s2: p.accel_range_m_s2(),
            switch_rad: p.switch_threshold_deg.to_radians(),
            accel_var: p.accel_meas_std_m_s2.powi(2),
            gyro_var: p.gyro_meas_std_rad_s.powi(2),
            p0: Covariance::from_diagonal(&d),
        }
    }
}

/// One IMU's inclination filter.
///
/// Streaming use: [`Ekf::step`] per sample (or [`Ekf::predict`] then [`Ekf::update`]).
/// The filter initialises itself from the first sample with a usable accelerometer vector
/// (roll and pitch from it, zero gyro bias), unless [`Ekf::initialize`] was called first with
/// the means of a still window. A NaN component means "missing": that component is not used
/// (a sample with everything missing is a prediction only). No method panics or returns NaN
/// for finite input.
#[derive(Debug, Clone)]
pub struct Ekf {
    pub(crate) params: Params,
    pub(crate) derived: Derived,
    pub(crate) x: StateVector,
    pub(crate) p: Covariance,
    pub(crate) yaw_rad: f64,
    pub(crate) seq: Sequence,
    pub(crate) initialized: bool,
    pub(crate) samples_since_check: u32,
    /// Running mean of the squared accelerometer innovations, per axis, (m/s²)².
    pub(crate) accel_innov_ms: [f64; 3],
    /// The time step of the last prediction, s (for the running mean's weight).
    pub(crate) last_dt_s: f64,
    pub(crate) rest: RestDetector,
    pub(crate) step_cache: StepCache,
    /// Sines and cosines of the angles of the last output `(roll, pitch, trig)`: the next
    /// prediction starts from the same angles.
    pub(crate) trig_cache: (f64, f64, euler::Trig),
    /// Use the plain dense covariance algebra (tests compare the fast kernels with it).
    pub(crate) dense_reference: bool,
    /// Work space of the covariance kernels, kept so that no sample zeroes or allocates it.
    scratch: Option<Box<Scratch>>,
}

/// The most scalar updates in one sample: three gyro, three rest, three accelerometer.
const MAX_UPDATES: usize = 9;

/// Scalar updates whose covariance step is deferred: the covariance is `P − Σ κₘ cₘ cₘᵀ`
/// until [`Pending::apply`] folds them into P in one pass.
#[derive(Debug, Clone)]
struct Pending {
    c: [[f64; N_STATES]; MAX_UPDATES],
    /// κₘ·cₘ while updating; dₘ = √κₘ·cₘ once applied.
    kc: [[f64; N_STATES]; MAX_UPDATES],
    kappa: [f64; MAX_UPDATES],
    n: usize,
}

impl Pending {
    /// `P ← P − Σ dₘ dₘᵀ`, `dₘ = √κₘ·cₘ`, every element in one pass; element (i, j) and (j, i)
    /// see the same products in the same order, so P stays exactly symmetric. Empties the list.
    #[inline(always)]
    fn apply(&mut self, a: &mut [[f64; N_STATES]; N_STATES]) {
        let n = self.n;
        for m in 0..n {
            let sq = self.kappa[m].sqrt();
            for i in 0..N_STATES {
                self.kc[m][i] = self.c[m][i] * sq;
            }
        }
        for (j, col) in a.iter_mut().enumerate() {
            // The column stays in registers across the n corrections.
            let mut acc = *col;
            for dm in self.kc.iter().take(n) {
                let dj = dm[j];
                for i in 0..N_STATES {
                    acc[i] -= dm[i] * dj;
                }
            }
            *col = acc;
        }
        self.n = 0;
    }
}

/// Work space of the covariance kernels.
#[derive(Debug, Clone)]
struct Scratch {
    pend: Pending,
    /// `F P` during the prediction.
    fp: [[f64; N_STATES]; N_STATES],
}

impl Scratch {
    fn new() -> Box<Scratch> {
        Box::new(Scratch {
            pend: Pending { c: [[0.0; N_STATES]; MAX_UPDATES], kc: [[0.0; N_STATES]; MAX_UPDATES], kappa: [0.0; MAX_UPDATES], n: 0 },
            fp: [[0.0; N_STATES]; N_STATES],
        })
    }
}

/// The measurement variance of a scalar update.
#[derive(Clone, Copy)]
enum Variance {
    /// A fixed variance.
    Fixed(f64),
    /// The accelerometer's, adapted to recent innovations of axis k.
    Accel(usize),
}

/// Everything an [`Ekf`] carries from one sample to the next, as plain data.
///
/// [`Ekf::snapshot`] takes it and [`Ekf::from_snapshot`] rebuilds the filter: the rebuilt
/// filter continues bit for bit as the original would have (the per-step constants are
/// recomputed from the parameters). Serialise it with serde to carry a filter across
/// processes, e.g. between the chunks of a long recording. JSON keeps every `f64` exactly when
/// `serde_json` parses with its `float_roundtrip` feature (as this workspace does).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EkfState {
    /// The state vector (14 entries, order of [`idx`]).
    pub x: Vec<f64>,
    /// The covariance, row-major (14 × 14).
    pub p: Vec<f64>,
    /// ψ̂, rad.
    pub yaw_rad: f64,
    /// The Euler sequence of the angles in `x`.
    pub sequence: Sequence,
    /// Whether the filter has been initialised.
    pub initialized: bool,
    /// Samples since the last covariance check.
    pub samples_since_check: u32,
    /// Running mean of the squared accelerometer innovations, (m/s²)².
    pub accel_innov_ms: [f64; 3],
    /// The last prediction's time step, s.
    pub last_dt_s: f64,
    /// Rest detector: gyro low-pass, rad/s.
    pub rest_gyro_lp: [f64; 3],
    /// Rest detector: accelerometer low-pass, m/s².
    pub rest_accel_lp: [f64; 3],
    /// Rest detector: time still so far, s.
    pub rest_still_for_s: f64,
    /// Rest detector: whether the low-passes hold a sample.
    pub rest_primed: bool,
}

/// Per-step constants of the propagation, recomputed only when Δt changes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepCache {
    pub(crate) dt_s: f64,
    pub(crate) ea: f64,
    pub(crate) ew: f64,
    pub(crate) eg: f64,
    pub(crate) gamma: f64,
    pub(crate) q_acc: f64,
    pub(crate) q_rate: f64,
    pub(crate) q_bias: f64,
}

impl StepCache {
    pub(crate) fn new(p: &Params, dt_s: f64) -> StepCache {
        let ea = (-p.accel_corr_rate_1_s * dt_s).exp();
        let ew = (-p.rate_corr_rate_1_s * dt_s).exp();
        let eg = (-p.bias_corr_rate_1_s * dt_s).exp();
        StepCache {
            dt_s,
            ea,
            ew,
            eg,
            gamma: p.velocity_damping_1_s2 * dt_s,
            q_acc: p.accel_std_m_s2.powi(2) * (1.0 - ea * ea),
            q_rate: p.rate_std_rad_s.powi(2) * (1.0 - ew * ew),
            q_bias: p.bias_std_rad_s.powi(2) * (1.0 - eg * eg),
        }
    }
}

/// Rest detection: low-passed gyro and accelerometer and how far the samples stray from them.
#[derive(Debug, Clone, Default)]
pub(crate) struct RestDetector {
    pub(crate) gyro_lp: [f64; 3],
    pub(crate) accel_lp: [f64; 3],
    pub(crate) still_for_s: f64,
    pub(crate) primed: bool,
}

/// Wrap an angle to (−π, π].
pub(crate) fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > PI {
        a - TAU * ((a + PI) / TAU).floor()
    } else if a <= -PI {
        a + TAU * ((PI - a) / TAU).floor()
    } else {
        a
    }
}

impl Ekf {
    /// A new, uninitialised filter.
    pub fn new(params: Params) -> Result<Ekf> {
        params.validate()?;
        let derived = Derived::new(&params);
        Ok(Ekf {
            p: derived.p0,
            derived,
            params,
            x: StateVector::zeros(),
            yaw_rad: 0.0,
            seq: Sequence::E321,
            initialized: false,
            samples_since_check: 0,
            accel_innov_ms: [0.0; 3],
            last_dt_s: 0.0,
            rest: RestDetector::default(),
            step_cache: StepCache { dt_s: f64::NAN, ea: 1.0, ew: 1.0, eg: 1.0, gamma: 0.0, q_acc: 0.0, q_rate: 0.0, q_bias: 0.0 },
            trig_cache: (f64::NAN, f64::NAN, euler::Trig { sf: 0.0, cf: 1.0, st: 0.0, ct: 1.0 }),
            dense_reference: false,
            scratch: Some(Scratch::new()),
        })
    }

    /// Run the covariance algebra the plain way: dense `F P Fᵀ` from [`Ekf::transition_matrix`]
    /// and dense Joseph-form updates. Slow; for tests that check the fast kernels against it.
    #[doc(hidden)]
    pub fn use_dense_reference(&mut self, on: bool) {
        self.dense_reference = on;
    }

    /// Sines and cosines of (roll, pitch), from the cache when they are the last output's.
    #[inline(always)]
    fn trig(&self, roll: f64, pitch: f64) -> euler::Trig {
        let (r, p, t) = self.trig_cache;
        if r == roll && p == pitch {
            t
        } else {
            euler::Trig::new(roll, pitch)
        }
    }

    /// The filter's state as plain data (see [`EkfState`]).
    pub fn snapshot(&self) -> EkfState {
        EkfState {
            x: self.x.iter().copied().collect(),
            p: (0..N_STATES).flat_map(|i| (0..N_STATES).map(move |j| (i, j))).map(|(i, j)| self.p[(i, j)]).collect(),
            yaw_rad: self.yaw_rad,
            sequence: self.seq,
            initialized: self.initialized,
            samples_since_check: self.samples_since_check,
            accel_innov_ms: self.accel_innov_ms,
            last_dt_s: self.last_dt_s,
            rest_gyro_lp: self.rest.gyro_lp,
            rest_accel_lp: self.rest.accel_lp,
            rest_still_for_s: self.rest.still_for_s,
            rest_primed: self.rest.primed,
        }
    }

    /// Rebuild a filter from `params` and a [`Ekf::snapshot`] taken with the same parameters.
    /// A snapshot with the wrong sizes or non-finite values is an error.
    pub fn from_snapshot(params: Params, s: &EkfState) -> Result<Ekf> {
        let mut ekf = Ekf::new(params)?;
        if s.x.len() != N_STATES || s.p.len() != N_STATES * N_STATES {
            return Err(Error::BadSnapshot(format!(
                "expected {N_STATES} states and {} covariance entries, found {} and {}",
                N_STATES * N_STATES,
                s.x.len(),
                s.p.len()
            )));
        }
        let finite = s.x.iter().chain(s.p.iter()).chain(s.accel_innov_ms.iter()).chain(s.rest_gyro_lp.iter()).chain(s.rest_accel_lp.iter()).all(|v| v.is_finite())
            && s.yaw_rad.is_finite()
            && s.last_dt_s.is_finite()
            && s.rest_still_for_s.is_finite();
        if !finite {
            return Err(Error::BadSnapshot("a value is not finite".into()));
        }
        ekf.x = StateVector::from_column_slice(&s.x);
        ekf.p = Covariance::from_row_slice(&s.p);
        ekf.yaw_rad = s.yaw_rad;
        ekf.seq = s.sequence;
        ekf.initialized = s.initialized;
        ekf.samples_since_check = s.samples_since_check;
        ekf.accel_innov_ms = s.accel_innov_ms;
        ekf.last_dt_s = s.last_dt_s;
        ekf.rest = RestDetector { gyro_lp: s.rest_gyro_lp, accel_lp: s.rest_accel_lp, still_for_s: s.rest_still_for_s, primed: s.rest_primed };
        Ok(ekf)
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }
    /// Whether the filter has been initialised.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }
    /// The current state vector.
    pub fn state(&self) -> &StateVector {
        &self.x
    }
    /// The current state covariance.
    pub fn covariance(&self) -> &Covariance {
        &self.p
    }
    /// The current Euler sequence.
    pub fn sequence(&self) -> Sequence {
        self.seq
    }
    /// ψ̂, the yaw relative to the pseudo-inertial frame, rad.
    pub fn yaw_rad(&self) -> f64 {
        self.yaw_rad
    }
    /// The current `up` estimate.
    pub fn up(&self) -> Vector3<f64> {
        euler::up(self.seq, self.x[idx::ROLL], self.x[idx::PITCH])
    }

    /// Initialise from a (mean) still accelerometer vector and a gyro bias estimate.
    ///
    /// Roll and pitch follow from the accelerometer direction; the sequence is 321 unless its
    /// pitch is past the switching threshold, then 312. Velocity, acceleration and rate start at
    /// zero, the covariance at its initial value.
    pub fn initialize(&mut self, accel_m_s2: [f64; 3], gyro_bias_rad_s: [f64; 3]) -> Result<()> {
        let a = Vector3::from(accel_m_s2);
        let n = a.norm();
        if !(n.is_finite() && n > 1e-3 * self.params.gravity_m_s2) {
            return Err(Error::NoValidAccel);
        }
        let b = Vector3::from(gyro_bias_rad_s).map(|v| if v.is_finite() { v } else { 0.0 });
        self.init_state(&a, &b, false);
        Ok(())
    }

    /// Initialise from one accelerometer sample taken while the sensor may be moving: as
    /// [`Ekf::initialize`], with the angles' initial 1σ at `init_moving_angle_std_deg`, since
    /// linear acceleration can tilt the first reading by tens of degrees.
    pub fn initialize_moving(&mut self, accel_m_s2: [f64; 3], gyro_bias_rad_s: [f64; 3]) -> Result<()> {
        self.initialize(accel_m_s2, gyro_bias_rad_s)?;
        self.widen_initial_angles();
        Ok(())
    }

    fn widen_initial_angles(&mut self) {
        let var = self.params.init_moving_angle_std_deg.to_radians().powi(2);
        for i in [idx::ROLL, idx::PITCH] {
            for j in 0..N_STATES {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
            self.p[(i, i)] = var;
        }
    }

    fn init_state(&mut self, accel: &Vector3<f64>, bias: &Vector3<f64>, moving: bool) {
        let (r, p) = euler::angles_from_up(Sequence::E321, accel);
        let (seq, r, p) = if p.abs() > self.derived.switch_rad {
            let (r2, p2) = euler::angles_from_up(Sequence::E312, accel);
            (Sequence::E312, r2, p2)
        } else {
            (Sequence::E321, r, p)
        };
        self.x = StateVector::zeros();
        self.x.fixed_rows_mut::<3>(idx::BIAS).copy_from(bias);
        self.x[idx::ROLL] = r;
        self.x[idx::PITCH] = p;
        self.seq = seq;
        self.yaw_rad = 0.0;
        self.p = self.derived.p0;
        self.initialized = true;
        self.accel_innov_ms = [self.derived.accel_var; 3];
        self.rest = RestDetector::default();
        if moving {
            self.widen_initial_angles();
        }
    }

    /// Whether the sensor is at rest: for at least `rest_min_s`, the gyro norm, raw or
    /// bias-corrected (so that a filter whose bias estimate went wrong in motion still finds
    /// rest and corrects it), below `rest_gyro_max_rad_s`, the gyro and accelerometer within `rest_gyro_dev_rad_s` and
    /// `rest_accel_dev_m_s2` of their 0.25 s low-pass, and the accelerometer norm within
    /// `rest_accel_dev_m_s2` of gravity.
    #[inline(always)]
    fn detect_rest(&mut self, gyro: &[f64; 3], accel: &[f64; 3]) -> bool {
        let pr = &self.params;
        if pr.rest_min_s <= 0.0 || !gyro.iter().chain(accel.iter()).all(|v| v.is_finite()) {
            self.rest.still_for_s = 0.0;
            return false;
        }
        let dt = self.last_dt_s;
        let r = &mut self.rest;
        if !r.primed {
            r.gyro_lp = *gyro;
            r.accel_lp = *accel;
            r.primed = true;
            return false;
        }
        let w = (dt / 0.25).clamp(0.0, 1.0);
        let mut dg = 0.0;
        let mut da = 0.0;
        let mut corrected = 0.0;
        let mut raw = 0.0;
        let mut an = 0.0;
        for k in 0..3 {
            r.gyro_lp[k] += w * (gyro[k] - r.gyro_lp[k]);
            r.accel_lp[k] += w * (accel[k] - r.accel_lp[k]);
            dg += (gyro[k] - r.gyro_lp[k]).powi(2);
            da += (accel[k] - r.accel_lp[k]).powi(2);
            corrected += (gyro[k] - self.x[idx::BIAS + k]).powi(2);
            raw += gyro[k] * gyro[k];
            an += accel[k] * accel[k];
        }
        let still = dg.sqrt() < pr.rest_gyro_dev_rad_s
            && da.sqrt() < pr.rest_accel_dev_m_s2
            && corrected.min(raw).sqrt() < pr.rest_gyro_max_rad_s
            && (an.sqrt() - pr.gravity_m_s2).abs() < pr.rest_accel_dev_m_s2;
        r.still_for_s = if still { r.still_for_s + dt } else { 0.0 };
        r.still_for_s >= pr.rest_min_s
    }

    /// Propagate state and covariance over `dt_s` (paper eqs. 2–6, 8–10).
    ///
    /// `a' = a·e^(−β_a Δt) − γ v`, `v' = v + a Δt`, `ω' = ω e^(−β_ω Δt)`, `b' = b e^(−β_g Δt)`,
    /// `(φ, θ, ψ̂)' = (φ, θ, ψ̂) + Euler rates(ω, φ, θ)·Δt`, `P' = F P Fᵀ + Q` with the
    /// Gauss–Markov `Q = q²(1 − e^(−2βΔt))` on a, ω, b and zero on v and the angles.
    /// F is block-sparse, so `F P Fᵀ` is done by row operations instead of dense products.
    /// A `dt_s` that is not finite or not positive does nothing.
    ///
    /// This is the paper's rectangle rule (eq. 6) whatever `angle_integration` says; [`Ekf::step`]
    /// uses [`Ekf::predict_to`], which knows the next gyro sample.
    pub fn predict(&mut self, dt_s: f64) {
        self.predict_inner(dt_s, None);
    }

    /// Propagate over `dt_s` to a sample whose gyro reading is `gyro_next_rad_s`.
    ///
    /// With `angle_integration = "midpoint"` (the default) the angles are integrated with the
    /// mean of the current rate state and the next gyro sample less the bias estimate, by the
    /// explicit midpoint rule: `ω_m = ½(ω + z_next − b)`, `Δ = Δt·rates(ω_m, angles + ½Δt·rates(ω_m, angles))`.
    /// The paper's rectangle rule (eq. 6, `"paper"`) uses ω alone, which makes the angles lag
    /// the truth by half a sample (ω·Δt/2: ~0.9° at 3 rad/s and 100 Hz). The midpoint rule's
    /// angle rows of F gain ∂/∂b, and the angles get the gyro noise it brings in as process noise.
    /// A missing or saturated next gyro sample falls back to the rectangle rule.
    #[inline(always)]
    pub fn predict_to(&mut self, dt_s: f64, gyro_next_rad_s: [f64; 3]) {
        let usable = gyro_next_rad_s.iter().all(|v| v.is_finite() && v.abs() < self.derived.gyro_range_rad_s);
        let next = (self.params.angle_integration != AngleIntegration::Paper && usable).then_some(gyro_next_rad_s);
        self.predict_inner(dt_s, next);
    }

    #[inline(always)]
    fn predict_inner(&mut self, dt_s: f64, gyro_next: Option<[f64; 3]>) {
        if !(dt_s.is_finite() && dt_s > 0.0 && self.initialized) {
            return;
        }
        self.last_dt_s = dt_s;
        if dt_s != self.step_cache.dt_s {
            self.step_cache = StepCache::new(&self.params, dt_s);
        }
        let StepCache { ea, ew, eg, gamma, q_acc, q_rate, q_bias, .. } = self.step_cache;
        let (roll, pitch) = (self.x[idx::ROLL], self.x[idx::PITCH]);
        let dense_f = self.dense_reference.then(|| self.transition_matrix(dt_s, gyro_next));
        let AngleStep { roll_dot, pitch_dot, yaw_dot, fee, few, feb } = self.angle_step(dt_s, gyro_next);

        // State.
        for k in 0..3 {
            let v = self.x[idx::VEL + k];
            let a = self.x[idx::ACC + k];
            self.x[idx::VEL + k] = v + a * dt_s;
            self.x[idx::ACC + k] = a * ea - gamma * v;
            self.x[idx::RATE + k] *= ew;
            self.x[idx::BIAS + k] *= eg;
        }
        self.x[idx::ROLL] = roll + roll_dot * dt_s;
        self.x[idx::PITCH] = pitch + pitch_dot * dt_s;
        self.yaw_rad = wrap_pi(self.yaw_rad + yaw_dot * dt_s);

        // Covariance: M = F P, then P' = F Mᵀ (= F P Fᵀ, P symmetric).
        let coeffs = TransitionCoeffs { dt_s, ea, ew, eg, gamma, fee, few, feb };
        let gyro_var = self.derived.gyro_var;
        let p = &mut self.p;
        match dense_f {
            Some(f) => *p = f * *p * f.transpose(),
            None => {
                let mut scratch = self.scratch.take().unwrap_or_else(Scratch::new);
                coeffs.propagate(&mut p.data.0, &mut scratch.fp);
                self.scratch = Some(scratch);
            }
        }
        for (off, var) in [(idx::ACC, q_acc), (idx::RATE, q_rate), (idx::BIAS, q_bias)] {
            for k in 0..3 {
                p[(off + k, off + k)] += var;
            }
        }
        if gyro_next.is_some() {
            // The next gyro sample's noise enters the angles: G·σ²·Gᵀ with G = −∂Δ/∂b
            // (= ½Δt·J_ω for the midpoint rule, Δt·J_ω for the latest sample alone).
            let qa = feb * feb.transpose() * gyro_var;
            for r in 0..2 {
                for c in 0..2 {
                    p[(idx::ROLL + r, idx::ROLL + c)] += qa[(r, c)];
                }
            }
        }
        if self.dense_reference {
            symmetrize(p);
        }
    }

    /// The dense transition matrix F of [`Ekf::predict`] at the current state (for tests and
    /// reference implementations; the filter itself never forms it).
    ///
    /// With `gyro_next_rad_s` it is the F of [`Ekf::predict_to`] in midpoint mode, else that of
    /// the rectangle rule.
    pub fn transition_matrix(&self, dt_s: f64, gyro_next_rad_s: Option<[f64; 3]>) -> Covariance {
        let pr = &self.params;
        let st = self.angle_step(dt_s, gyro_next_rad_s);
        let mut f = Covariance::zeros();
        for k in 0..3 {
            f[(idx::VEL + k, idx::VEL + k)] = 1.0;
            f[(idx::VEL + k, idx::ACC + k)] = dt_s;
            f[(idx::ACC + k, idx::ACC + k)] = (-pr.accel_corr_rate_1_s * dt_s).exp();
            f[(idx::ACC + k, idx::VEL + k)] = -pr.velocity_damping_1_s2 * dt_s;
            f[(idx::RATE + k, idx::RATE + k)] = (-pr.rate_corr_rate_1_s * dt_s).exp();
            f[(idx::BIAS + k, idx::BIAS + k)] = (-pr.bias_corr_rate_1_s * dt_s).exp();
        }
        for r in 0..2 {
            for c in 0..2 {
                f[(idx::ROLL + r, idx::ROLL + c)] = st.fee[(r, c)];
            }
            for k in 0..3 {
                f[(idx::ROLL + r, idx::RATE + k)] = st.few[(r, k)];
                f[(idx::ROLL + r, idx::BIAS + k)] = st.feb[(r, k)];
            }
        }
        f
    }

    /// The angle increment over `dt_s` and its Jacobians (the angle rows of F).
    ///
    /// Rectangle rule (eq. 6): `Δ = Δt·r(ω, a)`. Midpoint rule: `ω_m = ½(ω + z − b)`,
    /// `a_h = a + ½Δt·r(ω_m, a)`, `Δ = Δt·r(ω_m, a_h)`, differentiated exactly by the chain rule.
    #[inline(always)]
    fn angle_step(&self, dt_s: f64, gyro_next: Option<[f64; 3]>) -> AngleStep {
        let (roll, pitch) = (self.x[idx::ROLL], self.x[idx::PITCH]);
        let w = Vector3::new(self.x[idx::RATE], self.x[idx::RATE + 1], self.x[idx::RATE + 2]);
        match gyro_next {
            None => {
                let t0 = self.trig(roll, pitch);
                let (je, jw) = euler::euler_rates_jacobian_trig(self.seq, &w, &t0);
                let (roll_dot, pitch_dot, yaw_dot) = euler::euler_rates_trig(self.seq, &w, &t0);
                AngleStep {
                    roll_dot,
                    pitch_dot,
                    yaw_dot,
                    fee: Matrix2::identity() + je * dt_s,
                    few: jw * dt_s,
                    feb: nalgebra::Matrix2x3::zeros(),
                }
            }
            Some(z) => {
                // Weight of the rate state in the step's rate: ½ (midpoint) or 0 (latest).
                let c = if self.params.angle_integration == AngleIntegration::Latest { 0.0 } else { 0.5 };
                let b = Vector3::new(self.x[idx::BIAS], self.x[idx::BIAS + 1], self.x[idx::BIAS + 2]);
                let wm = c * w + (1.0 - c) * (Vector3::from(z) - b);
                let t0 = self.trig(roll, pitch);
                let (r1, p1, _) = euler::euler_rates_trig(self.seq, &wm, &t0);
                let (je0, jw0) = euler::euler_rates_jacobian_trig(self.seq, &wm, &t0);
                let th = euler::Trig::new(roll + 0.5 * dt_s * r1, pitch + 0.5 * dt_s * p1);
                let (roll_dot, pitch_dot, yaw_dot) = euler::euler_rates_trig(self.seq, &wm, &th);
                let (jeh, jwh) = euler::euler_rates_jacobian_trig(self.seq, &wm, &th);
                let fee = Matrix2::identity() + jeh * (Matrix2::identity() + je0 * (0.5 * dt_s)) * dt_s;
                let d_wm = (jwh + jeh * jw0 * (0.5 * dt_s)) * dt_s;
                AngleStep { roll_dot, pitch_dot, yaw_dot, fee, few: d_wm * c, feb: d_wm * (c - 1.0) }
            }
        }
    }

    /// Measurement update with one sample (paper eq. 7): `z = (f_b, ω_meas)`,
    /// `h(s) = (M_p→b(φ, θ, ψ̂)·(a_p + g e_z), ω_b + b_g)`, diagonal R.
    ///
    /// The model is linearised once at the prior and the six components are processed as
    /// sequential scalar updates, each with a Joseph-form covariance step (exactly the batch
    /// EKF update, cheaper and symmetric by construction). A NaN component is skipped, as is one
    /// at the sensor's range; an accelerometer innovation beyond `outlier_gate_sigma` is
    /// down-weighted (Huber) and beyond `outlier_reject_sigma` rejected.
    /// Returns the flags of what was done. Before initialisation it does nothing.
    #[inline(always)]
    pub fn update(&mut self, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3]) -> Flags {
        self.update_inner(gyro_rad_s, accel_m_s2, 0.0)
    }

    /// [`Ekf::update`] for a sample whose accelerometer reading is the mean over the step that
    /// ends at it (`angle_integration = "latest"`): the specific force is predicted at the middle
    /// of that step, `half_step_s` before the state's time, by turning the body-frame vector back
    /// with the step's rate: `f_mid = f + ½Δt·(z − b) × f` (first order in ½Δt; the gyro
    /// sample `z` less the bias is the mean rate over the step). `half_step_s = 0` is
    /// [`Ekf::update`].
    #[inline(always)]
    fn update_inner(&mut self, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3], half_step_s: f64) -> Flags {
        let mut flags = Flags::default();
        if !self.initialized {
            return flags;
        }
        let gyro_range_rad_s = self.derived.gyro_range_rad_s;
        let gyro_var = self.derived.gyro_var;
        let x0 = self.x;
        let mut scratch = self.scratch.take().unwrap_or_else(Scratch::new);
        let pend = &mut scratch.pend;
        pend.n = 0;

        // Gyro: h = ω + b, rows touch two states each.
        for k in 0..3 {
            let z = gyro_rad_s[k];
            if z.is_nan() {
                flags.0 |= Flags::GYRO_MISSING;
                continue;
            }
            if !z.is_finite() || z.abs() >= gyro_range_rad_s {
                flags.0 |= Flags::GYRO_SATURATED;
                continue;
            }
            let h = [(idx::RATE + k, 1.0), (idx::BIAS + k, 1.0)];
            let pred = x0[idx::RATE + k] + x0[idx::BIAS + k];
            let nu = z - pred - lin_delta(&h, &self.x, &x0);
            self.scalar_update(&h, nu, Variance::Fixed(gyro_var), None, pend);
        }

        // At rest the body rate is zero: a pseudo-measurement ω = 0 makes every gyro-bias axis
        // observable, including the one along gravity that the accelerometer cannot see.
        if self.detect_rest(&gyro_rad_s, &accel_m_s2) {
            flags.0 |= Flags::REST;
            let var = self.params.rest_rate_std_rad_s.powi(2);
            for k in 0..3 {
                let h = [(idx::RATE + k, 1.0)];
                let nu = -x0[idx::RATE + k] - lin_delta(&h, &self.x, &x0);
                self.scalar_update(&h, nu, Variance::Fixed(var), None, pend);
            }
        }

        // Accelerometer: rows touch a_p (3) and the two angles.
        let a_norm2: f64 = accel_m_s2.iter().filter(|v| v.is_finite()).map(|v| v * v).sum();
        let all_finite = accel_m_s2.iter().all(|v| v.is_finite());
        if accel_m_s2.iter().any(|v| v.is_nan()) {
            flags.0 |= Flags::ACCEL_MISSING;
        }
        let g = self.params.gravity_m_s2;
        if all_finite && a_norm2 < (1e-3 * g).powi(2) {
            flags.0 |= Flags::ACCEL_INVALID;
        } else {
            let a = Vector3::new(x0[idx::ACC], x0[idx::ACC + 1], x0[idx::ACC + 2]);
            let (mut f_pred, mut ja, mut je) =
                euler::specific_force(self.seq, x0[idx::ROLL], x0[idx::PITCH], self.yaw_rad, &a, g);
            // Mid-step prediction: f_mid = (I + c[ω]×) f, ∂f_mid/∂b = c[f]× (ω = z − b).
            let mut jb = nalgebra::Matrix3::zeros();
            if half_step_s > 0.0 {
                let w = Vector3::from(gyro_rad_s) - x0.fixed_rows::<3>(idx::BIAS);
                let turn = nalgebra::Matrix3::identity() + w.cross_matrix() * half_step_s;
                jb = f_pred.cross_matrix() * half_step_s;
                f_pred = turn * f_pred;
                ja = turn * ja;
                je = turn * je;
            }
            let gate = (self.params.outlier_gate_sigma, self.params.outlier_reject_sigma);
            for k in 0..3 {
                let z = accel_m_s2[k];
                if z.is_nan() {
                    continue;
                }
                if !z.is_finite() || z.abs() >= self.derived.accel_range_m_s2 {
                    flags.0 |= Flags::ACCEL_SATURATED;
                    continue;
                }
                let h5 = [
                    (idx::ACC, ja[(k, 0)]),
                    (idx::ACC + 1, ja[(k, 1)]),
                    (idx::ACC + 2, ja[(k, 2)]),
                    (idx::ROLL, je[(k, 0)]),
                    (idx::PITCH, je[(k, 1)]),
                ];
                if half_step_s > 0.0 {
                    let h8 = [h5[0], h5[1], h5[2], h5[3], h5[4], (idx::BIAS, jb[(k, 0)]), (idx::BIAS + 1, jb[(k, 1)]), (idx::BIAS + 2, jb[(k, 2)])];
                    let nu = z - f_pred[k] - lin_delta(&h8, &self.x, &x0);
                    flags.0 |= self.scalar_update(&h8, nu, Variance::Accel(k), Some(gate), pend).0;
                } else {
                    let nu = z - f_pred[k] - lin_delta(&h5, &self.x, &x0);
                    flags.0 |= self.scalar_update(&h5, nu, Variance::Accel(k), Some(gate), pend).0;
                }
            }
        }
        pend.apply(&mut self.p.data.0);
        self.scratch = Some(scratch);
        self.x[idx::ROLL] = wrap_pi(self.x[idx::ROLL]);
        self.x[idx::PITCH] = wrap_pi(self.x[idx::PITCH]);
        flags
    }

    /// The accelerometer noise variance for axis `k`: the configured one, raised to what the
    /// recent innovations show (vibration, impacts) when `accel_noise_adapt_s > 0`:
    /// `r = max(r₀, m − hPhᵀ)`, `m` a running mean of `ν²` with time constant
    /// `accel_noise_adapt_s`. This keeps the filter consistent when the accelerometer carries
    /// disturbances the acceleration model cannot explain.
    #[inline(always)]
    fn adapted_accel_var(&mut self, k: usize, hph: f64, nu: f64) -> f64 {
        let r0 = self.derived.accel_var;
        let tau = self.params.accel_noise_adapt_s;
        if tau <= 0.0 || !nu.is_finite() {
            return r0;
        }
        let w = (self.last_dt_s / tau).clamp(0.0, 1.0);
        let m = self.accel_innov_ms[k] + w * (nu * nu - self.accel_innov_ms[k]);
        self.accel_innov_ms[k] = m;
        r0.max(m - hph)
    }

    /// One scalar measurement `z = h·s + r` with innovation `nu`, variance `var`, optional
    /// (gate, reject) thresholds in σ. Joseph form for a scalar:
    /// `P' = P − K cᵀ − c Kᵀ + (hPhᵀ + r) K Kᵀ = P − κ c cᵀ`, `c = P hᵀ`, `K = c / S_eff`,
    /// `κ = (2 S_eff − S)/S_eff²` (S = hPhᵀ + r; S_eff = S unless the Huber gate inflates it).
    ///
    /// The covariance step is deferred to `pend` (the true P is `P − Σ κₘ cₘ cₘᵀ`, so
    /// `c = P hᵀ − Σ κₘ cₘ (cₘ·h)`), and folded in once per sample; the state is updated at once.
    #[inline(always)]
    fn scalar_update<const N: usize>(&mut self, h: &[(usize, f64); N], nu: f64, var: Variance, gate: Option<(f64, f64)>, pend: &mut Pending) -> Flags {
        let mut flags = Flags::default();
        let a = &self.p.data.0; // column-major: a[col][row]
        let mut c = [0.0f64; N_STATES];
        for &(j, hj) in h {
            let col = &a[j];
            for i in 0..N_STATES {
                c[i] += hj * col[i];
            }
        }
        for m in 0..pend.n {
            let t: f64 = h.iter().map(|&(j, hj)| hj * pend.c[m][j]).sum();
            let kc = &pend.kc[m];
            for i in 0..N_STATES {
                c[i] -= kc[i] * t;
            }
        }
        let hph: f64 = h.iter().map(|&(j, hj)| hj * c[j]).sum();
        let var = match var {
            Variance::Fixed(v) => v,
            Variance::Accel(k) => self.adapted_accel_var(k, hph, nu),
        };
        let s = hph + var;
        if !(s.is_finite() && s > 0.0 && nu.is_finite()) {
            return flags;
        }
        let mut s_eff = s;
        if let Some((g, rej)) = gate {
            let m2 = nu * nu / s;
            if m2 > rej * rej {
                flags.0 |= Flags::OUTLIER_REJECTED;
                return flags;
            }
            if m2 > g * g {
                flags.0 |= Flags::OUTLIER_DOWNWEIGHTED;
                s_eff = nu * nu / (g * g);
            }
        }
        let gain = nu / s_eff;
        for (xi, ci) in self.x.iter_mut().zip(c.iter()) {
            *xi += ci * gain;
        }
        // κ = 2/S_eff − S/S_eff² = (2 S_eff − S)/S_eff² > 0.
        let kappa = (2.0 * s_eff - s) / (s_eff * s_eff);
        if self.dense_reference {
            let mut hv = StateVector::zeros();
            for &(j, hj) in h {
                hv[j] += hj;
            }
            let k = StateVector::from_column_slice(&c) / s_eff;
            let ikh = Covariance::identity() - k * hv.transpose();
            self.p = ikh * self.p * ikh.transpose() + k * k.transpose() * var;
            return flags;
        }
        let n = pend.n;
        pend.c[n] = c;
        pend.kc[n] = c.map(|v| v * kappa);
        pend.kappa[n] = kappa;
        pend.n = n + 1;
        flags
    }

    /// Switch to the other Euler sequence when the current one nears its singularity
    /// (Appendix A): angles converted for the same attitude, the angle rows and columns of P
    /// transformed with the conversion's Jacobian. Returns whether it switched.
    pub fn maybe_switch_sequence(&mut self) -> bool {
        let (roll, pitch) = (self.x[idx::ROLL], self.x[idx::PITCH]);
        if self.seq.singular_angle(roll, pitch).abs() <= self.derived.switch_rad {
            return false;
        }
        let ((r2, p2, y2), j) = euler::convert(self.seq, roll, pitch, self.yaw_rad);
        self.x[idx::ROLL] = r2;
        self.x[idx::PITCH] = p2;
        self.yaw_rad = y2;
        self.seq = self.seq.other();
        // P' = T P Tᵀ with T = diag(I₁₂, J): rows then columns of the angle block.
        let e = idx::ROLL;
        for col in 0..N_STATES {
            let (a, b) = (self.p[(e, col)], self.p[(e + 1, col)]);
            self.p[(e, col)] = j[(0, 0)] * a + j[(0, 1)] * b;
            self.p[(e + 1, col)] = j[(1, 0)] * a + j[(1, 1)] * b;
        }
        for row in 0..N_STATES {
            let (a, b) = (self.p[(row, e)], self.p[(row, e + 1)]);
            self.p[(row, e)] = j[(0, 0)] * a + j[(0, 1)] * b;
            self.p[(row, e + 1)] = j[(1, 0)] * a + j[(1, 1)] * b;
        }
        symmetrize(&mut self.p);
        true
    }

    /// 1σ inclination uncertainty, rad: `sqrt(trace(G P_θθ Gᵀ))` with `G = ∂up/∂(φ, θ)`.
    pub fn inclination_sigma_rad(&self) -> f64 {
        self.sigma_from_trig(&euler::Trig::new(self.x[idx::ROLL], self.x[idx::PITCH]))
    }

    #[inline(always)]
    fn sigma_from_trig(&self, t: &euler::Trig) -> f64 {
        let pa = [self.p[(idx::ROLL, idx::ROLL)], self.p[(idx::ROLL, idx::PITCH)], self.p[(idx::PITCH, idx::PITCH)]];
        sigma_from_trig(self.seq, t, pa)
    }

    /// Keep the covariance usable: diagonal positive and finite every sample, a Cholesky test
    /// every 256 samples; repair by clamping eigenvalues, else restart from the initial
    /// covariance. Returns whether a repair was made.
    fn check_covariance(&mut self) -> bool {
        // Non-short-circuiting, so that it compiles to a few vector compares.
        let diag_ok = (0..N_STATES).fold(true, |ok, i| {
            let v = self.p[(i, i)];
            ok & (v > 0.0) & (v < f64::INFINITY)
        });
        self.samples_since_check += 1;
        let periodic = self.samples_since_check >= 256;
        if diag_ok && !periodic {
            return false;
        }
        self.samples_since_check = 0;
        if diag_ok && self.p.cholesky().is_some() {
            return false;
        }
        if self.p.iter().all(|v| v.is_finite()) {
            let eig = self.p.symmetric_eigen();
            let floor = 1e-15;
            let vals = eig.eigenvalues.map(|v| v.max(floor));
            let repaired = eig.eigenvectors * Covariance::from_diagonal(&vals) * eig.eigenvectors.transpose();
            let mut repaired = repaired;
            symmetrize(&mut repaired);
            if repaired.cholesky().is_some() {
                self.p = repaired;
                return true;
            }
        }
        self.p = self.derived.p0;
        true
    }

    /// Process one sample: predict over `dt_s`, update with the gyro and accelerometer,
    /// switch sequence if needed, and report.
    ///
    /// `dt_s` is the time since the previous sample (ignored for the very first). A step longer
    /// than `max_step_s` is propagated in sub-steps; one longer than `max_gap_s` re-initialises
    /// from this sample's accelerometer (keeping the bias estimate); a non-finite or
    /// non-positive step skips the prediction. All of these are flagged.
    pub fn step(&mut self, dt_s: f64, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3]) -> Output {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::simd::uses_avx2() {
                // SAFETY: `step_avx2` only requires AVX2, which the CPU was just seen to have.
                #[allow(unsafe_code)]
                return unsafe { self.step_avx2(dt_s, gyro_rad_s, accel_m_s2) };
            }
        }
        self.step_impl(dt_s, gyro_rad_s, accel_m_s2)
    }

    /// [`Ekf::step`] compiled for AVX2: the same operations in the same order (no FMA
    /// contraction), so the results are bit-identical to the baseline build, only the 14-wide
    /// row operations run on wider vectors.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(unsafe_code)]
    unsafe fn step_avx2(&mut self, dt_s: f64, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3]) -> Output {
        self.step_impl(dt_s, gyro_rad_s, accel_m_s2)
    }

    #[inline(always)]
    fn step_impl(&mut self, dt_s: f64, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3]) -> Output {
        let mut flags = Flags::default();
        if !self.initialized {
            let a = Vector3::from(accel_m_s2);
            let n = a.norm();
            if n.is_finite() && n > 1e-3 * self.params.gravity_m_s2 {
                self.init_state(&a, &Vector3::zeros(), true);
                flags.0 |= Flags::INIT;
                // Seed the angular-rate state with the first gyro reading.
                for (k, &w) in gyro_rad_s.iter().enumerate() {
                    if w.is_finite() && w.abs() < self.derived.gyro_range_rad_s {
                        self.x[idx::RATE + k] = w;
                    }
                }
                flags.0 |= self.update(gyro_rad_s, accel_m_s2).0;
            } else {
                flags.0 |= Flags::ACCEL_INVALID;
            }
            return self.output(flags);
        }

        // Half the step the accelerometer sample averages over (latest rule), else 0.
        let mut half_step_s = 0.0;
        if !(dt_s.is_finite() && dt_s > 0.0) {
            flags.0 |= Flags::BAD_DT;
        } else if dt_s > self.params.max_gap_s {
            flags.0 |= Flags::GAP;
            let bias = self.x.fixed_rows::<3>(idx::BIAS).into_owned();
            let a = Vector3::from(accel_m_s2);
            let n = a.norm();
            if n.is_finite() && n > 1e-3 * self.params.gravity_m_s2 {
                self.init_state(&a, &bias, true);
                flags.0 |= Flags::INIT;
            } else {
                self.predict_substeps(dt_s.min(self.params.max_gap_s));
            }
        } else if dt_s > self.params.max_step_s {
            flags.0 |= Flags::GAP;
            self.predict_substeps(dt_s);
        } else {
            self.predict_to(dt_s, gyro_rad_s);
            if self.params.angle_integration == AngleIntegration::Latest
                && gyro_rad_s.iter().all(|v| v.is_finite() && v.abs() < self.derived.gyro_range_rad_s)
            {
                half_step_s = 0.5 * dt_s;
            }
        }
        flags.0 |= self.update_inner(gyro_rad_s, accel_m_s2, half_step_s).0;
        self.finish_step(flags, accel_m_s2)
    }

    /// The end of [`Ekf::step`] after the update: sequence switch, recovery from a non-finite
    /// state, the covariance check, and the output.
    #[inline(always)]
    pub(crate) fn finish_step(&mut self, mut flags: Flags, accel_m_s2: [f64; 3]) -> Output {
        if self.maybe_switch_sequence() {
            flags.0 |= Flags::SEQ_SWITCH;
        }
        if !self.x.iter().all(|v| v.is_finite()) || !self.yaw_rad.is_finite() {
            // Cannot happen for finite input with valid parameters; recover anyway.
            let a = Vector3::from(accel_m_s2);
            let a = if a.iter().all(|v| v.is_finite()) && a.norm() > 0.0 { a } else { self.up() };
            let a = if a.iter().all(|v| v.is_finite()) { a } else { Vector3::z() };
            self.init_state(&a, &Vector3::zeros(), true);
            flags.0 |= Flags::INIT | Flags::COV_REPAIRED;
        }
        if self.check_covariance() {
            flags.0 |= Flags::COV_REPAIRED;
        }
        let (roll, pitch) = (self.x[idx::ROLL], self.x[idx::PITCH]);
        let t = euler::Trig::new(roll, pitch);
        self.trig_cache = (roll, pitch, t);
        self.output_trig(flags, &t)
    }

    fn predict_substeps(&mut self, dt_s: f64) {
        let n = (dt_s / self.params.max_step_s).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        for _ in 0..n {
            self.predict(h);
            self.maybe_switch_sequence();
        }
    }

    /// The current estimate as an [`Output`] with the given flags.
    #[inline(always)]
    pub fn output(&self, flags: Flags) -> Output {
        if !self.initialized {
            return Output {
                roll_deg: f64::NAN,
                pitch_deg: f64::NAN,
                seq: self.seq,
                up: [f64::NAN; 3],
                sigma_deg: f64::NAN,
                flags,
                gyro_bias_rad_s: [f64::NAN; 3],
                rate_rad_s: [f64::NAN; 3],
                yaw_deg: f64::NAN,
            };
        }
        self.output_trig(flags, &self.trig(self.x[idx::ROLL], self.x[idx::PITCH]))
    }

    #[inline(always)]
    fn output_trig(&self, flags: Flags, t: &euler::Trig) -> Output {
        let x = &self.x;
        let angle_cov = [self.p[(idx::ROLL, idx::ROLL)], self.p[(idx::ROLL, idx::PITCH)], self.p[(idx::PITCH, idx::PITCH)]];
        let bias = [x[idx::BIAS], x[idx::BIAS + 1], x[idx::BIAS + 2]];
        let rate = [x[idx::RATE], x[idx::RATE + 1], x[idx::RATE + 2]];
        make_output(self.seq, x[idx::ROLL], x[idx::PITCH], angle_cov, bias, rate, self.yaw_rad, t, flags)
    }
}

/// An [`Output`] from the estimate's parts: `angle_cov` is (P_φφ, P_φθ, P_θθ), `t` the sines and
/// cosines of roll and pitch (shared by the filter and the lane-parallel batch).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn make_output(
    seq: Sequence,
    roll: f64,
    pitch: f64,
    angle_cov: [f64; 3],
    bias: [f64; 3],
    rate: [f64; 3],
    yaw_rad: f64,
    t: &euler::Trig,
    flags: Flags,
) -> Output {
    let u = euler::up_trig(seq, t);
    Output {
        roll_deg: roll.to_degrees(),
        pitch_deg: pitch.to_degrees(),
        seq,
        up: [u.x, u.y, u.z],
        sigma_deg: sigma_from_trig(seq, t, angle_cov).to_degrees(),
        flags,
        gyro_bias_rad_s: bias,
        rate_rad_s: rate,
        yaw_deg: yaw_rad.to_degrees(),
    }
}

/// 1σ inclination uncertainty, rad, from the angles' covariance `(P_φφ, P_φθ, P_θθ)`.
#[inline(always)]
fn sigma_from_trig(seq: Sequence, t: &euler::Trig, pa: [f64; 3]) -> f64 {
    let g = euler::up_jacobian_trig(seq, t);
    let gtg = g.transpose() * g;
    let t = gtg[(0, 0)] * pa[0] + 2.0 * gtg[(0, 1)] * pa[1] + gtg[(1, 1)] * pa[2];
    t.max(0.0).sqrt()
}

/// `Σ h_j (x_j − x0_j)`: the change of a linearised measurement since the prior.
#[inline(always)]
fn lin_delta<const N: usize>(h: &[(usize, f64); N], x: &StateVector, x0: &StateVector) -> f64 {
    h.iter().map(|&(j, hj)| hj * (x[j] - x0[j])).sum()
}

#[inline(always)]
fn symmetrize(p: &mut Covariance) {
    for i in 0..N_STATES {
        for j in (i + 1)..N_STATES {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

/// The angle increment's rates and the angle rows of F.
struct AngleStep {
    roll_dot: f64,
    pitch_dot: f64,
    yaw_dot: f64,
    fee: Matrix2<f64>,
    few: nalgebra::Matrix2x3<f64>,
    feb: nalgebra::Matrix2x3<f64>,
}

/// The non-zero blocks of F.
struct TransitionCoeffs {
    dt_s: f64,
    ea: f64,
    ew: f64,
    eg: f64,
    gamma: f64,
    fee: Matrix2<f64>,
    few: nalgebra::Matrix2x3<f64>,
    feb: nalgebra::Matrix2x3<f64>,
}

impl TransitionCoeffs {
    /// `Y = F·X` for X given by its rows (`x[r]` = row r), written as rows of Y, using F's
    /// block structure: every row of Y is a short combination of whole rows of X.
    #[inline(always)]
    fn rows(&self, x: &[[f64; N_STATES]; N_STATES], y: &mut [[f64; N_STATES]; N_STATES]) {
        for k in 0..3 {
            let (v, a, w, b) = (idx::VEL + k, idx::ACC + k, idx::RATE + k, idx::BIAS + k);
            let (xv, xa) = (&x[v], &x[a]);
            for i in 0..N_STATES {
                y[v][i] = xv[i] + self.dt_s * xa[i];
                y[a][i] = self.ea * xa[i] - self.gamma * xv[i];
                y[w][i] = self.ew * x[w][i];
                y[b][i] = self.eg * x[b][i];
            }
        }
        let (xr, xp) = (&x[idx::ROLL], &x[idx::PITCH]);
        let (w0, w1, w2) = (&x[idx::RATE], &x[idx::RATE + 1], &x[idx::RATE + 2]);
        let (b0, b1, b2) = (&x[idx::BIAS], &x[idx::BIAS + 1], &x[idx::BIAS + 2]);
        for r in 0..2 {
            let (e0, e1) = (self.fee[(r, 0)], self.fee[(r, 1)]);
            let (c0, c1, c2) = (self.few[(r, 0)], self.few[(r, 1)], self.few[(r, 2)]);
            let (d0, d1, d2) = (self.feb[(r, 0)], self.feb[(r, 1)], self.feb[(r, 2)]);
            let out = &mut y[idx::ROLL + r];
            for i in 0..N_STATES {
                out[i] = e0 * xr[i] + e1 * xp[i] + c0 * w0[i] + c1 * w1[i] + c2 * w2[i] + d0 * b0[i] + d1 * b1[i] + d2 * b2[i];
            }
        }
    }

    /// `out = F·u` for one vector, using F's block structure.
    #[inline(always)]
    fn apply(&self, u: &[f64; N_STATES], out: &mut [f64; N_STATES]) {
        for k in 0..3 {
            let (v, a, w, b) = (idx::VEL + k, idx::ACC + k, idx::RATE + k, idx::BIAS + k);
            out[v] = u[v] + self.dt_s * u[a];
            out[a] = self.ea * u[a] - self.gamma * u[v];
            out[w] = self.ew * u[w];
            out[b] = self.eg * u[b];
        }
        for r in 0..2 {
            let mut acc = self.fee[(r, 0)] * u[idx::ROLL] + self.fee[(r, 1)] * u[idx::PITCH];
            for k in 0..3 {
                acc += self.few[(r, k)] * u[idx::RATE + k] + self.feb[(r, k)] * u[idx::BIAS + k];
            }
            out[idx::ROLL + r] = acc;
        }
    }

    /// `P ← F P Fᵀ` in place for a symmetric P (column-major storage, `p[col][row]`).
    ///
    /// P symmetric, so its storage read as rows is P. `X = F P` by row combinations (14-wide
    /// vector operations); row r of `F P Fᵀ = X Fᵀ` is F applied to row r of X. Only the lower
    /// triangle is kept and mirrored, so the result is exactly symmetric.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // the mirror reads p[c][r] and writes p[r][c]
    fn propagate(&self, p: &mut [[f64; N_STATES]; N_STATES], x: &mut [[f64; N_STATES]; N_STATES]) {
        self.rows(p, x);
        for (r, xr) in x.iter().enumerate() {
            self.apply(xr, &mut p[r]);
        }
        for c in 0..N_STATES {
            for r in (c + 1)..N_STATES {
                p[r][c] = p[c][r];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn filter_in_motion(seq_pitch_deg: f64) -> Ekf {
        let mut ekf = Ekf::new(Params::default()).unwrap();
        let th = seq_pitch_deg.to_radians();
        ekf.initialize([-th.sin() * 9.8, 0.3, th.cos() * 9.8], [0.01, -0.02, 0.03]).unwrap();
        // Put every state away from zero and give P correlations.
        for (i, v) in [0.3, -0.2, 0.1, 1.5, -2.0, 0.7, 1.1, -0.6, 2.2].iter().enumerate() {
            ekf.x[i] = *v;
        }
        for _ in 0..5 {
            ekf.predict_to(0.01, [1.0, -0.5, 2.0]);
            ekf.update([1.0, -0.5, 2.0], [0.5, 0.3, 9.5]);
        }
        ekf
    }

    /// State propagation as a pure function, for finite differences.
    fn propagate(ekf: &Ekf, x: &StateVector, dt: f64, gyro_next: Option<[f64; 3]>) -> StateVector {
        let mut e = ekf.clone();
        e.x = *x;
        e.predict_inner(dt, gyro_next);
        e.x
    }

    #[test]
    fn transition_matrix_matches_finite_differences() {
        for (pitch, rule) in [(10.0, AngleIntegration::Midpoint), (50.0, AngleIntegration::Midpoint), (10.0, AngleIntegration::Latest), (50.0, AngleIntegration::Latest)] {
            let mut ekf = filter_in_motion(pitch);
            ekf.params.angle_integration = rule;
            for gyro_next in [None, Some([1.2, -0.4, 1.9])] {
                let f = ekf.transition_matrix(0.01, gyro_next);
                let h = 1e-6;
                for j in 0..N_STATES {
                    let mut xp = ekf.x;
                    let mut xm = ekf.x;
                    xp[j] += h;
                    xm[j] -= h;
                    let col = (propagate(&ekf, &xp, 0.01, gyro_next) - propagate(&ekf, &xm, 0.01, gyro_next)) / (2.0 * h);
                    for i in 0..N_STATES {
                        assert!((f[(i, j)] - col[i]).abs() < 1e-8, "F[{i},{j}] = {} vs {} ({gyro_next:?})", f[(i, j)], col[i]);
                    }
                }
            }
        }
    }

    #[test]
    fn structured_covariance_prediction_equals_dense() {
        for (gyro_next, rule) in [(None, AngleIntegration::Midpoint), (Some([1.2, -0.4, 1.9]), AngleIntegration::Midpoint), (Some([1.2, -0.4, 1.9]), AngleIntegration::Latest)] {
            let mut ekf = filter_in_motion(30.0);
            ekf.params.angle_integration = rule;
            let f = ekf.transition_matrix(0.01, gyro_next);
            let mut e = ekf.clone();
            e.predict_inner(0.01, gyro_next);
            let mut q = Covariance::zeros();
            let pr = &ekf.params;
            for k in 0..3 {
                q[(idx::ACC + k, idx::ACC + k)] = pr.accel_std_m_s2.powi(2) * (1.0 - (-2.0 * pr.accel_corr_rate_1_s * 0.01f64).exp());
                q[(idx::RATE + k, idx::RATE + k)] = pr.rate_std_rad_s.powi(2) * (1.0 - (-2.0 * pr.rate_corr_rate_1_s * 0.01f64).exp());
                q[(idx::BIAS + k, idx::BIAS + k)] = pr.bias_std_rad_s.powi(2) * (1.0 - (-2.0 * pr.bias_corr_rate_1_s * 0.01f64).exp());
            }
            if gyro_next.is_some() {
                // The gyro sample enters as z − b: its noise maps through −∂Δ/∂b.
                let g = -f.fixed_view::<2, 3>(idx::ROLL, idx::BIAS).into_owned();
                let qa = g * g.transpose() * ekf.derived.gyro_var;
                for r in 0..2 {
                    for c in 0..2 {
                        q[(idx::ROLL + r, idx::ROLL + c)] += qa[(r, c)];
                    }
                }
            }
            let dense = f * ekf.p * f.transpose() + q;
            assert_relative_eq!(e.p, dense, epsilon = 1e-12, max_relative = 1e-10);
            assert_eq!(e.p, e.p.transpose());
        }
    }

    #[test]
    fn sequential_update_equals_batch_joseph_update() {
        // Without gating or adaptation, six sequential scalar updates on the model linearised at
        // the prior equal the textbook batch EKF update with the Joseph form.
        let params = Params { outlier_gate_sigma: 1e6, outlier_reject_sigma: 1e6, accel_noise_adapt_s: 0.0, ..Params::default() };
        let mut ekf = filter_in_motion(40.0);
        ekf.params = params.clone();
        ekf.derived = Derived::new(&params);
        let x0 = ekf.x;
        let p0 = ekf.p;
        let gyro = [1.1, -0.3, 2.4];
        let accel = [0.9, 0.1, 9.3];
        let mut seq = ekf.clone();
        seq.update(gyro, accel);

        let a = nalgebra::Vector3::new(x0[idx::ACC], x0[idx::ACC + 1], x0[idx::ACC + 2]);
        let (fp, ja, je) = euler::specific_force(ekf.seq, x0[idx::ROLL], x0[idx::PITCH], ekf.yaw_rad, &a, params.gravity_m_s2);
        let mut h = SMatrix::<f64, 6, N_STATES>::zeros();
        let mut zp = SVector::<f64, 6>::zeros();
        for k in 0..3 {
            h[(k, idx::RATE + k)] = 1.0;
            h[(k, idx::BIAS + k)] = 1.0;
            zp[k] = x0[idx::RATE + k] + x0[idx::BIAS + k];
            for c in 0..3 {
                h[(3 + k, idx::ACC + c)] = ja[(k, c)];
            }
            h[(3 + k, idx::ROLL)] = je[(k, 0)];
            h[(3 + k, idx::PITCH)] = je[(k, 1)];
            zp[3 + k] = fp[k];
        }
        let mut r = SMatrix::<f64, 6, 6>::zeros();
        for k in 0..3 {
            r[(k, k)] = params.gyro_meas_std_rad_s.powi(2);
            r[(3 + k, 3 + k)] = params.accel_meas_std_m_s2.powi(2);
        }
        let z = SVector::<f64, 6>::from_column_slice(&[gyro[0], gyro[1], gyro[2], accel[0], accel[1], accel[2]]);
        let s = h * p0 * h.transpose() + r;
        let k = p0 * h.transpose() * s.try_inverse().unwrap();
        let x1 = x0 + k * (z - zp);
        let ikh = Covariance::identity() - k * h;
        let p1 = ikh * p0 * ikh.transpose() + k * r * k.transpose();
        let mut xs = seq.x;
        xs[idx::ROLL] = x1[idx::ROLL]; // compare before wrapping (angles are small here anyway)
        xs[idx::PITCH] = seq.x[idx::PITCH];
        assert_relative_eq!(seq.x, x1, epsilon = 1e-9);
        assert_relative_eq!(seq.p, p1, epsilon = 1e-9);
    }

    #[test]
    fn sequence_switch_keeps_attitude_and_transforms_covariance() {
        let mut ekf = filter_in_motion(20.0);
        ekf.x[idx::PITCH] = 70f64.to_radians();
        let before_up = ekf.up();
        let seq = ekf.seq;
        let p_before = ekf.p;
        let (r, p) = (ekf.x[idx::ROLL], ekf.x[idx::PITCH]);
        assert!(ekf.maybe_switch_sequence());
        assert_ne!(ekf.seq, seq);
        assert_relative_eq!(ekf.up(), before_up, epsilon = 1e-12);
        let (_, j) = euler::convert(seq, r, p, 0.0);
        let mut t = Covariance::identity();
        t.fixed_view_mut::<2, 2>(idx::ROLL, idx::ROLL).copy_from(&j);
        assert_relative_eq!(ekf.p, t * p_before * t.transpose(), epsilon = 1e-12);
        // The inclination uncertainty is a property of the attitude, not of the sequence.
        let mut e2 = ekf.clone();
        e2.p = p_before;
        e2.seq = seq;
        e2.x[idx::ROLL] = r;
        e2.x[idx::PITCH] = p;
        assert_relative_eq!(ekf.inclination_sigma_rad(), e2.inclination_sigma_rad(), epsilon = 1e-12);
    }
}
