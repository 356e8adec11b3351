//! The simulated paper protocol run end to end for the knee estimators (shared by
//! `tests/knee_protocol.rs` and `examples/table2.rs`): simulate → inclination EKF per IMU →
//! knee angle by (a) the paper's estimator with the true calibration (and (a′) the same with its
//! zero taken from the standing window), (b) the same with the IMU-only calibration, (c) the
//! gyro-aided fusion with the true calibration and the standing window as its reference pose
//! (and (c′) without it), (d) fusion with the IMU-only calibration, (e, f) the offline pipeline
//! (smoothed inclinations, smoothed fusion) with the true and the IMU-only calibration; RMS
//! error per speed segment as in the paper's Table 2.

#![allow(dead_code, clippy::needless_range_loop)]

use kneel::ekf;
use kneel::knee::{self, Calibration, FusionInput, FusionParams, ImuCalibParams, ImuRecording, KneeSample, PaperParams};
use kneel::sim::{self, Path, SimConfig};

/// The paper's Table 2 knee RMS errors, degrees, at 1–5 mph.
pub const PAPER_TABLE2_DEG: [f64; 5] = [0.7, 0.8, 1.0, 2.3, 3.4];

/// What varies between seeds besides the noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variant {
    /// The default mounting (sensor x along the segment), treadmill.
    Default,
    /// Uniformly random mountings on both units.
    RandomMountings,
    /// Random mountings, over ground with a 90° turn every 20 s.
    Turning,
}

impl Variant {
    /// The variant used for a seed: cycles through the three.
    pub fn for_seed(seed: u64) -> Variant {
        match seed % 3 {
            0 => Variant::Turning,
            1 => Variant::Default,
            _ => Variant::RandomMountings,
        }
    }
}

/// Per-speed results of one seed.
#[derive(Debug, Clone)]
pub struct SeedResult {
    pub seed: u64,
    pub variant: Variant,
    /// Speeds, mph.
    pub speeds_mph: Vec<f64>,
    /// Knee RMS error per speed, degrees: (a) paper + true calibration.
    pub paper_true: Vec<f64>,
    /// (a′) paper + true calibration, less its mean over the standing window (the same zero
    /// as the fusion's reference pose).
    pub paper_true_rezeroed: Vec<f64>,
    /// (b) paper + IMU-only calibration.
    pub paper_imu: Vec<f64>,
    /// (c) fusion + true calibration, the standing window as reference pose.
    pub fused_true: Vec<f64>,
    /// (c′) fusion + true calibration without a reference pose.
    pub fused_true_unreferenced: Vec<f64>,
    /// (d) fusion + IMU-only calibration, the standing window as reference pose.
    pub fused_imu: Vec<f64>,
    /// (e) offline: smoothed inclinations (`kneel_ekf::smooth`) and smoothed fusion with
    /// reference pose, true calibration.
    pub smoothed_true: Vec<f64>,
    /// (f) the same offline pipeline with the IMU-only calibration.
    pub smoothed_imu: Vec<f64>,
    /// (a) with the simulator's true thigh `up` in place of the thigh EKF's: what the shank
    /// EKF alone costs.
    pub paper_true_thigh_up: Vec<f64>,
    /// (a) with the true shank `up`: what the thigh EKF alone costs.
    pub paper_true_shank_up: Vec<f64>,
    /// Angle between the IMU-only and the true hinge axis, thigh and shank, degrees.
    pub hinge_error_deg: [f64; 2],
    /// Angle of `M12_0(IMU-only) · M12_0(true)ᵀ`, degrees.
    pub m12_error_deg: f64,
    /// Thigh and shank inclination RMS error of the EKF over the whole recording, degrees.
    pub inclination_rms_deg: [f64; 2],
    pub quality: knee::CalibrationQuality,
}

/// The paper protocol (standing, then 1–5 mph) with `segment_s` seconds per speed.
pub fn protocol(seed: u64, segment_s: f64) -> SimConfig {
    let mut cfg = SimConfig::paper_protocol(seed);
    for s in &mut cfg.segments {
        s.duration_s = segment_s;
    }
    match Variant::for_seed(seed) {
        Variant::Default => cfg,
        Variant::RandomMountings => cfg.with_random_mountings(),
        Variant::Turning => {
            let mut cfg = cfg.with_random_mountings();
            cfg.path = Path::Turns { turn_deg: 90.0, interval_s: 20.0, turn_s: 3.0 };
            cfg
        }
    }
}

