//! The filter's parameters: one serde struct, loadable from TOML or JSON.
//!
//! The paper gives no numbers ("based on the typical velocities, accelerations and angular rates
//! seen during running"). The defaults below were chosen from the physics of gait and then tuned
//! on simulated treadmill gait (1–5 mph) and checked on the BROAD trials; `docs/ekf.md` says how.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How the angles are integrated over a step (see [`crate::Ekf::predict_to`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AngleIntegration {
    /// The paper's eq. 6: rectangle rule with the current rate state (lags by half a sample).
    Paper,
    /// Explicit midpoint rule with the mean of the rate state and the next gyro sample: exact
    /// when each gyro sample is the instantaneous rate at its time stamp.
    Midpoint,
    /// Explicit midpoint rule with the next gyro sample alone over the step to it: exact when
    /// each gyro sample is the mean rate over the sample period that ends at its time stamp
    /// (a sensor that averages or decimates internally).
    Latest,
}

/// Every tunable of the inclination EKF. Field names carry their units.
///
/// Missing fields take their defaults when read from TOML/JSON; unknown fields are an error
/// (a typo must not silently fall back to a default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Magnitude of gravity, m/s².
    pub gravity_m_s2: f64,

    /// β_a, the Gauss–Markov correlation rate of the pseudo-inertial acceleration (eq. 2), 1/s.
    pub accel_corr_rate_1_s: f64,
    /// q_a, the long-term RMS of the acceleration (eq. 10), m/s².
    pub accel_std_m_s2: f64,
    /// γ of eq. 2 per second: the velocity feedback is `γ·v_p` with `γ = velocity_damping_1_s2·Δt`,
    /// so the model means the same thing at every sample rate. It bounds the long-term velocity.
    pub velocity_damping_1_s2: f64,

    /// β_ω, correlation rate of the body angular rate (eq. 4), 1/s.
    pub rate_corr_rate_1_s: f64,
    /// q_ω, long-term RMS of the body angular rate, rad/s.
    pub rate_std_rad_s: f64,

    /// β_g, correlation rate of the gyro bias (eq. 4), 1/s.
    pub bias_corr_rate_1_s: f64,
    /// q_g, long-term RMS of the gyro bias, rad/s.
    pub bias_std_rad_s: f64,

    /// Accelerometer measurement noise (1σ per axis), m/s².
    pub accel_meas_std_m_s2: f64,
    /// Gyro measurement noise (1σ per axis), rad/s.
    pub gyro_meas_std_rad_s: f64,
    /// Time constant of the running mean of squared accelerometer innovations that raises the
    /// accelerometer noise during vibration and impacts, s; 0 keeps it fixed (the paper).
    pub accel_noise_adapt_s: f64,

    /// Initial 1σ of the velocity, m/s.
    pub init_velocity_std_m_s: f64,
    /// Initial 1σ of the acceleration, m/s².
    pub init_accel_std_m_s2: f64,
    /// Initial 1σ of the angular rate, rad/s.
    pub init_rate_std_rad_s: f64,
    /// Initial 1σ of the gyro bias, rad/s.
    pub init_bias_std_rad_s: f64,
    /// Initial 1σ of roll and pitch when initialised from a still window, degrees.
    pub init_angle_std_deg: f64,
    /// Initial 1σ of roll and pitch when initialised from a sample that may be moving (the
    /// start of a recording that is not still, after a gap, streaming), degrees.
    pub init_moving_angle_std_deg: f64,

    /// Angle integration rule: `"latest"` (default: samples are means over the period ending at
    /// them, as real IMUs that low-pass and decimate deliver them), `"midpoint"` (samples are
    /// instantaneous values) or `"paper"` (eq. 6).
    pub angle_integration: AngleIntegration,

    /// Switch Euler sequence when the current sequence's singular angle (θ in 321, φ in 312)
    /// exceeds this, degrees. After a switch the new sequence's angle is at most 90° minus this,
    /// which gives the hysteresis.
    pub switch_threshold_deg: f64,

    /// Gyro full scale, °/s: a component at or beyond it is saturated and not used.
    pub gyro_range_dps: f64,
    /// Accelerometer full scale, g: a component at or beyond it is saturated and not used.
    pub accel_range_g: f64,

    /// An accelerometer innovation beyond this many σ is down-weighted (Huber), σ.
    pub outlier_gate_sigma: f64,
    /// An accelerometer innovation beyond this many σ is rejected, σ.
    pub outlier_reject_sigma: f64,

    /// A time step longer than this is propagated in sub-steps, s.
    pub max_step_s: f64,
    /// A time step longer than this (a gap in the data) re-initialises the filter, s.
    pub max_gap_s: f64,

    /// Rest detection: how long the still conditions must hold before a zero-rate
    /// pseudo-measurement is applied, s; 0 disables it (the paper has none).
    pub rest_min_s: f64,
    /// Rest: gyro norm (raw or bias-corrected) below this, rad/s.
    pub rest_gyro_max_rad_s: f64,
    /// Rest: gyro within this of its 0.25 s low-pass, rad/s.
    pub rest_gyro_dev_rad_s: f64,
    /// Rest: accelerometer within this of its low-pass, and its norm within this of gravity, m/s².
    pub rest_accel_dev_m_s2: f64,
    /// Rest: 1σ of the zero-rate pseudo-measurement, rad/s.
    pub rest_rate_std_rad_s: f64,

    /// Offline smoothing: how long a filter that did not start from a still window takes to
    /// converge, s; its weight in the smoother ramps up over this time.
    pub smooth_converge_s: f64,
    /// Offline smoothing: time constant of the zero-phase gyro stage that follows the two
    /// filters (their `up` is averaged with the bias-corrected gyro's attitude pulled to the
    /// forward–backward low-passed accelerometer), s; 0 leaves the two-filter estimate alone.
    pub smooth_gyro_tau_s: f64,

    /// Length of the window at the start searched for still samples to initialise from, s.
    pub init_window_s: f64,
    /// A start sample is still when its gyro norm is below this, rad/s.
    pub still_gyro_max_rad_s: f64,
    /// ... and its accelerometer norm is within this of gravity, m/s².
    pub still_accel_tol_m_s2: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            gravity_m_s2: 9.80665,
            accel_corr_rate_1_s: 7.182,
            accel_std_m_s2: 36.98,
            velocity_damping_1_s2: 306.9,
            rate_corr_rate_1_s: 89.36,
            rate_std_rad_s: 9.853,
            bias_corr_rate_1_s: 1.0 / 600.0,
            bias_std_rad_s: 0.01885,
            accel_meas_std_m_s2: 1.918,
            gyro_meas_std_rad_s: 0.09747,
            accel_noise_adapt_s: 2.9,
            init_velocity_std_m_s: 0.2,
            init_accel_std_m_s2: 1.0,
            init_rate_std_rad_s: 0.2,
            init_bias_std_rad_s: 0.02726,
            init_angle_std_deg: 5.0,
            init_moving_angle_std_deg: 30.0,
            angle_integration: AngleIntegration::Latest,
            switch_threshold_deg: 60.0,
            gyro_range_dps: 1200.0,
            accel_range_g: 5.0,
            outlier_gate_sigma: 1.693,
            outlier_reject_sigma: 30.0,
            max_step_s: 0.02,
            max_gap_s: 5.0,
            rest_min_s: 0.5,
            rest_gyro_max_rad_s: 0.1,
            rest_gyro_dev_rad_s: 0.03,
            rest_accel_dev_m_s2: 0.4,
            rest_rate_std_rad_s: 0.01915,
            smooth_converge_s: 111.8,
            smooth_gyro_tau_s: 1.0,
            init_window_s: 1.0,
            still_gyro_max_rad_s: 0.3,
            still_accel_tol_m_s2: 0.5,
        }
    }
}

