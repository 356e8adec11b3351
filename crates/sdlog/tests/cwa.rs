//! The CWA reader against the real AX3 / AX6 samples and their references decoded by an
//! independent reader (scikit-digital-health), and against damaged copies of them.

use std::path::PathBuf;

use kneel_sdlog::cwa::{self, CwaError, DeviceType, SECTOR_BYTES};
use proptest::prelude::*;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cwa")
}

/// The bytes of a shared sample, or None (with a printed reason) when the data is absent.
fn sample(name: &str) -> Option<Vec<u8>> {
    let path = data_dir().join(name);
    match std::fs::read(&path) {
        Ok(b) => Some(b),
        Err(e) => {
            eprintln!(
                "skipping: shared CWA sample {} not readable ({e})",
                path.display()
            );
            None
        }
    }
}

/// Reference rows: every column as f64.
fn reference(name: &str) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
    let path = data_dir().join(name);
    let mut reader = match csv::Reader::from_path(&path) {
        Ok(r) => r,
        Err(e) => {
            eprintln!(
                "skipping: shared CWA reference {} not readable ({e})",
                path.display()
            );
            return None;
        }
    };
    let headers: Vec<String> = reader.headers().ok()?.iter().map(str::to_string).collect();
    let mut rows = Vec::new();
    for (line, rec) in reader.records().enumerate() {
        let rec = rec.unwrap_or_else(|e| panic!("{name}: line {}: {e}", line + 2));
        let row: Vec<f64> = rec
            .iter()
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .unwrap_or_else(|e| panic!("{name}: line {}: {v:?}: {e}", line + 2))
            })
            .collect();
        rows.push(row);
    }
    Some((headers, rows))
}

/// Equal to the reference's printed precision (it prints about 7 significant digits).
fn close(found: f64, expected: f64) -> bool {
    (found - expected).abs() <= 1e-6 * expected.abs().max(1.0)
}

fn col(headers: &[String], name: &str) -> usize {
    headers
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("reference has no column {name}"))
}

/// Compare a decoded log with its reference, sample by sample.
fn check_against_reference(
    log: &cwa::CwaLog,
    headers: &[String],
    rows: &[Vec<f64>],
    has_gyro: bool,
) {
    assert_eq!(log.len(), rows.len(), "sample count");
    let period_s = 1.0 / log.header.nominal_rate_hz;
    let (it, iax) = (col(headers, "time_unix_s"), col(headers, "ax_g"));
    let itemp = col(headers, "temperature_c");
    let mut worst_dt_s: f64 = 0.0;
    for (i, row) in rows.iter().enumerate() {
        for k in 0..3 {
            assert!(
                close(log.accel_g[i][k], row[iax + k]),
                "sample {i} accel[{k}]: {} vs {}",
                log.accel_g[i][k],
                row[iax + k]
            );
        }
        if has_gyro {
            let igx = col(headers, "gx_dps");
            let g = log.gyro_dps.as_ref().expect("an AX6 log has gyro")[i];
            for k in 0..3 {
                assert!(
                    close(g[k], row[igx + k]),
                    "sample {i} gyro[{k}]: {} vs {}",
                    g[k],
                    row[igx + k]
                );
            }
        }
        assert!(
            (log.temperature_c[i] - row[itemp]).abs() <= 0.006,
            "sample {i} temperature"
        );
        worst_dt_s = worst_dt_s.max((log.time_unix_s[i] - row[it]).abs());
    }
    assert!(
        worst_dt_s <= 1.5 * period_s,
        "time differs from the reference by up to {worst_dt_s} s (> 1.5 periods of {period_s} s)"
    );
    eprintln!(
        "worst time difference {:.2} sample periods",
        worst_dt_s / period_s
    );
}

