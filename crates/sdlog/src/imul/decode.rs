//! The sans-IO IMUL decoder: bytes in, a checked log and its statistics out.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::format::{
    AnchorRecord, EdgeRecord, EndRecord, HEADER_SIZE, Header, RECORD_SIZE, Record, SampleRecord,
    Slot, TEMP_NONE, header_flag, imul_err, parse_slot, sample_flag,
};
use crate::error::Result;
use crate::stream::{ImuStream, SampleFlags};

/// How the decoder treats a bad record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Fail on the first bad record (bad magic or CRC, partial record, bad header CRC, a
    /// duplicated or backward seq, ticks going backwards) with its byte offset.
    Strict,
    /// Recover (step to the next 32-byte slot, drop duplicates, keep the first of a conflict)
    /// and count everything in [`ImulStats`].
    #[default]
    Lossy,
}

/// One decoded sample: the record's raw fields, unwrapped seq and ticks, time and SI values.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Sequence number, unwrapped past 2^32.
    pub seq: u64,
    /// Timer ticks, unwrapped past 2^32.
    pub ticks: i64,
    /// Local time, s: `(ticks − start_ticks) / tick_hz` (start_ticks from the header, unwrapped).
    pub t_s: f64,
    /// The record's flags byte (see [`sample_flag`]).
    pub flags: u8,
    /// Raw gyro counts.
    pub gyro_counts: [i16; 3],
    /// Raw accelerometer counts.
    pub accel_counts: [i16; 3],
    /// Raw temperature ([`TEMP_NONE`] = none).
    pub temp_raw: i16,
    /// Auxiliary field.
    pub aux: u16,
    /// Gyro, rad/s: `M_g · (raw − b_g) − K · accel_m_s2`.
    pub gyro_rad_s: [f64; 3],
    /// Accelerometer, m/s²: `M_a · (raw − b_a)`.
    pub accel_m_s2: [f64; 3],
    /// Temperature, °C (None when absent or the header says it is not valid).
    pub temperature_c: Option<f64>,
    /// Saturation as stream flags (raw at or beyond the header's limits, or the firmware's bits).
    pub saturation: SampleFlags,
    /// Byte offset of the record in the file.
    pub offset: u64,
}

impl Sample {
    /// The sync input level at this sample (`true` = active).
    pub fn sync_level(&self) -> bool {
        self.flags & sample_flag::SYNC_LEVEL != 0
    }
}

/// A 0x02 edge capture with its unwrapped ticks and local time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeCapture {
    /// The record.
    pub record: EdgeRecord,
    /// Captured ticks, unwrapped against the sample with the record's seq.
    pub ticks: i64,
    /// Local time, s.
    pub t_s: f64,
    /// Byte offset of the record.
    pub offset: u64,
}

/// A 0x03 time anchor with its local time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    /// The record.
    pub record: AnchorRecord,
    /// Local time, s.
    pub t_s: f64,
}

/// A jump in seq: `missing` samples lost between local times `start_s` and `end_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gap {
    /// Time of the last sample before the gap, s.
    pub start_s: f64,
    /// Time of the first sample after the gap, s.
    pub end_s: f64,
    /// Samples missing (seq jump − 1); 0 when only the OVERRUN flag tells of a loss.
    pub missing: u64,
    /// Seq of the first sample after the gap.
    pub seq_after: u64,
    /// Whether the sample after the gap carried OVERRUN (the firmware knew it dropped).
    pub overrun: bool,
}

/// The same seq twice with different payloads: the first is kept.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Conflict {
    /// The seq.
    pub seq: u64,
    /// Byte offset of the record kept.
    pub kept_offset: u64,
    /// Byte offset of the record dropped.
    pub dropped_offset: u64,
}

/// A run of saturated samples on one sensor axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SaturationRun {
    /// `gyro` or `accel`.
    pub sensor: String,
    /// Axis 0, 1, 2 (x, y, z); None when only the firmware's flag says so.
    pub axis: Option<u8>,
    /// Time of the first saturated sample, s.
    pub start_s: f64,
    /// Time of the last saturated sample, s.
    pub end_s: f64,
    /// Number of samples.
    pub samples: u64,
}

