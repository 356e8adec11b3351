//! Simulated recordings through the IMUL logger model and back through the decoder.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel_sdlog::{DecodeOptions, LogInput, decode_logs, read_unit};
use kneel_sim::{ImulOptions, SimConfig, simulate, to_imul};

#[test]
fn imul_logs_decode_back_to_the_simulated_samples() {
    let mut cfg = SimConfig::walking(5.0, 30.0, 41);
    cfg.shank.rate_error = 0.012;
    let rec = simulate(&cfg).unwrap();
    let opts = ImulOptions::default();
    let logs = to_imul(&rec, &opts).unwrap();
    for (name, logged, stream, clock, unit) in [
        (
            "thigh",
            &logs.thigh,
            &rec.thigh,
            opts.thigh_clock,
            &cfg.thigh,
        ),
        (
            "shank",
            &logs.shank,
            &rec.shank,
            opts.shank_clock,
            &cfg.shank,
        ),
    ] {
        let u = read_unit(name, &logged.bytes, &DecodeOptions::default()).unwrap();
        assert_eq!(u.stream.len(), stream.len(), "{name}");
        assert_eq!(u.stream.label, unit.label);
        assert_eq!(logged.truth.true_t_s, stream.t_s);
        // Quantisation: half a count of the full-scale calibration, plus f32 rounding.
        let (g_lsb, a_lsb) = (
            unit.errors.gyro_range_rad_s / 32767.0,
            unit.errors.accel_range_m_s2 / 32767.0,
        );
        let tick_s = 1.0 / f64::from(clock.tick_hz);
        for i in 0..stream.len() {
            for k in 0..3 {
                assert!(
                    (u.stream.gyro_rad_s[i][k] - stream.gyro_rad_s[i][k]).abs()
                        <= 0.5 * g_lsb * 1.001 + 1e-6,
                    "{name} {i} gyro"
                );
                assert!(
                    (u.stream.accel_m_s2[i][k] - stream.accel_m_s2[i][k]).abs()
                        <= 0.5 * a_lsb * 1.001 + 1e-6,
                    "{name} {i} accel"
                );
            }
            // Local time from the unit's own clock (up to the tick resolution and the
            // decoder's choice of time origin).
            let local = clock.local_s(stream.t_s[i]) - clock.local_s(stream.t_s[0]);
            assert!(
                (u.stream.t_s[i] - u.stream.t_s[0] - local).abs() <= 2.0 * tick_s,
                "{name} {i} time"
            );
        }
    }
    // Both logs together: the sync trains align the shank unit on the thigh unit's clock.
    let inputs = [
        LogInput {
            file: "thigh.imul",
            bytes: &logs.thigh.bytes,
        },
        LogInput {
            file: "shank.imul",
            bytes: &logs.shank.bytes,
        },
    ];
    let aligned = decode_logs(&inputs, &DecodeOptions::default()).unwrap();
    assert!(!aligned.report.data_loss, "{}", aligned.report.to_json());
    let map = aligned.report.units[1].clock_map;
    let (a, _) = opts.thigh_clock.map_from(&opts.shank_clock);
    assert!(
        (map.a - a).abs() < 2e-6,
        "clock map a = {}, expected {a}",
        map.a
    );
    assert!(aligned.report.units[1].sync.trains >= 2);
}

#[test]
fn write_imul_writes_both_logs() {
    let rec = simulate(&SimConfig::walking(2.0, 6.0, 42)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let logs = kneel_sim::write_imul(&rec, &ImulOptions::default(), dir.path()).unwrap();
    assert_eq!(
        std::fs::read(dir.path().join("thigh.imul")).unwrap(),
        logs.thigh.bytes
    );
    assert_eq!(
        std::fs::read(dir.path().join("shank.imul")).unwrap(),
        logs.shank.bytes
    );
    assert_eq!(&logs.thigh.bytes[..4], b"IMUL");
    // A too-long label cannot go into an IMUL header.
    let mut cfg = SimConfig::walking(2.0, 6.0, 42);
    cfg.thigh.label = "A_VERY_LONG_UNIT_LABEL".into();
    let e = to_imul(&simulate(&cfg).unwrap(), &ImulOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("thigh.label") && e.contains("16 bytes"), "{e}");
}
