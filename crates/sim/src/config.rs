//! The simulation configuration: protocol, subject, path, sensors. Every field has a
//! documented default; `SimConfig::default()` is the paper's treadmill protocol.

use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};

/// Metres per second in one mile per hour.
pub const M_S_PER_MPH: f64 = 0.44704;
/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// One treadmill speed held for a while.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedSegment {
    /// Belt speed, mph (≥ 0). Walking below about 4.5 mph, running above; 0 is standing
    /// still (the subject stops over `onset_s`, stands, and starts again over `onset_s` after).
    pub speed_mph: f64,
    /// How long this speed is held, s (the transition into it is part of it).
    pub duration_s: f64,
}

/// The subject's anthropometry and gait scaling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Subject {
    /// Hip joint centre to knee joint centre, m. Default 0.45.
    pub thigh_length_m: f64,
    /// Pelvis centre to the hip joint centre (lateral), m. Default 0.09.
    pub hip_half_width_m: f64,
    /// Factor on the knee flexion curve. Default 1.
    pub knee_scale: f64,
    /// Factor on the hip flexion and adduction curves. Default 1.
    pub hip_scale: f64,
    /// Factor on the stride frequency. Default 1.
    pub cadence_scale: f64,
}

impl Default for Subject {
    fn default() -> Self {
        Subject {
            thigh_length_m: 0.45,
            hip_half_width_m: 0.09,
            knee_scale: 1.0,
            hip_scale: 1.0,
            cadence_scale: 1.0,
        }
    }
}

impl Subject {
    /// A random adult subject around the defaults, for studies over "subjects": thigh length
    /// N(0.45, 0.03) m, hip half-width N(0.09, 0.01) m, knee and hip scales N(1, 0.06), cadence
    /// scale N(1, 0.04), each clipped to ±2.5σ. Deterministic in `seed`.
    pub fn sample(seed: u64) -> Subject {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(SUBJECT_STREAM);
        let mut draw = |mean: f64, std: f64| {
            mean + std
                * rng
                    .sample::<f64, _>(rand_distr::StandardNormal)
                    .clamp(-2.5, 2.5)
        };
        Subject {
            thigh_length_m: draw(0.45, 0.03),
            hip_half_width_m: draw(0.09, 0.01),
            knee_scale: draw(1.0, 0.06),
            hip_scale: draw(1.0, 0.06),
            cadence_scale: draw(1.0, 0.04),
        }
    }
}

/// RNG stream of [`Subject::sample`] (apart from the simulator's own streams).
const SUBJECT_STREAM: u64 = 101;

/// Where the subject goes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Path {
    /// On a treadmill: the pelvis stays in place on average, heading fixed (the paper).
    #[default]
    Treadmill,
    /// Over ground in a straight line at the belt speed.
    Straight,
    /// Over ground on a circle (heading rotates about the vertical at speed / radius).
    Circle {
        /// Radius, m (> 0).
        radius_m: f64,
        /// Turn to the left (counter-clockwise seen from above) if true.
        left: bool,
    },
    /// Over ground with a turn every `interval_s` seconds (a corridor or a square).
    Turns {
        /// Heading change of each turn, degrees (positive: to the left).
        turn_deg: f64,
        /// Time from one turn's start to the next, s.
        interval_s: f64,
        /// Duration of each turn, s (≤ interval_s).
        turn_s: f64,
    },
}

/// How a sensor is fixed to its segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Mounting {
    /// Sensor x along the segment, pointing up when standing; sensor z pointing laterally
    /// (to the subject's right, as on the outside of a right leg); then turned about the
    /// segment axis by a random twist uniform in `±twist_max_deg` and tilted by a random angle
    /// uniform in `[0, tilt_max_deg]` about a random horizontal axis.
    AlongSegment {
        /// Largest twist about the segment axis, degrees.
        twist_max_deg: f64,
        /// Largest tilt of the sensor x axis away from the segment axis, degrees.
        tilt_max_deg: f64,
    },
    /// A uniformly random rotation.
    Random,
    /// A given rotation: row-major matrix mapping sensor coordinates to segment coordinates.
    Fixed {
        /// Sensor → segment rotation, row-major.
        sensor_to_segment: [[f64; 3]; 3],
    },
}