#[test]
fn ax6_sample_matches_reference() {
    let (Some(bytes), Some((headers, rows))) =
        (sample("ax6_sample.cwa"), reference("ax6_reference.csv"))
    else {
        return;
    };
    let log = cwa::decode(&bytes, true).expect("the AX6 sample is intact");
    assert_eq!(log.header.device_type, DeviceType::Ax6);
    assert_eq!(log.header.nominal_rate_hz, 100.0);
    assert_eq!(log.header.accel_range_g, 16.0);
    assert_eq!(log.header.gyro_range_dps, Some(2000.0));
    assert_eq!(log.header.firmware, 53);
    assert_eq!(log.stats.blocks_read, 259);
    assert!(log.stats.fractional_timestamps);
    assert!(!log.stats.data_loss(), "{:?}", log.stats);
    let rate = log.stats.measured_rate_hz.expect("a measured rate");
    assert!(
        (rate - 98.39).abs() < 0.05,
        "measured rate {rate} Hz, README says 98.39"
    );
    check_against_reference(&log, &headers, &rows, true);

    // The gyro peaks at about 1240 °/s in this recording.
    let peak = log
        .gyro_dps
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!((1200.0..1300.0).contains(&peak), "gyro peak {peak} °/s");

    let stream = log.to_stream();
    stream.validate().expect("a usable time axis");
    assert_eq!(stream.len(), rows.len());
    assert_eq!(stream.t_s[0], 0.0);
    assert!((stream.accel_m_s2[5][2] - log.accel_g[5][2] * 9.80665).abs() < 1e-12);
    assert!(
        (stream.gyro_rad_s[5][0]
            - log
                .gyro_dps
                .as_ref()
                .map_or(f64::NAN, |g| g[5][0])
                .to_radians())
        .abs()
            < 1e-12
    );
    let median_dt_s = stream.median_dt_s().expect("many samples");
    assert!(
        (1.0 / median_dt_s - rate).abs() < 1.0,
        "median step {median_dt_s} s"
    );
}

#[test]
fn ax3_sample_matches_reference() {
    let (Some(bytes), Some((headers, rows))) =
        (sample("ax3_sample.cwa"), reference("ax3_reference.csv"))
    else {
        return;
    };
    let log = cwa::decode(&bytes, true).expect("the AX3 sample is intact");
    assert_eq!(log.header.device_type, DeviceType::Ax3);
    assert_eq!(log.header.nominal_rate_hz, 200.0);
    assert_eq!(log.header.accel_range_g, 8.0);
    assert_eq!(log.header.gyro_range_dps, None);
    assert_eq!(log.header.firmware, 45);
    assert_eq!(log.stats.blocks_read, 490);
    assert!(log.gyro_dps.is_none());
    assert!(!log.stats.data_loss(), "{:?}", log.stats);
    check_against_reference(&log, &headers, &rows, false);
    let stream = log.to_stream();
    stream.validate().expect("a usable time axis");
    assert!(
        stream.gyro_rad_s.iter().flatten().all(|v| v.is_nan()),
        "an AX3 has no gyro"
    );
    assert_eq!(stream.label, log.header.device_id.to_string());
}

/// The data-block offsets of a file (after its header).
fn block_offsets(bytes: &[u8]) -> Vec<usize> {
    let header = cwa::parse_header(bytes).expect("a header");
    (header.header_bytes..bytes.len())
        .step_by(SECTOR_BYTES)
        .filter(|o| o + SECTOR_BYTES <= bytes.len())
        .collect()
}

#[test]
fn flipped_bytes_are_checksum_failures() {
    let Some(mut bytes) = sample("ax6_sample.cwa") else {
        return;
    };
    let blocks = block_offsets(&bytes);
    let hit = [blocks[3], blocks[100]];
    for &o in &hit {
        bytes[o + 200] ^= 0x40;
    }
    let log = cwa::decode(&bytes, false).expect("lossy decoding goes on");
    assert_eq!(log.stats.checksum_failures, hit.map(|o| o as u64).to_vec());
    assert_eq!(log.stats.blocks_read, blocks.len() - 2);
    assert_eq!(log.len(), (blocks.len() - 2) * 40);
    // Each skipped block leaves a one-block gap in the sequence ids.
    assert_eq!(log.stats.sequence_gaps.len(), 2);
    assert!(
        log.stats
            .sequence_gaps
            .iter()
            .all(|g| g.missing_blocks == 1)
    );
    let g = &log.stats.sequence_gaps[0];
    let gap_s = g.end_unix_s - g.start_unix_s;
    assert!(
        (0.39..0.43).contains(&gap_s),
        "a missing 40-sample block at ~98 Hz spans ~0.41 s, found {gap_s} s"
    );
    assert!(log.stats.data_loss());
    log.to_stream().validate().expect("a usable time axis");

    match cwa::decode(&bytes, true) {
        Err(CwaError::Checksum { offset, sum }) => {
            assert_eq!(offset, hit[0] as u64);
            assert_ne!(sum, 0);
        }
        other => panic!("expected a checksum error, found {other:?}"),
    }
}