fn to_calibration(c: &sim::TrueCalibration) -> Calibration {
    Calibration { hinge_thigh: c.hinge_thigh, hinge_shank: c.hinge_shank, m12_0: c.m12_0, knee0_deg: c.knee0_deg }
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    let na = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    (dot / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

fn rotation_angle_deg(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    // trace(A·Bᵀ) = 1 + 2 cos θ
    let mut tr = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            tr += a[i][j] * b[i][j];
        }
    }
    ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

/// RMS of `est − (truth − truth at calibration)` per speed over the samples at the segment's
/// nominal speed (transitions excluded), the scoring of DESIGN §6.
fn rms_per_speed(est: &[KneeSample], rec: &sim::Recording, speeds: &[f64]) -> Vec<f64> {
    let t = &rec.truth;
    let knee_ref0 = rec.calibration.knee0_deg;
    speeds
        .iter()
        .map(|&v| {
            let (mut s, mut n) = (0.0, 0usize);
            for i in 0..t.len() {
                if t.segment[i] >= 1 && (t.speed_mph[i] - v).abs() < 1e-9 && (t.belt_speed_mph[i] - v).abs() < 0.01 {
                    let e = est[i].knee_deg - (t.knee_deg[i] - knee_ref0);
                    s += e * e;
                    n += 1;
                }
            }
            (s / n.max(1) as f64).sqrt()
        })
        .collect()
}

/// One seed end to end.
pub fn run_seed(seed: u64, segment_s: f64) -> Result<SeedResult, Box<dyn std::error::Error>> {
    let cfg = protocol(seed, segment_s);
    let rec = sim::simulate(&cfg)?;
    let params = ekf::Params::default();
    let inc1 = ekf::incline(&rec.thigh.t_s, &rec.thigh.gyro_rad_s, &rec.thigh.accel_m_s2, &params)?;
    let inc2 = ekf::incline(&rec.shank.t_s, &rec.shank.gyro_rad_s, &rec.shank.accel_m_s2, &params)?;
    let up1: Vec<[f64; 3]> = inc1.iter().map(|o| o.up).collect();
    let up2: Vec<[f64; 3]> = inc2.iter().map(|o| o.up).collect();
    let s1: Vec<f64> = inc1.iter().map(|o| o.sigma_deg).collect();
    let s2: Vec<f64> = inc2.iter().map(|o| o.sigma_deg).collect();
    let n = rec.truth.len().min(up1.len()).min(up2.len());
    let incl = |up: &[[f64; 3]], truth: &[[f64; 3]]| {
        (up.iter().zip(truth).map(|(a, b)| angle_deg(*a, *b).powi(2)).sum::<f64>() / up.len().max(1) as f64).sqrt()
    };
    let inclination_rms_deg = [incl(&up1, &rec.truth.up_thigh), incl(&up2, &rec.truth.up_shank)];

    let truth_cal = to_calibration(&rec.calibration);
    let thigh = ImuRecording { t_s: &rec.thigh.t_s[..n], gyro_rad_s: &rec.thigh.gyro_rad_s[..n], accel_m_s2: &rec.thigh.accel_m_s2[..n], up: &up1[..n] };
    let shank = ImuRecording { t_s: &rec.shank.t_s[..n], gyro_rad_s: &rec.shank.gyro_rad_s[..n], accel_m_s2: &rec.shank.accel_m_s2[..n], up: &up2[..n] };
    let (w0, w1) = rec.standing_window_s;
    // Leave the first second for the filters to settle and stop before the gait onset.
    let static_s = [w0 + 1.0, w1 - 0.5];
    let (imu_cal, quality) = knee::calibrate_imu_only(&thigh, &shank, static_s, None, &ImuCalibParams::default())?;

    let sig = Some((&s1[..n], &s2[..n]));
    let paper_true = knee::knee_paper_with(&up1[..n], &up2[..n], sig, &truth_cal, PaperParams::default())?;
    // (a′): the paper's angle less its mean over the standing window, where it is knee0 by the
    // calibration's definition (no truth used).
    let standing: Vec<usize> = (0..n).filter(|&i| (static_s[0]..=static_s[1]).contains(&rec.thigh.t_s[i])).collect();
    let offset = standing.iter().map(|&i| paper_true[i].knee_deg - truth_cal.knee0_deg).sum::<f64>() / standing.len().max(1) as f64;
    let paper_true_rezeroed: Vec<KneeSample> = paper_true.iter().map(|k| KneeSample { knee_deg: k.knee_deg - offset, ..*k }).collect();
    let paper_imu = knee::knee_paper_with(&up1[..n], &up2[..n], sig, &imu_cal, PaperParams::default())?;
    let input = FusionInput {
        t_s: &rec.thigh.t_s[..n],
        gyro_thigh_rad_s: &rec.thigh.gyro_rad_s[..n],
        gyro_shank_rad_s: &rec.shank.gyro_rad_s[..n],
        up_thigh: &up1[..n],
        up_shank: &up2[..n],
        sigma_thigh_deg: Some(&s1[..n]),
        sigma_shank_deg: Some(&s2[..n]),
    };
    let fp = FusionParams::default();
    let fused_true = knee::knee_fused_with_reference(&input, static_s, &truth_cal, fp)?;
    let fused_true_unreferenced = knee::knee_fused(&input, &truth_cal, fp)?;
    let fused_imu = knee::knee_fused_with_reference(&input, static_s, &imu_cal, fp)?;
    // The offline pipeline: smoothed inclinations, then the smoothed fusion.
    let sm1 = ekf::smooth(&rec.thigh.t_s, &rec.thigh.gyro_rad_s, &rec.thigh.accel_m_s2, &params)?;
    let sm2 = ekf::smooth(&rec.shank.t_s, &rec.shank.gyro_rad_s, &rec.shank.accel_m_s2, &params)?;
    let (sup1, sup2): (Vec<[f64; 3]>, Vec<[f64; 3]>) = (sm1.iter().map(|o| o.up).collect(), sm2.iter().map(|o| o.up).collect());
    let (ss1, ss2): (Vec<f64>, Vec<f64>) = (sm1.iter().map(|o| o.sigma_deg).collect(), sm2.iter().map(|o| o.sigma_deg).collect());
    let offline = FusionInput { up_thigh: &sup1[..n], up_shank: &sup2[..n], sigma_thigh_deg: Some(&ss1[..n]), sigma_shank_deg: Some(&ss2[..n]), ..input };
    let smoothed_true = knee::knee_fused_smoothed_with_reference(&offline, static_s, &truth_cal, fp)?;
    let smoothed_imu = knee::knee_fused_smoothed_with_reference(&offline, static_s, &imu_cal, fp)?;
    let true_thigh = knee::knee_paper(&rec.truth.up_thigh[..n], &up2[..n], &truth_cal)?;
    let true_shank = knee::knee_paper(&up1[..n], &rec.truth.up_shank[..n], &truth_cal)?;

    let speeds: Vec<f64> = cfg.segments.iter().map(|s| s.speed_mph).collect();
    Ok(SeedResult {
        seed,
        variant: Variant::for_seed(seed),
        paper_true: rms_per_speed(&paper_true, &rec, &speeds),
        paper_true_rezeroed: rms_per_speed(&paper_true_rezeroed, &rec, &speeds),
        paper_imu: rms_per_speed(&paper_imu, &rec, &speeds),
        fused_true: rms_per_speed(&fused_true, &rec, &speeds),
        fused_true_unreferenced: rms_per_speed(&fused_true_unreferenced, &rec, &speeds),
        fused_imu: rms_per_speed(&fused_imu, &rec, &speeds),
        smoothed_true: rms_per_speed(&smoothed_true, &rec, &speeds),
        smoothed_imu: rms_per_speed(&smoothed_imu, &rec, &speeds),
        paper_true_thigh_up: rms_per_speed(&true_thigh, &rec, &speeds),
        paper_true_shank_up: rms_per_speed(&true_shank, &rec, &speeds),
        speeds_mph: speeds,
        hinge_error_deg: [angle_deg(imu_cal.hinge_thigh, truth_cal.hinge_thigh), angle_deg(imu_cal.hinge_shank, truth_cal.hinge_shank)],
        m12_error_deg: rotation_angle_deg(&imu_cal.m12_0, &truth_cal.m12_0),
        inclination_rms_deg,
        quality,
    })
}

/// Mean and sample SD.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 { v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    (m, var.sqrt())
}

