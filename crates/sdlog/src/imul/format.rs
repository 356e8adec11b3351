//! IMUL v1 wire format: header and record layouts (`docs/imul-v1.md`).
//!
//! Everything little-endian; floats are `f32`; CRC-32/ISO-HDLC (zlib) over the bytes before the
//! CRC field.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// File magic, bytes 0..4 of the header.
pub const MAGIC: [u8; 4] = *b"IMUL";
/// The only format version this crate reads and writes.
pub const FORMAT_VERSION: u16 = 1;
/// Header size in bytes.
pub const HEADER_SIZE: usize = 512;
/// Record size in bytes; 16 records fill one 512-byte SD sector.
pub const RECORD_SIZE: usize = 32;
/// SD sector size in bytes.
pub const SECTOR_SIZE: usize = 512;
/// Bytes 0..2 of every record.
pub const RECORD_MAGIC: [u8; 2] = [0xA5, 0x5A];
/// Raw temperature value meaning "no temperature".
pub const TEMP_NONE: i16 = i16::MIN;

/// Record type codes (byte 2 of a record).
pub mod record_type {
    /// 0x01 sample.
    pub const SAMPLE: u8 = 0x01;
    /// 0x02 sync edge (timer input capture).
    pub const EDGE: u8 = 0x02;
    /// 0x03 time anchor.
    pub const ANCHOR: u8 = 0x03;
    /// 0x04 free-text marker (reserved).
    pub const MARKER: u8 = 0x04;
    /// 0x05 configuration change (reserved).
    pub const CONFIG: u8 = 0x05;
    /// 0x0E end of session.
    pub const END: u8 = 0x0E;
}

/// Bits of a sample record's flags byte.
pub mod sample_flag {
    /// Sync input level at this sample (1 = active).
    pub const SYNC_LEVEL: u8 = 1 << 0;
    /// An edge record refers to the interval before this sample.
    pub const SYNC_EDGE: u8 = 1 << 1;
    /// Accelerometer saturated (firmware's view).
    pub const ACC_SAT: u8 = 1 << 2;
    /// Gyro saturated (firmware's view).
    pub const GYR_SAT: u8 = 1 << 3;
    /// Samples were lost before this one (FIFO overflow, SD stall).
    pub const OVERRUN: u8 = 1 << 4;
    /// The tick was estimated, not latched.
    pub const TIME_INTERP: u8 = 1 << 5;
}

/// Bits of the header's `header_flags`.
pub mod header_flag {
    /// Ticks come from a crystal/TCXO timer.
    pub const CRYSTAL: u16 = 1 << 0;
    /// Sync-edge (0x02) records present.
    pub const EDGE_RECORDS: u16 = 1 << 1;
    /// Temperature valid.
    pub const TEMPERATURE: u16 = 1 << 2;
}

/// Bits of the header's `sync_config`.
pub mod sync_config {
    /// Sync input active-high.
    pub const ACTIVE_HIGH: u8 = 1 << 0;
    /// Timer input capture enabled.
    pub const CAPTURE: u8 = 1 << 1;
}

/// CRC-32/ISO-HDLC (zlib) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// A calibration block (56 bytes): SI value = `M · (raw − b)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// `M`, row-major, SI units per count (m/s² or rad/s per LSB).
    pub m_si_per_count: [f32; 9],
    /// `b`, bias in counts.
    pub bias_counts: [f32; 3],
    /// Lowest raw value (saturation limit), counts.
    pub raw_min: i16,
    /// Highest raw value (saturation limit), counts.
    pub raw_max: i16,
    /// Nominal full scale, SI units.
    pub range_si: f32,
}

impl Calibration {
    /// Datasheet calibration: `M = diag(si_per_count)`, `b = 0`, full i16 range.
    pub fn diagonal(si_per_count: f32, range_si: f32) -> Self {
        let s = si_per_count;
        Self {
            m_si_per_count: [s, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, s],
            bias_counts: [0.0; 3],
            raw_min: i16::MIN,
            raw_max: i16::MAX,
            range_si,
        }
    }

