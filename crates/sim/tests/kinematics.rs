//! The simulated gyro and accelerometer are consistent with the true motion.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel_sim::{LegModel, Path, SimConfig, Slip, simulate};
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

fn mat(r: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| r[i][j])
}

fn quat(r: &[[f64; 3]; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(mat(r)))
}

/// `q̇ = ½·q ⊗ (0, ω)` for a body-frame rate ω.
fn qdot(q: &Quaternion<f64>, w: &[f64; 3]) -> Quaternion<f64> {
    q * Quaternion::new(0.0, w[0], w[1], w[2]) * 0.5
}

/// RK4 over steps of 2h using the gyro samples at t, t + h, t + 2h; returns the largest
/// angle (degrees) between the integrated and the true orientation, checked every 100 steps.
fn integration_error_deg(gyro: &[[f64; 3]], rot: &[[[f64; 3]; 3]], h_s: f64, start: usize) -> f64 {
    let mut q = *quat(&rot[start]).quaternion();
    let big_h = 2.0 * h_s;
    let mut worst = 0.0_f64;
    let mut k = start;
    let mut steps = 0;
    while k + 2 < gyro.len() {
        let (w0, w1, w2) = (&gyro[k], &gyro[k + 1], &gyro[k + 2]);
        let k1 = qdot(&q, w0);
        let k2 = qdot(&(q + k1 * (big_h / 2.0)), w1);
        let k3 = qdot(&(q + k2 * (big_h / 2.0)), w1);
        let k4 = qdot(&(q + k3 * big_h), w2);
        q += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (big_h / 6.0);
        q = q.normalize();
        k += 2;
        steps += 1;
        if steps % 100 == 0 || k + 2 >= gyro.len() {
            let truth = quat(&rot[k]);
            let err = UnitQuaternion::from_quaternion(q)
                .angle_to(&truth)
                .to_degrees();
            worst = worst.max(err);
        }
    }
    worst
}

#[test]
fn integrating_the_noise_free_gyro_reproduces_the_true_orientation() {
    // Walking, running, and walking on a circle (heading turning); 60 s of gait each, 1 kHz.
    let mut circle = SimConfig::walking(3.0, 60.0, 3);
    circle.path = Path::Circle {
        radius_m: 4.0,
        left: true,
    };
    let mut turns = SimConfig::walking(4.0, 60.0, 9);
    turns.path = Path::Turns {
        turn_deg: -90.0,
        interval_s: 7.0,
        turn_s: 1.5,
    };
    // Both units turning on their segments part-way through: the gyro sees the turns.
    let mut slips = SimConfig::walking(3.0, 60.0, 4);
    slips.shank.slip = Some(Slip { at_s: 20.0, duration_s: 0.3, angle_deg: 10.0, axis: [0.0, 0.0, 1.0] });
    slips.thigh.slip = Some(Slip { at_s: 40.0, duration_s: 0.5, angle_deg: -25.0, axis: [0.3, 1.0, 0.2] });
    for (name, mut cfg) in [
        ("walk 3 mph", SimConfig::walking(3.0, 60.0, 1)),
        ("slips", slips),
        ("run 5 mph", SimConfig::walking(5.0, 60.0, 2)),
        ("circle", circle),
        ("turns", turns),
    ] {
        cfg = cfg.with_ideal_sensors();
        cfg.rate_hz = 1000.0;
        cfg.standing_s = 1.0;
        let rec = simulate(&cfg).unwrap();
        let t = &rec.truth;
        assert!(t.t_s.last().copied().unwrap_or(0.0) > 60.9);
        for (unit, stream, rot) in [
            ("thigh", &rec.thigh, &t.rot_thigh),
            ("shank", &rec.shank, &t.rot_shank),
        ] {
            assert_eq!(
                stream.gyro_rad_s,
                if unit == "thigh" {
                    t.gyro_thigh_rad_s.clone()
                } else {
                    t.gyro_shank_rad_s.clone()
                }
            );
            let err = integration_error_deg(&stream.gyro_rad_s, rot, 1.0 / cfg.rate_hz, 0);
            eprintln!("{name} {unit}: integrated gyro vs truth after 60 s: {err:.1e}°");
            assert!(
                err < 0.01,
                "{name} {unit}: integrated orientation off by {err}° over 60 s"
            );
        }
    }
}

