//! The mounting check (`kneel_knee::check_mounting`) on the simulated protocol: quiet on every
//! seed as recorded, and it finds a unit turned on its segment part-way through — about a line
//! across the knee's axis (the axes show it) and about the knee's axis itself (a later
//! standing pose shows it).

#![allow(clippy::unwrap_used)]

mod knee_support;

use kneel::ekf;
use kneel::knee::{self, Calibration, ImuCalibParams, ImuRecording, MountingCheck};
use kneel::sim;

struct Pair {
    t_s: Vec<f64>,
    gyro: [Vec<[f64; 3]>; 2],
    accel: [Vec<[f64; 3]>; 2],
    truth: Calibration,
    standing_s: [f64; 2],
}

/// The protocol of `seed` with `segment_s` per speed, both units' signals.
fn simulate(seed: u64, segment_s: f64) -> Pair {
    pair_of(&knee_support::protocol(seed, segment_s))
}

/// Both units' signals of a simulation, and its truth.
fn pair_of(cfg: &sim::SimConfig) -> Pair {
    let rec = sim::simulate(cfg).unwrap();
    let c = &rec.calibration;
    let (w0, w1) = rec.standing_window_s;
    Pair {
        t_s: rec.thigh.t_s.clone(),
        gyro: [rec.thigh.gyro_rad_s.clone(), rec.shank.gyro_rad_s.clone()],
        accel: [rec.thigh.accel_m_s2.clone(), rec.shank.accel_m_s2.clone()],
        truth: Calibration { hinge_thigh: c.hinge_thigh, hinge_shank: c.hinge_shank, m12_0: c.m12_0, knee0_deg: c.knee0_deg },
        standing_s: [w0 + 1.0, w1 - 0.5],
    }
}

type M3 = [[f64; 3]; 3];

/// Active rotation by `angle_deg` about the unit axis `h` (Rodrigues).
fn rot(h: [f64; 3], angle_deg: f64) -> M3 {
    let (s, c) = angle_deg.to_radians().sin_cos();
    let k: M3 = [[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]];
    let kk: M3 = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|m| k[i][m] * k[m][j]).sum()));
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| f64::from(u8::from(i == j)) + s * k[i][j] + (1.0 - c) * kk[i][j]))
}

/// The unit `k` (0 thigh, 1 shank) turned on its segment by `r` from `from_s` on: its frame
/// turned by `r`, so that it reads `rᵀ·v` for every vector `v` it read before.
fn turn_unit(p: &mut Pair, k: usize, r: &M3, from_s: f64) {
    let apply = |v: [f64; 3]| [0, 1, 2].map(|i| (0..3).map(|j| r[j][i] * v[j]).sum());
    for i in p.t_s.partition_point(|&t| t < from_s)..p.t_s.len() {
        p.gyro[k][i] = apply(p.gyro[k][i]);
        p.accel[k][i] = apply(p.accel[k][i]);
    }
}

/// Both filters, the IMU-only calibration on the standing window, and the check.
fn check(p: &Pair) -> (MountingCheck, Calibration) {
    let params = ekf::Params::default();
    let ups = [0, 1].map(|k| ekf::incline(&p.t_s, &p.gyro[k], &p.accel[k], &params).unwrap().iter().map(|o| o.up).collect::<Vec<_>>());
    let rec = |k: usize| ImuRecording { t_s: &p.t_s, gyro_rad_s: &p.gyro[k], accel_m_s2: &p.accel[k], up: &ups[k] };
    let cp = ImuCalibParams::default();
    let (calib, _) = knee::calibrate_imu_only(&rec(0), &rec(1), p.standing_s, Some([p.standing_s[1], p.standing_s[1] + 60.0]), &cp).unwrap();
    (knee::check_mounting(&rec(0), &rec(1), &calib, &cp).unwrap(), calib)
}

/// A unit vector across `h` (normal to it).
fn across(h: [f64; 3]) -> [f64; 3] {
    let a = if h[0].abs() < 0.6 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let c = [h[1] * a[2] - h[2] * a[1], h[2] * a[0] - h[0] * a[2], h[0] * a[1] - h[1] * a[0]];
    let n = c.iter().map(|x| x * x).sum::<f64>().sqrt();
    c.map(|x| x / n)
}

const SEEDS: [u64; 3] = [1, 2, 3];
/// Seconds per speed.
const SEGMENT_S: f64 = 30.0;

#[test]
fn quiet_on_the_protocol_as_recorded() {
    let cp = ImuCalibParams::default();
    for seed in SEEDS {
        let p = simulate(seed, SEGMENT_S);
        let (c, _) = check(&p);
        assert!(c.warnings(&cp).is_empty(), "seed {seed}: {:?}", c.warnings(&cp));
        // 10 s standing and 5 × 30 s: six windows, every one with movement in it.
        assert_eq!(c.windows.len(), 6, "seed {seed}: {:?}", c.windows);
        let [t, s] = c.max_axis_change_deg().unwrap();
        assert!(t < 1.5 && s < 1.5, "seed {seed}: axes moved by {t:.2}° / {s:.2}° with the units fixed");
        // The only standing pose is the calibration's, and it reads knee0 there.
        assert_eq!(c.standing.len(), 1, "seed {seed}: {:?}", c.standing);
        assert!(c.standing[0].change_deg.abs() < 0.5, "seed {seed}: {:?}", c.standing);
        assert_eq!(c.recalibration_window(&cp), None, "seed {seed}");
    }
}