impl Default for Mounting {
    fn default() -> Self {
        Mounting::AlongSegment {
            twist_max_deg: 5.0,
            tilt_max_deg: 0.0,
        }
    }
}

/// Sensor errors of one unit. Noise values are per output sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorErrors {
    /// Gyro white noise, rad/s per sample (1σ). Default 0.006 (≈ 0.34 °/s).
    pub gyro_noise_std_rad_s: f64,
    /// Accelerometer white noise, m/s² per sample (1σ). Default 0.03 (≈ 3 mg).
    pub accel_noise_std_m_s2: f64,
    /// Constant gyro bias per axis, drawn once per unit (1σ), rad/s. Default 0.01 (≈ 0.57 °/s).
    pub gyro_bias_std_rad_s: f64,
    /// Constant accelerometer bias per axis, drawn once per unit (1σ), m/s². Default 0.05.
    pub accel_bias_std_m_s2: f64,
    /// Gyro bias random walk, rad/s per √s. Default 2e-4.
    pub gyro_bias_walk_rad_s_per_sqrt_s: f64,
    /// Accelerometer bias random walk, m/s² per √s. Default 5e-4.
    pub accel_bias_walk_m_s2_per_sqrt_s: f64,
    /// Scale-factor error per axis (1σ, fraction), both sensors. Default 0.005.
    pub scale_std: f64,
    /// Axis misalignment per off-diagonal entry (1σ), rad, both sensors. Default 0.003.
    pub misalignment_std_rad: f64,
    /// Clip at the ranges below and flag saturated samples. Default true.
    pub saturate: bool,
    /// Gyro range per axis, rad/s. Default 1200 °/s (the paper's IMU).
    pub gyro_range_rad_s: f64,
    /// Accelerometer range per axis, m/s². Default 5 g (the paper's IMU).
    pub accel_range_m_s2: f64,
    /// Add heel-strike vibration bursts ([`Bursts`]). Default true.
    pub bursts: bool,
    /// Cut-off of the sensor's anti-aliasing low-pass filter (2nd-order Butterworth), Hz;
    /// 0 = no filter, the outputs are instantaneous values (the default).
    pub anti_alias_hz: f64,
    /// Internal step rate of the anti-aliasing filter, Hz (≥ 1000 and ≥ 20 × the cut-off).
    /// Default 1000.
    pub internal_rate_hz: f64,
    /// Each output sample is the mean of the (anti-aliased) signal over the sample period that
    /// ends at its time stamp, as a sensor that averages or decimates an internal high-rate
    /// signal delivers it, instead of its value at the time stamp. Both sensors, bursts
    /// included; integrated on steps of at most `1 / internal_rate_hz`. Default true: real
    /// MEMS IMUs low-pass and decimate an internal high-rate signal, so their samples lag the
    /// instantaneous value by about half a sample; false gives instantaneous samples.
    pub interval_average: bool,
}

impl Default for SensorErrors {
    fn default() -> Self {
        SensorErrors {
            gyro_noise_std_rad_s: 0.006,
            accel_noise_std_m_s2: 0.03,
            gyro_bias_std_rad_s: 0.01,
            accel_bias_std_m_s2: 0.05,
            gyro_bias_walk_rad_s_per_sqrt_s: 2e-4,
            accel_bias_walk_m_s2_per_sqrt_s: 5e-4,
            scale_std: 0.005,
            misalignment_std_rad: 0.003,
            saturate: true,
            gyro_range_rad_s: 1200.0_f64.to_radians(),
            accel_range_m_s2: 5.0 * STANDARD_GRAVITY_M_S2,
            bursts: true,
            anti_alias_hz: 0.0,
            internal_rate_hz: 1000.0,
            interval_average: true,
        }
    }
}

impl SensorErrors {
    /// A perfect sensor: no noise, bias, scale, misalignment, saturation or bursts, and each
    /// sample the exact value at its time stamp (no averaging over the sample period; the
    /// inclination filter's `angle_integration = "midpoint"` is the rule for such samples).
    pub fn ideal() -> Self {
        SensorErrors {
            gyro_noise_std_rad_s: 0.0,
            accel_noise_std_m_s2: 0.0,
            gyro_bias_std_rad_s: 0.0,
            accel_bias_std_m_s2: 0.0,
            gyro_bias_walk_rad_s_per_sqrt_s: 0.0,
            accel_bias_walk_m_s2_per_sqrt_s: 0.0,
            scale_std: 0.0,
            misalignment_std_rad: 0.0,
            saturate: false,
            bursts: false,
            interval_average: false,
            ..SensorErrors::default()
        }
    }
}