#[test]
fn integrating_the_specific_force_reproduces_the_true_velocity() {
    // a = R·f − g·e_z must integrate to the sensor's velocity: this checks the tangential and
    // centripetal terms of the lever arm and the path acceleration, including turning.
    for path in [
        Path::Circle {
            radius_m: 6.0,
            left: false,
        },
        Path::Turns {
            turn_deg: 120.0,
            interval_s: 4.0,
            turn_s: 1.0,
        },
    ] {
        let mut cfg = SimConfig::walking(5.0, 20.0, 4);
        cfg.path = path;
        cfg.standing_s = 1.0;
        let model = LegModel::new(&cfg).unwrap();
        let g = cfg.gravity_m_s2;
        let h_s = 1e-3;
        let accel = |t: f64, thigh: bool| {
            let s = model.state(t);
            let s = if thigh { s.thigh } else { s.shank };
            (
                s.rot_sensor_to_inertial * s.accel_m_s2 - Vector3::new(0.0, 0.0, g),
                s.velocity_m_s,
            )
        };
        for thigh in [true, false] {
            let (t0, t1) = (0.5, 12.0);
            let mut v = accel(t0, thigh).1;
            let mut t = t0;
            let mut worst = 0.0_f64;
            // Simpson over [t, t + 2h].
            while t + 2.0 * h_s <= t1 + 1e-12 {
                let (a0, _) = accel(t, thigh);
                let (a1, _) = accel(t + h_s, thigh);
                let (a2, v2) = accel(t + 2.0 * h_s, thigh);
                v += (a0 + a1 * 4.0 + a2) * (h_s / 3.0);
                t += 2.0 * h_s;
                worst = worst.max((v - v2).norm());
            }
            assert!(
                worst < 1e-6,
                "{path:?} thigh={thigh}: velocity from the accelerometer off by {worst} m/s"
            );
            // The sensor really moves: the walking speed is there.
            assert!(accel(t1, thigh).1.norm() > 1.0);
        }
    }
}

#[test]
fn periodic_turns_change_the_heading_by_the_turn_angle() {
    let mut cfg = SimConfig::walking(3.0, 40.0, 10);
    cfg.path = Path::Turns {
        turn_deg: 90.0,
        interval_s: 10.0,
        turn_s: 2.0,
    };
    let model = LegModel::new(&cfg).unwrap();
    // Gait starts at 10 s; turn j starts at 10 + 10·j s and lasts 2 s.
    for (t, deg) in [
        (5.0, 0.0),
        (19.9, 0.0),
        (21.0, 45.0),
        (22.0, 90.0),
        (29.0, 90.0),
        (32.5, 180.0),
        (45.0, 270.0),
    ] {
        let h = model.state(t).heading_rad.to_degrees();
        assert!(
            (h - deg).abs() < 1e-9,
            "t = {t}: heading {h}°, expected {deg}°"
        );
    }
}

#[test]
fn a_noise_free_still_accelerometer_reads_g_up() {
    let cfg = SimConfig::paper_protocol(5).with_ideal_sensors();
    let rec = simulate(&cfg).unwrap();
    let (start_s, end_s) = rec.standing_window_s;
    assert_eq!((start_s, end_s), (0.0, 10.0));
    let g = cfg.gravity_m_s2;
    let mut n = 0;
    for (i, &t) in rec.truth.t_s.iter().enumerate() {
        if t > end_s {
            break;
        }
        for (stream, up) in [
            (&rec.thigh, rec.truth.up_thigh[i]),
            (&rec.shank, rec.truth.up_shank[i]),
        ] {
            for k in 0..3 {
                assert!(
                    (stream.accel_m_s2[i][k] - g * up[k]).abs() < 1e-9,
                    "t = {t}: accel {:?} vs g·up {:?}",
                    stream.accel_m_s2[i],
                    up
                );
                assert!(stream.gyro_rad_s[i][k].abs() < 1e-12);
            }
        }
        n += 1;
    }
    assert_eq!(n, 1001);
    // And the gait has started right after: the shank moves.
    let i = rec.truth.t_s.iter().position(|&t| t >= 13.0).unwrap();
    assert!(
        rec.shank.gyro_rad_s[i..i + 200]
            .iter()
            .any(|w| w[1].abs() + w[2].abs() > 0.5)
    );
}

#[test]
fn speed_transitions_have_no_acceleration_spikes() {
    // With C² blends, the sample-to-sample change of the noise-free specific force inside a
    // speed transition stays within what the steady gaits on either side show.
    let mut cfg = SimConfig::paper_protocol(6).with_ideal_sensors();
    cfg.rate_hz = 1000.0;
    cfg.segments.truncate(0);
    for speed in [2.0, 3.0, 4.0, 5.0] {
        cfg.segments.push(kneel_sim::SpeedSegment {
            speed_mph: speed,
            duration_s: 12.0,
        });
    }
    let rec = simulate(&cfg).unwrap();
    let jump = |from_s: f64, to_s: f64, s: &kneel_sdlog::ImuStream| {
        let mut worst = 0.0_f64;
        for i in 1..s.len() {
            if s.t_s[i] >= from_s && s.t_s[i] < to_s {
                let d = Vector3::from(s.accel_m_s2[i]) - Vector3::from(s.accel_m_s2[i - 1]);
                worst = worst.max(d.norm());
            }
        }
        worst
    };
    for stream in [&rec.thigh, &rec.shank] {
        // Segment k starts at 10 + 12(k − 1); the transition lasts 3 s.
        for k in 2..=4 {
            let b = 10.0 + 12.0 * (k as f64 - 1.0);
            let before = jump(b - 9.0, b, stream);
            let after = jump(b + 3.0, b + 12.0, stream);
            let during = jump(b, b + 3.0, stream);
            assert!(
                during <= 1.2 * before.max(after),
                "{} transition {k}: {during} vs steady {before} / {after}",
                stream.label
            );
        }
    }
}

