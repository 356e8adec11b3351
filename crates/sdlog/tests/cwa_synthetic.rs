//! The CWA reader on files built here from the format description, for the variants the real
//! samples do not cover: unpacked 3-axis samples, other scales, whole-second timestamps, the
//! oldest rate-in-offset format, reordered blocks and clock jumps. Times are checked against
//! the truth the files were built from.

use kneel_sdlog::cwa::{self, CwaError, DeviceType, SECTOR_BYTES};

/// Packed device date-time (years from 2000) of a Unix time in 2020 (whole seconds).
fn packed_time(unix_s: i64) -> u32 {
    // 2020-01-01T00:00:00Z; the tests stay within January 2020.
    const JAN_2020_UNIX_S: i64 = 1_577_836_800;
    let s = unix_s - JAN_2020_UNIX_S;
    assert!(
        (0..31 * 86_400).contains(&s),
        "test times stay in January 2020"
    );
    let day = (s / 86_400) as u32 + 1;
    let hour = ((s % 86_400) / 3600) as u32;
    let minute = ((s % 3600) / 60) as u32;
    let second = (s % 60) as u32;
    (20 << 26) | (1 << 22) | (day << 17) | (hour << 12) | (minute << 6) | second
}

const T0_UNIX_S: f64 = 1_577_880_000.25; // 2020-01-01T12:00:00.25Z

fn header(hardware_type: u8, sensor_config: u8, rate_code: u8) -> Vec<u8> {
    let mut h = vec![0u8; 1024];
    h[0..2].copy_from_slice(b"MD");
    h[2..4].copy_from_slice(&1020u16.to_le_bytes());
    h[4] = hardware_type;
    h[5..7].copy_from_slice(&4321u16.to_le_bytes());
    h[7..11].copy_from_slice(&77u32.to_le_bytes());
    h[11..13].copy_from_slice(&0xffffu16.to_le_bytes());
    h[35] = sensor_config;
    h[36] = rate_code;
    h[41] = 99;
    h
}

struct BlockSpec<'a> {
    sequence_id: u32,
    packed_time: u32,
    device_fractional: u16,
    timestamp_offset: i16,
    light: u16,
    rate_code: u8,
    num_axes_bps: u8,
    sample_count: u16,
    payload: &'a [u8],
}

fn block(b: &BlockSpec) -> Vec<u8> {
    let mut s = vec![0u8; SECTOR_BYTES];
    s[0..2].copy_from_slice(b"AX");
    s[2..4].copy_from_slice(&508u16.to_le_bytes());
    s[4..6].copy_from_slice(&b.device_fractional.to_le_bytes());
    s[6..10].copy_from_slice(&77u32.to_le_bytes());
    s[10..14].copy_from_slice(&b.sequence_id.to_le_bytes());
    s[14..18].copy_from_slice(&b.packed_time.to_le_bytes());
    s[18..20].copy_from_slice(&b.light.to_le_bytes());
    s[20..22].copy_from_slice(&300u16.to_le_bytes());
    s[24] = b.rate_code;
    s[25] = b.num_axes_bps;
    s[26..28].copy_from_slice(&b.timestamp_offset.to_le_bytes());
    s[28..30].copy_from_slice(&b.sample_count.to_le_bytes());
    s[30..30 + b.payload.len()].copy_from_slice(b.payload);
    let sum = s.chunks_exact(2).fold(0u16, |a, w| {
        a.wrapping_add(u16::from_le_bytes([w[0], w[1]]))
    });
    s[510..512].copy_from_slice(&0u16.wrapping_sub(sum).to_le_bytes());
    s
}