/// On the simulator's true `up` vectors and noise-free gyro rates: the largest error of the
/// paper's estimator and the RMS error of the fusion, both with the true calibration, degrees.
pub fn truth_consistency(seed: u64, segment_s: f64) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let cfg = protocol(seed, segment_s);
    let rec = sim::simulate(&cfg)?;
    let t = &rec.truth;
    let cal = to_calibration(&rec.calibration);
    let paper = knee::knee_paper(&t.up_thigh, &t.up_shank, &cal)?;
    let input = FusionInput {
        t_s: &t.t_s,
        gyro_thigh_rad_s: &t.gyro_thigh_rad_s,
        gyro_shank_rad_s: &t.gyro_shank_rad_s,
        up_thigh: &t.up_thigh,
        up_shank: &t.up_shank,
        sigma_thigh_deg: None,
        sigma_shank_deg: None,
    };
    // The truth's rates are instantaneous values, not means over the sample period.
    let fused = knee::knee_fused(&input, &cal, FusionParams { gyro_samples_are_means: false, ..FusionParams::default() })?;
    let reference = |i: usize| t.knee_deg[i] - rec.calibration.knee0_deg;
    let max_paper = (0..t.len()).map(|i| (paper[i].knee_deg - reference(i)).abs()).fold(0.0, f64::max);
    let rms_fused = ((0..t.len()).map(|i| (fused[i].knee_deg - reference(i)).powi(2)).sum::<f64>() / t.len() as f64).sqrt();
    Ok((max_paper, rms_fused))
}