    /// `M · (raw − b)`, SI units.
    pub fn apply(&self, raw: [i16; 3]) -> [f64; 3] {
        let d = [
            f64::from(raw[0]) - f64::from(self.bias_counts[0]),
            f64::from(raw[1]) - f64::from(self.bias_counts[1]),
            f64::from(raw[2]) - f64::from(self.bias_counts[2]),
        ];
        let m = &self.m_si_per_count;
        let mut out = [0.0; 3];
        for (r, o) in out.iter_mut().enumerate() {
            *o = (0..3).map(|c| f64::from(m[3 * r + c]) * d[c]).sum();
        }
        out
    }

    fn write(&self, b: &mut [u8]) {
        for (k, v) in self.m_si_per_count.iter().enumerate() {
            put_f32(b, 4 * k, *v);
        }
        for (k, v) in self.bias_counts.iter().enumerate() {
            put_f32(b, 36 + 4 * k, *v);
        }
        put_i16(b, 48, self.raw_min);
        put_i16(b, 50, self.raw_max);
        put_f32(b, 52, self.range_si);
    }

    fn read(b: &[u8]) -> Self {
        let mut m = [0f32; 9];
        for (k, v) in m.iter_mut().enumerate() {
            *v = get_f32(b, 4 * k);
        }
        let mut bias = [0f32; 3];
        for (k, v) in bias.iter_mut().enumerate() {
            *v = get_f32(b, 36 + 4 * k);
        }
        Self {
            m_si_per_count: m,
            bias_counts: bias,
            raw_min: get_i16(b, 48),
            raw_max: get_i16(b, 50),
            range_si: get_f32(b, 52),
        }
    }
}

/// The 512-byte IMUL header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// `header_flags` (see [`header_flag`]).
    pub header_flags: u16,
    /// Serial number of the physical unit.
    pub unit_id: u32,
    /// The same on every unit of one recording.
    pub session_id: u32,
    /// Unit label, e.g. `R_THIGH` (at most 16 bytes of UTF-8).
    pub unit_label: String,
    /// Frequency of the timestamp timer, Hz.
    pub tick_hz: u32,
    /// Nominal sample rate numerator (rate = num / den Hz).
    pub nominal_rate_num: u32,
    /// Nominal sample rate denominator.
    pub nominal_rate_den: u32,
    /// Clock tolerance declared by the maker, ppm.
    pub clock_tolerance_ppm: u16,
    /// 0 unknown, 1 MCU crystal, 2 TCXO, 3 32 kHz RTC, 4 GNSS-disciplined.
    pub clock_source: u8,
    /// `sync_config` (see [`sync_config`]).
    pub sync_config: u8,
    /// Shortest valid sync pulse, ms.
    pub sync_min_width_ms: u16,
    /// Longest valid sync pulse, ms.
    pub sync_max_width_ms: u16,
    /// Wall clock at start, µs since the Unix epoch (0 = unknown).
    pub start_unix_us: i64,
    /// Tick value at that instant.
    pub start_ticks: u32,
    /// Accelerometer calibration (m/s² per count).
    pub accel_cal: Calibration,
    /// Gyro calibration (rad/s per count).
    pub gyro_cal: Calibration,
    /// Gyro g-sensitivity K, rad/s per m/s², row-major; all zero = unused.
    pub gyro_g_sensitivity: [f32; 9],
    /// Temperature scale: °C = raw · scale + offset.
    pub temp_scale: f32,
    /// Temperature offset, °C.
    pub temp_offset_c: f32,
    /// Accelerometer part number.
    pub accel_part: String,
    /// Gyro part number.
    pub gyro_part: String,
    /// Firmware version.
    pub firmware: String,
    /// Calibration date, Unix seconds (0 = nominal datasheet values).
    pub calibration_date_unix_s: u32,
    /// Free metadata, `key=value&key=value` (at most 228 bytes).
    pub metadata: String,
}