/// The most samples per unit a simulation may have (a week at 100 Hz is 60 M; this is 55 h).
pub const MAX_SAMPLES: usize = 20_000_000;

/// One IMU: where it sits, how it errs, how its clock runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UnitConfig {
    /// Stream label.
    pub label: String,
    /// Mounting rotation.
    pub mounting: Mounting,
    /// Sensor position relative to the knee joint centre, in the segment frame
    /// (x forward, y to the subject's left, z up along the segment when standing), m.
    pub lever_arm_m: [f64; 3],
    /// Sensor errors.
    pub errors: SensorErrors,
    /// Relative error of the unit's sample rate: it samples at `rate_hz · (1 + rate_error)`.
    /// |rate_error| ≤ 0.05. Default 0.
    pub rate_error: f64,
    /// True time of the unit's first sample, s (≥ 0). Default 0.
    pub start_offset_s: f64,
    /// The unit turning on its segment part-way through (a strap that slips). Default none.
    pub slip: Option<Slip>,
}

/// A unit turning on its segment (a strap that slips, a unit knocked): from `at_s` over
/// `duration_s` (a C² blend, which the gyro sees) its frame turns by `angle_deg` about
/// `axis`, given in the segment's frame (x forward, y to the subject's left — the knee's
/// axis —, z up along the segment when standing), and stays so. The truth's calibration is
/// the one before it; its `up` vectors are in the turned frame after it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Slip {
    /// When the turn starts, s of the simulation's time. Default 0.
    pub at_s: f64,
    /// How long it takes, s (> 0). Default 0.5.
    pub duration_s: f64,
    /// The turn, degrees (|angle| ≤ 180). Default 10.
    pub angle_deg: f64,
    /// Its axis in the segment's frame (any length > 0). Default z, along the segment.
    pub axis: [f64; 3],
}

impl Default for Slip {
    fn default() -> Self {
        Slip { at_s: 0.0, duration_s: 0.5, angle_deg: 10.0, axis: [0.0, 0.0, 1.0] }
    }
}

impl UnitConfig {
    /// The thigh unit: label `THIGH`, on the lateral thigh 0.20 m above the knee centre.
    pub fn thigh() -> Self {
        UnitConfig {
            label: "THIGH".into(),
            mounting: Mounting::default(),
            lever_arm_m: [0.02, -0.08, 0.20],
            errors: SensorErrors::default(),
            rate_error: 0.0,
            start_offset_s: 0.0,
            slip: None,
        }
    }

    /// The shank unit: label `SHANK`, on the lateral shank 0.15 m below the knee centre.
    pub fn shank() -> Self {
        UnitConfig {
            label: "SHANK".into(),
            mounting: Mounting::default(),
            lever_arm_m: [0.02, -0.06, -0.15],
            errors: SensorErrors::default(),
            rate_error: 0.0,
            start_offset_s: 0.0,
            slip: None,
        }
    }
}

impl Default for UnitConfig {
    fn default() -> Self {
        UnitConfig::thigh()
    }
}

/// Heel-strike vibration bursts: at each heel strike of the instrumented leg, a damped
/// oscillation `A·e^(−τ/decay)·(cos ωτ − sin ωτ/(ω·decay))`, ω = 2π·f (τ = time since the
/// strike), is added to the accelerometer, mostly along the segment axis, and a smaller one
/// to the gyro. Its integral over the burst is zero: the sensor rings about its rest
/// position on the segment, with no net rotation or velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Bursts {
    /// Shank burst amplitude when walking at 3 mph, m/s². Default 10. The amplitude grows in
    /// proportion to speed and by `running_gain` when running.
    pub shank_accel_m_s2: f64,
    /// Thigh amplitude as a fraction of the shank's. Default 0.35.
    pub thigh_ratio: f64,
    /// Amplitude factor when running (blended with the walk–run transition). Default 2.
    pub running_gain: f64,
    /// Shank vibration frequency, Hz. Default 28.
    pub shank_frequency_hz: f64,
    /// Thigh vibration frequency, Hz (softer tissue). Default 18.
    pub thigh_frequency_hz: f64,
    /// Decay time constant, s. Default 0.025.
    pub decay_s: f64,
    /// Gyro burst amplitude per m/s² of accelerometer burst, rad/s per m/s². Default 0.03.
    pub gyro_rad_s_per_m_s2: f64,
    /// Random spread of each burst's amplitude (uniform ±, fraction). Default 0.3.
    pub amplitude_spread: f64,
}

