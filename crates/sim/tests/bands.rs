//! For the paper's protocol, per speed: knee range, stride frequency, and peak gyro and
//! accelerometer magnitudes fall in realistic bands (walking knee ≈ 0–65°, running ≈ 15–100°;
//! stride 0.65 Hz at 1 mph to 1.35 Hz at 5 mph; the paper's ±1200 °/s and ±5 g sensors).

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel_sim::stats::segment_stats;
use kneel_sim::{SimConfig, simulate};

/// (speed mph, knee min band, knee max band, thigh gyro °/s, shank gyro °/s, thigh accel g,
/// shank accel g), each band (low, high).
type Band = (f64, f64);
const BANDS: [(f64, Band, Band, Band, Band, Band, Band); 5] = [
    (
        1.0,
        (-2.0, 8.0),
        (45.0, 60.0),
        (40.0, 150.0),
        (150.0, 350.0),
        (1.0, 1.5),
        (1.1, 2.0),
    ),
    (
        2.0,
        (-2.0, 8.0),
        (50.0, 65.0),
        (60.0, 200.0),
        (200.0, 450.0),
        (1.05, 1.7),
        (1.3, 2.5),
    ),
    (
        3.0,
        (-2.0, 8.0),
        (52.0, 68.0),
        (90.0, 250.0),
        (300.0, 550.0),
        (1.1, 2.0),
        (1.6, 3.0),
    ),
    (
        4.0,
        (-2.0, 8.0),
        (55.0, 70.0),
        (120.0, 300.0),
        (350.0, 700.0),
        (1.2, 2.5),
        (2.0, 4.0),
    ),
    (
        5.0,
        (10.0, 25.0),
        (85.0, 105.0),
        (200.0, 500.0),
        (600.0, 1200.0),
        (1.8, 4.0),
        (3.5, 8.0),
    ),
];

fn within(name: &str, speed: f64, v: f64, (lo, hi): Band) {
    assert!(
        v >= lo && v <= hi,
        "{speed} mph: {name} = {v:.2} outside [{lo}, {hi}]"
    );
}

#[test]
fn paper_protocol_signals_fall_in_realistic_bands() {
    for seed in [1, 2, 3] {
        let rec = simulate(&SimConfig::paper_protocol(seed)).unwrap();
        let stats = segment_stats(&rec);
        assert_eq!(stats.len(), 5);
        for (s, band) in stats.iter().zip(BANDS.iter()) {
            let (speed, kmin, kmax, tg, sg, ta, sa) = *band;
            assert_eq!(s.speed_mph, speed);
            within("knee min °", speed, s.knee_min_deg, kmin);
            within("knee max °", speed, s.knee_max_deg, kmax);
            within("thigh peak gyro °/s", speed, s.thigh_gyro_peak_dps, tg);
            within("shank peak gyro °/s", speed, s.shank_gyro_peak_dps, sg);
            within("thigh peak accel g", speed, s.thigh_accel_peak_g, ta);
            within("shank peak accel g", speed, s.shank_accel_peak_g, sa);
            // The shank always moves faster than the thigh.
            assert!(s.shank_gyro_peak_dps > 1.5 * s.thigh_gyro_peak_dps);
        }
        // Everything grows with speed.
        for w in stats.windows(2) {
            assert!(w[1].knee_max_deg > w[0].knee_max_deg);
            assert!(w[1].shank_gyro_peak_dps > w[0].shank_gyro_peak_dps);
            assert!(w[1].thigh_gyro_peak_dps > w[0].thigh_gyro_peak_dps);
            assert!(w[1].shank_accel_peak_g > w[0].shank_accel_peak_g);
        }
    }
}

#[test]
fn stride_frequency_rises_from_0_65_hz_at_1_mph_to_1_35_hz_at_5_mph() {
    let rec = simulate(&SimConfig::paper_protocol(4)).unwrap();
    let t = &rec.truth;
    for (s, expected_hz) in segment_stats(&rec)
        .iter()
        .zip([0.65, 0.825, 1.0, 1.175, 1.35])
    {
        // Upward crossings of the knee through the middle of its range, one per stride.
        let mid = 0.5 * (s.knee_min_deg + s.knee_max_deg);
        let idx: Vec<usize> = (1..t.len())
            .filter(|&i| t.t_s[i] >= s.window_s.0 && t.t_s[i] < s.window_s.1)
            .collect();
        let ups: Vec<f64> = idx
            .iter()
            .filter(|&&i| t.knee_deg[i - 1] < mid && t.knee_deg[i] >= mid)
            .map(|&i| t.t_s[i])
            .collect();
        assert!(ups.len() > 20);
        let hz = (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0]);
        assert!(
            (hz - expected_hz).abs() < 0.01,
            "{} mph: stride {hz:.3} Hz, expected {expected_hz}",
            s.speed_mph
        );
    }
}

#[test]
fn sampled_subjects_differ_but_stay_realistic() {
    let a = kneel_sim::Subject::sample(1);
    let b = kneel_sim::Subject::sample(2);
    assert_ne!(a, b);
    assert_eq!(a, kneel_sim::Subject::sample(1));
    for seed in 0..50 {
        let s = kneel_sim::Subject::sample(seed);
        assert!(
            (0.375..=0.525).contains(&s.thigh_length_m)
                && (0.85..=1.15).contains(&s.knee_scale)
                && (0.9..=1.1).contains(&s.cadence_scale),
            "{s:?}"
        );
    }
    // The knee curve scales with the subject's knee scale.
    let knee_max = |cfg: &SimConfig| {
        simulate(cfg)
            .unwrap()
            .truth
            .knee_deg
            .iter()
            .cloned()
            .fold(f64::MIN, f64::max)
    };
    let mut cfg = SimConfig::walking(3.0, 20.0, 5);
    let reference = knee_max(&cfg);
    cfg.subject = a;
    let max = knee_max(&cfg);
    assert!(
        (max - reference * a.knee_scale).abs() < 0.5,
        "knee max {max}, default subject {reference}, knee scale {}",
        a.knee_scale
    );
}