impl Default for Header {
    /// A 100 Hz unit with a 32768 Hz crystal, ±16 g and ±2000 °/s i16 sensors, edge capture on.
    fn default() -> Self {
        Self {
            header_flags: header_flag::CRYSTAL | header_flag::EDGE_RECORDS,
            unit_id: 0,
            session_id: 0,
            unit_label: String::new(),
            tick_hz: 32768,
            nominal_rate_num: 100,
            nominal_rate_den: 1,
            clock_tolerance_ppm: 20,
            clock_source: 1,
            sync_config: sync_config::ACTIVE_HIGH | sync_config::CAPTURE,
            sync_min_width_ms: 50,
            sync_max_width_ms: 400,
            start_unix_us: 0,
            start_ticks: 0,
            accel_cal: Calibration::diagonal(
                (16.0 * 9.80665 / 32768.0) as f32,
                (16.0 * 9.80665) as f32,
            ),
            gyro_cal: Calibration::diagonal(
                (2000.0_f64.to_radians() / 32768.0) as f32,
                2000.0_f64.to_radians() as f32,
            ),
            gyro_g_sensitivity: [0.0; 9],
            temp_scale: 1.0 / 256.0,
            temp_offset_c: 25.0,
            accel_part: String::new(),
            gyro_part: String::new(),
            firmware: String::new(),
            calibration_date_unix_s: 0,
            metadata: String::new(),
        }
    }
}

impl Header {
    /// Nominal sample rate, Hz (`num / den`; NaN when `den` is 0).
    pub fn nominal_rate_hz(&self) -> f64 {
        if self.nominal_rate_den == 0 {
            f64::NAN
        } else {
            f64::from(self.nominal_rate_num) / f64::from(self.nominal_rate_den)
        }
    }

    /// Whether the gyro g-sensitivity matrix is in use (not all zero).
    pub fn has_g_sensitivity(&self) -> bool {
        self.gyro_g_sensitivity.iter().any(|v| *v != 0.0)
    }

    /// Encode the header, CRC included.
    pub fn to_bytes(&self) -> [u8; HEADER_SIZE] {
        let mut b = [0u8; HEADER_SIZE];
        b[0..4].copy_from_slice(&MAGIC);
        put_u16(&mut b, 4, FORMAT_VERSION);
        put_u16(&mut b, 6, HEADER_SIZE as u16);
        put_u16(&mut b, 8, RECORD_SIZE as u16);
        put_u16(&mut b, 10, self.header_flags);
        put_u32(&mut b, 12, self.unit_id);
        put_u32(&mut b, 16, self.session_id);
        put_str(&mut b[20..36], &self.unit_label);
        put_u32(&mut b, 36, self.tick_hz);
        put_u32(&mut b, 40, self.nominal_rate_num);
        put_u32(&mut b, 44, self.nominal_rate_den);
        put_u16(&mut b, 48, self.clock_tolerance_ppm);
        b[50] = self.clock_source;
        b[51] = self.sync_config;
        put_u16(&mut b, 52, self.sync_min_width_ms);
        put_u16(&mut b, 54, self.sync_max_width_ms);
        b[56..64].copy_from_slice(&self.start_unix_us.to_le_bytes());
        put_u32(&mut b, 64, self.start_ticks);
        self.accel_cal.write(&mut b[72..128]);
        self.gyro_cal.write(&mut b[128..184]);
        for (k, v) in self.gyro_g_sensitivity.iter().enumerate() {
            put_f32(&mut b, 184 + 4 * k, *v);
        }
        put_f32(&mut b, 220, self.temp_scale);
        put_f32(&mut b, 224, self.temp_offset_c);
        put_str(&mut b[228..244], &self.accel_part);
        put_str(&mut b[244..260], &self.gyro_part);
        put_str(&mut b[260..276], &self.firmware);
        put_u32(&mut b, 276, self.calibration_date_unix_s);
        put_str(&mut b[280..508], &self.metadata);
        let crc = crc32(&b[..508]);
        put_u32(&mut b, 508, crc);
        b
    }

