//! Axivity CWA (AX3 / AX6) reader, sans-IO: bytes in, samples and damage statistics out.
//!
//! A CWA file is a sequence of 512-byte sectors: a metadata header (`"MD"`, normally two
//! sectors), then data blocks (`"AX"`), each with its own sequence id, RTC timestamp, scale
//! bits, sample-format byte, up to 480 bytes of samples and a 16-bit checksum (the word sum of
//! the whole sector is 0). Supported sample formats:
//!
//! - 3 axes, packed: one little-endian 32-bit word per sample, `eezzzzzz zzzzyyyy yyyyyyxx
//!   xxxxxxxx`, each 10-bit value signed and shifted left by the 2-bit exponent `e`
//!   (120 samples per block, AX3);
//! - 3 axes, unpacked: three signed 16-bit values (80 per block, AX3);
//! - 6 axes: gyro x, y, z *then* accelerometer x, y, z, signed 16-bit (40 per block, AX6).
//!   A 9-axis block (magnetometer after the accelerometer) is read for its gyro and
//!   accelerometer.
//!
//! Scales come from each block's `light` word (`AAAGGGLLLLLLLLLL`): accelerometer
//! `1 g = 2^(8 + A)` counts, gyro range `8000 / 2^G` °/s over ±32768 counts.
//!
//! Sample times: each block's timestamp (whole seconds, plus a 15-bit fraction in the
//! `deviceFractional` field when its top bit is set) is valid at sample index
//! `timestampOffset` of that block. Times of the samples are interpolated linearly between
//! these anchors within a run of consecutive blocks, so the real sample rate (often 1–2 % off
//! the nominal one) is followed. See `docs/cwa.md`.
//!
//! Damage: [`decode`] with `strict = true` stops at the first bad block with its byte offset
//! and what was expected and found; with `strict = false` it skips and counts the damage in
//! [`CwaStats`].

use std::collections::HashMap;
use std::path::Path;

use serde::Serialize;

use crate::stream::{ImuStream, SampleFlags};

/// Bytes in a CWA sector (every header and data block is one or more sectors).
pub const SECTOR_BYTES: usize = 512;

/// Standard gravity used to convert g to m/s².
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

const MAGIC_METADATA: [u8; 2] = *b"MD";
const MAGIC_DATA: [u8; 2] = *b"AX";
/// Known non-data sector types, skipped without being counted as damage.
const MAGIC_USAGE: [u8; 2] = *b"UB";
const MAGIC_SESSION_INFO: [u8; 2] = *b"SI";
/// Payload length of a data block: 512 minus the 4-byte packet header.
const DATA_PACKET_LENGTH: u16 = 508;
/// Bytes of sample data in a data block (offset 30 to 510).
const DATA_PAYLOAD_BYTES: usize = 480;
const DATA_PAYLOAD_OFFSET: usize = 30;
/// Temperature sensor: `T_c = (raw − 171) / 3.142` (the conversion of the reference reader).
const TEMPERATURE_OFFSET_COUNTS: f64 = 171.0;
#[allow(clippy::approx_constant)] // a sensor scale that happens to be close to π
const TEMPERATURE_COUNTS_PER_C: f64 = 3.142;
/// A value at or beyond this fraction of a sensor's range is flagged saturated (the largest
/// count is one LSB short of the nominal range).
const SATURATION_FRACTION: f64 = 0.999;

/// Errors of the CWA reader. Offsets are byte offsets from the start of the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CwaError {
    /// The file is too short to hold a header.
    #[error("CWA file too short: expected at least {expected} bytes for the header, found {found}")]
    TooShort {
        /// Bytes needed.
        expected: usize,
        /// Bytes in the file.
        found: usize,
    },
    /// The metadata header is missing or malformed.
    #[error("CWA header at byte 0: expected {expected}, found {found}")]
    BadHeader {
        /// What a header should hold.
        expected: String,
        /// What the file holds.
        found: String,
    },
    /// A block's 16-bit word sum is not zero.
    #[error(
        "CWA block at byte {offset}: checksum failed (word sum expected 0x0000, found 0x{sum:04x})"
    )]
    Checksum {
        /// Start of the block.
        offset: u64,
        /// The 16-bit word sum over the block.
        sum: u16,
    },
    /// A data block has a field that cannot be right.
    #[error("CWA block at byte {offset}: {field}: expected {expected}, found {found}")]
    InvalidBlock {
        /// Start of the block.
        offset: u64,
        /// The field.
        field: &'static str,
        /// What was expected.
        expected: String,
        /// What was found.
        found: String,
    },
    /// A sector is neither a data block nor a known non-data block.
    #[error(
        "CWA block at byte {offset}: expected a data block (\"AX\"), found header bytes {found:02x?}"
    )]
    UnknownBlock {
        /// Start of the block.
        offset: u64,
        /// The first two bytes.
        found: [u8; 2],
    },
    /// Blocks are missing: the sequence id jumps (strict mode only).
    #[error("CWA block at byte {offset}: sequence id expected {expected}, found {found}")]
    SequenceGap {
        /// Start of the block after the gap.
        offset: u64,
        /// The sequence id that should have come next.
        expected: u32,
        /// The sequence id found.
        found: u32,
    },
    /// A block repeats or goes back to an earlier sequence id (strict mode only).
    #[error(
        "CWA block at byte {offset}: sequence id {found} repeats or goes back (last read {last})"
    )]
    Duplicate {
        /// Start of the block.
        offset: u64,
        /// The sequence id found.
        found: u32,
        /// The last sequence id read.
        last: u32,
    },
    /// The file ends inside a block (strict mode only).
    #[error(
        "CWA file truncated at byte {offset}: expected a {expected}-byte block, found {found} bytes"
    )]
    Truncated {
        /// Start of the partial block.
        offset: u64,
        /// Bytes a block needs.
        expected: usize,
        /// Bytes left in the file.
        found: usize,
    },
}

