//! The project's sign conventions, pinned on the simulator's truth (DESIGN §1, §3).

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel_sim::{LegModel, SimConfig, TrueCalibration, simulate};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

fn mat(r: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| r[i][j])
}

/// The knee angle from two `up` vectors and a calibration, DESIGN §3:
/// `u = M12_0·up1`, `w = up2`, `α = atan2(w·(h2×u), w·u − (w·h2)(h2·u))`, `knee = knee0 − α`.
/// Also returns the observability amplitude `A`.
fn closed_form_knee_deg(cal: &TrueCalibration, up1: &[f64; 3], up2: &[f64; 3]) -> (f64, f64) {
    let h2 = Vector3::from(cal.hinge_shank);
    let u = mat(&cal.m12_0) * Vector3::from(*up1);
    let w = Vector3::from(*up2);
    let y = w.dot(&h2.cross(&u));
    let x = w.dot(&u) - w.dot(&h2) * h2.dot(&u);
    (cal.knee0_deg - y.atan2(x).to_degrees(), y.hypot(x))
}

fn configs() -> Vec<(&'static str, SimConfig)> {
    vec![
        ("paper protocol", SimConfig::paper_protocol(11)),
        (
            "random mountings",
            SimConfig::paper_protocol(12).with_random_mountings(),
        ),
        ("tilted mountings", {
            let mut c = SimConfig::paper_protocol(13);
            c.thigh.mounting = kneel_sim::Mounting::AlongSegment {
                twist_max_deg: 20.0,
                tilt_max_deg: 10.0,
            };
            c.shank.mounting = kneel_sim::Mounting::AlongSegment {
                twist_max_deg: 20.0,
                tilt_max_deg: 10.0,
            };
            c
        }),
    ]
}

#[test]
fn closed_form_with_true_up_and_true_calibration_reproduces_the_knee_angle() {
    for (name, cfg) in configs() {
        let rec = simulate(&cfg).unwrap();
        let cal = rec.calibration;
        assert_eq!(cal.knee0_deg, 0.0);
        let mut worst = 0.0_f64;
        for i in 0..rec.truth.len() {
            let (knee, amplitude) =
                closed_form_knee_deg(&cal, &rec.truth.up_thigh[i], &rec.truth.up_shank[i]);
            assert!(
                amplitude > 0.3,
                "{name}: sample {i}: hinge geometry unobservable ({amplitude})"
            );
            worst = worst.max((knee - rec.truth.knee_deg[i]).abs());
        }
        assert!(worst < 1e-9, "{name}: closed form off by {worst}°");
        // Flexion is positive: the truth reaches well into flexion.
        let max = rec.truth.knee_deg.iter().cloned().fold(f64::MIN, f64::max);
        assert!(max > 60.0, "{name}: max knee {max}");
    }
}

#[test]
fn knee_truth_is_the_angle_of_the_true_relative_rotation_about_the_left_pointing_hinge() {
    for (name, cfg) in configs() {
        let rec = simulate(&cfg).unwrap();
        let cal = rec.calibration;
        let (h1, h2) = (
            Vector3::from(cal.hinge_thigh),
            Vector3::from(cal.hinge_shank),
        );
        let m12_0 = mat(&cal.m12_0);
        assert!((h1.norm() - 1.0).abs() < 1e-12 && (h2.norm() - 1.0).abs() < 1e-12);
        assert!(
            (m12_0.transpose() * m12_0 - Matrix3::identity()).norm() < 1e-12
                && (m12_0.determinant() - 1.0).abs() < 1e-12
        );
        assert!(
            (m12_0.transpose() * h2 - h1).norm() < 1e-12,
            "{name}: h1 = M12_0ᵀ·h2"
        );
        for i in (0..rec.truth.len()).step_by(7) {
            let (r1, r2) = (mat(&rec.truth.rot_thigh[i]), mat(&rec.truth.rot_shank[i]));
            // The hinge is one physical axis: the same inertial vector from both IMUs.
            assert!(
                (r1 * h1 - r2 * h2).norm() < 1e-12,
                "{name}: sample {i}: hinge axes disagree"
            );
            // M12(t) = M_ROT(t)·M12_0 with M_ROT a rotation about h2 by −knee (fixed vectors turn
            // the other way in the shank frame when the shank flexes right-handedly about h).
            let m12 = r2.transpose() * r1;
            let m_rot = m12 * m12_0.transpose();
            let expected = Rotation3::from_axis_angle(
                &Unit::new_normalize(h2),
                -rec.truth.knee_deg[i].to_radians(),
            );
            assert!(
                (m_rot - expected.matrix()).norm() < 1e-12,
                "{name}: sample {i}: relative rotation is not −knee about h2"
            );
            // The hinge points to the subject's left: on the treadmill (heading +x), left is +y.
            let h_inertial = r1 * h1;
            if rec.truth.segment[i] == 0 {
                assert!((h_inertial - Vector3::y()).norm() < 1e-12);
            } else {
                assert!(
                    h_inertial.y > 0.9,
                    "{name}: sample {i}: hinge {h_inertial:?} does not point left"
                );
            }
        }
    }
}

#[test]
fn knee_rate_is_the_difference_of_the_gyros_about_the_hinge() {
    // DESIGN §3: d(knee)/dt = h2·ω2 − h1·ω1.
    let cfg = SimConfig::paper_protocol(14).with_random_mountings();
    let model = LegModel::new(&cfg).unwrap();
    let cal = model.calibration();
    let (h1, h2) = (
        Vector3::from(cal.hinge_thigh),
        Vector3::from(cal.hinge_shank),
    );
    let mut t = 0.0;
    while t < cfg.duration_s() {
        let s = model.state(t);
        let rate = h2.dot(&s.shank.gyro_rad_s) - h1.dot(&s.thigh.gyro_rad_s);
        assert!(
            (rate - s.knee_rate_rad_s).abs() < 1e-9,
            "t = {t}: {rate} vs {}",
            s.knee_rate_rad_s
        );
        t += 0.0137;
    }
}

#[test]
fn default_mounting_puts_sensor_x_along_the_segment_pointing_up() {
    // So that pitch is −90° in Euler 321 while standing: the EKF's 321/312 switch is exercised.
    let rec = simulate(&SimConfig::paper_protocol(15)).unwrap();
    for i in 0..1000 {
        for up in [rec.truth.up_thigh[i], rec.truth.up_shank[i]] {
            assert!((up[0] - 1.0).abs() < 1e-12, "standing up = {up:?}");
        }
    }
    // The twist differs between units and seeds (random, a few degrees).
    let other = simulate(&SimConfig::paper_protocol(16)).unwrap();
    assert_ne!(rec.calibration.hinge_thigh, other.calibration.hinge_thigh);
    for h in [rec.calibration.hinge_thigh, rec.calibration.hinge_shank] {
        // The hinge (left) is sensor −z turned by at most 5° about sensor x.
        assert!(
            h[0].abs() < 1e-12 && -h[2] > 5.0_f64.to_radians().cos() - 1e-12,
            "hinge {h:?}"
        );
    }
}