#[test]
fn removed_sector_is_a_sequence_gap() {
    let Some(bytes) = sample("ax3_sample.cwa") else {
        return;
    };
    let blocks = block_offsets(&bytes);
    let cut = blocks[50];
    let mut damaged = bytes[..cut].to_vec();
    damaged.extend_from_slice(&bytes[cut + SECTOR_BYTES..]);
    let log = cwa::decode(&damaged, false).expect("lossy decoding goes on");
    assert_eq!(log.stats.sequence_gaps.len(), 1);
    let gap = &log.stats.sequence_gaps[0];
    assert_eq!(gap.missing_blocks, 1);
    assert_eq!(gap.missing_samples, 120);
    assert_eq!(gap.offset, cut as u64);
    assert_eq!(gap.sequence_id, gap.after_sequence_id + 2);
    // 120 samples at ~200 Hz are missing: the times on either side keep their true spacing.
    let gap_s = gap.end_unix_s - gap.start_unix_s;
    assert!((0.55..0.66).contains(&gap_s), "gap of {gap_s} s");
    assert_eq!(log.len(), (blocks.len() - 1) * 120);

    match cwa::decode(&damaged, true) {
        Err(CwaError::SequenceGap {
            offset,
            expected,
            found,
        }) => {
            assert_eq!(offset, cut as u64);
            assert_eq!(found, expected + 1);
        }
        other => panic!("expected a sequence-gap error, found {other:?}"),
    }
}

#[test]
fn duplicated_sector_is_counted_once() {
    let Some(bytes) = sample("ax6_sample.cwa") else {
        return;
    };
    let blocks = block_offsets(&bytes);
    let at = blocks[10];
    let mut damaged = bytes[..at + SECTOR_BYTES].to_vec();
    damaged.extend_from_slice(&bytes[at..]);
    let log = cwa::decode(&damaged, false).expect("lossy decoding goes on");
    assert_eq!(log.stats.duplicates, vec![(at + SECTOR_BYTES) as u64]);
    assert_eq!(log.stats.blocks_read, blocks.len());
    assert!(log.stats.sequence_gaps.is_empty());
    let intact = cwa::decode(&bytes, true).expect("intact");
    assert_eq!(log.accel_g, intact.accel_g);
    assert_eq!(log.time_unix_s, intact.time_unix_s);

    assert!(
        matches!(cwa::decode(&damaged, true), Err(CwaError::Duplicate { offset, .. }) if offset == (at + SECTOR_BYTES) as u64)
    );
}

#[test]
fn file_cut_short_is_truncated() {
    let Some(bytes) = sample("ax6_sample.cwa") else {
        return;
    };
    let blocks = block_offsets(&bytes);
    let cut = blocks[200] + 300;
    let log = cwa::decode(&bytes[..cut], false).expect("lossy decoding goes on");
    assert!(log.stats.truncated);
    assert_eq!(log.stats.trailing_bytes, 300);
    assert_eq!(log.stats.blocks_read, 200);
    assert!(log.stats.data_loss());
    match cwa::decode(&bytes[..cut], true) {
        Err(CwaError::Truncated {
            offset,
            expected,
            found,
        }) => {
            assert_eq!(
                (offset, expected, found),
                (blocks[200] as u64, SECTOR_BYTES, 300)
            );
        }
        other => panic!("expected a truncation error, found {other:?}"),
    }
    // Cut inside the header: an error in both modes.
    assert!(matches!(
        cwa::decode(&bytes[..100], false),
        Err(CwaError::TooShort { found: 100, .. })
    ));
}