/// Everything the decoder counted, lost or repaired.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ImulStats {
    /// File size, bytes.
    pub bytes: u64,
    /// Whether the header CRC matched.
    pub header_crc_ok: bool,
    /// Valid records (CRC and magic good), of every type, duplicates included.
    pub records: u64,
    /// Distinct samples kept.
    pub samples: u64,
    /// Slots of all 0xFF or all 0x00 (no data).
    pub empty_slots: u64,
    /// Byte offsets of records whose CRC did not match.
    pub crc_failures: Vec<u64>,
    /// Byte offsets of slots whose first two bytes were not `A5 5A`.
    pub bad_magic: Vec<u64>,
    /// Times the decoder found a good record again after bad slots.
    pub resyncs: u64,
    /// Records of reserved or unknown types, skipped.
    pub skipped_records: u64,
    /// Samples with a seq seen before and an identical payload, dropped.
    pub duplicates: u64,
    /// Samples with a seq seen before and a different payload.
    pub conflicts: Vec<Conflict>,
    /// Byte offsets of samples whose ticks did not increase with seq, dropped.
    pub time_faults: Vec<u64>,
    /// Gaps in seq (and OVERRUN flags).
    pub gaps: Vec<Gap>,
    /// Total samples missing in gaps.
    pub samples_missing: u64,
    /// Times the 32-bit tick counter wrapped.
    pub tick_wraps: u64,
    /// Bytes of an incomplete last record (0 if none).
    pub partial_tail_bytes: u64,
    /// Whether the 0x0E end-of-session record was found.
    pub end_record: bool,
    /// Valid records after the end-of-session record.
    pub records_after_end: u64,
    /// Truncated: a partial last record or no end-of-session record.
    pub truncated: bool,
    /// Saturation runs per sensor and axis.
    pub saturation: Vec<SaturationRun>,
    /// Nominal rate from the header, Hz.
    pub nominal_rate_hz: f64,
    /// Robust fit of time against seq, Hz (NaN with fewer than two samples).
    pub effective_rate_hz: f64,
    /// Things a reader should know (end record disagreeing with the data, etc.).
    pub warnings: Vec<String>,
}

impl ImulStats {
    /// Whether anything was lost or repaired (CRC failures, gaps, conflicts, truncation, …).
    pub fn data_loss(&self) -> bool {
        !self.crc_failures.is_empty()
            || !self.bad_magic.is_empty()
            || !self.conflicts.is_empty()
            || !self.time_faults.is_empty()
            || self.samples_missing > 0
            || self.gaps.iter().any(|g| g.overrun)
            || self.truncated
            || !self.header_crc_ok
    }
}

/// A decoded IMUL log.
#[derive(Debug, Clone, PartialEq)]
pub struct ImulLog {
    /// The header.
    pub header: Header,
    /// Distinct samples in seq order.
    pub samples: Vec<Sample>,
    /// 0x02 edge captures in file order (duplicates removed).
    pub edges: Vec<EdgeCapture>,
    /// 0x03 time anchors.
    pub anchors: Vec<Anchor>,
    /// The 0x0E record, if present.
    pub end: Option<EndRecord>,
    /// What the decoder counted.
    pub stats: ImulStats,
}

impl ImulLog {
    /// The samples as an [`ImuStream`] on the unit's local time (saturation flags kept).
    pub fn to_stream(&self) -> ImuStream {
        let mut s = ImuStream::new(self.header.unit_label.clone());
        s.t_s.reserve(self.samples.len());
        for x in &self.samples {
            s.push(x.t_s, x.gyro_rad_s, x.accel_m_s2, x.saturation);
        }
        s
    }
}

