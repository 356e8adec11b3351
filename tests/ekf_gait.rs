//! The inclination filter on simulated treadmill gait (the paper's protocol), against the
//! simulator's truth: at or below the paper's Table 2 inclination errors at every speed, and
//! the offline smoother no worse than the causal filter overall.
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel::ekf::{incline, inclination_error_deg, smooth, Output, Params};
use kneel::sim::{simulate, SimConfig};

/// Paper Table 2 per speed (1–5 mph) as an inclination error, `hypot(θ error, φ error)`, degrees
/// (the angle between estimated and true `up` combines both).
const PAPER_THIGH_DEG: [f64; 5] = [0.566, 1.030, 1.000, 1.345, 1.749];
const PAPER_SHANK_DEG: [f64; 5] = [0.985, 1.616, 1.897, 4.934, 6.088];

fn rms_by_segment(out: &[Output], up: &[[f64; 3]], segment: &[u32]) -> [f64; 6] {
    let mut s = [0.0; 6];
    let mut n = [0usize; 6];
    for i in 0..out.len() {
        let k = segment[i] as usize;
        s[k] += inclination_error_deg(&up[i], &out[i].up).powi(2);
        n[k] += 1;
    }
    std::array::from_fn(|k| (s[k] / n[k].max(1) as f64).sqrt())
}

fn overall(out: &[Output], up: &[[f64; 3]]) -> f64 {
    let s: f64 = out.iter().zip(up).map(|(o, u)| inclination_error_deg(u, &o.up).powi(2)).sum();
    (s / out.len() as f64).sqrt()
}

#[test]
fn gait_inclination_meets_the_paper_and_smoothing_does_not_hurt() {
    let p = Params::default();
    for seed in [1u64, 7] {
        let rec = simulate(&SimConfig::paper_protocol(seed)).unwrap();
        for (name, imu, up, paper) in [
            ("thigh", &rec.thigh, &rec.truth.up_thigh, PAPER_THIGH_DEG),
            ("shank", &rec.shank, &rec.truth.up_shank, PAPER_SHANK_DEG),
        ] {
            let causal = incline(&imu.t_s, &imu.gyro_rad_s, &imu.accel_m_s2, &p).unwrap();
            let rms = rms_by_segment(&causal, up, &rec.truth.segment);
            eprintln!("seed {seed} {name}: RMS by segment {rms:.2?}");
            for k in 0..5 {
                assert!(rms[k + 1] <= paper[k], "seed {seed} {name} at {} mph: {:.2}° above the paper's {}°", k + 1, rms[k + 1], paper[k]);
            }
            let smoothed = smooth(&imu.t_s, &imu.gyro_rad_s, &imu.accel_m_s2, &p).unwrap();
            let (c, s) = (overall(&causal, up), overall(&smoothed, up));
            eprintln!("seed {seed} {name}: overall causal {c:.3}°, smoothed {s:.3}°");
            assert!(s <= c, "seed {seed} {name}: smoothed {s:.3}° worse than causal {c:.3}°");
        }
    }
}