impl Params {
    /// Whether each sample is the mean over the sample period that ends at it (the
    /// `"latest"` rule's sensors) rather than the value at its time stamp: a property of the
    /// sensors, which the knee fusion's gyro integration follows too.
    pub fn samples_are_means(&self) -> bool {
        self.angle_integration == AngleIntegration::Latest
    }

    /// The gyro's full scale, rad/s: a component at or beyond it is saturated.
    pub fn gyro_range_rad_s(&self) -> f64 {
        self.gyro_range_dps.to_radians()
    }

    /// The accelerometer's full scale, m/s² (`accel_range_g` in standard gravity): a component
    /// at or beyond it is saturated.
    pub fn accel_range_m_s2(&self) -> f64 {
        self.accel_range_g * 9.80665
    }

    /// Parse from TOML text (missing keys take their defaults).
    pub fn from_toml_str(text: &str) -> Result<Params> {
        let p: Params = toml::from_str(text).map_err(|e| Error::ParseParams(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// Parse from JSON text (missing keys take their defaults).
    pub fn from_json_str(text: &str) -> Result<Params> {
        let p: Params = serde_json::from_str(text).map_err(|e| Error::ParseParams(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// The parameters as TOML text, with the defaults' documentation as comments.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Check every value is in its valid range.
    pub fn validate(&self) -> Result<()> {
        let positive: [(&'static str, f64); 21] = [
            ("gravity_m_s2", self.gravity_m_s2),
            ("accel_std_m_s2", self.accel_std_m_s2),
            ("rate_std_rad_s", self.rate_std_rad_s),
            ("bias_std_rad_s", self.bias_std_rad_s),
            ("accel_meas_std_m_s2", self.accel_meas_std_m_s2),
            ("gyro_meas_std_rad_s", self.gyro_meas_std_rad_s),
            ("init_velocity_std_m_s", self.init_velocity_std_m_s),
            ("init_accel_std_m_s2", self.init_accel_std_m_s2),
            ("init_rate_std_rad_s", self.init_rate_std_rad_s),
            ("init_bias_std_rad_s", self.init_bias_std_rad_s),
            ("init_angle_std_deg", self.init_angle_std_deg),
            ("init_moving_angle_std_deg", self.init_moving_angle_std_deg),
            ("gyro_range_dps", self.gyro_range_dps),
            ("accel_range_g", self.accel_range_g),
            ("outlier_gate_sigma", self.outlier_gate_sigma),
            ("max_step_s", self.max_step_s),
            ("max_gap_s", self.max_gap_s),
            ("rest_gyro_max_rad_s", self.rest_gyro_max_rad_s),
            ("rest_gyro_dev_rad_s", self.rest_gyro_dev_rad_s),
            ("rest_accel_dev_m_s2", self.rest_accel_dev_m_s2),
            ("rest_rate_std_rad_s", self.rest_rate_std_rad_s),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidParameter { name, expected: "a finite value > 0", found: v });
            }
        }
        let non_negative: [(&'static str, f64); 12] = [
            ("accel_corr_rate_1_s", self.accel_corr_rate_1_s),
            ("velocity_damping_1_s2", self.velocity_damping_1_s2),
            ("rate_corr_rate_1_s", self.rate_corr_rate_1_s),
            ("bias_corr_rate_1_s", self.bias_corr_rate_1_s),
            ("init_window_s", self.init_window_s),
            ("still_gyro_max_rad_s", self.still_gyro_max_rad_s),
            ("still_accel_tol_m_s2", self.still_accel_tol_m_s2),
            ("outlier_reject_sigma", self.outlier_reject_sigma),
            ("accel_noise_adapt_s", self.accel_noise_adapt_s),
            ("rest_min_s", self.rest_min_s),
            ("smooth_converge_s", self.smooth_converge_s),
            ("smooth_gyro_tau_s", self.smooth_gyro_tau_s),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidParameter { name, expected: "a finite value ≥ 0", found: v });
            }
        }
        // Physical ranges: a value outside them is a unit mistake, not a sensor.
        let physical: [(&'static str, f64, f64, f64, &'static str); 3] = [
            ("gravity_m_s2", self.gravity_m_s2, 9.0, 10.5, "Earth's gravity, 9.0–10.5 m/s²"),
            ("gyro_range_dps", self.gyro_range_dps, 30.0, 1e5, "a gyro range of 30–100000 °/s"),
            ("accel_range_g", self.accel_range_g, 1.0, 1000.0, "an accelerometer range of 1–1000 g"),
        ];
        for (name, v, lo, hi, expected) in physical {
            if !(lo..=hi).contains(&v) {
                return Err(Error::InvalidParameter { name, expected, found: v });
            }
        }
        if !(self.switch_threshold_deg > 45.0 && self.switch_threshold_deg < 85.0) {
            return Err(Error::InvalidParameter {
                name: "switch_threshold_deg",
                expected: "between 45 and 85 degrees",
                found: self.switch_threshold_deg,
            });
        }
        if self.outlier_reject_sigma < self.outlier_gate_sigma {
            return Err(Error::InvalidParameter {
                name: "outlier_reject_sigma",
                expected: "at least outlier_gate_sigma",
                found: self.outlier_reject_sigma,
            });
        }
        // The discrete velocity/acceleration model (eqs. 2–3) is a damped oscillator whose
        // forward-Euler step is stable only while γΔt² < 1 − e^(−β_a Δt): keep every step so.
        let h = self.max_step_s;
        if self.velocity_damping_1_s2 * h * h >= 1.0 - (-self.accel_corr_rate_1_s * h).exp() {
            return Err(Error::InvalidParameter {
                name: "max_step_s",
                expected: "short enough that velocity_damping_1_s2·max_step_s² < 1 − exp(−accel_corr_rate_1_s·max_step_s) (a stable acceleration model)",
                found: h,
            });
        }
        if self.max_gap_s < self.max_step_s {
            return Err(Error::InvalidParameter { name: "max_gap_s", expected: "at least max_step_s", found: self.max_gap_s });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip_through_toml_and_json() {
        let p = Params::default();
        p.validate().unwrap();
        assert_eq!(Params::from_toml_str(&p.to_toml_string()).unwrap(), p);
        assert_eq!(Params::from_json_str(&serde_json::to_string(&p).unwrap()).unwrap(), p);
    }

    #[test]
    fn partial_files_take_defaults_and_typos_are_errors() {
        let p = Params::from_toml_str("accel_std_m_s2 = 2.5\n").unwrap();
        assert_eq!(p.accel_std_m_s2, 2.5);
        assert_eq!(p.gyro_range_dps, 1200.0);
        let e = Params::from_toml_str("acel_std_m_s2 = 2.5\n").unwrap_err().to_string();
        assert!(e.contains("acel_std_m_s2"), "{e}");
        let e = Params::from_toml_str("gyro_meas_std_rad_s = -1\n").unwrap_err().to_string();
        assert!(e.contains("gyro_meas_std_rad_s") && e.contains("-1"), "{e}");
    }

    #[test]
    fn values_outside_their_physical_range_are_errors() {
        for (text, name) in [("gravity_m_s2 = 1e300", "gravity_m_s2"), ("gyro_range_dps = 1e-9", "gyro_range_dps"), ("accel_range_g = 0.01", "accel_range_g")] {
            let e = Params::from_toml_str(text).unwrap_err().to_string();
            assert!(e.contains(name), "{text}: {e}");
        }
        assert!(Params::from_toml_str("gyro_range_dps = 2000\naccel_range_g = 16").is_ok());
    }
}
