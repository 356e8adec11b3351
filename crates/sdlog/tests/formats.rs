//! The format-detecting entry point: IMUL, the real CWA samples, CSV; files (memory-mapped
//! when large) and damaged copies.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use std::io::Write;
use std::path::PathBuf;

use kneel_sdlog::imul::Header;
use kneel_sdlog::imul::logger::{self, LoggerConfig};
use kneel_sdlog::sync::ClockMethod;
use kneel_sdlog::{
    DecodeOptions, FileBytes, Format, LogInput, Mode, decode_files, decode_logs, read_unit,
};

fn cwa_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cwa")
}

fn shared(name: &str) -> Option<Vec<u8>> {
    let p = cwa_dir().join(name);
    match std::fs::read(&p) {
        Ok(b) => Some(b),
        Err(e) => {
            eprintln!("skipping: shared data {} not readable ({e})", p.display());
            None
        }
    }
}

#[test]
fn format_is_detected_by_magic() {
    assert_eq!(Format::detect(b"IMUL\x01\x00"), Format::Imul);
    assert_eq!(Format::detect(b"MD\xfc\x03"), Format::Cwa);
    assert_eq!(Format::detect(b"t,gx,gy,gz,ax,ay,az\n"), Format::Csv);
}

#[test]
fn real_cwa_decodes_through_the_entry_point_to_its_reference() {
    let (Some(ax6), Some(reference)) = (shared("ax6_sample.cwa"), shared("ax6_reference.csv"))
    else {
        return;
    };
    let u = read_unit("ax6_sample.cwa", &ax6, &DecodeOptions::default()).unwrap();
    assert_eq!(u.report.format, "cwa");
    assert!(!u.report.data_loss);
    let mut rdr = csv::Reader::from_reader(&reference[..]);
    let rows: Vec<Vec<f64>> = rdr
        .records()
        .map(|r| r.unwrap().iter().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), u.stream.len());
    let t0 = rows[0][0];
    let period = 1.0 / 100.0;
    let (mut worst_a, mut worst_g, mut worst_t) = (0.0f64, 0.0f64, 0.0f64);
    for (k, row) in rows.iter().enumerate() {
        for ax in 0..3 {
            let da = (u.stream.accel_m_s2[k][ax] - row[1 + ax] * 9.80665).abs();
            let dg = (u.stream.gyro_rad_s[k][ax] - row[4 + ax].to_radians()).abs();
            assert!(da < 1e-4, "accel {k}");
            assert!(dg < 1e-5, "gyro {k}");
            worst_a = worst_a.max(da);
            worst_g = worst_g.max(dg);
        }
        let t = u.stream.t_s[k] + u.start_unix_s.unwrap();
        worst_t = worst_t.max((t - row[0]).abs());
        assert!(
            (t - row[0]).abs() <= 1.5 * period,
            "time {k}: {t} vs {} (start {t0})",
            row[0]
        );
    }
    eprintln!(
        "AX6 vs reference: accel {worst_a:.2e} m/s², gyro {worst_g:.2e} rad/s, time {:.2} ms",
        worst_t * 1e3
    );
    assert!(
        (u.report.effective_rate_hz - 98.39).abs() < 0.5,
        "{}",
        u.report.effective_rate_hz
    );
}

