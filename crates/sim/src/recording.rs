//! The simulator's output: both IMU streams, the truth, the true calibration, and the files
//! of DESIGN §4.

use std::io::Write;
use std::path::Path as FsPath;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use kneel_sdlog::{ImuStream, SampleFlags};

use crate::config::SimConfig;
use crate::error::{Error, Result};
use crate::model::{LegModel, LegState, TrueCalibration, rng_for, streams};
use crate::sensor::{AntiAlias, SHANK, Sensed, THIGH, UnitErrors, burst_at, heel_strikes, mounts};

/// Ground truth on the nominal grid `t_k = k / rate_hz`, k = 0, 1, … while `t_k` is before the
/// end of the schedule. All vectors have the same length.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Sample times, s.
    pub t_s: Vec<f64>,
    /// Knee flexion, degrees: the angle of the shank's rotation relative to the thigh about
    /// the hinge axis, 0 standing, flexion positive.
    pub knee_deg: Vec<f64>,
    /// Nominal (belt setting) speed of the schedule segment, mph (0 while standing).
    pub speed_mph: Vec<f64>,
    /// Instantaneous speed, including the C² transitions and the gait onset, mph.
    pub belt_speed_mph: Vec<f64>,
    /// Schedule segment: 0 standing, k ≥ 1 the k-th entry of `SimConfig::segments`.
    pub segment: Vec<u32>,
    /// Thigh IMU `up` (inertial z in the sensor frame).
    pub up_thigh: Vec<[f64; 3]>,
    /// Shank IMU `up`.
    pub up_shank: Vec<[f64; 3]>,
    /// Thigh IMU noise-free angular rate, sensor frame, rad/s.
    pub gyro_thigh_rad_s: Vec<[f64; 3]>,
    /// Shank IMU noise-free angular rate, sensor frame, rad/s.
    pub gyro_shank_rad_s: Vec<[f64; 3]>,
    /// Thigh IMU noise-free specific force, sensor frame, m/s².
    pub accel_thigh_m_s2: Vec<[f64; 3]>,
    /// Shank IMU noise-free specific force, sensor frame, m/s².
    pub accel_shank_m_s2: Vec<[f64; 3]>,
    /// Thigh IMU orientation, row-major rotation sensor → inertial.
    pub rot_thigh: Vec<[[f64; 3]; 3]>,
    /// Shank IMU orientation, row-major rotation sensor → inertial.
    pub rot_shank: Vec<[[f64; 3]; 3]>,
}

impl Truth {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    fn push(&mut self, t_s: f64, s: &LegState, segment: u32, speed_mph: f64) {
        let v = |x: Vector3<f64>| [x.x, x.y, x.z];
        let m = |r: &nalgebra::Matrix3<f64>| [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)]));
        self.t_s.push(t_s);
        self.knee_deg.push(s.knee_rad.to_degrees());
        self.speed_mph.push(speed_mph);
        self.belt_speed_mph.push(s.speed_mph);
        self.segment.push(segment);
        self.up_thigh.push(v(s.thigh.up()));
        self.up_shank.push(v(s.shank.up()));
        self.gyro_thigh_rad_s.push(v(s.thigh.gyro_rad_s));
        self.gyro_shank_rad_s.push(v(s.shank.gyro_rad_s));
        self.accel_thigh_m_s2.push(v(s.thigh.accel_m_s2));
        self.accel_shank_m_s2.push(v(s.shank.accel_m_s2));
        self.rot_thigh.push(m(&s.thigh.rot_sensor_to_inertial));
        self.rot_shank.push(m(&s.shank.rot_sensor_to_inertial));
    }
}

/// One simulated recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Thigh IMU stream, label from the config (default `THIGH`); `t_s` are true times.
    pub thigh: ImuStream,
    /// Shank IMU stream (default label `SHANK`).
    pub shank: ImuStream,
    /// Ground truth.
    pub truth: Truth,
    /// True calibration.
    pub calibration: TrueCalibration,
    /// The still standing window `(start_s, end_s)` (the calibration window).
    pub standing_window_s: (f64, f64),
    /// True times of the instrumented leg's heel strikes (where the stride phase reaches
    /// 1, 2, 3, …; phase 0 is the gait onset), s.
    pub heel_strikes_s: Vec<f64>,
    /// The config that made this recording.
    pub config: SimConfig,
}