/// Decode an IMUL v1 log from bytes.
///
/// Strict mode returns [`crate::Error::Imul`] at the first bad record (offset, what, expected,
/// found); lossy mode recovers as `docs/imul-v1.md` describes and counts everything in
/// [`ImulLog::stats`]. A file that is not IMUL at all (short, bad magic, other version) is an
/// error in both modes. Never panics, whatever the bytes.
pub fn decode(bytes: &[u8], mode: Mode) -> Result<ImulLog> {
    let strict = mode == Mode::Strict;
    let (header, header_crc_ok) = Header::parse(bytes)?;
    if strict && !header_crc_ok {
        return Err(imul_err(
            508,
            "header CRC",
            "CRC-32 of bytes 0..508".into(),
            "a mismatch".into(),
        ));
    }
    let mut st = ImulStats {
        bytes: bytes.len() as u64,
        header_crc_ok,
        nominal_rate_hz: header.nominal_rate_hz(),
        ..ImulStats::default()
    };
    if !header_crc_ok {
        st.warnings
            .push("header CRC mismatch: header fields used as found".into());
    }
    let body = &bytes[HEADER_SIZE..];
    let n_slots = body.len() / RECORD_SIZE;
    let tail = body.len() % RECORD_SIZE;

    // Pass 1: slots → raw records (file order).
    let mut raw_samples: Vec<(SampleRecord, u64)> = Vec::with_capacity(n_slots);
    let mut raw_edges: Vec<(EdgeRecord, u64)> = Vec::new();
    let mut raw_anchors: Vec<AnchorRecord> = Vec::new();
    let mut end: Option<EndRecord> = None;
    let mut in_bad = false;
    for (k, chunk) in body.chunks_exact(RECORD_SIZE).enumerate() {
        let offset = (HEADER_SIZE + k * RECORD_SIZE) as u64;
        let mut slot = [0u8; RECORD_SIZE];
        slot.copy_from_slice(chunk);
        match parse_slot(&slot) {
            Slot::Empty => st.empty_slots += 1,
            Slot::BadMagic => {
                if strict {
                    return Err(imul_err(
                        offset,
                        "record magic",
                        "A5 5A".into(),
                        format!("{:02X} {:02X}", slot[0], slot[1]),
                    ));
                }
                st.bad_magic.push(offset);
                in_bad = true;
            }
            Slot::BadCrc(stored, computed) => {
                if strict {
                    return Err(imul_err(
                        offset,
                        &format!("record type 0x{:02X} CRC", slot[2]),
                        format!("0x{computed:08X}"),
                        format!("0x{stored:08X}"),
                    ));
                }
                st.crc_failures.push(offset);
                in_bad = true;
            }
            Slot::Record(rec) => {
                if in_bad {
                    st.resyncs += 1;
                    in_bad = false;
                }
                st.records += 1;
                if end.is_some() {
                    st.records_after_end += 1;
                }
                match rec {
                    Record::Sample(s) => raw_samples.push((s, offset)),
                    Record::Edge(e) => raw_edges.push((e, offset)),
                    Record::Anchor(a) => raw_anchors.push(a),
                    Record::End(e) => {
                        if end.is_none() {
                            end = Some(e);
                        }
                    }
                    Record::Other { .. } => st.skipped_records += 1,
                }
            }
        }
    }
    if tail != 0 {
        if strict {
            return Err(imul_err(
                (HEADER_SIZE + n_slots * RECORD_SIZE) as u64,
                "last record",
                format!("{RECORD_SIZE} bytes"),
                format!("{tail} bytes"),
            ));
        }
        st.partial_tail_bytes = tail as u64;
    }
    st.end_record = end.is_some();
    st.truncated = tail != 0 || end.is_none();
    if st.records_after_end > 0 {
        st.warnings.push(format!(
            "{} valid records after the end-of-session record (kept)",
            st.records_after_end
        ));
    }

    // Pass 2: unwrap seq in file order, drop duplicates, keep the first of a conflict. `kept`
    // stays sorted by seq; only a seq at or below the highest so far needs a search.
    let payload_at = |offset: u64| &bytes[offset as usize + 3..offset as usize + 28];
    let mut kept: Vec<(u64, SampleRecord, u64)> = Vec::with_capacity(raw_samples.len());
    let mut prev_raw: Option<(u32, i64)> = None;
    let mut reordered = 0u64;
    for (s, offset) in raw_samples {
        let seq_u = match prev_raw {
            None => i64::from(s.seq),
            Some((raw, u)) => u + i64::from(s.seq.wrapping_sub(raw) as i32),
        };
        if seq_u < 0 {
            // A seq far before the first sample cannot be placed: treat it as corrupt.
            if strict {
                return Err(imul_err(
                    offset,
                    "sample seq",
                    "a seq after the first sample's".into(),
                    s.seq.to_string(),
                ));
            }
            st.time_faults.push(offset);
            continue;
        }
        let seq_u = seq_u as u64;
        prev_raw = Some((s.seq, seq_u as i64));
        if kept.last().is_none_or(|l| l.0 < seq_u) {
            kept.push((seq_u, s, offset));
            continue;
        }
        let pos = kept.partition_point(|k| k.0 < seq_u);
        if pos < kept.len() && kept[pos].0 == seq_u {
            let first_offset = kept[pos].2;
            if strict {
                return Err(imul_err(
                    offset,
                    "sample seq",
                    format!("a seq not seen before (seq {seq_u} first at byte {first_offset})"),
                    "a repeat".into(),
                ));
            }
            if payload_at(first_offset) == payload_at(offset) {
                st.duplicates += 1;
            } else {
                st.conflicts.push(Conflict {
                    seq: seq_u,
                    kept_offset: first_offset,
                    dropped_offset: offset,
                });
            }
            continue;
        }
        if strict {
            return Err(imul_err(
                offset,
                "sample seq",
                "increasing seq".into(),
                format!("{seq_u} after {}", kept.last().map(|l| l.0).unwrap_or(0)),
            ));
        }
        // A new seq below the highest so far: a misplaced sector.
        kept.insert(pos, (seq_u, s, offset));
        reordered += 1;
    }
    if reordered > 0 {
        st.warnings.push(format!(
            "{reordered} samples out of seq order in the file (put in order)"
        ));
    }

    // Pass 3: unwrap ticks along seq, compute times and SI values.
    let tick_hz = f64::from(header.tick_hz);
    let mut samples: Vec<Sample> = Vec::with_capacity(kept.len());
    let mut prev_tick: Option<(u32, i64)> = None;
    let mut start_u: i64 = 0;
    let use_k = header.has_g_sensitivity();
    let temp_valid = header.header_flags & header_flag::TEMPERATURE != 0;
    for (seq_u, s, offset) in kept {
        let ticks_u = match prev_tick {
            None => {
                let t0 = i64::from(s.ticks);
                start_u = t0 - i64::from(s.ticks.wrapping_sub(header.start_ticks) as i32);
                t0
            }
            Some((raw, u)) => {
                let d = i64::from(s.ticks.wrapping_sub(raw) as i32);
                if d <= 0 {
                    if strict {
                        return Err(imul_err(
                            offset,
                            "sample ticks",
                            format!("ticks after {raw} (seq {seq_u})"),
                            s.ticks.to_string(),
                        ));
                    }
                    st.time_faults.push(offset);
                    continue;
                }
                if s.ticks < raw {
                    st.tick_wraps += 1;
                }
                u + d
            }
        };
        prev_tick = Some((s.ticks, ticks_u));
        let accel = header.accel_cal.apply(s.accel_counts);
        let mut gyro = header.gyro_cal.apply(s.gyro_counts);
        if use_k {
            let k = &header.gyro_g_sensitivity;
            for (r, g) in gyro.iter_mut().enumerate() {
                *g -= (0..3)
                    .map(|c| f64::from(k[3 * r + c]) * accel[c])
                    .sum::<f64>();
            }
        }
        let mut sat = 0u8;
        if s.flags & sample_flag::GYR_SAT != 0 || at_limit(&s.gyro_counts, &header.gyro_cal) {
            sat |= SampleFlags::GYRO_SATURATED;
        }
        if s.flags & sample_flag::ACC_SAT != 0 || at_limit(&s.accel_counts, &header.accel_cal) {
            sat |= SampleFlags::ACCEL_SATURATED;
        }
        samples.push(Sample {
            seq: seq_u,
            ticks: ticks_u,
            t_s: (ticks_u - start_u) as f64 / tick_hz,
            flags: s.flags,
            gyro_counts: s.gyro_counts,
            accel_counts: s.accel_counts,
            temp_raw: s.temp_raw,
            aux: s.aux,
            gyro_rad_s: gyro,
            accel_m_s2: accel,
            temperature_c: (temp_valid && s.temp_raw != TEMP_NONE).then(|| {
                f64::from(s.temp_raw) * f64::from(header.temp_scale)
                    + f64::from(header.temp_offset_c)
            }),
            saturation: SampleFlags(sat),
            offset,
        });
    }
    st.samples = samples.len() as u64;

    // Gaps.
    for w in samples.windows(2) {
        let jump = w[1].seq - w[0].seq;
        let overrun = w[1].flags & sample_flag::OVERRUN != 0;
        if jump > 1 || overrun {
            st.gaps.push(Gap {
                start_s: w[0].t_s,
                end_s: w[1].t_s,
                missing: jump - 1,
                seq_after: w[1].seq,
                overrun,
            });
            st.samples_missing += jump - 1;
        }
    }

    // Edges, anchors, end: unwrap their ticks against the sample they name.
    let unwrap_at = |seq: u32, ticks: u32| -> Option<i64> {
        let s = nearest_sample(&samples, seq)?;
        Some(s.ticks + i64::from(ticks.wrapping_sub(s.ticks as u32) as i32))
    };
    let mut edges: Vec<EdgeCapture> = Vec::with_capacity(raw_edges.len());
    let mut seen_edges: HashMap<(u32, u32, bool), ()> = HashMap::new();
    for (e, offset) in raw_edges {
        if seen_edges
            .insert((e.edge_count, e.ticks, e.to_active), ())
            .is_some()
        {
            st.duplicates += 1;
            continue;
        }
        match unwrap_at(e.seq, e.ticks) {
            Some(t) => edges.push(EdgeCapture {
                record: e,
                ticks: t,
                t_s: (t - start_u) as f64 / tick_hz,
                offset,
            }),
            None => st.warnings.push(format!(
                "edge record at byte {offset} names no sample (no samples decoded): ignored"
            )),
        }
    }
    let anchors: Vec<Anchor> = raw_anchors
        .into_iter()
        .filter_map(|a| {
            unwrap_at(a.seq, a.ticks).map(|t| Anchor {
                record: a,
                t_s: (t - start_u) as f64 / tick_hz,
            })
        })
        .collect();
    if let (Some(e), Some(last)) = (end, samples.last()) {
        let decoded = samples.len() as u64;
        if (last.seq as u32) != e.last_seq {
            st.warnings.push(format!(
                "end record: last seq {} but the last sample decoded has seq {}",
                e.last_seq, last.seq as u32
            ));
        }
        if u64::from(e.samples_written) != decoded {
            st.warnings.push(format!(
                "end record: {} samples written, {} decoded",
                e.samples_written, decoded
            ));
        }
    }

    st.saturation = saturation_runs(&samples, &header);
    st.effective_rate_hz = effective_rate_hz(samples.iter().map(|s| (s.seq, s.t_s)));
    Ok(ImulLog {
        header,
        samples,
        edges,
        anchors,
        end,
        stats: st,
    })
}