#[test]
fn two_cwa_logs_need_start_time_alignment() {
    let (Some(ax6), Some(ax3)) = (shared("ax6_sample.cwa"), shared("ax3_sample.cwa")) else {
        return;
    };
    let inputs = [
        LogInput {
            file: "ax6.cwa",
            bytes: &ax6,
        },
        LogInput {
            file: "ax3.cwa",
            bytes: &ax3,
        },
    ];
    let e = decode_logs(&inputs, &DecodeOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no sync train"), "{e}");
    // The two recordings are from different days: aligned by start time they share no time.
    let e = decode_logs(
        &inputs,
        &DecodeOptions {
            align_by_start_time: true,
            ..DecodeOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("share no time"), "{e}");
    let same = [
        LogInput {
            file: "ax3.cwa",
            bytes: &ax3,
        },
        LogInput {
            file: "ax3_copy.cwa",
            bytes: &ax3,
        },
    ];
    let al = decode_logs(
        &same,
        &DecodeOptions {
            align_by_start_time: true,
            ..DecodeOptions::default()
        },
    )
    .unwrap();
    assert_eq!(al.report.units[1].clock_map.method, ClockMethod::StartTime);
    assert_eq!(al.report.units[1].clock_map.b, 0.0);
    assert_eq!(al.streams[0].len(), al.streams[1].len());
    assert!(
        al.streams[1]
            .gyro_rad_s
            .iter()
            .all(|g| g.iter().all(|v| v.is_nan())),
        "AX3 has no gyro"
    );
    assert!(al.report.warnings.iter().any(|w| w.contains("start time")));
    assert!(
        !al.report.warnings.iter().any(|w| w.contains("session id")),
        "same file, same session"
    );
    assert!(
        al.report
            .warnings
            .iter()
            .any(|w| w.contains("share the label")),
        "{:?}",
        al.report.warnings
    );
}

#[test]
fn damaged_real_cwa_gives_a_report_not_a_panic() {
    let Some(ax6) = shared("ax6_sample.cwa") else {
        return;
    };
    let sector = 512;
    let mut flipped = ax6.clone();
    for k in 0..20 {
        let i = 1024 + k * 6007 % (ax6.len() - 1024);
        flipped[i] ^= 0x5A;
    }
    let mut removed = ax6.clone();
    removed.drain(1024 + 10 * sector..1024 + 13 * sector);
    let mut duplicated = ax6.clone();
    let s = duplicated[1024 + 40 * sector..1024 + 41 * sector].to_vec();
    duplicated.splice(1024 + 41 * sector..1024 + 41 * sector, s);
    let cut = ax6[..ax6.len() - 700].to_vec();
    for (name, bytes) in [
        ("flipped", &flipped),
        ("removed", &removed),
        ("duplicated", &duplicated),
        ("cut", &cut),
    ] {
        let u = read_unit(name, bytes, &DecodeOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            u.report.data_loss,
            "{name}: damage not reported: {:?}",
            u.report.decoder
        );
        let strict = read_unit(
            name,
            bytes,
            &DecodeOptions {
                mode: Mode::Strict,
                ..DecodeOptions::default()
            },
        );
        assert!(
            strict.is_err(),
            "{name}: strict mode accepted a damaged file"
        );
    }
    let u = read_unit("removed", &removed, &DecodeOptions::default()).unwrap();
    assert!(u.report.samples_missing >= 3 * 40, "{:?}", u.report.gaps);
    let u = read_unit("duplicated", &duplicated, &DecodeOptions::default()).unwrap();
    assert_eq!(u.report.duplicates, 1);
    let u = read_unit("cut", &cut, &DecodeOptions::default()).unwrap();
    assert!(u.report.truncated);
}

#[test]
fn large_imul_files_are_memory_mapped_and_csv_files_are_read() {
    let dir = tempfile::tempdir().unwrap();
    // 40 min at 100 Hz ≈ 7.7 MB of records.
    let s = logger::smooth_motion("BIG", 100.0, 2400.0, 0.0);
    let cfg = LoggerConfig {
        header: Header {
            unit_label: "BIG".into(),
            ..Header::default()
        },
        sync: logger::start_and_end_trains(0.0, 2400.0),
        ..LoggerConfig::default()
    };
    let u = logger::log_unit(&s, &cfg).unwrap();
    let big = dir.path().join("big.imul");
    std::fs::write(&big, &u.bytes).unwrap();
    assert!(matches!(
        FileBytes::open(&big).unwrap(),
        FileBytes::Mapped(_)
    ));
    let csv_path = dir.path().join("small.csv");
    let mut f = std::fs::File::create(&csv_path).unwrap();
    writeln!(f, "t,gx,gy,gz,ax,ay,az").unwrap();
    for k in 0..500 {
        if (200..210).contains(&k) {
            continue; // a 10-sample gap
        }
        writeln!(f, "{},0,0,{},0,0,1", k as f64 * 0.01, 90.0).unwrap();
    }
    drop(f);
    assert!(matches!(
        FileBytes::open(&csv_path).unwrap(),
        FileBytes::Read(_)
    ));
    let opts = DecodeOptions {
        csv_units: kneel_sdlog::CsvUnits {
            gyro: kneel_sdlog::GyroUnit::Dps,
            accel: kneel_sdlog::AccelUnit::G,
            time: kneel_sdlog::TimeUnit::S,
        },
        ..DecodeOptions::default()
    };
    let one = decode_files(&[&big], &opts).unwrap();
    assert_eq!(one.streams[0].len(), s.len());
    assert_eq!(one.report.units[0].label, "BIG");
    let c = decode_files(&[&csv_path], &opts).unwrap();
    let r = &c.report.units[0];
    assert_eq!(r.format, "csv");
    assert_eq!(r.label, "small");
    assert_eq!(r.gaps.len(), 1);
    assert_eq!(r.gaps[0].missing, 10);
    assert!((c.streams[0].gyro_rad_s[0][2] - 90f64.to_radians()).abs() < 1e-12);
    assert!((c.streams[0].accel_m_s2[0][2] - 9.80665).abs() < 1e-12);
    // Resampled, the 10-sample gap becomes NaN + GAP; a rate is needed for that.
    let rs = decode_files(
        &[&csv_path],
        &DecodeOptions {
            rate_hz: Some(100.0),
            ..opts.clone()
        },
    )
    .unwrap();
    let gaps = rs.streams[0]
        .flags
        .iter()
        .filter(|f| f.contains(kneel_sdlog::SampleFlags::GAP))
        .count();
    assert!((9..=11).contains(&gaps), "{gaps}");
    assert!(
        rs.streams[0]
            .accel_m_s2
            .iter()
            .zip(&rs.streams[0].flags)
            .all(|(a, f)| f.contains(kneel_sdlog::SampleFlags::GAP) == a[0].is_nan())
    );
    let missing = dir.path().join("nope.imul");
    assert!(
        decode_files(&[&missing], &opts)
            .unwrap_err()
            .to_string()
            .contains("nope.imul")
    );
}

#[test]
fn short_gaps_are_interpolated_and_flagged() {
    let s = logger::smooth_motion("G", 100.0, 20.0, 0.0);
    let cfg = LoggerConfig {
        faults: vec![
            logger::Fault::Overrun { at: 500, count: 2 },
            logger::Fault::Overrun { at: 900, count: 3 },
        ],
        ..LoggerConfig::default()
    };
    let u = logger::log_unit(&s, &cfg).unwrap();
    let al = decode_logs(
        &[LogInput {
            file: "g.imul",
            bytes: &u.bytes,
        }],
        &DecodeOptions {
            rate_hz: Some(100.0),
            ..DecodeOptions::default()
        },
    )
    .unwrap();
    let r = al.report.units[0].resampled.clone().unwrap();
    // 2 missing → interpolated (2 grid samples); 3 missing → a gap (3 grid samples NaN).
    assert!((1..=3).contains(&r.interpolated_samples), "{r:?}");
    assert!((2..=4).contains(&r.gap_samples), "{r:?}");
    assert!(al.report.data_loss);
}

/// Regression: a CSV whose time axis jumps by 1e300 s made the grid length overflow (and would
/// have allocated it), and the seq counter overflow on the huge step.
#[test]
fn a_huge_time_span_is_an_error_not_an_allocation() {
    let text = "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n0.01,0,0,0,0,0,1\n1e300,0,0,0,0,0,1\n";
    let opts = DecodeOptions {
        rate_hz: Some(100.0),
        ..DecodeOptions::default()
    };
    let e = decode_logs(
        &[LogInput {
            file: "huge.csv",
            bytes: text.as_bytes(),
        }],
        &opts,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("grid would hold"), "{e}");
    let u = read_unit("huge.csv", text.as_bytes(), &DecodeOptions::default()).unwrap();
    assert_eq!(u.report.gaps.len(), 1);
}