#[test]
fn erased_and_foreign_sectors_are_unknown_blocks() {
    let Some(mut bytes) = sample("ax3_sample.cwa") else {
        return;
    };
    let blocks = block_offsets(&bytes);
    let at = blocks[7];
    bytes[at..at + SECTOR_BYTES].fill(0xff);
    let log = cwa::decode(&bytes, false).expect("lossy decoding goes on");
    assert_eq!(log.stats.unknown_blocks, vec![at as u64]);
    assert!(
        matches!(cwa::decode(&bytes, true), Err(CwaError::UnknownBlock { offset, found: [0xff, 0xff] }) if offset == at as u64)
    );
}

#[test]
fn not_a_cwa_file_is_a_header_error() {
    let bytes = vec![0u8; 4096];
    assert!(matches!(
        cwa::decode(&bytes, false),
        Err(CwaError::BadHeader { .. })
    ));
    assert!(matches!(
        cwa::decode(&[], false),
        Err(CwaError::TooShort { found: 0, .. })
    ));
}

/// A minimal header with an arbitrary body: lossy decoding must never panic and what it
/// returns must be a usable stream.
fn header_prefix() -> Vec<u8> {
    let mut h = vec![0u8; 1024];
    h[0] = b'M';
    h[1] = b'D';
    h[2..4].copy_from_slice(&1020u16.to_le_bytes());
    h[4] = 0x64;
    h[35] = 0x02;
    h[36] = 0x0a;
    h
}

/// Fix a sector's checksum so that mutated fields get past it and reach the field checks.
fn fix_checksum(sector: &mut [u8]) {
    sector[510] = 0;
    sector[511] = 0;
    let sum = sector.chunks_exact(2).fold(0u16, |a, w| {
        a.wrapping_add(u16::from_le_bytes([w[0], w[1]]))
    });
    sector[510..512].copy_from_slice(&0u16.wrapping_sub(sum).to_le_bytes());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(body in proptest::collection::vec(any::<u8>(), 0..3000), strict in any::<bool>()) {
        let _ = cwa::decode(&body, strict);
        let mut bytes = header_prefix();
        bytes.extend_from_slice(&body);
        if let Ok(log) = cwa::decode(&bytes, strict) {
            prop_assert!(log.to_stream().validate().is_ok());
        }
    }

    #[test]
    fn data_blocks_with_arbitrary_fields_never_panic(
        fields in proptest::collection::vec(any::<u8>(), 30),
        payload in proptest::collection::vec(any::<u8>(), 480),
        blocks in 1usize..4,
    ) {
        let mut bytes = header_prefix();
        for k in 0..blocks {
            let mut s = [fields.as_slice(), payload.as_slice(), &[0, 0]].concat();
            s[0] = b'A';
            s[1] = b'X';
            s[10..14].copy_from_slice(&(k as u32).to_le_bytes());
            fix_checksum(&mut s);
            bytes.extend_from_slice(&s);
        }
        for strict in [false, true] {
            if let Ok(log) = cwa::decode(&bytes, strict) {
                prop_assert!(log.to_stream().validate().is_ok());
                prop_assert_eq!(log.accel_g.len(), log.time_unix_s.len());
                prop_assert_eq!(log.temperature_c.len(), log.time_unix_s.len());
            }
        }
    }
}

#[test]
fn mutations_of_the_real_file_never_panic() {
    let Some(bytes) = sample("ax6_sample.cwa") else {
        return;
    };
    // Deterministic mutations, with checksums fixed half of the time so that damaged fields
    // reach the checks behind the checksum.
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let strategy = (
        proptest::collection::vec((0usize..bytes.len(), any::<u8>()), 1..20),
        any::<bool>(),
        0usize..bytes.len(),
    );
    runner
        .run(&strategy, |(edits, fix, cut)| {
            let mut m = bytes.clone();
            for &(at, v) in &edits {
                m[at] = v;
            }
            if fix {
                for &(at, _) in &edits {
                    let start = at / SECTOR_BYTES * SECTOR_BYTES;
                    if start >= 1024 {
                        fix_checksum(&mut m[start..start + SECTOR_BYTES]);
                    }
                }
            }
            for input in [&m[..], &m[..cut]] {
                for strict in [false, true] {
                    if let Ok(log) = cwa::decode(input, strict) {
                        prop_assert!(log.to_stream().validate().is_ok());
                    }
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}