fn at_limit(raw: &[i16; 3], cal: &super::format::Calibration) -> bool {
    raw.iter().any(|&v| v <= cal.raw_min || v >= cal.raw_max)
}

/// The sample with `seq` (low 32 bits), else the nearest one before it, else the first.
fn nearest_sample(samples: &[Sample], seq: u32) -> Option<&Sample> {
    // Compare in the unwrapped domain near the samples' own seqs: find by low bits.
    let first = samples.first()?;
    let base = first.seq;
    let target = base as i64 + i64::from(seq.wrapping_sub(base as u32) as i32);
    let i = samples.partition_point(|s| (s.seq as i64) <= target);
    Some(&samples[i.saturating_sub(1)])
}

fn saturation_runs(samples: &[Sample], header: &Header) -> Vec<SaturationRun> {
    let mut runs = Vec::new();
    for (sensor, cal, bit) in [
        ("gyro", &header.gyro_cal, sample_flag::GYR_SAT),
        ("accel", &header.accel_cal, sample_flag::ACC_SAT),
    ] {
        // Axis 0..2 from the raw limits; 3 = the firmware's flag with no axis at a limit.
        for axis in 0..4u8 {
            let mut open: Option<(f64, f64, u64, u64)> = None; // start, end, count, last seq
            for s in samples {
                let raw = if sensor == "gyro" {
                    s.gyro_counts
                } else {
                    s.accel_counts
                };
                let hit = if axis < 3 {
                    let v = raw[usize::from(axis)];
                    v <= cal.raw_min || v >= cal.raw_max
                } else {
                    s.flags & bit != 0 && !at_limit(&raw, cal)
                };
                open = match (open, hit) {
                    (Some((a, _, n, last)), true) if s.seq == last + 1 => {
                        Some((a, s.t_s, n + 1, s.seq))
                    }
                    (Some(r), true) => {
                        runs.push(run(sensor, axis, r));
                        Some((s.t_s, s.t_s, 1, s.seq))
                    }
                    (None, true) => Some((s.t_s, s.t_s, 1, s.seq)),
                    (Some(r), false) => {
                        runs.push(run(sensor, axis, r));
                        None
                    }
                    (None, false) => None,
                };
            }
            if let Some(r) = open {
                runs.push(run(sensor, axis, r));
            }
        }
    }
    runs
}

