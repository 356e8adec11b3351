//! The knee calibration and estimator on real IMU signals: a BROAD recording (one IMU, with
//! optical ground truth of its `up` vector, `../shared/data/broad`) is the thigh; the shank is
//! that IMU seen through a virtual hinge with a known axis, mounting and flexion profile. Real
//! gyro noise, bias and movement on one side, exact geometry on the other. Skips with a
//! message when the data folder is absent.

#![allow(clippy::unwrap_used, clippy::type_complexity)]

use std::f64::consts::TAU;
use std::path::PathBuf;

use kneel::knee::{self, Calibration, Error, ImuCalibParams, ImuRecording};

struct Trial {
    t_s: Vec<f64>,
    gyro: Vec<[f64; 3]>,
    accel: Vec<[f64; 3]>,
    up: Vec<[f64; 3]>,
    moving: Vec<bool>,
}

fn data_file(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/broad").join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: {} not found (the shared real-data folder is absent)", p.display());
        None
    }
}

/// Columns `t,gx,gy,gz,ax,ay,az,up_x,up_y,up_z,movement`; an empty `up` (cameras lost the
/// sensor) reads as NaN.
fn read_trial(path: &PathBuf) -> Trial {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut tr = Trial { t_s: vec![], gyro: vec![], accel: vec![], up: vec![], moving: vec![] };
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| if x.trim().is_empty() { f64::NAN } else { x.trim().parse().unwrap_or_else(|e| panic!("line {}: {e}", i + 1)) }).collect();
        assert_eq!(f.len(), 11, "line {}", i + 1);
        tr.t_s.push(f[0]);
        tr.gyro.push([f[1], f[2], f[3]]);
        tr.accel.push([f[4], f[5], f[6]]);
        tr.up.push([f[7], f[8], f[9]]);
        tr.moving.push(f[10] > 0.5);
    }
    tr
}

type M3 = [[f64; 3]; 3];

fn mat_vec(m: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

fn mat_mul(a: &M3, b: &M3) -> M3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// Active rotation by `angle` about the unit axis `h` (Rodrigues).
fn rot(h: [f64; 3], angle: f64) -> M3 {
    let (s, c) = angle.sin_cos();
    let k: M3 = [[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]];
    let kk = mat_mul(&k, &k);
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| f64::from(u8::from(i == j)) + s * k[i][j] + (1.0 - c) * kk[i][j]))
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d: f64 = (0..3).map(|k| a[k] * b[k]).sum::<f64>();
    let n = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (d / (n(a) * n(b))).clamp(-1.0, 1.0).acos().to_degrees()
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.map(|x| x / n)
}

/// The shank of a virtual hinge: `M(t) = Rot(h2, −knee(t))·M12_0` maps thigh to shank
/// coordinates; `ω2 = M·ω1 + knee_rate·h2`.
fn virtual_shank(tr: &Trial, m12_0: &M3, h2: [f64; 3], knee: impl Fn(f64) -> (f64, f64)) -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let (mut g, mut a, mut u) = (vec![], vec![], vec![]);
    for i in 0..tr.t_s.len() {
        let (k, k_rate) = knee(tr.t_s[i]);
        let m = mat_mul(&rot(h2, -k), m12_0);
        let w = mat_vec(&m, tr.gyro[i]);
        g.push([0, 1, 2].map(|j| w[j] + k_rate * h2[j]));
        a.push(mat_vec(&m, tr.accel[i]));
        u.push(mat_vec(&m, tr.up[i]));
    }
    (g, a, u)
}

/// The virtual hinge of these tests: its `M12_0` and shank axis, and a flexion 0 → 60° and back
/// at 0.5 Hz from half a second after the static window `st`.
struct Flexing {
    m12_0: M3,
    h2: [f64; 3],
    t_move: f64,
}

impl Flexing {
    fn after(st: [f64; 2]) -> Flexing {
        Flexing { m12_0: rot(normalize([1.0, 2.0, 3.0]), 1.0), h2: normalize([0.3, 0.9, -0.2]), t_move: st[1] + 0.5 }
    }

    /// The knee angle and rate at `t`, rad and rad/s.
    fn knee(&self, t: f64) -> (f64, f64) {
        if t < self.t_move {
            return (0.0, 0.0);
        }
        let (a, w) = (30f64.to_radians(), TAU * 0.5);
        (a * (1.0 - (w * (t - self.t_move)).cos()), a * w * (w * (t - self.t_move)).sin())
    }
}

