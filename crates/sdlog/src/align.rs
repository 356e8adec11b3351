//! Several logs → one time base: format detection, per-unit decoding, sync, clock maps and
//! resampling onto a common grid, with the decode report.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::cwa;
use crate::error::{Error, Result};
use crate::imul::{self, Mode};
use crate::report::{DecodeReport, GapReport, GridReport, ResampleReport, SyncReport, UnitReport};
use crate::stream::{CsvColumns, CsvUnits, ImuStream, SampleFlags};
use crate::sync::{self, ClockMap, ClockMethod, SyncDetection, SyncInput};

/// Clock tolerance assumed for formats that declare none (CWA, CSV), ppm.
pub const ASSUMED_TOLERANCE_PPM: f64 = 50.0;

/// A log format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// IMUL v1 (magic `IMUL`).
    Imul,
    /// Axivity CWA (header `MD`).
    Cwa,
    /// IMU CSV (anything else).
    Csv,
}

impl Format {
    /// Detect by magic: `IMUL`, CWA's `MD` header, else CSV.
    pub fn detect(bytes: &[u8]) -> Format {
        if bytes.starts_with(&imul::MAGIC) {
            Format::Imul
        } else if bytes.starts_with(b"MD") {
            Format::Cwa
        } else {
            Format::Csv
        }
    }

    /// `imul`, `cwa` or `csv`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Imul => "imul",
            Format::Cwa => "cwa",
            Format::Csv => "csv",
        }
    }
}

/// Options of a decode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecodeOptions {
    /// Strict (fail on the first bad record) or lossy (recover and count).
    pub mode: Mode,
    /// Resampling rate, Hz. None: the reference's nominal rate for several logs; a single log
    /// keeps its own samples.
    pub rate_hz: Option<f64>,
    /// Without sync trains, align by the units' start times (with a warning) instead of failing.
    pub align_by_start_time: bool,
    /// Units of CSV inputs.
    pub csv_units: CsvUnits,
    /// Header names of CSV inputs' columns (absent: the standard `t,gx,gy,gz,ax,ay,az`).
    #[serde(default, skip_serializing_if = "CsvColumns::is_standard")]
    pub csv_columns: CsvColumns,
    /// Clock maps found outside the decoder, by input (empty, or one entry per input: `None`
    /// for the reference and for units aligned as usual). A given map is used as it is,
    /// instead of the sync trains or the start times (the CLI's `--align-by-motion`: see
    /// [`ClockMap::corrected_by_lag`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub clock_maps: Vec<Option<ClockMap>>,
}

impl Default for DecodeOptions {
    fn default() -> Self {
        Self {
            mode: Mode::Lossy,
            rate_hz: None,
            align_by_start_time: false,
            csv_units: CsvUnits::default(),
            csv_columns: CsvColumns::default(),
            clock_maps: Vec::new(),
        }
    }
}

/// One decoded unit on its own local time.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitLog {
    /// Samples, local time, SI.
    pub stream: ImuStream,
    /// Seq of each sample (IMUL: from the records; other formats: from the time steps).
    pub seq: Vec<u64>,
    /// Sync found.
    pub sync: SyncDetection,
    /// Wall-clock time of local time 0, Unix s (None when unknown).
    pub start_unix_s: Option<f64>,
    /// Declared (or assumed) clock tolerance, ppm.
    pub tolerance_ppm: f64,
    /// Session id from the log header (IMUL, CWA), None when the format has none.
    pub session_id: Option<u32>,
    /// The report, clock map still the identity.
    pub report: UnitReport,
}

fn file_stem(file: &str) -> String {
    Path::new(file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| file.to_string())
}

/// Seqs from time steps for formats without a counter: a step of `k` median periods (k ≥ 2,
/// rounded) counts `k − 1` missing samples.
fn seq_from_times(t: &[f64]) -> Vec<u64> {
    let med = sync::median_step(t);
    let mut seq = Vec::with_capacity(t.len());
    let mut s = 0u64;
    for (i, &x) in t.iter().enumerate() {
        if i > 0 {
            let step = x - t[i - 1];
            s = s.saturating_add(if med > 0.0 && step > 1.5 * med {
                (step / med).round().max(1.0) as u64
            } else {
                1
            });
        }
        seq.push(s);
    }
    seq
}

