//! The files of DESIGN §4: IMU CSVs, truth CSV, calibration JSON.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use std::path::Path;

use kneel_sdlog::{CsvUnits, ImuStream};
use kneel_sim::{SimConfig, simulate, write_calibration_json, write_recording, write_truth_csv};

#[test]
fn recording_files_round_trip() {
    let rec = simulate(&SimConfig::walking(4.0, 8.0, 31)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    write_recording(&rec, &out).unwrap();
    for name in [
        "thigh.csv",
        "shank.csv",
        "truth.csv",
        "heel_strikes.csv",
        "calibration.json",
        "config.json",
    ] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    let thigh = ImuStream::read_csv(&out.join("thigh.csv"), CsvUnits::default()).unwrap();
    let shank = ImuStream::read_csv(&out.join("shank.csv"), CsvUnits::default()).unwrap();
    assert_eq!(
        (
            thigh.t_s.clone(),
            thigh.gyro_rad_s.clone(),
            thigh.accel_m_s2.clone(),
            thigh.flags.clone()
        ),
        (
            rec.thigh.t_s.clone(),
            rec.thigh.gyro_rad_s.clone(),
            rec.thigh.accel_m_s2.clone(),
            rec.thigh.flags.clone()
        )
    );
    assert_eq!(shank.accel_m_s2, rec.shank.accel_m_s2);
    assert_eq!(thigh.label, "thigh");

    let truth = std::fs::read_to_string(out.join("truth.csv")).unwrap();
    let mut lines = truth.lines();
    assert_eq!(
        lines.next(),
        Some("t,knee_deg,speed_mph,up1_x,up1_y,up1_z,up2_x,up2_y,up2_z")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), rec.truth.len());
    for i in [0, 999, 1000, 1500, rows.len() - 1] {
        let r = &rows[i];
        let u1 = rec.truth.up_thigh[i];
        let u2 = rec.truth.up_shank[i];
        assert_eq!(
            r,
            &vec![
                rec.truth.t_s[i],
                rec.truth.knee_deg[i],
                rec.truth.speed_mph[i],
                u1[0],
                u1[1],
                u1[2],
                u2[0],
                u2[1],
                u2[2]
            ]
        );
    }
    assert_eq!(rows[0][2], 0.0);
    assert_eq!(rows[1500][2], 4.0);

    let cal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("calibration.json")).unwrap())
            .unwrap();
    let keys: Vec<&String> = cal.as_object().unwrap().keys().collect();
    let mut sorted = keys.clone();
    sorted.sort();
    assert_eq!(sorted, ["hinge_shank", "hinge_thigh", "knee0_deg", "m12_0"]);
    // Row-major: m12_0[i][j] is row i, column j, mapping thigh-IMU to shank-IMU coordinates.
    for i in 0..3 {
        for j in 0..3 {
            assert_eq!(
                cal["m12_0"][i][j].as_f64().unwrap(),
                rec.calibration.m12_0[i][j]
            );
        }
    }
    let back: kneel_sim::TrueCalibration = serde_json::from_value(cal).unwrap();
    assert_eq!(back, rec.calibration);

    let cfg: SimConfig =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(cfg, rec.config);
    assert_eq!(simulate(&cfg).unwrap(), rec);
}

#[test]
fn writers_work_on_any_writer_and_report_io_errors_with_the_path() {
    let rec = simulate(&SimConfig::walking(1.0, 3.0, 32)).unwrap();
    let mut buf = Vec::new();
    write_truth_csv(&rec.truth, &mut buf).unwrap();
    assert_eq!(
        String::from_utf8(buf).unwrap().lines().count(),
        rec.truth.len() + 1
    );
    let mut buf = Vec::new();
    write_calibration_json(&rec.calibration, &mut buf).unwrap();
    assert!(
        String::from_utf8(buf)
            .unwrap()
            .contains("\"knee0_deg\": 0.0")
    );

    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let err = write_recording(&rec, &blocker.join("sub"))
        .unwrap_err()
        .to_string();
    assert!(err.contains(&*blocker.to_string_lossy()), "{err}");
}

#[test]
fn a_partial_config_fills_in_the_defaults() {
    let cfg: SimConfig = serde_json::from_str(r#"{ "seed": 9, "segments": [{ "speed_mph": 2.5, "duration_s": 30 }], "path": { "kind": "circle", "radius_m": 3.0, "left": true } }"#).unwrap();
    assert_eq!(cfg.seed, 9);
    assert_eq!(cfg.rate_hz, 100.0);
    assert_eq!(cfg.standing_s, 10.0);
    assert_eq!(cfg.thigh.label, "THIGH");
    assert_eq!(cfg.shank.label, "SHANK");
    assert_eq!(cfg.duration_s(), 40.0);
    assert!(Path::new("x").is_relative());
    assert_eq!(SimConfig::default(), SimConfig::paper_protocol(1));
    assert_eq!(SimConfig::default().duration_s(), 310.0);
    // Typos are errors, not silently ignored.
    let e = serde_json::from_str::<SimConfig>(r#"{ "sed": 9 }"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("sed"), "{e}");
    let e = serde_json::from_str::<SimConfig>(
        r#"{ "thigh": { "errors": { "gyro_noise_std": 0.1 } } }"#,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("gyro_noise_std"), "{e}");
    let e = serde_json::from_str::<SimConfig>(
        r#"{ "path": { "kind": "circle", "radius": 3.0, "left": true } }"#,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("radius"), "{e}");
}