/// The first rest phase, less a margin at each end.
fn static_window(tr: &Trial) -> [f64; 2] {
    let first_move = tr.moving.iter().position(|&m| m).unwrap_or(tr.t_s.len() / 2);
    [tr.t_s[0] + 0.2, tr.t_s[first_move.saturating_sub(1)] - 0.5]
}

#[test]
fn virtual_hinge_on_a_real_recording_is_calibrated_and_measured() {
    let Some(path) = data_file("01_undisturbed_slow_rotation_A.csv") else { return };
    let tr = read_trial(&path);
    let st = static_window(&tr);
    let flex = Flexing::after(st);
    let (m12_0, h2, t_move, knee) = (flex.m12_0, flex.h2, flex.t_move, |t: f64| flex.knee(t));
    let (g2, a2, u2) = virtual_shank(&tr, &m12_0, h2, knee);
    let thigh = ImuRecording { t_s: &tr.t_s, gyro_rad_s: &tr.gyro, accel_m_s2: &tr.accel, up: &tr.up };
    let shank = ImuRecording { t_s: &tr.t_s, gyro_rad_s: &g2, accel_m_s2: &a2, up: &u2 };
    let (cal, q) = knee::calibrate_imu_only(&thigh, &shank, st, None, &ImuCalibParams::default()).unwrap_or_else(|e| panic!("{e}"));
    let h1 = {
        // h1 = M12_0ᵀ·h2
        [0, 1, 2].map(|j| (0..3).map(|i| m12_0[i][j] * h2[i]).sum::<f64>())
    };
    let (e1, e2) = (angle_deg(cal.hinge_thigh, h1), angle_deg(cal.hinge_shank, h2));
    assert!(e1 < 2.0 && e2 < 2.0, "hinge errors {e1:.2}°, {e2:.2}° ({q:?})");
    eprintln!("hinge errors {e1:.3}°, {e2:.3}°, residual {:.4} rad/s", q.hinge_residual_rms_rad_s);
    let truth = Calibration { hinge_thigh: h1, hinge_shank: h2, m12_0, knee0_deg: 0.0 };
    // Knee from the optical up vectors through the IMU-only calibration.
    let est = knee::knee_paper(&tr.up, &u2, &cal).unwrap_or_else(|e| panic!("{e}"));
    let (mut s, mut n) = (0.0, 0usize);
    for (i, k) in est.iter().enumerate() {
        if tr.up[i][0].is_finite() && k.observability > 0.2 {
            s += (k.knee_deg - knee(tr.t_s[i]).0.to_degrees()).powi(2);
            n += 1;
        }
    }
    let rms = (s / n.max(1) as f64).sqrt();
    assert!(n > 1000 && rms < 1.0, "knee RMS {rms:.3}° over {n} samples");
    eprintln!("knee RMS {rms:.3}° over {n} samples");
    // The rest phase found in the real recording (its sensor noise and drift) by `auto`: the
    // same calibration within 0.1°, on a window within the rest phase.
    let found = knee::still_windows(&thigh, &shank, &ImuCalibParams::default()).unwrap();
    eprintln!("still stretches {found:?}, rest phase {st:?}");
    let (auto, qa) = knee::find_standing(&thigh, &shank, None, &ImuCalibParams::default()).unwrap_or_else(|e| panic!("{e}"));
    let w = qa.static_window_s;
    assert!(w[0] >= tr.t_s[0] && w[1] <= t_move && w[1] - w[0] >= 2.0, "{w:?} vs rest until {t_move}");
    let (a1, a2) = (angle_deg(auto.hinge_thigh, h1), angle_deg(auto.hinge_shank, h2));
    assert!(a1 < 2.0 && a2 < 2.0 && (a1 - e1).abs() < 0.1 && (a2 - e2).abs() < 0.1, "auto: {a1:.3}°, {a2:.3}° ({qa:?})");
    // And the true calibration gives the exact angle on the same data.
    let exact = knee::knee_paper(&tr.up, &u2, &truth).unwrap_or_else(|e| panic!("{e}"));
    let worst = exact.iter().enumerate().filter(|(i, k)| tr.up[*i][0].is_finite() && k.observability > 0.2).map(|(i, k)| (k.knee_deg - knee(tr.t_s[i]).0.to_degrees()).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn a_rigid_pair_on_a_real_recording_is_not_excited() {
    let Some(path) = data_file("01_undisturbed_slow_rotation_A.csv") else { return };
    let tr = read_trial(&path);
    let st = static_window(&tr);
    let m12_0 = rot(normalize([-1.0, 0.5, 2.0]), 2.0);
    let (g2, a2, u2) = virtual_shank(&tr, &m12_0, [0.0, 1.0, 0.0], |_| (0.0, 0.0));
    let thigh = ImuRecording { t_s: &tr.t_s, gyro_rad_s: &tr.gyro, accel_m_s2: &tr.accel, up: &tr.up };
    let shank = ImuRecording { t_s: &tr.t_s, gyro_rad_s: &g2, accel_m_s2: &a2, up: &u2 };
    let e = knee::calibrate_imu_only(&thigh, &shank, st, None, &ImuCalibParams::default()).unwrap_err();
    eprintln!("{e}");
    assert!(matches!(e, Error::NotExcited { .. }), "{e}");
    // The moving part of the recording as the "static" window is refused as not still.
    let moving = tr.moving.iter().position(|&m| m).unwrap_or(0);
    let e = knee::calibrate_imu_only(&thigh, &shank, [tr.t_s[moving] + 1.0, tr.t_s[moving] + 5.0], None, &ImuCalibParams::default()).unwrap_err();
    assert!(matches!(e, Error::NotStill { .. }), "{e}");
}

/// The mounting check on real signals: the virtual hinge as it is passes, and the virtual shank
/// unit turned on its segment half-way through is found (its axis moved by the turn).
#[test]
fn the_mounting_check_on_a_real_recording() {
    let Some(path) = data_file("01_undisturbed_slow_rotation_A.csv") else { return };
    let tr = read_trial(&path);
    let st = static_window(&tr);
    let flex = Flexing::after(st);
    let t_move = flex.t_move;
    let (g2, a2, u2) = virtual_shank(&tr, &flex.m12_0, flex.h2, |t| flex.knee(t));
    let thigh = ImuRecording { t_s: &tr.t_s, gyro_rad_s: &tr.gyro, accel_m_s2: &tr.accel, up: &tr.up };
    let shank = ImuRecording { t_s: &tr.t_s, gyro_rad_s: &g2, accel_m_s2: &a2, up: &u2 };
    let t_end = *tr.t_s.last().unwrap();
    let t_turn = 0.5 * (t_move + t_end);
    let params = ImuCalibParams { mounting_window_s: 10.0, ..Default::default() };
    let (cal, _) = knee::calibrate_imu_only(&thigh, &shank, st, Some([t_move, t_turn]), &params).unwrap_or_else(|e| panic!("{e}"));
    let check = knee::check_mounting(&thigh, &shank, &cal, &params).unwrap_or_else(|e| panic!("{e}"));
    let fitted = check.windows.iter().filter(|w| w.axis_change_deg.is_some()).count();
    let [a, b] = check.max_axis_change_deg().unwrap();
    eprintln!("as recorded: {} ({fitted} windows fitted)", check.summary());
    assert!(fitted >= 3 && a < 1.5 && b < 1.5, "{check:?}");
    assert!(check.warnings(&params).is_empty(), "{:?}", check.warnings(&params));
    // Turned by 10° about a line across its axis: it reads Rᵀ·v from then on.
    let turn = rot(normalize([0.9, -0.3, 0.0]), 10f64.to_radians());
    let back = |v: [f64; 3]| [0, 1, 2].map(|j| (0..3).map(|i| turn[i][j] * v[i]).sum::<f64>());
    let from = tr.t_s.partition_point(|&t| t < t_turn);
    let (mut g3, mut a3, mut u3) = (g2.clone(), a2.clone(), u2.clone());
    for i in from..tr.t_s.len() {
        (g3[i], a3[i], u3[i]) = (back(g2[i]), back(a2[i]), back(u2[i]));
    }
    let moved = ImuRecording { t_s: &tr.t_s, gyro_rad_s: &g3, accel_m_s2: &a3, up: &u3 };
    let check = knee::check_mounting(&thigh, &moved, &cal, &params).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("turned: {}", check.summary());
    let warnings = check.warnings(&params);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("the shank unit may have moved"), "{}", warnings[0]);
    for w in check.windows.iter().filter(|w| w.window_s[0] > t_turn) {
        if let Some([_, s]) = w.axis_change_deg {
            assert!((s - 10.0).abs() < 1.5, "{w:?}");
        }
    }
}