fn gaps_from_seq(t: &[f64], seq: &[u64]) -> Vec<GapReport> {
    (1..t.len().min(seq.len()))
        .filter(|&i| seq[i] > seq[i - 1].saturating_add(1))
        .map(|i| GapReport {
            start_s: t[i - 1],
            end_s: t[i],
            missing: seq[i] - seq[i - 1] - 1,
        })
        .collect()
}

fn sync_report(d: &SyncDetection) -> SyncReport {
    SyncReport {
        trains: d.trains.len() as u64,
        edges: d.edges,
        edges_rejected: d.edges_rejected,
        edges_from_capture: d.edges_from_capture,
        glitches: d.glitches,
        captures_unmatched: d.captures_unmatched,
        trains_refined: d.trains_refined,
        codes: d.trains.iter().map(|t| t.code.clone()).collect(),
        train_starts_s: d.trains.iter().map(|t| t.start_s()).collect(),
    }
}

/// Decode one log of any format (detected by magic) onto its own local time.
///
/// Never panics, whatever the bytes; errors name the input.
pub fn read_unit(file: &str, bytes: &[u8], opts: &DecodeOptions) -> Result<UnitLog> {
    let wrap = |e: Error| Error::InFile {
        file: file.to_string(),
        source: Box::new(e),
    };
    let format = Format::detect(bytes);
    match format {
        Format::Imul => {
            let log = imul::decode(bytes, opts.mode).map_err(wrap)?;
            let mut stream = log.to_stream();
            if stream.label.is_empty() {
                stream.label = file_stem(file);
            }
            let seq: Vec<u64> = log.samples.iter().map(|s| s.seq).collect();
            let level: Vec<bool> = log.samples.iter().map(|s| s.sync_level()).collect();
            let caps: Vec<(f64, bool)> = log
                .edges
                .iter()
                .map(|e| (e.t_s, e.record.to_active))
                .collect();
            let h = &log.header;
            let sync = sync::detect(&SyncInput {
                t_s: &stream.t_s,
                seq: &seq,
                level: &level,
                captures: &caps,
                min_width_s: f64::from(h.sync_min_width_ms) * 1e-3,
                max_width_s: f64::from(h.sync_max_width_ms) * 1e-3,
            });
            let st = &log.stats;
            let report = UnitReport {
                file: file.to_string(),
                label: stream.label.clone(),
                format: format.name().into(),
                records: st.records,
                samples: st.samples,
                crc_failures: st.crc_failures.clone(),
                bad_magic: st.bad_magic.clone(),
                resyncs: st.resyncs,
                duplicates: st.duplicates,
                conflicts: st.conflicts.clone(),
                gaps: st
                    .gaps
                    .iter()
                    .map(|g| GapReport {
                        start_s: g.start_s,
                        end_s: g.end_s,
                        missing: g.missing,
                    })
                    .collect(),
                samples_missing: st.samples_missing,
                truncated: st.truncated,
                saturation: st.saturation.clone(),
                nominal_rate_hz: Some(st.nominal_rate_hz),
                effective_rate_hz: st.effective_rate_hz,
                sync: sync_report(&sync),
                clock_map: ClockMap::reference(),
                resampled: None,
                data_loss: st.data_loss(),
                warnings: st.warnings.clone(),
                decoder: serde_json::to_value(st).unwrap_or(serde_json::Value::Null),
            };
            if stream.is_empty() {
                return Err(Error::Input {
                    file: file.to_string(),
                    message: format!(
                        "no samples: the IMUL header is valid but no sample record was decoded ({} bytes after the {}-byte header, {} valid records, {} CRC failures, {} slots with a bad record magic)",
                        bytes.len().saturating_sub(imul::HEADER_SIZE),
                        imul::HEADER_SIZE,
                        st.records,
                        st.crc_failures.len(),
                        st.bad_magic.len()
                    ),
                });
            }
            Ok(UnitLog {
                stream,
                seq,
                sync,
                // The header's wall clock, else the first time anchor's.
                start_unix_s: if h.start_unix_us != 0 {
                    Some(h.start_unix_us as f64 * 1e-6)
                } else {
                    log.anchors
                        .first()
                        .map(|a| a.record.unix_us as f64 * 1e-6 - a.t_s)
                },
                tolerance_ppm: f64::from(h.clock_tolerance_ppm),
                session_id: Some(h.session_id),
                report,
            })
        }
        Format::Cwa => {
            let log =
                cwa::decode(bytes, opts.mode == Mode::Strict).map_err(|e| wrap(Error::Cwa(e)))?;
            let stream = log.to_stream();
            let seq = seq_from_times(&stream.t_s);
            let t0 = log.start_unix_s().unwrap_or(0.0);
            let st = &log.stats;
            if stream.is_empty() {
                return Err(Error::Input {
                    file: file.to_string(),
                    message: format!(
                        "no samples: the CWA header is valid but no sample was decoded ({} data blocks read, {} checksum failures)",
                        st.blocks_read,
                        st.checksum_failures.len()
                    ),
                });
            }
            let gaps: Vec<GapReport> = if st.sequence_gaps.is_empty() {
                gaps_from_seq(&stream.t_s, &seq)
            } else {
                st.sequence_gaps
                    .iter()
                    .map(|g| GapReport {
                        start_s: g.start_unix_s - t0,
                        end_s: g.end_unix_s - t0,
                        missing: ((g.end_unix_s - g.start_unix_s) * log.header.nominal_rate_hz)
                            .round()
                            .max(1.0) as u64
                            - 1,
                    })
                    .collect()
            };
            let mut warnings = vec!["CWA logs carry no sync pulses".to_string()];
            if st.non_monotonic_samples > 0 {
                warnings.push(format!(
                    "{} samples with non-increasing time dropped by the CWA reader",
                    st.non_monotonic_samples
                ));
            }
            let report = UnitReport {
                file: file.to_string(),
                label: stream.label.clone(),
                format: format.name().into(),
                records: st.blocks_read as u64,
                samples: stream.len() as u64,
                crc_failures: st.checksum_failures.clone(),
                bad_magic: st
                    .invalid_blocks
                    .iter()
                    .map(|b| b.offset)
                    .chain(st.unknown_blocks.iter().copied())
                    .collect(),
                resyncs: 0,
                duplicates: st.duplicates.len() as u64,
                conflicts: Vec::new(),
                samples_missing: gaps.iter().map(|g| g.missing).sum(),
                gaps,
                truncated: st.truncated,
                saturation: saturation_runs_from_flags(&stream),
                nominal_rate_hz: Some(log.header.nominal_rate_hz),
                effective_rate_hz: imul::effective_rate_hz(
                    seq.iter().copied().zip(stream.t_s.iter().copied()),
                ),
                sync: SyncReport::default(),
                clock_map: ClockMap::reference(),
                resampled: None,
                data_loss: st.data_loss(),
                warnings,
                decoder: serde_json::to_value(st).unwrap_or(serde_json::Value::Null),
            };
            Ok(UnitLog {
                stream,
                seq,
                sync: SyncDetection::default(),
                start_unix_s: Some(t0),
                tolerance_ppm: ASSUMED_TOLERANCE_PPM,
                session_id: Some(log.header.session_id),
                report,
            })
        }
        Format::Csv => {
            let label = file_stem(file);
            let stream = ImuStream::read_csv_with(bytes, Path::new(file), &label, opts.csv_units, &opts.csv_columns)?;
            let seq = seq_from_times(&stream.t_s);
            let gaps = gaps_from_seq(&stream.t_s, &seq);
            let report = UnitReport {
                file: file.to_string(),
                label: label.clone(),
                format: format.name().into(),
                records: stream.len() as u64,
                samples: stream.len() as u64,
                crc_failures: Vec::new(),
                bad_magic: Vec::new(),
                resyncs: 0,
                duplicates: 0,
                conflicts: Vec::new(),
                samples_missing: gaps.iter().map(|g| g.missing).sum(),
                data_loss: !gaps.is_empty(),
                gaps,
                truncated: false,
                saturation: saturation_runs_from_flags(&stream),
                nominal_rate_hz: None,
                effective_rate_hz: imul::effective_rate_hz(
                    seq.iter().copied().zip(stream.t_s.iter().copied()),
                ),
                sync: SyncReport::default(),
                clock_map: ClockMap::reference(),
                resampled: None,
                warnings: vec!["CSV streams carry no sync pulses".to_string()],
                decoder: serde_json::Value::Null,
            };
            Ok(UnitLog {
                stream,
                seq,
                sync: SyncDetection::default(),
                start_unix_s: None,
                tolerance_ppm: ASSUMED_TOLERANCE_PPM,
                session_id: None,
                report,
            })
        }
    }
}