/// Simulate a configuration: exact kinematics at every sample instant of each unit, then the
/// sensor errors. Deterministic in `cfg.seed`.
pub fn simulate(cfg: &SimConfig) -> Result<Recording> {
    let model = LegModel::new(cfg)?;
    let end_s = cfg.duration_s();
    let n = truth_len(end_s, cfg.rate_hz);
    let mut truth = Truth::default();
    let mut states = Vec::with_capacity(n);
    for k in 0..n {
        let t_s = k as f64 / cfg.rate_hz;
        let s = model.state(t_s);
        let (segment, speed) = model.schedule().segment_at(t_s);
        truth.push(t_s, &s, segment, speed);
        states.push(s);
    }
    let strikes = heel_strikes(model.schedule(), end_s, &cfg.bursts, cfg.seed);
    let mounts = mounts(&model);
    // One unit's stream: its own error draws and noise, the model evaluated at its own sample
    // instants. The two units share nothing that changes, so they run on two threads; each
    // stream is the same, bit for bit, as when they ran one after the other.
    let unit_stream = |seg: usize, unit: &crate::config::UnitConfig, param_stream: u64, noise_stream: u64| {
        let mut errors = UnitErrors::draw(
            &unit.errors,
            &mut rng_for(cfg.seed, param_stream),
            rng_for(cfg.seed, noise_stream),
        );
        let rate_hz = cfg.rate_hz * (1.0 + unit.rate_error);
        let on_truth_grid = unit.rate_error == 0.0 && unit.start_offset_s == 0.0;
        let sensing = errors.sensing();
        let sensed_at = |t_s: f64, known: Option<&LegState>| {
            let owned;
            let s = match known {
                Some(s) => s,
                None => {
                    owned = model.state(t_s);
                    &owned
                }
            };
            let sensor = if seg == THIGH { &s.thigh } else { &s.shank };
            let burst = if unit.errors.bursts {
                burst_at(&strikes, &cfg.bursts, seg, &mounts[seg], t_s)
            } else {
                (Vector3::zeros(), Vector3::zeros())
            };
            sensing.sense(&sensor.gyro_rad_s, &sensor.accel_m_s2, &burst)
        };
        let mut filter: Option<AntiAlias> = None;
        let mut out = ImuStream::new(unit.label.clone());
        let mut prev_t: Option<f64> = None;
        // What the transducers saw at the previous sample instant: the start of this period.
        let mut carry: Option<Sensed> = None;
        let mut k = 0usize;
        loop {
            let t_s = unit.start_offset_s + k as f64 / rate_hz;
            if t_s >= end_s {
                break;
            }
            let averaging = unit.errors.interval_average;
            let sensed = if unit.errors.anti_alias_hz > 0.0 {
                if let (Some(f), Some(p)) = (filter.as_mut(), prev_t) {
                    // Run the filter over the internal steps since the last sample.
                    let steps = ((t_s - p) * unit.errors.internal_rate_hz).ceil().max(1.0) as usize;
                    let h_s = (t_s - p) / steps as f64;
                    let mut u0 = carry.take().unwrap_or_else(|| sensed_at(p, None));
                    // Trapezoid mean of the filter output over the period (interval_average).
                    let mut mean = Sensed::scaled(&f.output(), 0.5 / steps as f64);
                    for j in 0..steps {
                        let ta = p + j as f64 * h_s;
                        let um = sensed_at(ta + 0.5 * h_s, None);
                        let u1 = sensed_at(if j + 1 == steps { t_s } else { ta + h_s }, None);
                        f.step(h_s, &u0, &um, &u1);
                        let w = if j + 1 == steps { 0.5 } else { 1.0 } / steps as f64;
                        mean.add_scaled(&f.output(), w);
                        u0 = u1;
                    }
                    carry = Some(u0);
                    if averaging { mean } else { f.output() }
                } else {
                    let u = sensed_at(t_s, None);
                    filter = Some(AntiAlias::at_rest(unit.errors.anti_alias_hz, &u));
                    carry = Some(u);
                    u
                }
            } else if let (true, Some(p)) = (averaging, prev_t) {
                // Simpson's rule on the internal steps since the last sample.
                let steps = ((t_s - p) * unit.errors.internal_rate_hz).ceil().max(1.0) as usize;
                let h_s = (t_s - p) / steps as f64;
                let mut u0 = carry.take().unwrap_or_else(|| sensed_at(p, None));
                let mut mean = Sensed::scaled(&u0, 0.0);
                for j in 0..steps {
                    let ta = p + j as f64 * h_s;
                    let um = sensed_at(ta + 0.5 * h_s, None);
                    let u1 = if j + 1 == steps {
                        sensed_at(t_s, if on_truth_grid { states.get(k) } else { None })
                    } else {
                        sensed_at(ta + h_s, None)
                    };
                    let w = 1.0 / (6.0 * steps as f64);
                    mean.add_scaled(&u0, w);
                    mean.add_scaled(&um, 4.0 * w);
                    mean.add_scaled(&u1, w);
                    u0 = u1;
                }
                carry = Some(u0);
                mean
            } else {
                let u = sensed_at(t_s, if on_truth_grid { states.get(k) } else { None });
                carry = Some(u);
                u
            };
            let dt_s = prev_t.map_or(0.0, |p| t_s - p);
            let (g, a, flags) = errors.measure(dt_s, &sensed);
            out.push(t_s, g, a, flags);
            prev_t = Some(t_s);
            k += 1;
        }
        out
    };
    let (thigh, shank) = std::thread::scope(|scope| {
        let thigh = scope.spawn(|| unit_stream(THIGH, &cfg.thigh, streams::ERRORS_THIGH, streams::NOISE_THIGH));
        let shank = unit_stream(SHANK, &cfg.shank, streams::ERRORS_SHANK, streams::NOISE_SHANK);
        // A panic on the thigh's thread is a bug: carry it on here.
        let thigh = thigh.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
        (thigh, shank)
    });
    Ok(Recording {
        thigh,
        shank,
        truth,
        calibration: model.calibration(),
        standing_window_s: (0.0, cfg.standing_s),
        heel_strikes_s: strikes.iter().map(|s| s.t_s).collect(),
        config: cfg.clone(),
    })
}