/// The kind of device that wrote the file (header byte 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum DeviceType {
    /// Axivity AX3: accelerometer only (hardware type 0x00, 0x17 or 0xFF).
    Ax3,
    /// Axivity AX6: gyro and accelerometer (hardware type 0x64).
    Ax6,
    /// Another hardware type code.
    Other(u8),
}

/// The metadata ("MD") header.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CwaHeader {
    /// Device type from the hardware-type byte.
    pub device_type: DeviceType,
    /// The raw hardware-type byte.
    pub hardware_type: u8,
    /// Device id: lower 16 bits at byte 5, upper 16 bits at byte 11 (0xFFFF there reads as 0).
    pub device_id: u32,
    /// Session id.
    pub session_id: u32,
    /// Nominal sample rate, Hz: `3200 / 2^(15 - (rate_code & 0x0F))`.
    pub nominal_rate_hz: f64,
    /// Accelerometer range, ±g: `16 >> (rate_code >> 6)`.
    pub accel_range_g: f64,
    /// Gyro range, ±°/s: `8000 / 2^(sensor_config & 0x0F)`; None for an accelerometer-only
    /// configuration (sensor config 0x00 or 0xFF).
    pub gyro_range_dps: Option<f64>,
    /// Firmware revision.
    pub firmware: u8,
    /// The raw rate code (header byte 36).
    pub rate_code: u8,
    /// Delayed-start time, Unix s (None for "always" or an invalid date).
    pub logging_start_unix_s: Option<f64>,
    /// Delayed-stop time, Unix s (None for "always" or an invalid date).
    pub logging_end_unix_s: Option<f64>,
    /// The annotation text (URL-encoded name=value pairs), trailing padding removed.
    pub annotation: String,
    /// Bytes taken by the header (a multiple of 512); data blocks start here.
    pub header_bytes: usize,
}

/// Blocks missing between two blocks that were read (by the block sequence id).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SequenceGap {
    /// Byte offset of the first block after the gap.
    pub offset: u64,
    /// Sequence id of the last block before the gap.
    pub after_sequence_id: u32,
    /// Sequence id of the first block after the gap.
    pub sequence_id: u32,
    /// Number of missing blocks.
    pub missing_blocks: u64,
    /// Samples those blocks would have held (missing blocks × samples in the block before).
    pub missing_samples: u64,
    /// Time of the last sample before the gap, Unix s.
    pub start_unix_s: f64,
    /// Time of the first sample after the gap, Unix s.
    pub end_unix_s: f64,
}

/// A block that was skipped, with why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkippedBlock {
    /// Byte offset of the block.
    pub offset: u64,
    /// What was wrong.
    pub reason: String,
}

/// What was read and what was damaged.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CwaStats {
    /// Length of the input, bytes.
    pub file_bytes: usize,
    /// Data blocks decoded.
    pub blocks_read: usize,
    /// Known non-data sectors after the header (usage, session info), skipped.
    pub other_blocks: usize,
    /// Byte offsets of blocks whose checksum failed (skipped).
    pub checksum_failures: Vec<u64>,
    /// Data blocks skipped for an impossible field (length, format, count, date, rate).
    pub invalid_blocks: Vec<SkippedBlock>,
    /// Byte offsets of sectors that are not data blocks (unknown type or erased).
    pub unknown_blocks: Vec<u64>,
    /// Byte offsets of blocks that repeat, byte for byte, a block already read (skipped).
    pub duplicates: Vec<u64>,
    /// Byte offsets of blocks whose sequence id was already read with other contents (skipped;
    /// the first one read is kept).
    pub conflicts: Vec<u64>,
    /// Byte offsets of blocks whose sequence id goes back to one not yet read (skipped).
    pub out_of_order: Vec<u64>,
    /// Missing blocks, by sequence id.
    pub sequence_gaps: Vec<SequenceGap>,
    /// Byte offsets of blocks whose timestamp does not follow from the previous block at a
    /// plausible rate (between half and twice nominal); timing restarts there.
    pub timestamp_jumps: Vec<u64>,
    /// Samples dropped because their reconstructed time did not increase.
    pub non_monotonic_samples: usize,
    /// The file length is not a whole number of sectors (the last block is partial).
    pub truncated: bool,
    /// Bytes after the last whole sector.
    pub trailing_bytes: usize,
    /// Whether the blocks carry fractional timestamps.
    pub fractional_timestamps: bool,
    /// Measured sample rate, Hz: samples over seconds between the first and last timestamp
    /// anchors of each run of consecutive blocks (None without two consecutive blocks).
    pub measured_rate_hz: Option<f64>,
}