fn saturation_runs_from_flags(s: &ImuStream) -> Vec<imul::SaturationRun> {
    let mut runs = Vec::new();
    for (sensor, bit) in [
        ("gyro", SampleFlags::GYRO_SATURATED),
        ("accel", SampleFlags::ACCEL_SATURATED),
    ] {
        let mut open: Option<(f64, f64, u64)> = None;
        for (t, f) in s.t_s.iter().zip(&s.flags) {
            if f.contains(bit) {
                open = Some(match open {
                    Some((a, _, n)) => (a, *t, n + 1),
                    None => (*t, *t, 1),
                });
            } else if let Some((a, b, n)) = open.take() {
                runs.push(imul::SaturationRun {
                    sensor: sensor.into(),
                    axis: None,
                    start_s: a,
                    end_s: b,
                    samples: n,
                });
            }
        }
        if let Some((a, b, n)) = open {
            runs.push(imul::SaturationRun {
                sensor: sensor.into(),
                axis: None,
                start_s: a,
                end_s: b,
                samples: n,
            });
        }
    }
    runs
}

/// The units on one time base.
#[derive(Debug, Clone, PartialEq)]
pub struct Aligned {
    /// One stream per input, in input order, on the reference unit's time base (resampled onto
    /// one grid, unless a single log kept its own samples).
    pub streams: Vec<ImuStream>,
    /// The decode report.
    pub report: DecodeReport,
}