/// A unit turned by 10° about a line across the knee's axis at 75 s: the windows after it see
/// its axis moved by the turn, those before do not, the other unit's stays.
#[test]
fn a_unit_turned_across_the_axis_is_found() {
    let cp = ImuCalibParams::default();
    for (seed, k) in [(2, 1), (3, 0)] {
        let mut p = simulate(seed, SEGMENT_S);
        let h = if k == 0 { p.truth.hinge_thigh } else { p.truth.hinge_shank };
        turn_unit(&mut p, k, &rot(across(h), 10.0), 75.0);
        let (c, _) = check(&p);
        let warnings = c.warnings(&cp);
        let unit = ["thigh", "shank"][k];
        assert_eq!(warnings.len(), 1, "seed {seed}: {warnings:?}");
        assert!(warnings[0].contains(&format!("the {unit} unit may have moved")), "{}", warnings[0]);
        // The first window named holds the turn, or is the one after it; so does the largest
        // turn between windows.
        assert!(warnings[0].contains("the first 60.0..90.0 s") || warnings[0].contains("the first 90.0..120.0 s"), "{}", warnings[0]);
        let segment = if k == 0 { knee::Segment::Thigh } else { knee::Segment::Shank };
        let (deg, from, to) = c.largest_turn(segment).unwrap();
        // (The turn at 75 s lies in the window 60..90 s: into it or out of it.)
        assert!(from[0] == 60.0 || to[0] == 60.0, "seed {seed}: {from:?} → {to:?}");
        assert!(deg > 4.0 && deg < 11.0, "seed {seed}: largest turn {deg:.2}°");
        assert!(warnings[0].contains("it turns most, by"), "{}", warnings[0]);
        // No standing pose after the turn to calibrate again on.
        assert_eq!(c.recalibration_window(&cp), None, "seed {seed}");
        for w in &c.windows {
            let change = w.axis_change_deg.unwrap();
            // (The window that holds the turn fits neither pose.)
            if w.window_s[1] < 75.0 {
                assert!(change[k] < 1.5, "seed {seed}: before the turn {w:?}");
            } else if w.window_s[0] > 75.0 {
                assert!((change[k] - 10.0).abs() < 1.5, "seed {seed}: after the turn {w:?}");
            }
            if !(w.window_s[0]..=w.window_s[1]).contains(&75.0) {
                assert!(change[1 - k] < 1.5, "seed {seed}: the other unit {w:?}");
            }
        }
    }
}

/// A unit turned about the knee's axis leaves the axes as they were; a standing pose after it
/// reads the turn as knee angle. The simulator's own slip, while the subject stands between two
/// speeds (the shank unit tilted by 8° about the knee's axis as it is strapped on again), for
/// default and random mountings.
#[test]
fn a_unit_turned_about_the_axis_shows_at_the_next_standing() {
    let cp = ImuCalibParams::default();
    for seed in [1, 2] {
        let mut cfg = knee_support::protocol(seed, 30.0);
        cfg.segments = [2.0, 0.0, 3.0].map(|speed_mph| sim::SpeedSegment { speed_mph, duration_s: 30.0 }).to_vec();
        // Standing 10 s, 2 mph to 40 s, a stop and standing to 70 s, 3 mph to 100 s.
        cfg.shank.slip = Some(sim::Slip { at_s: 45.0, angle_deg: 8.0, axis: [0.0, 1.0, 0.0], ..Default::default() });
        let p = pair_of(&cfg);
        let (c, _) = check(&p);
        let warnings = c.warnings(&cp);
        // The calibration's, the standing before the slip, and after it.
        assert_eq!(c.standing.len(), 3, "seed {seed}: {:?}", c.standing);
        assert!(c.standing[..2].iter().all(|p| p.change_deg.abs() < 0.5 && p.window_s[1] < 45.0), "seed {seed}: {:?}", c.standing);
        let later = &c.standing[2];
        assert!(later.window_s[0] >= 45.5 && later.window_s[1] <= 70.0, "seed {seed}: {later:?}");
        assert!((later.change_deg.abs() - 8.0).abs() < 1.0, "seed {seed}: {later:?}");
        assert_eq!(warnings.len(), 1, "seed {seed}: {warnings:?}");
        assert!(warnings[0].starts_with(&format!("standing still at {:.1}..", later.window_s[0])), "{}", warnings[0]);
        // That pose, with the 3 mph after it, is where to calibrate again.
        assert_eq!(c.recalibration_window(&cp), Some(later.window_s), "seed {seed}");
        let [a, b] = c.max_axis_change_deg().unwrap();
        assert!(a < 1.5 && b < 1.5, "seed {seed}: the axes do not show a turn about themselves: {a:.2}° / {b:.2}°");
    }
}