impl Default for Bursts {
    fn default() -> Self {
        Bursts {
            shank_accel_m_s2: 10.0,
            thigh_ratio: 0.35,
            running_gain: 2.0,
            shank_frequency_hz: 28.0,
            thigh_frequency_hz: 18.0,
            decay_s: 0.025,
            gyro_rad_s_per_m_s2: 0.03,
            amplitude_spread: 0.3,
        }
    }
}

/// The whole simulation. `Default` is the paper's protocol (Cooper et al. 2009, §3): standing
/// 10 s, then 1, 2, 3, 4, 5 mph for 60 s each on a treadmill, sampled at 100 Hz, seed 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Seed of every random choice (mountings, sensor errors, noise, bursts).
    pub seed: u64,
    /// Nominal output rate, Hz; also the rate of the truth.
    pub rate_hz: f64,
    /// Still standing period at the start (the calibration window), s.
    pub standing_s: f64,
    /// The speed schedule after standing.
    pub segments: Vec<SpeedSegment>,
    /// Duration of the gait onset after standing, and of the stop before a standing segment
    /// (amplitude 0 → 1 and 1 → 0, C²), s. Default 2.
    pub onset_s: f64,
    /// Duration of each speed change (C² blend), s. Default 3.
    pub transition_s: f64,
    /// Treadmill or over-ground path.
    pub path: Path,
    /// Subject.
    pub subject: Subject,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
    /// Thigh unit.
    pub thigh: UnitConfig,
    /// Shank unit.
    pub shank: UnitConfig,
    /// Heel-strike vibration model.
    pub bursts: Bursts,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig::paper_protocol(1)
    }
}

impl SimConfig {
    /// The paper's protocol: standing 10 s, then 1, 2, 3, 4, 5 mph × 60 s, 100 Hz.
    pub fn paper_protocol(seed: u64) -> Self {
        SimConfig {
            seed,
            rate_hz: 100.0,
            standing_s: 10.0,
            segments: [1.0, 2.0, 3.0, 4.0, 5.0]
                .iter()
                .map(|&speed_mph| SpeedSegment {
                    speed_mph,
                    duration_s: 60.0,
                })
                .collect(),
            onset_s: 2.0,
            transition_s: 3.0,
            path: Path::Treadmill,
            subject: Subject::default(),
            gravity_m_s2: STANDARD_GRAVITY_M_S2,
            thigh: UnitConfig::thigh(),
            shank: UnitConfig::shank(),
            bursts: Bursts::default(),
        }
    }

    /// Standing 10 s, then one speed for `duration_s` (walking or running by speed).
    pub fn walking(speed_mph: f64, duration_s: f64, seed: u64) -> Self {
        SimConfig {
            segments: vec![SpeedSegment {
                speed_mph,
                duration_s,
            }],
            ..SimConfig::paper_protocol(seed)
        }
    }

    /// The same config with perfect sensors on both units (no noise, bias, saturation, bursts).
    pub fn with_ideal_sensors(mut self) -> Self {
        self.thigh.errors = SensorErrors::ideal();
        self.shank.errors = SensorErrors::ideal();
        self
    }

    /// The same config with fully random mountings on both units.
    pub fn with_random_mountings(mut self) -> Self {
        self.thigh.mounting = Mounting::Random;
        self.shank.mounting = Mounting::Random;
        self
    }

    /// Total duration: standing plus every segment, s.
    pub fn duration_s(&self) -> f64 {
        self.standing_s + self.segments.iter().map(|s| s.duration_s).sum::<f64>()
    }