impl CwaStats {
    /// Whether anything was lost: skipped blocks, gaps, dropped samples or truncation.
    pub fn data_loss(&self) -> bool {
        !self.checksum_failures.is_empty()
            || !self.invalid_blocks.is_empty()
            || !self.unknown_blocks.is_empty()
            || !self.duplicates.is_empty()
            || !self.conflicts.is_empty()
            || !self.out_of_order.is_empty()
            || !self.sequence_gaps.is_empty()
            || !self.timestamp_jumps.is_empty()
            || self.non_monotonic_samples > 0
            || self.truncated
    }
}

/// A decoded CWA recording. All per-sample vectors have the same length.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CwaLog {
    /// The metadata header.
    pub header: CwaHeader,
    /// Sample times, Unix s (UTC as set on the device clock), strictly increasing.
    pub time_unix_s: Vec<f64>,
    /// Accelerometer, g.
    pub accel_g: Vec<[f64; 3]>,
    /// Gyro, °/s (None when the blocks hold accelerometer only).
    pub gyro_dps: Option<Vec<[f64; 3]>>,
    /// Temperature of each sample's block, °C: `(raw & 0x3FF − 171) / 3.142`.
    pub temperature_c: Vec<f64>,
    /// What was read and what was damaged.
    pub stats: CwaStats,
}

impl CwaLog {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time_unix_s.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.time_unix_s.is_empty()
    }

    /// Time of the first sample, Unix s.
    pub fn start_unix_s(&self) -> Option<f64> {
        self.time_unix_s.first().copied()
    }

    /// The stream label: the device id, else the session id, else `"cwa"`.
    pub fn label(&self) -> String {
        if self.header.device_id != 0 {
            self.header.device_id.to_string()
        } else if self.header.session_id != 0 {
            self.header.session_id.to_string()
        } else {
            "cwa".to_string()
        }
    }

    /// The samples as an [`ImuStream`] in SI units: `t_s` = seconds since the first sample,
    /// gyro in rad/s (NaN without a gyro), accelerometer `a_m_s2 = a_g · 9.80665`. Samples
    /// with an axis at 99.9 % of a sensor's header range or beyond are flagged saturated.
    pub fn to_stream(&self) -> ImuStream {
        let mut stream = ImuStream::new(self.label());
        let t0_s = self.start_unix_s().unwrap_or(0.0);
        let accel_limit_g = self.header.accel_range_g * SATURATION_FRACTION;
        let gyro_limit_dps = self
            .header
            .gyro_range_dps
            .map_or(f64::INFINITY, |r| r * SATURATION_FRACTION);
        for (i, (&t_unix_s, a_g)) in self.time_unix_s.iter().zip(&self.accel_g).enumerate() {
            let mut flags = 0u8;
            if a_g.iter().any(|v| v.abs() >= accel_limit_g) {
                flags |= SampleFlags::ACCEL_SATURATED;
            }
            let gyro_rad_s = match self.gyro_dps.as_ref().and_then(|g| g.get(i)) {
                Some(g_dps) => {
                    if g_dps.iter().any(|v| v.abs() >= gyro_limit_dps) {
                        flags |= SampleFlags::GYRO_SATURATED;
                    }
                    g_dps.map(f64::to_radians)
                }
                None => [f64::NAN; 3],
            };
            stream.push(
                t_unix_s - t0_s,
                gyro_rad_s,
                a_g.map(|v| v * STANDARD_GRAVITY_M_S2),
                SampleFlags(flags),
            );
        }
        stream
    }
}

impl CwaLog {
    /// Drop the samples whose time is NaN or does not exceed the last one kept, so that the
    /// time axis is strictly increasing; count them in `stats.non_monotonic_samples`.
    fn keep_increasing_times(&mut self) {
        let n = self.time_unix_s.len();
        let lengths_agree = self.accel_g.len() == n
            && self.temperature_c.len() == n
            && self.gyro_dps.as_ref().is_none_or(|g| g.len() == n);
        let increasing = self.time_unix_s.first().is_none_or(|t| !t.is_nan())
            && self.time_unix_s.windows(2).all(|w| w[1] > w[0]);
        if increasing && lengths_agree {
            return;
        }
        let mut keep = Vec::with_capacity(n);
        let mut last_t = f64::NEG_INFINITY;
        for &t in &self.time_unix_s {
            let ok = !t.is_nan() && t > last_t;
            if ok {
                last_t = t;
            }
            keep.push(ok);
        }
        fn retain_by<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| k.next().copied().unwrap_or(false));
        }
        retain_by(&mut self.time_unix_s, &keep);
        retain_by(&mut self.accel_g, &keep);
        retain_by(&mut self.temperature_c, &keep);
        if let Some(g) = self.gyro_dps.as_mut() {
            retain_by(g, &keep);
        }
        self.stats.non_monotonic_samples += keep.iter().filter(|k| !**k).count();
        // Only reachable through a decoder bug; keep the vectors the same length regardless.
        let m = self.time_unix_s.len();
        self.accel_g.resize(m, [f64::NAN; 3]);
        self.temperature_c.resize(m, f64::NAN);
        if let Some(g) = self.gyro_dps.as_mut() {
            g.resize(m, [f64::NAN; 3]);
        }
    }
}