#[test]
fn a_circle_turns_the_heading_at_speed_over_radius() {
    // R = Rz(ψ)·B(t) with the same gait B on the treadmill and on the circle, so the vertical
    // angular velocity (up·ω_b) differs by exactly ψ̇ = v / r at every instant. (Its own mean on
    // the treadmill is not zero: periodic non-commuting rotations have a geometric drift.)
    let radius_m = 5.0;
    let tread = simulate(&SimConfig::walking(3.0, 40.0, 8).with_ideal_sensors()).unwrap();
    let mut cfg = SimConfig::walking(3.0, 40.0, 8).with_ideal_sensors();
    cfg.path = Path::Circle {
        radius_m,
        left: true,
    };
    let circle = simulate(&cfg).unwrap();
    let expected = 3.0 * kneel_sim::M_S_PER_MPH / radius_m;
    let vertical = |up: &[f64; 3], w: &[f64; 3]| Vector3::from(*up).dot(&Vector3::from(*w));
    let mut n = 0;
    for i in 0..circle.truth.len() {
        let t = circle.truth.t_s[i];
        let d_thigh = vertical(&circle.truth.up_thigh[i], &circle.truth.gyro_thigh_rad_s[i])
            - vertical(&tread.truth.up_thigh[i], &tread.truth.gyro_thigh_rad_s[i]);
        let d_shank = vertical(&circle.truth.up_shank[i], &circle.truth.gyro_shank_rad_s[i])
            - vertical(&tread.truth.up_shank[i], &tread.truth.gyro_shank_rad_s[i]);
        if t >= cfg.standing_s + cfg.onset_s {
            assert!(
                (d_thigh - expected).abs() < 1e-9 && (d_shank - expected).abs() < 1e-9,
                "t = {t}: turn rate {d_thigh} / {d_shank}, expected {expected}"
            );
            n += 1;
        } else if t <= cfg.standing_s {
            assert!(d_thigh.abs() < 1e-12 && d_shank.abs() < 1e-12);
        }
    }
    assert!(n > 3000);
    // The knee does not care where the subject walks.
    assert_eq!(circle.truth.knee_deg, tread.truth.knee_deg);
}

/// A slip turns the unit's frame by its angle about its axis in the segment's frame, from its
/// end on; before it the unit is as mounted; the truth's calibration is the one before.
#[test]
fn a_slip_turns_the_unit_on_its_segment() {
    let plain = SimConfig::walking(3.0, 30.0, 5);
    let mut slipped = plain.clone();
    slipped.shank.slip = Some(Slip { at_s: 15.0, duration_s: 0.5, angle_deg: 12.0, axis: [0.0, 0.0, 1.0] });
    let (a, b) = (LegModel::new(&plain).unwrap(), LegModel::new(&slipped).unwrap());
    assert_eq!(a.calibration(), b.calibration());
    let m = b.mount_shank();
    let expected = m.transpose() * Rotation3::from_axis_angle(&Vector3::z_axis(), 12f64.to_radians()).matrix() * m;
    for t in [3.0, 14.9, 15.6, 20.0, 29.0] {
        let (sa, sb) = (a.state(t), b.state(t));
        assert_eq!(sa.knee_rad, sb.knee_rad);
        assert_eq!(sa.thigh.rot_sensor_to_inertial, sb.thigh.rot_sensor_to_inertial);
        // The slipped frame against the mounted one: R_b = R_a·Mᵀ·R_slip·M.
        let rel = sa.shank.rot_sensor_to_inertial.transpose() * sb.shank.rot_sensor_to_inertial;
        let want = if t < 15.0 { Matrix3::identity() } else { expected };
        assert!((rel - want).norm() < 1e-12, "t = {t}: {rel} vs {want}");
    }
    for bad in [
        Slip { duration_s: 0.0, ..Slip::default() },
        Slip { angle_deg: 200.0, ..Slip::default() },
        Slip { axis: [0.0; 3], ..Slip::default() },
        Slip { at_s: -1.0, ..Slip::default() },
    ] {
        let mut cfg = plain.clone();
        cfg.thigh.slip = Some(bad);
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("thigh.slip."), "{e}");
    }
}