/// IMU-only calibration from a short functional window, `functional_s` seconds of walking at
/// 1 mph right after standing: hinge-axis errors (thigh, shank) and `M12_0` error, degrees.
pub fn short_window_calibration(seed: u64, functional_s: f64) -> Result<([f64; 2], f64), Box<dyn std::error::Error>> {
    let mut cfg = protocol(seed, 30.0);
    cfg.segments.truncate(1);
    let rec = sim::simulate(&cfg)?;
    let params = ekf::Params::default();
    let inc1 = ekf::incline(&rec.thigh.t_s, &rec.thigh.gyro_rad_s, &rec.thigh.accel_m_s2, &params)?;
    let inc2 = ekf::incline(&rec.shank.t_s, &rec.shank.gyro_rad_s, &rec.shank.accel_m_s2, &params)?;
    let up1: Vec<[f64; 3]> = inc1.iter().map(|o| o.up).collect();
    let up2: Vec<[f64; 3]> = inc2.iter().map(|o| o.up).collect();
    let thigh = ImuRecording { t_s: &rec.thigh.t_s, gyro_rad_s: &rec.thigh.gyro_rad_s, accel_m_s2: &rec.thigh.accel_m_s2, up: &up1 };
    let shank = ImuRecording { t_s: &rec.shank.t_s, gyro_rad_s: &rec.shank.gyro_rad_s, accel_m_s2: &rec.shank.accel_m_s2, up: &up2 };
    let (w0, w1) = rec.standing_window_s;
    let (cal, _) = knee::calibrate_imu_only(&thigh, &shank, [w0 + 1.0, w1 - 0.5], Some([w1, w1 + functional_s]), &ImuCalibParams::default())?;
    let truth = to_calibration(&rec.calibration);
    Ok((
        [angle_deg(cal.hinge_thigh, truth.hinge_thigh), angle_deg(cal.hinge_shank, truth.hinge_shank)],
        rotation_angle_deg(&cal.m12_0, &truth.m12_0),
    ))
}

pub mod gait;