/// Samples `k / rate` strictly before `end_s`.
fn truth_len(end_s: f64, rate_hz: f64) -> usize {
    let mut n = (end_s * rate_hz).ceil().max(0.0) as usize;
    while n > 0 && (n - 1) as f64 / rate_hz >= end_s {
        n -= 1;
    }
    n
}

/// Write the truth CSV of DESIGN §4:
/// `t,knee_deg,speed_mph,up1_x,up1_y,up1_z,up2_x,up2_y,up2_z` (1 = thigh, 2 = shank).
pub fn write_truth_csv<W: Write>(truth: &Truth, writer: W) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(writer);
    writeln!(
        w,
        "t,knee_deg,speed_mph,up1_x,up1_y,up1_z,up2_x,up2_y,up2_z"
    )?;
    for i in 0..truth.len() {
        let (u1, u2) = (truth.up_thigh[i], truth.up_shank[i]);
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{}",
            truth.t_s[i],
            truth.knee_deg[i],
            truth.speed_mph[i],
            u1[0],
            u1[1],
            u1[2],
            u2[0],
            u2[1],
            u2[2]
        )?;
    }
    w.flush()
}

/// Write the heel strikes CSV: a column `t`, one row per true heel strike of the instrumented
/// leg, s (the contacts that `kneel gait --contacts` takes).
pub fn write_heel_strikes_csv<W: Write>(times_s: &[f64], writer: W) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(writer);
    writeln!(w, "t")?;
    for t in times_s {
        writeln!(w, "{t}")?;
    }
    w.flush()
}

/// Write the calibration JSON of DESIGN §3 (`hinge_thigh`, `hinge_shank`, `m12_0` row-major,
/// `knee0_deg`).
pub fn write_calibration_json<W: Write>(cal: &TrueCalibration, writer: W) -> Result<()> {
    serde_json::to_writer_pretty(writer, cal).map_err(|source| Error::Json {
        what: "calibration".into(),
        source,
    })
}

/// Write a recording into `dir` (created if needed): `thigh.csv`, `shank.csv` (IMU CSV),
/// `truth.csv`, `heel_strikes.csv`, `calibration.json`, and `config.json` (the config that
/// made it).
pub fn write_recording(rec: &Recording, dir: &FsPath) -> Result<()> {
    let io = |path: &FsPath| {
        let path = path.to_path_buf();
        move |source| Error::Io {
            path: path.clone(),
            source,
        }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let create = |name: &str| {
        let path = dir.join(name);
        std::fs::File::create(&path)
            .map_err(io(&path))
            .map(|f| (f, path))
    };
    for (name, stream) in [("thigh.csv", &rec.thigh), ("shank.csv", &rec.shank)] {
        let (f, path) = create(name)?;
        stream.write_csv_to(f).map_err(io(&path))?;
    }
    let (f, path) = create("truth.csv")?;
    write_truth_csv(&rec.truth, f).map_err(io(&path))?;
    let (f, path) = create("heel_strikes.csv")?;
    write_heel_strikes_csv(&rec.heel_strikes_s, f).map_err(io(&path))?;
    let (f, _) = create("calibration.json")?;
    write_calibration_json(&rec.calibration, f)?;
    let (f, _) = create("config.json")?;
    serde_json::to_writer_pretty(f, &rec.config).map_err(|source| Error::Json {
        what: "config".into(),
        source,
    })?;
    Ok(())
}

impl Recording {
    /// Write this recording into `dir`; see [`write_recording`].
    pub fn write_dir(&self, dir: &FsPath) -> Result<()> {
        write_recording(self, dir)
    }

    /// Flags of both streams that mark saturation, counted: (thigh, shank).
    pub fn saturated_samples(&self) -> (usize, usize) {
        let sat = SampleFlags::GYRO_SATURATED | SampleFlags::ACCEL_SATURATED;
        let count = |s: &ImuStream| s.flags.iter().filter(|f| f.0 & sat != 0).count();
        (count(&self.thigh), count(&self.shank))
    }
}