/// One log held in memory, named for the report.
#[derive(Debug, Clone, Copy)]
pub struct LogInput<'a> {
    /// The file name as given (reported, and the label's fallback).
    pub file: &'a str,
    /// Its bytes.
    pub bytes: &'a [u8],
}

/// Decode several logs and align them on the first one's clock.
///
/// Per unit after the first: match its sync trains to the reference's and fit the clock map
/// ([`sync::fit_clock_map`]); without a matched train, fail with [`Error::Align`] unless
/// `align_by_start_time` (then `t_ref = t + (start_unix − start_unix_ref)`, or `t_ref = t`
/// when a start time is unknown, with a warning). Then resample every unit onto one grid over
/// the time they all cover ([`resample`]); a single log keeps its samples unless a rate is set.
pub fn decode_logs(inputs: &[LogInput<'_>], opts: &DecodeOptions) -> Result<Aligned> {
    let units = read_units(inputs.len(), |k| read_unit(inputs[k].file, inputs[k].bytes, opts))?;
    align_units(units, opts)
}

/// The shank unit's lag behind the thigh unit's, as a line in reference time, found from the
/// data by the caller of [`decode_logs_realigned`] (`kneel_knee::motion_clock`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagLine {
    /// The lag at reference time 0, s: the second unit's sample that the first alignment puts
    /// at reference time `u` was taken at `t`, with `u = t + lag_s + drift_ppm · 10⁻⁶ · t`.
    pub lag_s: f64,
    /// How fast the lag grows, ppm.
    pub drift_ppm: f64,
    /// The scatter of the measurements about the line, ms (NaN when unknown).
    pub residual_rms_ms: f64,
}