    /// Parse a header. Returns the header and whether its CRC matched.
    ///
    /// Errors (in every mode) when the file is shorter than 512 bytes, the magic is not `IMUL`,
    /// or version, header size or record size differ from v1's: such a file cannot be read.
    pub fn parse(bytes: &[u8]) -> Result<(Header, bool)> {
        if bytes.len() < HEADER_SIZE {
            return Err(imul_err(
                0,
                "header",
                format!("{HEADER_SIZE} bytes"),
                format!("a file of {} bytes", bytes.len()),
            ));
        }
        let b = &bytes[..HEADER_SIZE];
        if b[0..4] != MAGIC {
            return Err(imul_err(
                0,
                "header magic",
                "`IMUL`".into(),
                format!("{:02X?}", &b[0..4]),
            ));
        }
        let version = get_u16(b, 4);
        if version != FORMAT_VERSION {
            return Err(imul_err(
                4,
                "header format_version",
                "1".into(),
                version.to_string(),
            ));
        }
        let header_size = get_u16(b, 6);
        if usize::from(header_size) != HEADER_SIZE {
            return Err(imul_err(
                6,
                "header header_size",
                HEADER_SIZE.to_string(),
                header_size.to_string(),
            ));
        }
        let record_size = get_u16(b, 8);
        if usize::from(record_size) != RECORD_SIZE {
            return Err(imul_err(
                8,
                "header record_size",
                RECORD_SIZE.to_string(),
                record_size.to_string(),
            ));
        }
        let crc_ok = get_u32(b, 508) == crc32(&b[..508]);
        let mut k = [0f32; 9];
        for (i, v) in k.iter_mut().enumerate() {
            *v = get_f32(b, 184 + 4 * i);
        }
        let h = Header {
            header_flags: get_u16(b, 10),
            unit_id: get_u32(b, 12),
            session_id: get_u32(b, 16),
            unit_label: get_str(&b[20..36]),
            tick_hz: get_u32(b, 36),
            nominal_rate_num: get_u32(b, 40),
            nominal_rate_den: get_u32(b, 44),
            clock_tolerance_ppm: get_u16(b, 48),
            clock_source: b[50],
            sync_config: b[51],
            sync_min_width_ms: get_u16(b, 52),
            sync_max_width_ms: get_u16(b, 54),
            start_unix_us: get_i64(b, 56),
            start_ticks: get_u32(b, 64),
            accel_cal: Calibration::read(&b[72..128]),
            gyro_cal: Calibration::read(&b[128..184]),
            gyro_g_sensitivity: k,
            temp_scale: get_f32(b, 220),
            temp_offset_c: get_f32(b, 224),
            accel_part: get_str(&b[228..244]),
            gyro_part: get_str(&b[244..260]),
            firmware: get_str(&b[260..276]),
            calibration_date_unix_s: get_u32(b, 276),
            metadata: get_str(&b[280..508]),
        };
        if h.tick_hz == 0 {
            return Err(imul_err(
                36,
                "header tick_hz",
                "a timer frequency > 0".into(),
                "0".into(),
            ));
        }
        Ok((h, crc_ok))
    }
}

/// A sample record (0x01) as written: raw counts and the latched tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SampleRecord {
    /// Flags (see [`sample_flag`]).
    pub flags: u8,
    /// Sample sequence number (+1 for every sample the sensor produced).
    pub seq: u32,
    /// Timer value latched at data-ready; wraps at 2^32.
    pub ticks: u32,
    /// Gyro x, y, z, counts.
    pub gyro_counts: [i16; 3],
    /// Accelerometer x, y, z, counts.
    pub accel_counts: [i16; 3],
    /// Temperature, raw ([`TEMP_NONE`] = none).
    pub temp_raw: i16,
    /// Auxiliary value (0; e.g. battery mV).
    pub aux: u16,
}