/// Read and decode a CWA file (see [`decode`]).
pub fn read_path(path: &Path, strict: bool) -> crate::Result<CwaLog> {
    let bytes = std::fs::read(path).map_err(|source| crate::Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(decode(&bytes, strict)?)
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    let s = b.get(at..at.checked_add(2)?)?;
    Some(u16::from_le_bytes([s[0], s[1]]))
}

fn i16_at(b: &[u8], at: usize) -> Option<i16> {
    u16_at(b, at).map(|v| v as i16)
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    let s = b.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

fn u8_at(b: &[u8], at: usize) -> Option<u8> {
    b.get(at).copied()
}

/// Days from 1970-01-01 to a proleptic-Gregorian date (days-from-civil).
fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = i64::from((month + 9) % 12);
    let doy = (153 * mp + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Unpack a device date-time `YYYYYYMM MMDDDDDh hhhhmmmm mmssssss` (years from 2000) into Unix
/// seconds. None for an impossible date (month 0, 31 February, hour 25, …).
pub fn packed_time_to_unix_s(packed: u32) -> Option<i64> {
    let year = 2000 + i64::from((packed >> 26) & 0x3f);
    let month = (packed >> 22) & 0x0f;
    let day = (packed >> 17) & 0x1f;
    let hour = i64::from((packed >> 12) & 0x1f);
    let minute = i64::from((packed >> 6) & 0x3f);
    let second = i64::from(packed & 0x3f);
    let leap = year % 4 == 0 && (year % 100 != 0 || year % 400 == 0);
    let days_in_month = match month {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if leap => 29,
        2 => 28,
        _ => return None,
    };
    if day == 0 || day > days_in_month || hour > 23 || minute > 59 || second > 59 {
        return None;
    }
    let days = days_from_civil(year, month, day);
    Some(days * 86_400 + hour * 3600 + minute * 60 + second)
}

/// Header dates: 0 is "always before", 0xFFFFFFFF "always after"; neither is a time.
fn header_time(packed: u32) -> Option<f64> {
    if packed == 0 || packed == u32::MAX {
        return None;
    }
    packed_time_to_unix_s(packed).map(|s| s as f64)
}

/// Nominal rate of a rate code, Hz: `3200 / 2^(15 − (code & 0x0F))`.
fn rate_hz_of_code(code: u8) -> f64 {
    3200.0 / f64::from(1u32 << (15 - u32::from(code & 0x0f)))
}

/// Parse the metadata header at the start of the file.
pub fn parse_header(bytes: &[u8]) -> Result<CwaHeader, CwaError> {
    let Some(first) = bytes.get(..SECTOR_BYTES) else {
        return Err(CwaError::TooShort {
            expected: SECTOR_BYTES,
            found: bytes.len(),
        });
    };
    let magic = [first[0], first[1]];
    if magic != MAGIC_METADATA {
        return Err(CwaError::BadHeader {
            expected: "\"MD\" at bytes 0..2".into(),
            found: format!("{magic:02x?}"),
        });
    }
    let packet_length = u16_at(first, 2).unwrap_or(0);
    if packet_length < DATA_PACKET_LENGTH {
        return Err(CwaError::BadHeader {
            expected: format!("header packet length ≥ {DATA_PACKET_LENGTH}"),
            found: packet_length.to_string(),
        });
    }
    // The header spans whole sectors: its length plus the 4-byte packet header, rounded up.
    let header_bytes = (usize::from(packet_length) + 4).div_ceil(SECTOR_BYTES) * SECTOR_BYTES;
    let hardware_type = first[4];
    let device_type = match hardware_type {
        0x00 | 0x17 | 0xff => DeviceType::Ax3,
        0x64 => DeviceType::Ax6,
        other => DeviceType::Other(other),
    };
    let lower_id = u16_at(first, 5).unwrap_or(0);
    let upper_id = u16_at(first, 11).unwrap_or(0);
    let upper_id = if upper_id == 0xffff { 0 } else { upper_id };
    let device_id = u32::from(lower_id) | (u32::from(upper_id) << 16);
    let session_id = u32_at(first, 7).unwrap_or(0);
    let sensor_config = first[35];
    let rate_code = first[36];
    let gyro_range_dps = match sensor_config {
        0x00 | 0xff => None,
        c => Some(8000.0 / f64::from(1u32 << (c & 0x0f).min(15))),
    };
    let annotation_bytes = first.get(64..SECTOR_BYTES).unwrap_or(&[]);
    let annotation = String::from_utf8_lossy(annotation_bytes)
        .trim_end_matches([' ', '\0', '\u{ff}', '\u{fffd}'])
        .to_string();
    Ok(CwaHeader {
        device_type,
        hardware_type,
        device_id,
        session_id,
        nominal_rate_hz: rate_hz_of_code(rate_code),
        accel_range_g: f64::from(16u32 >> (rate_code >> 6)),
        gyro_range_dps,
        firmware: first[41],
        rate_code,
        logging_start_unix_s: u32_at(first, 13).and_then(header_time),
        logging_end_unix_s: u32_at(first, 17).and_then(header_time),
        annotation,
        header_bytes,
    })
}

/// Sample layout of a data block, from its `numAxesBPS` byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    /// 3 axes, 32-bit packed.
    Packed3,
    /// 3 axes, 16-bit.
    Unpacked3,
    /// 6 (or 9) axes, 16-bit: gyro, accelerometer (, magnetometer).
    Unpacked { channels: usize },
}

impl Layout {
    fn from_byte(num_axes_bps: u8) -> Option<Self> {
        let channels = usize::from(num_axes_bps >> 4);
        match (channels, num_axes_bps & 0x0f) {
            (3, 0) => Some(Layout::Packed3),
            (3, 2) => Some(Layout::Unpacked3),
            (6 | 9, 2) => Some(Layout::Unpacked { channels }),
            _ => None,
        }
    }

    fn bytes_per_sample(self) -> usize {
        match self {
            Layout::Packed3 => 4,
            Layout::Unpacked3 => 6,
            Layout::Unpacked { channels } => 2 * channels,
        }
    }

    fn has_gyro(self) -> bool {
        matches!(self, Layout::Unpacked { .. })
    }
}

/// Why a sector was not decoded.
enum BlockIssue {
    /// A known non-data sector type.
    Other,
    Unknown([u8; 2]),
    Checksum(u16),
    Invalid {
        field: &'static str,
        expected: String,
        found: String,
    },
}

/// One decoded data block, before its samples get times.
struct Block {
    offset: u64,
    sequence_id: u32,
    /// The layout byte and rate code: every block of a file must share them.
    format: (u8, u8),
    layout: Layout,
    rate_hz: f64,
    /// Sample index within the block at which `anchor_unix_s` holds.
    anchor_index: f64,
    anchor_unix_s: f64,
    fractional: bool,
    accel_scale_g: f64,
    gyro_scale_dps: f64,
    temperature_c: f64,
    sample_count: usize,
}

/// 16-bit little-endian word sum of a sector (0 for an intact block).
fn word_sum(sector: &[u8]) -> u16 {
    sector.chunks_exact(2).fold(0u16, |acc, w| {
        acc.wrapping_add(u16::from_le_bytes([w[0], w[1]]))
    })
}

fn invalid(field: &'static str, expected: impl Into<String>, found: impl ToString) -> BlockIssue {
    BlockIssue::Invalid {
        field,
        expected: expected.into(),
        found: found.to_string(),
    }
}

/// Parse a data block's fields (not its samples). `sector` is exactly 512 bytes.
fn parse_block(sector: &[u8], offset: u64) -> Result<Block, BlockIssue> {
    let magic = [
        sector.first().copied().unwrap_or(0),
        sector.get(1).copied().unwrap_or(0),
    ];
    if magic == MAGIC_USAGE || magic == MAGIC_SESSION_INFO || magic == MAGIC_METADATA {
        return Err(BlockIssue::Other);
    }
    if magic != MAGIC_DATA {
        return Err(BlockIssue::Unknown(magic));
    }
    let sum = word_sum(sector);
    if sum != 0 {
        return Err(BlockIssue::Checksum(sum));
    }
    let field = |v: Option<u32>| v.unwrap_or(0);
    let packet_length = u16_at(sector, 2).unwrap_or(0);
    if packet_length != DATA_PACKET_LENGTH {
        return Err(invalid(
            "packet length",
            DATA_PACKET_LENGTH.to_string(),
            packet_length,
        ));
    }
    let device_fractional = u16_at(sector, 4).unwrap_or(0);
    let sequence_id = field(u32_at(sector, 10));
    let packed_time = field(u32_at(sector, 14));
    let light = u16_at(sector, 18).unwrap_or(0);
    let temperature_raw = u16_at(sector, 20).unwrap_or(0);
    let rate_code = u8_at(sector, 24).unwrap_or(0);
    let num_axes_bps = u8_at(sector, 25).unwrap_or(0);
    let mut timestamp_offset = i16_at(sector, 26).map(i32::from).unwrap_or(0);
    let sample_count = usize::from(u16_at(sector, 28).unwrap_or(0));

    let layout = Layout::from_byte(num_axes_bps).ok_or_else(|| {
        invalid(
            "sample format (numAxesBPS)",
            "0x30, 0x32, 0x62 or 0x92",
            format!("0x{num_axes_bps:02x}"),
        )
    })?;
    let capacity = DATA_PAYLOAD_BYTES / layout.bytes_per_sample();
    if sample_count == 0 || sample_count > capacity {
        return Err(invalid(
            "sample count",
            format!("1..={capacity}"),
            sample_count,
        ));
    }
    let Some(whole_unix_s) = packed_time_to_unix_s(packed_time) else {
        return Err(invalid(
            "timestamp",
            "a valid packed date-time",
            format!("0x{packed_time:08x}"),
        ));
    };
    // Rate code 0 is the oldest format: the rate in whole Hz sits in the offset field and the
    // timestamp holds at the block start.
    let rate_hz = if rate_code == 0 {
        let r = f64::from(timestamp_offset);
        timestamp_offset = 0;
        r
    } else {
        rate_hz_of_code(rate_code)
    };
    if rate_hz.is_nan() || rate_hz <= 0.0 {
        return Err(invalid("sample rate", "> 0 Hz", rate_hz));
    }
    let fractional = device_fractional & 0x8000 != 0;
    let mut anchor_unix_s = whole_unix_s as f64;
    if fractional {
        // The firmware moved timestampOffset back by the whole samples the fraction spans
        // (at the nominal rate) for old readers; undo that and use the true fraction.
        let fraction_u16 = u32::from(device_fractional & 0x7fff) << 1;
        let shift = (u64::from(fraction_u16) * rate_hz as u64) >> 16;
        timestamp_offset += i32::try_from(shift).unwrap_or(0);
        anchor_unix_s += f64::from(fraction_u16) / 65536.0;
    }
    let accel_scale_g = 1.0 / f64::from(1u32 << (8 + u32::from((light >> 13) & 0x07)));
    let gyro_code = u32::from((light >> 10) & 0x07);
    let gyro_range_dps = if gyro_code == 0 {
        2000.0
    } else {
        8000.0 / f64::from(1u32 << gyro_code)
    };
    Ok(Block {
        offset,
        sequence_id,
        format: (num_axes_bps, rate_code),
        layout,
        rate_hz,
        anchor_index: f64::from(timestamp_offset),
        anchor_unix_s,
        fractional,
        accel_scale_g,
        gyro_scale_dps: gyro_range_dps / 32768.0,
        temperature_c: (f64::from(temperature_raw & 0x3ff) - TEMPERATURE_OFFSET_COUNTS)
            / TEMPERATURE_COUNTS_PER_C,
        sample_count,
    })
}

/// Sign-extend a 10-bit field and shift it left by the exponent.
fn unpack_10(word: u32, shift: u32, exponent: u32) -> i32 {
    let v = ((word >> shift) & 0x3ff) as i32;
    let signed = (v ^ 0x200) - 0x200;
    signed << exponent
}

/// Append a block's samples to the output vectors.
fn push_samples(
    block: &Block,
    sector: &[u8],
    accel_g: &mut Vec<[f64; 3]>,
    gyro_dps: &mut Vec<[f64; 3]>,
) {
    let bps = block.layout.bytes_per_sample();
    let payload = sector
        .get(DATA_PAYLOAD_OFFSET..DATA_PAYLOAD_OFFSET + DATA_PAYLOAD_BYTES)
        .unwrap_or(&[]);
    for s in payload.chunks_exact(bps).take(block.sample_count) {
        match block.layout {
            Layout::Packed3 => {
                let w = u32::from_le_bytes([s[0], s[1], s[2], s[3]]);
                let e = w >> 30;
                accel_g.push(
                    [0, 10, 20].map(|sh| f64::from(unpack_10(w, sh, e)) * block.accel_scale_g),
                );
            }
            Layout::Unpacked3 => {
                accel_g.push(
                    [0, 2, 4].map(|o| f64::from(i16_at(s, o).unwrap_or(0)) * block.accel_scale_g),
                );
            }
            Layout::Unpacked { .. } => {
                gyro_dps.push(
                    [0, 2, 4].map(|o| f64::from(i16_at(s, o).unwrap_or(0)) * block.gyro_scale_dps),
                );
                accel_g.push(
                    [6, 8, 10].map(|o| f64::from(i16_at(s, o).unwrap_or(0)) * block.accel_scale_g),
                );
            }
        }
    }
}

/// Decode a whole CWA file held in memory.
///
/// `strict = true`: the first bad block (checksum, impossible field, unknown sector type,
/// sequence gap, duplicate or out-of-order block, implausible timestamp step, partial last
/// block) is an error naming its byte offset. `strict = false`: such blocks are skipped and
/// counted in [`CwaStats`]. A missing or malformed header is an error in both modes. Never
/// panics: every count read from the file is checked against the sector it is in.
pub fn decode(bytes: &[u8], strict: bool) -> Result<CwaLog, CwaError> {
    let header = parse_header(bytes)?;
    let mut stats = CwaStats {
        file_bytes: bytes.len(),
        ..CwaStats::default()
    };
    let mut blocks: Vec<Block> = Vec::new();
    let mut accel_g: Vec<[f64; 3]> = Vec::new();
    let mut gyro_dps: Vec<[f64; 3]> = Vec::new();
    // Sequence id → byte offset of the block read with it, to tell copies from conflicts.
    let mut seen: HashMap<u32, usize> = HashMap::new();

    let mut offset = header.header_bytes;
    while offset < bytes.len() {
        let offset_u64 = offset as u64;
        let Some(sector) = bytes.get(offset..offset.saturating_add(SECTOR_BYTES)) else {
            let found = bytes.len() - offset;
            if strict {
                return Err(CwaError::Truncated {
                    offset: offset_u64,
                    expected: SECTOR_BYTES,
                    found,
                });
            }
            stats.truncated = true;
            stats.trailing_bytes = found;
            break;
        };
        offset += SECTOR_BYTES;
        let block = match parse_block(sector, offset_u64) {
            Ok(b) => b,
            Err(BlockIssue::Other) => {
                stats.other_blocks += 1;
                continue;
            }
            Err(BlockIssue::Unknown(found)) => {
                if strict {
                    return Err(CwaError::UnknownBlock {
                        offset: offset_u64,
                        found,
                    });
                }
                stats.unknown_blocks.push(offset_u64);
                continue;
            }
            Err(BlockIssue::Checksum(sum)) => {
                if strict {
                    return Err(CwaError::Checksum {
                        offset: offset_u64,
                        sum,
                    });
                }
                stats.checksum_failures.push(offset_u64);
                continue;
            }
            Err(BlockIssue::Invalid {
                field,
                expected,
                found,
            }) => {
                if strict {
                    return Err(CwaError::InvalidBlock {
                        offset: offset_u64,
                        field,
                        expected,
                        found,
                    });
                }
                stats.invalid_blocks.push(SkippedBlock {
                    offset: offset_u64,
                    reason: format!("{field}: expected {expected}, found {found}"),
                });
                continue;
            }
        };
        if let Some(first) = blocks.first() {
            if block.format != first.format {
                let expected = format!(
                    "numAxesBPS 0x{:02x}, rate code 0x{:02x}",
                    first.format.0, first.format.1
                );
                let found = format!(
                    "numAxesBPS 0x{:02x}, rate code 0x{:02x}",
                    block.format.0, block.format.1
                );
                if strict {
                    return Err(CwaError::InvalidBlock {
                        offset: offset_u64,
                        field: "format",
                        expected,
                        found,
                    });
                }
                stats.invalid_blocks.push(SkippedBlock {
                    offset: offset_u64,
                    reason: format!(
                        "format: expected {expected} (as the first block), found {found}"
                    ),
                });
                continue;
            }
        }
        if let Some(last) = blocks.last() {
            let last_id = last.sequence_id;
            if block.sequence_id <= last_id {
                if strict {
                    return Err(CwaError::Duplicate {
                        offset: offset_u64,
                        found: block.sequence_id,
                        last: last_id,
                    });
                }
                if let Some(&first_at) = seen.get(&block.sequence_id) {
                    let first = bytes.get(first_at..first_at.saturating_add(SECTOR_BYTES));
                    if first == Some(sector) {
                        stats.duplicates.push(offset_u64);
                    } else {
                        stats.conflicts.push(offset_u64);
                    }
                } else {
                    stats.out_of_order.push(offset_u64);
                }
                continue;
            }
            if strict && block.sequence_id != last_id.wrapping_add(1) {
                return Err(CwaError::SequenceGap {
                    offset: offset_u64,
                    expected: last_id.wrapping_add(1),
                    found: block.sequence_id,
                });
            }
        }
        seen.insert(block.sequence_id, offset - SECTOR_BYTES);
        push_samples(&block, sector, &mut accel_g, &mut gyro_dps);
        blocks.push(block);
    }

    let has_gyro = blocks.first().is_some_and(|b| b.layout.has_gyro());
    stats.blocks_read = blocks.len();
    stats.fractional_timestamps = blocks.iter().any(|b| b.fractional);
    let times = reconstruct_times(&blocks, strict, &mut stats)?;

    let temperature_c: Vec<f64> = blocks
        .iter()
        .flat_map(|b| std::iter::repeat_n(b.temperature_c, b.sample_count))
        .collect();
    let mut log = CwaLog {
        header,
        time_unix_s: times,
        accel_g,
        gyro_dps: has_gyro.then_some(gyro_dps),
        temperature_c,
        stats,
    };
    log.keep_increasing_times();
    Ok(log)
}

/// Give every sample a time.
///
/// Blocks form runs of consecutive sequence ids whose timestamps step at a plausible rate
/// (half to twice nominal). Within a run, block `k` starts at run sample index `c_k` and its
/// anchor `(A_k = c_k + timestampOffset_k, T_k)` says when sample `A_k` was taken; sample `s`
/// gets `t = T_m + (s − A_m)·(T_{m+1} − T_m)/(A_{m+1} − A_m)` with `m` the anchor interval
/// holding `s` (the first or last interval extrapolated at the run's ends). A run of one
/// block uses the nominal rate. Gaps between runs are recorded in `stats`.
fn reconstruct_times(
    blocks: &[Block],
    strict: bool,
    stats: &mut CwaStats,
) -> Result<Vec<f64>, CwaError> {
    let total: usize = blocks.iter().map(|b| b.sample_count).sum();
    let mut times = Vec::with_capacity(total);
    let mut run_start = 0usize;
    let mut measured_samples = 0.0;
    let mut measured_s = 0.0;
    while run_start < blocks.len() {
        // Extend the run while blocks follow on in sequence and in time, collecting anchors.
        let mut anchors: Vec<(f64, f64)> = Vec::new();
        let mut run_end = run_start;
        let mut c = 0usize;
        while let Some(next) = blocks.get(run_end) {
            let anchor = (c as f64 + next.anchor_index, next.anchor_unix_s);
            let prev = run_end
                .checked_sub(1)
                .and_then(|i| blocks.get(i))
                .filter(|_| run_end > run_start);
            match (prev, anchors.last()) {
                (Some(prev), Some(&(a0, t0))) => {
                    if next.sequence_id != prev.sequence_id.wrapping_add(1) {
                        break;
                    }
                    let di = anchor.0 - a0;
                    let dt_s = anchor.1 - t0;
                    let rate_hz = di / dt_s;
                    // Whole-second firmware repeats the anchor of the last tick in blocks that
                    // saw none: nothing new, but no jump either.
                    let same_tick = di.abs() < 0.5 && dt_s == 0.0;
                    let plausible = di > 0.0
                        && dt_s > 0.0
                        && rate_hz > 0.5 * prev.rate_hz
                        && rate_hz < 2.0 * prev.rate_hz;
                    if plausible {
                        anchors.push(anchor);
                    } else if !same_tick {
                        if strict {
                            return Err(CwaError::InvalidBlock {
                                offset: next.offset,
                                field: "timestamp",
                                expected: format!(
                                    "{:.4} s after the previous anchor (at ~{} Hz)",
                                    di / prev.rate_hz,
                                    prev.rate_hz
                                ),
                                found: format!("{dt_s:.4} s"),
                            });
                        }
                        stats.timestamp_jumps.push(next.offset);
                        break;
                    }
                }
                _ => anchors.push(anchor),
            }
            c += next.sample_count;
            run_end += 1;
        }
        let run = blocks.get(run_start..run_end).unwrap_or(&[]);
        let run_samples = c;
        if let (Some(&(i0, t0)), Some(&(i1, t1))) = (anchors.first(), anchors.last()) {
            if anchors.len() >= 2 {
                measured_samples += i1 - i0;
                measured_s += t1 - t0;
            }
        }
        let nominal_rate_hz = run.first().map_or(1.0, |b| b.rate_hz);
        let first_time_index = times.len();
        let mut m = 0usize;
        for s in 0..run_samples {
            let s_f = s as f64;
            let t = if anchors.len() < 2 {
                anchors
                    .first()
                    .map_or(f64::NAN, |&(a, t)| t + (s_f - a) / nominal_rate_hz)
            } else {
                while m + 2 < anchors.len() && anchors.get(m + 1).is_some_and(|&(a, _)| a <= s_f) {
                    m += 1;
                }
                match (anchors.get(m), anchors.get(m + 1)) {
                    (Some(&(a0, t0)), Some(&(a1, t1))) => t0 + (s_f - a0) * (t1 - t0) / (a1 - a0),
                    _ => f64::NAN,
                }
            };
            times.push(t);
        }
        // Record the gap between this run and the previous one.
        if let (Some(prev), Some(first)) = (
            run_start.checked_sub(1).and_then(|i| blocks.get(i)),
            run.first(),
        ) {
            let missing = first
                .sequence_id
                .wrapping_sub(prev.sequence_id)
                .wrapping_sub(1);
            if missing > 0 && first.sequence_id > prev.sequence_id {
                stats.sequence_gaps.push(SequenceGap {
                    offset: first.offset,
                    after_sequence_id: prev.sequence_id,
                    sequence_id: first.sequence_id,
                    missing_blocks: u64::from(missing),
                    missing_samples: u64::from(missing).saturating_mul(prev.sample_count as u64),
                    start_unix_s: first_time_index
                        .checked_sub(1)
                        .and_then(|i| times.get(i))
                        .copied()
                        .unwrap_or(f64::NAN),
                    end_unix_s: times.get(first_time_index).copied().unwrap_or(f64::NAN),
                });
            }
        }
        run_start = run_end;
    }
    if measured_s > 0.0 {
        stats.measured_rate_hz = Some(measured_samples / measured_s);
    }
    Ok(times)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packed_time_round_trips_known_dates() {
        // 2019-10-29 09:03:06 UTC is 1572339786.
        let packed = (19u32 << 26) | (10 << 22) | (29 << 17) | (9 << 12) | (3 << 6) | 6;
        assert_eq!(packed_time_to_unix_s(packed), Some(1_572_339_786));
        // 2000-01-01 00:00:00.
        let packed = (1u32 << 22) | (1 << 17);
        assert_eq!(packed_time_to_unix_s(packed), Some(946_684_800));
        // 2020-02-29 exists, 2021-02-29 does not.
        assert!(packed_time_to_unix_s((20u32 << 26) | (2 << 22) | (29 << 17)).is_some());
        assert!(packed_time_to_unix_s((21u32 << 26) | (2 << 22) | (29 << 17)).is_none());
        assert!(packed_time_to_unix_s(0).is_none());
    }

    #[test]
    fn packed_values_are_signed_and_shifted_by_the_exponent() {
        // x = -1 (0x3ff), y = 511, z = -512, exponent 3.
        let w = 0x3ffu32 | (0x1ff << 10) | (0x200 << 20) | (3 << 30);
        assert_eq!(unpack_10(w, 0, 3), -8);
        assert_eq!(unpack_10(w, 10, 3), 511 * 8);
        assert_eq!(unpack_10(w, 20, 3), -512 * 8);
    }

    #[test]
    fn rate_codes_give_nominal_rates() {
        assert_eq!(rate_hz_of_code(0x0a), 100.0);
        assert_eq!(rate_hz_of_code(0x4b), 200.0);
        assert_eq!(rate_hz_of_code(0x0f), 3200.0);
        assert_eq!(rate_hz_of_code(0x06), 6.25);
    }

    #[test]
    fn word_sum_of_a_balanced_sector_is_zero() {
        let mut s = vec![0u8; SECTOR_BYTES];
        s[0] = 0x34;
        s[1] = 0x12;
        let fix = 0u16.wrapping_sub(0x1234).to_le_bytes();
        s[510] = fix[0];
        s[511] = fix[1];
        assert_eq!(word_sum(&s), 0);
        s[100] = 1;
        assert_eq!(word_sum(&s), 1);
    }
}