fn run(sensor: &str, axis: u8, r: (f64, f64, u64, u64)) -> SaturationRun {
    SaturationRun {
        sensor: sensor.into(),
        axis: (axis < 3).then_some(axis),
        start_s: r.0,
        end_s: r.1,
        samples: r.2,
    }
}

/// Effective rate from (seq, t) pairs: the median of slopes `Δseq / Δt` between each sample and
/// the one half the record later (robust to outliers, exact for a constant rate), Hz.
pub fn effective_rate_hz(points: impl Iterator<Item = (u64, f64)>) -> f64 {
    let p: Vec<(u64, f64)> = points.collect();
    if p.len() < 2 {
        return f64::NAN;
    }
    let h = (p.len() / 2).max(1);
    let mut rates: Vec<f64> = (0..p.len() - h)
        .filter_map(|i| {
            let dt = p[i + h].1 - p[i].1;
            let dn = p[i + h].0.saturating_sub(p[i].0) as f64;
            (dt > 0.0 && dn > 0.0).then(|| dn / dt)
        })
        .collect();
    if rates.is_empty() {
        return f64::NAN;
    }
    let mid = rates.len() / 2;
    rates.select_nth_unstable_by(mid, f64::total_cmp);
    rates[mid]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn effective_rate_of_a_clean_line_is_exact() {
        let r = effective_rate_hz((0..1000u64).map(|k| (k, k as f64 / 101.5)));
        assert!((r - 101.5).abs() < 1e-9, "{r}");
    }

    #[test]
    fn effective_rate_ignores_a_few_outliers() {
        let r = effective_rate_hz(
            (0..1000u64).map(|k| (k, k as f64 / 98.0 + if k % 97 == 0 { 0.5 } else { 0.0 })),
        );
        assert!((r - 98.0).abs() < 0.05, "{r}");
    }
}