/// A sync-edge record (0x02): the timer's input capture of one sync edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct EdgeRecord {
    /// Seq of the last sample before the edge.
    pub seq: u32,
    /// Captured ticks.
    pub ticks: u32,
    /// `true` = edge to active, `false` = to inactive.
    pub to_active: bool,
    /// Edge count since start.
    pub edge_count: u32,
}

/// A time-anchor record (0x03).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct AnchorRecord {
    /// Seq at the anchor.
    pub seq: u32,
    /// Ticks at the anchor.
    pub ticks: u32,
    /// Wall clock, µs since the Unix epoch.
    pub unix_us: i64,
    /// 1 RTC, 2 GNSS, 3 host.
    pub source: u8,
}

/// An end-of-session record (0x0E).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct EndRecord {
    /// Last seq.
    pub last_seq: u32,
    /// Ticks at the end.
    pub ticks: u32,
    /// Samples written.
    pub samples_written: u32,
    /// Samples dropped by the firmware.
    pub samples_dropped: u32,
    /// 0 user, 1 battery, 2 storage full, 3 error.
    pub stop_reason: u32,
}

/// One decoded record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Record {
    /// 0x01.
    Sample(SampleRecord),
    /// 0x02.
    Edge(EdgeRecord),
    /// 0x03.
    Anchor(AnchorRecord),
    /// 0x0E.
    End(EndRecord),
    /// 0x04 marker, 0x05 configuration or a type this decoder does not know: skipped.
    Other {
        /// Record type byte.
        record_type: u8,
    },
}

fn finish(mut b: [u8; RECORD_SIZE], ty: u8) -> [u8; RECORD_SIZE] {
    b[0..2].copy_from_slice(&RECORD_MAGIC);
    b[2] = ty;
    let crc = crc32(&b[..28]);
    put_u32(&mut b, 28, crc);
    b
}

impl SampleRecord {
    /// Encode, CRC included.
    pub fn to_bytes(&self) -> [u8; RECORD_SIZE] {
        let mut b = [0u8; RECORD_SIZE];
        b[3] = self.flags;
        put_u32(&mut b, 4, self.seq);
        put_u32(&mut b, 8, self.ticks);
        for k in 0..3 {
            put_i16(&mut b, 12 + 2 * k, self.gyro_counts[k]);
            put_i16(&mut b, 18 + 2 * k, self.accel_counts[k]);
        }
        put_i16(&mut b, 24, self.temp_raw);
        put_u16(&mut b, 26, self.aux);
        finish(b, record_type::SAMPLE)
    }
}

impl EdgeRecord {
    /// Encode, CRC included.
    pub fn to_bytes(&self) -> [u8; RECORD_SIZE] {
        let mut b = [0u8; RECORD_SIZE];
        put_u32(&mut b, 4, self.seq);
        put_u32(&mut b, 8, self.ticks);
        b[12] = u8::from(self.to_active);
        put_u32(&mut b, 14, self.edge_count);
        finish(b, record_type::EDGE)
    }
}

impl AnchorRecord {
    /// Encode, CRC included.
    pub fn to_bytes(&self) -> [u8; RECORD_SIZE] {
        let mut b = [0u8; RECORD_SIZE];
        put_u32(&mut b, 4, self.seq);
        put_u32(&mut b, 8, self.ticks);
        b[12..20].copy_from_slice(&self.unix_us.to_le_bytes());
        b[20] = self.source;
        finish(b, record_type::ANCHOR)
    }
}

impl EndRecord {
    /// Encode, CRC included.
    pub fn to_bytes(&self) -> [u8; RECORD_SIZE] {
        let mut b = [0u8; RECORD_SIZE];
        put_u32(&mut b, 4, self.last_seq);
        put_u32(&mut b, 8, self.ticks);
        put_u32(&mut b, 12, self.samples_written);
        put_u32(&mut b, 16, self.samples_dropped);
        put_u32(&mut b, 20, self.stop_reason);
        finish(b, record_type::END)
    }
}