    /// Check every value; the error names the field, what it must be and what it is.
    pub fn validate(&self) -> Result<()> {
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(field, "a finite value > 0", v))
            }
        };
        let nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(field, "a finite value ≥ 0", v))
            }
        };
        pos("rate_hz", self.rate_hz)?;
        nonneg("standing_s", self.standing_s)?;
        nonneg("onset_s", self.onset_s)?;
        nonneg("transition_s", self.transition_s)?;
        pos("gravity_m_s2", self.gravity_m_s2)?;
        if self.segments.is_empty() && self.standing_s <= 0.0 {
            return Err(invalid(
                "segments",
                "at least one segment or a standing period",
                "none",
            ));
        }
        let mut moving = false;
        for (i, s) in self.segments.iter().enumerate() {
            // 0 mph: standing still (the subject stops, stands, and walks on after).
            nonneg(&format!("segments[{i}].speed_mph"), s.speed_mph)?;
            if s.speed_mph > 15.0 {
                return Err(invalid(
                    format!("segments[{i}].speed_mph"),
                    "at most 15 mph",
                    s.speed_mph,
                ));
            }
            pos(&format!("segments[{i}].duration_s"), s.duration_s)?;
            let standing = s.speed_mph == 0.0;
            // The lead-in of the segment (gait::Schedule): an onset after standing, a stop
            // before standing, a blend between speeds.
            let (what, lead) = match (moving, standing) {
                (false, false) | (true, true) => ("onset_s", self.onset_s),
                (true, false) => ("transition_s", self.transition_s),
                (false, true) => ("", 0.0),
            };
            if lead > s.duration_s {
                return Err(invalid(
                    format!("segments[{i}].duration_s"),
                    format!("at least {what} = {lead} s"),
                    s.duration_s,
                ));
            }
            moving = !standing;
        }
        let sub = &self.subject;
        pos("subject.thigh_length_m", sub.thigh_length_m)?;
        nonneg("subject.hip_half_width_m", sub.hip_half_width_m)?;
        nonneg("subject.knee_scale", sub.knee_scale)?;
        nonneg("subject.hip_scale", sub.hip_scale)?;
        pos("subject.cadence_scale", sub.cadence_scale)?;
        match self.path {
            Path::Treadmill | Path::Straight => {}
            Path::Circle { radius_m, .. } => pos("path.radius_m", radius_m)?,
            Path::Turns {
                turn_deg,
                interval_s,
                turn_s,
            } => {
                if !turn_deg.is_finite() {
                    return Err(invalid("path.turn_deg", "a finite angle", turn_deg));
                }
                pos("path.interval_s", interval_s)?;
                pos("path.turn_s", turn_s)?;
                if turn_s > interval_s {
                    return Err(invalid(
                        "path.turn_s",
                        format!("at most interval_s = {interval_s}"),
                        turn_s,
                    ));
                }
            }
        }
        let b = &self.bursts;
        for (name, v) in [
            ("bursts.shank_accel_m_s2", b.shank_accel_m_s2),
            ("bursts.thigh_ratio", b.thigh_ratio),
            ("bursts.running_gain", b.running_gain),
            ("bursts.gyro_rad_s_per_m_s2", b.gyro_rad_s_per_m_s2),
        ] {
            nonneg(name, v)?;
        }
        pos("bursts.shank_frequency_hz", b.shank_frequency_hz)?;
        pos("bursts.thigh_frequency_hz", b.thigh_frequency_hz)?;
        pos("bursts.decay_s", b.decay_s)?;
        if !(0.0..1.0).contains(&b.amplitude_spread) {
            return Err(invalid(
                "bursts.amplitude_spread",
                "a fraction in [0, 1)",
                b.amplitude_spread,
            ));
        }
        let duration_s = self.duration_s();
        // A recording with its truth takes about 500 bytes per sample: refuse what would not
        // fit in memory before allocating it.
        let samples = duration_s * self.rate_hz;
        if samples.is_nan() || samples > MAX_SAMPLES as f64 {
            return Err(invalid(
                "rate_hz × duration",
                format!("at most {MAX_SAMPLES} samples per unit (about 500 bytes each with the truth)"),
                format!("{} Hz × {duration_s} s = {samples:.0} samples", self.rate_hz),
            ));
        }
        for (name, u) in [("thigh", &self.thigh), ("shank", &self.shank)] {
            if u.rate_error.is_nan() || u.rate_error.abs() > 0.05 {
                return Err(invalid(
                    format!("{name}.rate_error"),
                    "a fraction within ±0.05",
                    u.rate_error,
                ));
            }
            if !(u.start_offset_s >= 0.0 && u.start_offset_s < duration_s) {
                return Err(invalid(
                    format!("{name}.start_offset_s"),
                    format!("in [0, {duration_s}) s"),
                    u.start_offset_s,
                ));
            }
            if let Some(k) = u.lever_arm_m.iter().position(|v| !v.is_finite()) {
                return Err(invalid(
                    format!("{name}.lever_arm_m[{k}]"),
                    "a finite length",
                    u.lever_arm_m[k],
                ));
            }
            if let Some(sl) = &u.slip {
                nonneg(&format!("{name}.slip.at_s"), sl.at_s)?;
                pos(&format!("{name}.slip.duration_s"), sl.duration_s)?;
                if !(sl.angle_deg.is_finite() && sl.angle_deg.abs() <= 180.0) {
                    return Err(invalid(format!("{name}.slip.angle_deg"), "an angle in [-180, 180]", sl.angle_deg));
                }
                let n = sl.axis.iter().map(|x| x * x).sum::<f64>().sqrt();
                if !(n.is_finite() && n > 1e-9) {
                    return Err(invalid(format!("{name}.slip.axis"), "a finite vector of non-zero length", format!("{:?}", sl.axis)));
                }
            }
            match u.mounting {
                Mounting::AlongSegment {
                    twist_max_deg,
                    tilt_max_deg,
                } => {
                    nonneg(&format!("{name}.mounting.twist_max_deg"), twist_max_deg)?;
                    nonneg(&format!("{name}.mounting.tilt_max_deg"), tilt_max_deg)?;
                }
                Mounting::Random => {}
                Mounting::Fixed { sensor_to_segment } => {
                    let m = nalgebra::Matrix3::from_fn(|i, j| sensor_to_segment[i][j]);
                    let err = (m.transpose() * m - nalgebra::Matrix3::identity()).norm();
                    if !(err < 1e-6 && m.determinant() > 0.0) {
                        return Err(invalid(
                            format!("{name}.mounting.sensor_to_segment"),
                            "a rotation matrix (orthonormal, det +1)",
                            format!("{sensor_to_segment:?}"),
                        ));
                    }
                }
            }
            let e = &u.errors;
            for (field, v) in [
                ("gyro_noise_std_rad_s", e.gyro_noise_std_rad_s),
                ("accel_noise_std_m_s2", e.accel_noise_std_m_s2),
                ("gyro_bias_std_rad_s", e.gyro_bias_std_rad_s),
                ("accel_bias_std_m_s2", e.accel_bias_std_m_s2),
                (
                    "gyro_bias_walk_rad_s_per_sqrt_s",
                    e.gyro_bias_walk_rad_s_per_sqrt_s,
                ),
                (
                    "accel_bias_walk_m_s2_per_sqrt_s",
                    e.accel_bias_walk_m_s2_per_sqrt_s,
                ),
                ("scale_std", e.scale_std),
                ("misalignment_std_rad", e.misalignment_std_rad),
            ] {
                nonneg(&format!("{name}.errors.{field}"), v)?;
            }
            nonneg(&format!("{name}.errors.anti_alias_hz"), e.anti_alias_hz)?;
            if e.interval_average && !(e.internal_rate_hz.is_finite() && e.internal_rate_hz >= 1000.0) {
                return Err(invalid(
                    format!("{name}.errors.internal_rate_hz"),
                    "at least 1000 Hz (interval_average)".to_string(),
                    e.internal_rate_hz,
                ));
            }
            if e.anti_alias_hz > 0.0 {
                let min_hz = (20.0 * e.anti_alias_hz).max(1000.0);
                if !(e.internal_rate_hz.is_finite() && e.internal_rate_hz >= min_hz) {
                    return Err(invalid(
                        format!("{name}.errors.internal_rate_hz"),
                        format!("at least {min_hz} Hz (1 kHz and 20 × anti_alias_hz)"),
                        e.internal_rate_hz,
                    ));
                }
            }
            pos(
                &format!("{name}.errors.gyro_range_rad_s"),
                e.gyro_range_rad_s,
            )?;
            pos(
                &format!("{name}.errors.accel_range_m_s2"),
                e.accel_range_m_s2,
            )?;
        }
        Ok(())
    }
}