/// Two logs that may share no sync pulse, aligned by what `find` sees in their data: first
/// [`decode_logs`] with the second aligned to the first by their sync trains, or else by their
/// start times; when it was the start times, `find` gets both streams on that alignment and
/// returns the second's lag behind the first ([`LagLine`]), and the two are decoded again with
/// the clock map that the lag corrects ([`ClockMap::corrected_by_lag`], method `motion`).
/// Returns the alignment and the lag found (None when the sync trains matched). `find`'s error
/// becomes an [`Error::Align`] that names the second unit.
pub fn decode_logs_realigned(
    inputs: &[LogInput<'_>],
    opts: &DecodeOptions,
    find: impl FnOnce(&ImuStream, &ImuStream) -> std::result::Result<LagLine, String>,
) -> Result<(Aligned, Option<LagLine>)> {
    if inputs.len() != 2 {
        return Err(Error::Option {
            option: "inputs".into(),
            expected: "two logs, to align the second to the first by their data".into(),
            found: inputs.len().to_string(),
        });
    }
    let opts = DecodeOptions { align_by_start_time: true, clock_maps: Vec::new(), ..opts.clone() };
    let first = decode_logs(inputs, &opts)?;
    let unit = &first.report.units[1];
    let m0 = unit.clock_map;
    if m0.method != ClockMethod::StartTime {
        return Ok((first, None));
    }
    let (label, file) = (unit.label.clone(), unit.file.clone());
    let lag = find(&first.streams[0], &first.streams[1]).map_err(|message| Error::Align { unit: label, file, message })?;
    drop(first);
    let opts = DecodeOptions {
        clock_maps: vec![None, Some(m0.corrected_by_lag(lag.lag_s, lag.drift_ppm, lag.residual_rms_ms))],
        ..opts
    };
    Ok((decode_logs(inputs, &opts)?, Some(lag)))
}

/// [`decode_logs`] on files (memory-mapped when large).
pub fn decode_files<P: AsRef<Path> + Sync>(paths: &[P], opts: &DecodeOptions) -> Result<Aligned> {
    let units = read_units(paths.len(), |k| {
        let p = paths[k].as_ref();
        let bytes = FileBytes::open(p)?;
        read_unit(&p.to_string_lossy(), &bytes, opts)
    })?;
    align_units(units, opts)
}

/// `read(k)` for the logs `0..n`, each on a core of its own (rayon); the error, if any, is the
/// first log's in input order, as when they are read one after the other.
fn read_units(n: usize, read: impl Fn(usize) -> Result<UnitLog> + Sync + Send) -> Result<Vec<UnitLog>> {
    use rayon::prelude::*;
    let units: Vec<Result<UnitLog>> = (0..n).into_par_iter().map(read).collect();
    units.into_iter().collect()
}

/// Align decoded units (see [`decode_logs`]).
pub fn align_units(units: Vec<UnitLog>, opts: &DecodeOptions) -> Result<Aligned> {
    if let Some(r) = opts.rate_hz {
        if !(r.is_finite() && r > 0.0) {
            return Err(Error::Option {
                option: "rate_hz (CLI: --rate)".into(),
                expected: "a finite rate > 0 Hz".into(),
                found: r.to_string(),
            });
        }
    }
    let Some(reference) = units.first() else {
        return Err(Error::Option {
            option: "inputs".into(),
            expected: "at least one log".into(),
            found: "none".into(),
        });
    };
    let ref_label = reference.report.label.clone();
    let ref_file = reference.report.file.clone();
    // "LABEL (file)": the label alone is ambiguous when two inputs share it.
    let who = |u: &UnitLog| format!("{} ({})", u.report.label, u.report.file);
    let mut warnings = Vec::new();
    for (i, u) in units.iter().enumerate() {
        if units[..i].iter().any(|o| o.report.label == u.report.label) {
            warnings.push(format!(
                "two inputs share the label `{}` ({})",
                u.report.label, u.report.file
            ));
        }
        if let (Some(a), Some(b)) = (reference.session_id, u.session_id) {
            if a != b && reference.report.format == u.report.format {
                warnings.push(format!(
                    "{}: session id {b} differs from the reference's {a}: a different recording?",
                    who(u)
                ));
            }
        }
    }
    if !opts.clock_maps.is_empty() && opts.clock_maps.len() != units.len() {
        return Err(Error::Option {
            option: "clock_maps".into(),
            expected: format!("none, or one entry per input ({})", units.len()),
            found: opts.clock_maps.len().to_string(),
        });
    }
    if opts.clock_maps.first().is_some_and(Option::is_some) {
        return Err(Error::Option {
            option: "clock_maps".into(),
            expected: "no map for the first input, the reference".into(),
            found: "a map".into(),
        });
    }
    let mut maps = vec![ClockMap::reference()];
    for (i, u) in units.iter().enumerate().skip(1) {
        if let Some(m) = opts.clock_maps.get(i).copied().flatten() {
            if !(m.a.is_finite() && m.a > 0.0 && m.b.is_finite()) {
                return Err(Error::Option {
                    option: "clock_maps".into(),
                    expected: "a finite rate factor a > 0 and a finite offset b".into(),
                    found: format!("a = {}, b = {} for {}", m.a, m.b, who(u)),
                });
            }
            maps.push(m);
            continue;
        }
        let duration_s = match (u.stream.t_s.first(), u.stream.t_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        let tol = reference.tolerance_ppm + u.tolerance_ppm;
        let pairs = sync::match_trains(&reference.sync.trains, &u.sync.trains);
        let map = match sync::fit_clock_map(
            &reference.sync.trains,
            &u.sync.trains,
            &pairs,
            tol,
            duration_s,
        ) {
            Some(m) => {
                if m.method == ClockMethod::OffsetOnly {
                    warnings.push(format!(
                        "{}: one sync train matched: aligned by offset only, error up to {:.1} ms over {duration_s:.0} s",
                        who(u),
                        m.error_bound_ms.unwrap_or(f64::NAN)
                    ));
                }
                if m.drift_ppm.abs() > 2.0 * tol {
                    warnings.push(format!(
                        "{}: drift {:.1} ppm exceeds twice the declared tolerances ({tol:.0} ppm together)",
                        who(u),
                        m.drift_ppm
                    ));
                }
                m
            }
            None if opts.align_by_start_time => {
                // Two units (a thigh and a shank): the way out, if their clocks were not set
                // together.
                let hint = if units.len() == 2 {
                    "; if the two clocks were not set together, --align-by-motion aligns the shank to the thigh by the knee's motion (align_by_motion in Python)"
                } else {
                    ""
                };
                let b = match (u.start_unix_s, reference.start_unix_s) {
                    (Some(su), Some(sr)) => {
                        warnings.push(format!(
                            "{}: no sync train matched the reference: aligned by start time{hint}",
                            who(u)
                        ));
                        su - sr
                    }
                    _ => {
                        warnings.push(format!(
                            "{}: no sync train matched the reference and a start time is unknown: local time 0 taken as reference time 0{hint}",
                            who(u)
                        ));
                        0.0
                    }
                };
                ClockMap {
                    a: 1.0,
                    b,
                    drift_ppm: 0.0,
                    residual_rms_ms: f64::NAN,
                    method: ClockMethod::StartTime,
                    edges_used: 0,
                    edges_outliers: 0,
                    trains_matched: 0,
                    error_bound_ms: None,
                }
            }
            None => {
                return Err(Error::Align {
                    unit: u.report.label.clone(),
                    file: u.report.file.clone(),
                    message: format!(
                        "no sync train matches the reference `{ref_label}` ({ref_file}) ({} trains there, {} here): set align_by_start_time (CLI: --align-by-start-time) to align the units by their start times instead, or, for a thigh and a shank unit, align_by_motion (CLI: --align-by-motion) to align them by the knee's motion",
                        reference.sync.trains.len(),
                        u.sync.trains.len()
                    ),
                });
            }
        };
        maps.push(map);
    }

    let single_kept = units.len() == 1 && opts.rate_hz.is_none();
    let mut streams = Vec::with_capacity(units.len());
    let mut reports = Vec::with_capacity(units.len());
    let mut grid_report = None;
    if single_kept {
        for (u, m) in units.into_iter().zip(maps) {
            let mut r = u.report;
            r.clock_map = m;
            streams.push(u.stream);
            reports.push(r);
        }
    } else {
        let rate_hz = opts
            .rate_hz
            .or(reference
                .report
                .nominal_rate_hz
                .filter(|r| r.is_finite() && *r > 0.0))
            .or(reference
                .stream
                .median_dt_s()
                .filter(|d| *d > 0.0)
                .map(|d| 1.0 / d))
            .ok_or_else(|| Error::Align {
                unit: ref_label.clone(),
                file: ref_file.clone(),
                message: "no rate to resample to: the reference has fewer than two samples".into(),
            })?;
        let mut start = f64::NEG_INFINITY;
        let mut end = f64::INFINITY;
        for (u, m) in units.iter().zip(&maps) {
            let (Some(a), Some(b)) = (u.stream.t_s.first(), u.stream.t_s.last()) else {
                return Err(Error::Align {
                    unit: u.report.label.clone(),
                    file: u.report.file.clone(),
                    message: "no samples".into(),
                });
            };
            start = start.max(m.apply(*a));
            end = end.min(m.apply(*b));
        }
        if !(end > start) {
            return Err(Error::Align {
                unit: ref_label.clone(),
                file: ref_file.clone(),
                message: format!(
                    "the units share no time: common span [{start:.3}, {end:.3}] s in reference time"
                ),
            });
        }
        let span = ((end - start) * rate_hz).floor();
        // A grid far longer than the inputs means a wrong rate or a broken time axis: refuse it
        // rather than allocate it.
        let inputs: f64 = units.iter().map(|u| u.stream.len() as f64).sum();
        let limit = 16.0 * inputs + 1e6;
        if !(span < limit) {
            return Err(Error::Align {
                unit: ref_label.clone(),
                file: ref_file.clone(),
                message: format!(
                    "the common grid would hold {span:.3e} samples at {rate_hz} Hz over [{start:.3}, {end:.3}] s for {inputs} input samples: check the rate and the time axes"
                ),
            });
        }
        let n = span as usize + 1;
        let grid: Vec<f64> = (0..n).map(|k| start + k as f64 / rate_hz).collect();
        for (u, m) in units.into_iter().zip(maps) {
            let t_ref: Vec<f64> = u.stream.t_s.iter().map(|&t| m.apply(t)).collect();
            let (s, mut rr) = resample(&u.stream, &t_ref, &u.seq, &grid);
            let mut r = u.report;
            // Samples outside the span all units cover have no place on the grid: say so.
            let before = t_ref.partition_point(|&t| t < start) as u64;
            let after = t_ref.len() as u64 - t_ref.partition_point(|&t| t <= end) as u64;
            rr.outside_span_samples = before + after;
            // Up to one grid period at an end is what any grid loses where the units' first or
            // last samples fall between grid times: counted, but not warned about.
            let beyond = |d: Option<f64>| d.is_some_and(|d| d > 1.0 / rate_hz);
            if beyond(t_ref.first().map(|t| start - t)) || beyond(t_ref.last().map(|t| t - end)) {
                r.warnings.push(format!(
                    "{} of {} samples outside the common time span [{start:.3}, {end:.3}] s (reference time) of all inputs, not written ({before} before it, {after} after it)",
                    before + after,
                    t_ref.len()
                ));
            }
            r.clock_map = m;
            r.resampled = Some(rr);
            streams.push(s);
            reports.push(r);
        }
        grid_report = Some(GridReport {
            rate_hz,
            start_s: start,
            samples: n as u64,
        });
    }
    let data_loss = reports.iter().any(|r| r.data_loss);
    Ok(Aligned {
        streams,
        report: DecodeReport {
            reference: ref_label,
            units: reports,
            grid: grid_report,
            data_loss,
            warnings,
        },
    })
}

/// Resample a stream onto `grid` (s, same time base as `t_s`) by linear interpolation.
///
/// Between two samples whose seqs differ by more than 3 (a gap longer than two samples) the
/// grid samples are NaN and flagged [`SampleFlags::GAP`]; across shorter gaps they are
/// interpolated and flagged [`SampleFlags::INTERPOLATED`]; grid times outside the samples are
/// gaps. Saturation flags of the two neighbours carry through.
pub fn resample(
    stream: &ImuStream,
    t_s: &[f64],
    seq: &[u64],
    grid: &[f64],
) -> (ImuStream, ResampleReport) {
    let mut out = ImuStream::new(stream.label.clone());
    let mut rep = ResampleReport::default();
    let n = t_s.len().min(seq.len()).min(stream.len());
    let nan = [f64::NAN; 3];
    let sat_mask = SampleFlags::GYRO_SATURATED | SampleFlags::ACCEL_SATURATED;
    let mut i = 0usize;
    for &g in grid {
        while i + 1 < n && t_s[i + 1] <= g {
            i += 1;
        }
        rep.samples += 1;
        if n == 0 || g < t_s[0] || g > t_s[n - 1] {
            out.push(g, nan, nan, SampleFlags(SampleFlags::GAP));
            rep.gap_samples += 1;
            continue;
        }
        if i + 1 >= n || t_s[i] == g {
            out.push(
                g,
                stream.gyro_rad_s[i],
                stream.accel_m_s2[i],
                SampleFlags(stream.flags[i].0 & sat_mask),
            );
            continue;
        }
        let jump = seq[i + 1].saturating_sub(seq[i]);
        if jump > 3 {
            out.push(g, nan, nan, SampleFlags(SampleFlags::GAP));
            rep.gap_samples += 1;
            continue;
        }
        let w = (g - t_s[i]) / (t_s[i + 1] - t_s[i]);
        let lerp = |a: [f64; 3], b: [f64; 3]| {
            [
                a[0] + w * (b[0] - a[0]),
                a[1] + w * (b[1] - a[1]),
                a[2] + w * (b[2] - a[2]),
            ]
        };
        let mut f = (stream.flags[i].0 | stream.flags[i + 1].0) & sat_mask;
        if jump > 1 {
            f |= SampleFlags::INTERPOLATED;
            rep.interpolated_samples += 1;
        }
        out.push(
            g,
            lerp(stream.gyro_rad_s[i], stream.gyro_rad_s[i + 1]),
            lerp(stream.accel_m_s2[i], stream.accel_m_s2[i + 1]),
            SampleFlags(f),
        );
    }
    (out, rep)
}

/// A file's bytes: memory-mapped when large, else read.
#[derive(Debug)]
pub enum FileBytes {
    /// A read-only memory map.
    Mapped(memmap2::Mmap),
    /// Read into memory.
    Read(Vec<u8>),
}

/// Files at least this large are memory-mapped.
pub const MMAP_MIN_BYTES: u64 = 1 << 20;

impl FileBytes {
    /// Open `path`: a memory map for files of at least [`MMAP_MIN_BYTES`], else (or when mapping
    /// fails) a plain read.
    pub fn open(path: &Path) -> Result<FileBytes> {
        let io = |source| Error::Io {
            path: PathBuf::from(path),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        if len >= MMAP_MIN_BYTES {
            // SAFETY: the map is read-only and we only ever read it as plain bytes. It is sound
            // as long as no other process truncates or rewrites the file while it is mapped;
            // logs are finished files copied off SD cards, and the decoder never relies on two
            // reads of the same byte agreeing (every value is read once and checked).
            #[allow(unsafe_code)]
            let map = unsafe { memmap2::Mmap::map(&file) };
            if let Ok(m) = map {
                return Ok(FileBytes::Mapped(m));
            }
        }
        let mut v = Vec::with_capacity(len as usize);
        std::io::Read::read_to_end(&mut &file, &mut v).map_err(io)?;
        Ok(FileBytes::Read(v))
    }
}

impl std::ops::Deref for FileBytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            FileBytes::Mapped(m) => m,
            FileBytes::Read(v) => v,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(t: &[f64]) -> ImuStream {
        let mut s = ImuStream::new("r");
        for &x in t {
            s.push(
                x,
                [x, 2.0 * x, -x],
                [3.0 * x, 0.0, 9.8],
                SampleFlags::default(),
            );
        }
        s
    }

    #[test]
    fn resampling_a_ramp_is_exact_and_gaps_are_masked() {
        let t: Vec<f64> = (0..10)
            .map(|k| k as f64 * 0.1)
            .chain((12..20).map(|k| k as f64 * 0.1))
            .chain((24..30).map(|k| k as f64 * 0.1))
            .collect();
        // Seq 9 → 12: two missing (interpolated); 19 → 24: four missing (a gap).
        let mut seq: Vec<u64> = (0..10).chain(12..20).chain(24..30).collect();
        let mut s = ramp(&t);
        s.flags[5] = SampleFlags(SampleFlags::GYRO_SATURATED);
        let grid: Vec<f64> = (0..60).map(|k| -0.05 + k as f64 * 0.05).collect();
        let (r, rep) = resample(&s, &t, &seq, &grid);
        assert_eq!(rep.samples, 60);
        for (k, &g) in grid.iter().enumerate() {
            let f = r.flags[k];
            if !(0.0..=2.9 + 1e-12).contains(&g) || (g > 1.9 + 1e-9 && g < 2.4 - 1e-9) {
                assert!(
                    f.contains(SampleFlags::GAP) && r.gyro_rad_s[k][0].is_nan(),
                    "t = {g}: {f:?}"
                );
            } else {
                assert!(!f.contains(SampleFlags::GAP), "t = {g}");
                assert!(
                    (r.gyro_rad_s[k][1] - 2.0 * g).abs() < 1e-12
                        && (r.accel_m_s2[k][0] - 3.0 * g).abs() < 1e-12,
                    "t = {g}"
                );
                assert_eq!(
                    f.contains(SampleFlags::INTERPOLATED),
                    g > t[9] && g < t[10],
                    "t = {g}"
                );
            }
        }
        // Saturation of sample 5 (t = 0.5) reaches the grid samples beside it.
        assert!(
            r.flags[11].contains(SampleFlags::GYRO_SATURATED)
                && r.flags[12].contains(SampleFlags::GYRO_SATURATED)
        );
        assert!(!r.flags[14].contains(SampleFlags::GYRO_SATURATED));
        assert_eq!(
            rep.gap_samples as usize,
            r.flags
                .iter()
                .filter(|f| f.contains(SampleFlags::GAP))
                .count()
        );
        // Seq, not time, decides: the same times with contiguous seqs interpolate everywhere.
        seq = (0..t.len() as u64).collect();
        let (r, _) = resample(&s, &t, &seq, &grid);
        assert_eq!(
            r.flags
                .iter()
                .filter(|f| f.contains(SampleFlags::GAP))
                .count(),
            1,
            "only the grid time before the first sample"
        );
    }

    #[test]
    fn seq_from_times_counts_missing_samples() {
        let t = [0.0, 0.01, 0.02, 0.05, 0.06, 0.5];
        assert_eq!(seq_from_times(&t), vec![0, 1, 2, 5, 6, 50]);
    }
}