fn i16_payload(values: &[i16]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// A synthetic AX3 with unpacked 16-bit samples, 80 per block, running at `true_rate_hz`
/// (nominal 100 Hz), with fractional timestamps anchored at each block's end.
fn unpacked_ax3(blocks: u32, true_rate_hz: f64, fractional: bool) -> (Vec<u8>, Vec<f64>) {
    let mut file = header(0x17, 0x00, 0x0a);
    let mut truth = Vec::new();
    for k in 0..blocks {
        let values: Vec<i16> = (0..240)
            .map(|i| (i as i16 - 120) * 100 + k as i16)
            .collect();
        let first = f64::from(k * 80);
        for j in 0..80 {
            truth.push(T0_UNIX_S + (first + f64::from(j)) / true_rate_hz);
        }
        let (packed, device_fractional, offset) = if fractional {
            // The time of (virtual) sample 80, just after the block.
            let t = T0_UNIX_S + (first + 80.0) / true_rate_hz;
            let whole = t.floor();
            let frac15 = ((t - whole) * 32768.0).round().min(32767.0) as u16;
            let shift = ((u32::from(frac15) << 1) * 100) >> 16;
            (
                packed_time(whole as i64),
                0x8000 | frac15,
                80 - shift as i16,
            )
        } else {
            // The index at which the last whole second before the block's end began.
            let t_end = T0_UNIX_S + (first + 79.0) / true_rate_hz;
            let whole = t_end.floor();
            let index = ((whole - T0_UNIX_S) * true_rate_hz).ceil() - first;
            (packed_time(whole as i64), 4321, index as i16)
        };
        file.extend(block(&BlockSpec {
            sequence_id: k,
            packed_time: packed,
            device_fractional,
            timestamp_offset: offset,
            light: 0,
            rate_code: 0x0a,
            num_axes_bps: 0x32,
            sample_count: 80,
            payload: &i16_payload(&values),
        }));
    }
    (file, truth)
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn unpacked_three_axis_values_are_signed_16_bit() {
    let (file, _) = unpacked_ax3(3, 100.0, true);
    let log = cwa::decode(&file, true).expect("a valid synthetic file");
    assert_eq!(log.header.device_type, DeviceType::Ax3);
    assert_eq!(log.header.device_id, 4321);
    assert_eq!(log.header.session_id, 77);
    assert_eq!(log.header.firmware, 99);
    assert_eq!(log.len(), 240);
    assert!(log.gyro_dps.is_none());
    // Block 1, sample 0: raw values -12000 + 1, -11900 + 1, -11800 + 1 at 256 counts/g.
    assert_eq!(
        log.accel_g[80],
        [-11999.0 / 256.0, -11899.0 / 256.0, -11799.0 / 256.0]
    );
    assert_eq!(
        log.accel_g[79],
        [(117 * 100) as f64 / 256.0, 11800.0 / 256.0, 11900.0 / 256.0]
    );
    // (300 − 171) / 3.142 °C
    assert!((log.temperature_c[0] - 41.0566).abs() < 1e-3);
}

#[test]
fn fractional_timestamps_follow_the_true_rate() {
    // 1.6 % slow, as real sensors are.
    let (file, truth) = unpacked_ax3(20, 98.4, true);
    let log = cwa::decode(&file, true).expect("a valid synthetic file");
    assert!(log.stats.fractional_timestamps);
    // Fractions have 1/32768 s resolution.
    let err_s = max_abs_diff(&log.time_unix_s, &truth);
    assert!(err_s < 1e-4, "time error {err_s} s");
    let rate = log.stats.measured_rate_hz.expect("a rate");
    assert!((rate - 98.4).abs() < 0.01, "measured {rate} Hz");
}

#[test]
fn whole_second_timestamps_are_good_to_a_sample() {
    let (file, truth) = unpacked_ax3(30, 101.3, false);
    let log = cwa::decode(&file, true).expect("a valid synthetic file");
    assert!(!log.stats.fractional_timestamps);
    let err_s = max_abs_diff(&log.time_unix_s, &truth);
    assert!(err_s < 1.0 / 101.3, "time error {err_s} s");
    let rate = log.stats.measured_rate_hz.expect("a rate");
    assert!((rate - 101.3).abs() < 0.5, "measured {rate} Hz");
}

#[test]
fn six_axis_blocks_hold_gyro_before_accelerometer_with_block_scales() {
    let mut file = header(0x64, 0x03, 0x0a);
    // light: accel code 2 (1024 counts/g), gyro code 3 (1000 °/s full scale).
    let light = (2 << 13) | (3 << 10) | 5;
    let mut values = Vec::new();
    for i in 0..40i16 {
        values.extend_from_slice(&[i, -i, 32767, -1024, 2048, -32768]);
    }
    for k in 0..2u32 {
        file.extend(block(&BlockSpec {
            sequence_id: k,
            packed_time: packed_time(1_577_880_000 + i64::from(k)),
            device_fractional: 0,
            timestamp_offset: 0,
            light,
            rate_code: 0x0a,
            num_axes_bps: 0x62,
            sample_count: 40,
            payload: &i16_payload(&values),
        }));
    }
    let log = cwa::decode(&file, false).expect("a valid synthetic file");
    assert_eq!(log.header.device_type, DeviceType::Ax6);
    assert_eq!(log.header.gyro_range_dps, Some(1000.0));
    let gyro = log.gyro_dps.as_ref().expect("six-axis blocks have a gyro");
    let lsb_dps = 1000.0 / 32768.0;
    assert_eq!(gyro[7], [7.0 * lsb_dps, -7.0 * lsb_dps, 32767.0 * lsb_dps]);
    assert_eq!(log.accel_g[7], [-1.0, 2.0, -32.0]);
    let stream = log.to_stream();
    stream.validate().expect("a usable time axis");
    // The gyro z axis sits at full scale and the accelerometer beyond the header's ±16 g.
    assert!(stream.flags[7].contains(kneel_sdlog::SampleFlags::GYRO_SATURATED));
    assert!(stream.flags[7].contains(kneel_sdlog::SampleFlags::ACCEL_SATURATED));
    // Blocks of 40 samples one second apart: 40 Hz, though nominal is 100 Hz — outside the
    // plausible band, so timing restarts at the second block.
    assert_eq!(log.stats.timestamp_jumps.len(), 1);
}

#[test]
fn oldest_format_keeps_the_rate_in_the_offset_field() {
    let mut file = header(0x17, 0x00, 0x00);
    for k in 0..4u32 {
        let values: Vec<i16> = (0..150).map(|i| i as i16).collect();
        file.extend(block(&BlockSpec {
            sequence_id: k,
            packed_time: packed_time(1_577_880_000 + i64::from(k)),
            device_fractional: 0,
            timestamp_offset: 50,
            light: 0,
            rate_code: 0x00,
            num_axes_bps: 0x32,
            sample_count: 50,
            payload: &i16_payload(&values),
        }));
    }
    let log = cwa::decode(&file, true).expect("a valid synthetic file");
    assert_eq!(log.len(), 200);
    for (j, t) in log.time_unix_s.iter().enumerate() {
        let expected = 1_577_880_000.0 + j as f64 / 50.0;
        assert!((t - expected).abs() < 1e-9, "sample {j}: {t} vs {expected}");
    }
    assert!((log.stats.measured_rate_hz.expect("a rate") - 50.0).abs() < 1e-9);
}

#[test]
fn swapped_blocks_are_a_gap_and_an_out_of_order_block() {
    let (file, _) = unpacked_ax3(10, 100.0, true);
    let a = 1024 + 4 * SECTOR_BYTES;
    let b = a + SECTOR_BYTES;
    let mut swapped = file.clone();
    swapped[a..b].copy_from_slice(&file[b..b + SECTOR_BYTES]);
    swapped[b..b + SECTOR_BYTES].copy_from_slice(&file[a..b]);
    let log = cwa::decode(&swapped, false).expect("lossy decoding goes on");
    assert_eq!(log.stats.out_of_order, vec![b as u64]);
    assert_eq!(log.stats.sequence_gaps.len(), 1);
    assert_eq!(log.stats.sequence_gaps[0].missing_blocks, 1);
    assert_eq!(log.len(), 9 * 80);
    log.to_stream().validate().expect("a usable time axis");
    assert!(matches!(
        cwa::decode(&swapped, true),
        Err(CwaError::SequenceGap { offset, expected: 4, found: 5 }) if offset == a as u64
    ));
}

#[test]
fn a_clock_jump_restarts_timing_and_backward_times_are_dropped() {
    let (file, _) = unpacked_ax3(10, 100.0, true);
    let at = 1024 + 6 * SECTOR_BYTES;
    let mut jumped = file.clone();
    // Block 6 claims to be 5 s earlier than it is: timing restarts there and the samples
    // whose times go back are dropped.
    let packed = u32::from_le_bytes([file[at + 14], file[at + 15], file[at + 16], file[at + 17]]);
    let earlier = packed - 5;
    let sector = &mut jumped[at..at + SECTOR_BYTES];
    sector[14..18].copy_from_slice(&earlier.to_le_bytes());
    sector[510] = 0;
    sector[511] = 0;
    let sum = sector.chunks_exact(2).fold(0u16, |a, w| {
        a.wrapping_add(u16::from_le_bytes([w[0], w[1]]))
    });
    sector[510..512].copy_from_slice(&0u16.wrapping_sub(sum).to_le_bytes());

    let log = cwa::decode(&jumped, false).expect("lossy decoding goes on");
    assert!(
        log.stats.timestamp_jumps.contains(&(at as u64)),
        "{:?}",
        log.stats
    );
    assert!(log.stats.non_monotonic_samples > 0);
    assert!(log.stats.data_loss());
    log.to_stream().validate().expect("a usable time axis");
    assert!(matches!(
        cwa::decode(&jumped, true),
        Err(CwaError::InvalidBlock { field: "timestamp", offset, .. }) if offset == at as u64
    ));
}

#[test]
fn impossible_fields_are_invalid_blocks() {
    let (mut file, _) = unpacked_ax3(4, 100.0, true);
    let at = 1024 + 2 * SECTOR_BYTES;
    let sector = &mut file[at..at + SECTOR_BYTES];
    sector[28..30].copy_from_slice(&81u16.to_le_bytes()); // more than 480 bytes of 16-bit triples
    sector[510] = 0;
    sector[511] = 0;
    let sum = sector.chunks_exact(2).fold(0u16, |a, w| {
        a.wrapping_add(u16::from_le_bytes([w[0], w[1]]))
    });
    sector[510..512].copy_from_slice(&0u16.wrapping_sub(sum).to_le_bytes());
    let log = cwa::decode(&file, false).expect("lossy decoding goes on");
    assert_eq!(log.stats.invalid_blocks.len(), 1);
    assert_eq!(log.stats.invalid_blocks[0].offset, at as u64);
    assert_eq!(log.len(), 3 * 80);
    match cwa::decode(&file, true) {
        Err(CwaError::InvalidBlock {
            field,
            expected,
            found,
            offset,
        }) => {
            assert_eq!(
                (field, expected.as_str(), found.as_str(), offset),
                ("sample count", "1..=80", "81", at as u64)
            );
        }
        other => panic!("expected an invalid-block error, found {other:?}"),
    }
}

#[test]
fn a_repeated_sequence_id_with_other_contents_is_a_conflict() {
    let (file, _) = unpacked_ax3(6, 100.0, true);
    let at = 1024 + 3 * SECTOR_BYTES;
    let mut other = file[at..at + SECTOR_BYTES].to_vec();
    other[40] ^= 0x55;
    other[510] = 0;
    other[511] = 0;
    let sum = other.chunks_exact(2).fold(0u16, |a, w| {
        a.wrapping_add(u16::from_le_bytes([w[0], w[1]]))
    });
    other[510..512].copy_from_slice(&0u16.wrapping_sub(sum).to_le_bytes());
    // Block 3, then a copy of it, then a different block 3, then the rest.
    let mut damaged = file[..at + SECTOR_BYTES].to_vec();
    damaged.extend_from_slice(&file[at..at + SECTOR_BYTES]);
    damaged.extend_from_slice(&other);
    damaged.extend_from_slice(&file[at + SECTOR_BYTES..]);
    let log = cwa::decode(&damaged, false).expect("lossy decoding goes on");
    assert_eq!(log.stats.duplicates, vec![(at + SECTOR_BYTES) as u64]);
    assert_eq!(log.stats.conflicts, vec![(at + 2 * SECTOR_BYTES) as u64]);
    let intact = cwa::decode(&file, true).expect("intact");
    assert_eq!(log.accel_g, intact.accel_g, "the first block read is kept");
    assert!(log.stats.data_loss());
}