/// A free-text marker record (0x04, reserved in v1): up to 24 bytes of UTF-8 at bytes 4..28 after
/// a `u8` length at byte 3. Decoders skip it.
pub fn marker_to_bytes(text: &str) -> [u8; RECORD_SIZE] {
    let mut b = [0u8; RECORD_SIZE];
    let n = truncate_utf8(text, 24).len();
    b[3] = n as u8;
    b[4..4 + n].copy_from_slice(&text.as_bytes()[..n]);
    finish(b, record_type::MARKER)
}

/// What a 32-byte slot holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Slot {
    /// All 0xFF (erased) or all 0x00: no data.
    Empty,
    /// Bytes 0..2 are not `A5 5A`.
    BadMagic,
    /// The CRC does not match: stored, computed.
    BadCrc(u32, u32),
    /// A valid record.
    Record(Record),
}

/// Classify and parse one 32-byte slot.
pub fn parse_slot(b: &[u8; RECORD_SIZE]) -> Slot {
    if b.iter().all(|&x| x == 0xFF) || b.iter().all(|&x| x == 0x00) {
        return Slot::Empty;
    }
    if b[0..2] != RECORD_MAGIC {
        return Slot::BadMagic;
    }
    let stored = get_u32(b, 28);
    let computed = crc32(&b[..28]);
    if stored != computed {
        return Slot::BadCrc(stored, computed);
    }
    let rec = match b[2] {
        record_type::SAMPLE => Record::Sample(SampleRecord {
            flags: b[3],
            seq: get_u32(b, 4),
            ticks: get_u32(b, 8),
            gyro_counts: [get_i16(b, 12), get_i16(b, 14), get_i16(b, 16)],
            accel_counts: [get_i16(b, 18), get_i16(b, 20), get_i16(b, 22)],
            temp_raw: get_i16(b, 24),
            aux: get_u16(b, 26),
        }),
        record_type::EDGE => Record::Edge(EdgeRecord {
            seq: get_u32(b, 4),
            ticks: get_u32(b, 8),
            to_active: b[12] != 0,
            edge_count: get_u32(b, 14),
        }),
        record_type::ANCHOR => Record::Anchor(AnchorRecord {
            seq: get_u32(b, 4),
            ticks: get_u32(b, 8),
            unix_us: get_i64(b, 12),
            source: b[20],
        }),
        record_type::END => Record::End(EndRecord {
            last_seq: get_u32(b, 4),
            ticks: get_u32(b, 8),
            samples_written: get_u32(b, 12),
            samples_dropped: get_u32(b, 16),
            stop_reason: get_u32(b, 20),
        }),
        other => Record::Other { record_type: other },
    };
    Slot::Record(rec)
}

pub(crate) fn imul_err(offset: u64, what: &str, expected: String, found: String) -> Error {
    Error::Imul {
        offset,
        what: what.to_string(),
        expected,
        found,
    }
}

// Little-endian field access on slices whose length the callers have checked (fixed layouts).
fn arr<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&b[at..at + N]);
    a
}
pub(crate) fn get_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(arr(b, at))
}
pub(crate) fn get_i16(b: &[u8], at: usize) -> i16 {
    i16::from_le_bytes(arr(b, at))
}
pub(crate) fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(arr(b, at))
}
fn get_i64(b: &[u8], at: usize) -> i64 {
    i64::from_le_bytes(arr(b, at))
}
fn get_f32(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(arr(b, at))
}
fn put_u16(b: &mut [u8], at: usize, v: u16) {
    b[at..at + 2].copy_from_slice(&v.to_le_bytes());
}
fn put_i16(b: &mut [u8], at: usize, v: i16) {
    b[at..at + 2].copy_from_slice(&v.to_le_bytes());
}
fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
fn put_f32(b: &mut [u8], at: usize, v: f32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
fn truncate_utf8(s: &str, max: usize) -> &str {
    let mut n = s.len().min(max);
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    &s[..n]
}
fn put_str(field: &mut [u8], s: &str) {
    let t = truncate_utf8(s, field.len());
    field[..t.len()].copy_from_slice(t.as_bytes());
}
fn get_str(field: &[u8]) -> String {
    let end = field.iter().position(|&c| c == 0).unwrap_or(field.len());
    String::from_utf8_lossy(&field[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn header_round_trip() {
        let h = Header {
            unit_label: "R_THIGH".into(),
            unit_id: 7,
            session_id: 99,
            start_unix_us: -5,
            start_ticks: u32::MAX - 3,
            metadata: "site=thigh&subject=S01".into(),
            gyro_g_sensitivity: [0.001, 0.0, 0.0, 0.0, 0.002, 0.0, 0.0, 0.0, 0.0],
            ..Header::default()
        };
        let b = h.to_bytes();
        let (r, ok) = Header::parse(&b).unwrap();
        assert!(ok);
        assert_eq!(r, h);
        let mut bad = b;
        bad[300] ^= 1;
        assert!(!Header::parse(&bad).unwrap().1);
        bad[0] = b'X';
        assert!(
            Header::parse(&bad)
                .unwrap_err()
                .to_string()
                .contains("magic")
        );
    }

    #[test]
    fn long_label_is_cut_at_a_char_boundary() {
        let h = Header {
            unit_label: "ÄÄÄÄÄÄÄÄÄ".into(),
            ..Header::default()
        };
        let (r, _) = Header::parse(&h.to_bytes()).unwrap();
        assert_eq!(r.unit_label, "ÄÄÄÄÄÄÄÄ");
    }

    #[test]
    fn records_round_trip() {
        let s = SampleRecord {
            flags: 0x15,
            seq: 42,
            ticks: 0xDEAD_BEEF,
            gyro_counts: [1, -2, 3],
            accel_counts: [-32768, 32767, 0],
            temp_raw: 100,
            aux: 7,
        };
        assert_eq!(parse_slot(&s.to_bytes()), Slot::Record(Record::Sample(s)));
        let e = EdgeRecord {
            seq: 5,
            ticks: 6,
            to_active: true,
            edge_count: 3,
        };
        assert_eq!(parse_slot(&e.to_bytes()), Slot::Record(Record::Edge(e)));
        let a = AnchorRecord {
            seq: 1,
            ticks: 2,
            unix_us: 1_700_000_000_000_000,
            source: 3,
        };
        assert_eq!(parse_slot(&a.to_bytes()), Slot::Record(Record::Anchor(a)));
        let n = EndRecord {
            last_seq: 9,
            ticks: 10,
            samples_written: 8,
            samples_dropped: 1,
            stop_reason: 2,
        };
        assert_eq!(parse_slot(&n.to_bytes()), Slot::Record(Record::End(n)));
        assert_eq!(
            parse_slot(&marker_to_bytes("button")),
            Slot::Record(Record::Other {
                record_type: record_type::MARKER
            })
        );
        assert_eq!(parse_slot(&[0xFF; 32]), Slot::Empty);
        assert_eq!(parse_slot(&[0x00; 32]), Slot::Empty);
        let mut bad = s.to_bytes();
        bad[13] ^= 0x10;
        assert!(matches!(parse_slot(&bad), Slot::BadCrc(..)));
        bad[0] = 0;
        assert_eq!(parse_slot(&bad), Slot::BadMagic);
    }

    #[test]
    fn calibration_applies_matrix_and_bias() {
        let mut c = Calibration::diagonal(0.5, 10.0);
        c.bias_counts = [2.0, 0.0, 0.0];
        c.m_si_per_count[1] = 0.25;
        let v = c.apply([4, 8, -2]);
        assert_eq!(v, [0.5 * 2.0 + 0.25 * 8.0, 4.0, -1.0]);
    }
}
