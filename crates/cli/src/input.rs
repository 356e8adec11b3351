//! Reading IMU inputs: IMU CSVs directly, raw logs (IMUL, CWA) through the decoder; pairs of
//! raw logs are decoded together so that they share one clock.

use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use kneel_sdlog::{
    AccelUnit, CsvColumns, CsvUnits, DecodeOptions, DecodeReport, FileBytes, Format, GyroUnit, ImuStream, UnitFinding,
    LogInput, Mode, TimeUnit,
};

use crate::cli::{AccUnitArg, GyroUnitArg, InputArgs, TimeUnitArg};
use crate::ui::Ui;

impl InputArgs {
    /// The CSV column units.
    pub fn csv_units(&self) -> CsvUnits {
        CsvUnits {
            gyro: match self.gyro_unit {
                GyroUnitArg::Rad => GyroUnit::Rad,
                GyroUnitArg::Dps => GyroUnit::Dps,
            },
            accel: match self.acc_unit {
                AccUnitArg::Ms2 => AccelUnit::Ms2,
                AccUnitArg::G => AccelUnit::G,
            },
            time: match self.time_unit {
                TimeUnitArg::S => TimeUnit::S,
                TimeUnitArg::Ms => TimeUnit::Ms,
                TimeUnitArg::Us => TimeUnit::Us,
                TimeUnitArg::Ns => TimeUnit::Ns,
            },
        }
    }

    /// Check the option values clap cannot: a bad value is a usage error (exit 2) naming the
    /// option.
    pub fn check(&self) -> Result<()> {
        if !(self.max_lag.is_finite() && self.max_lag > 0.0) {
            return Err(crate::exit::usage(format!(
                "invalid value `{}` for `--max-lag`: expected a finite time > 0 s",
                self.max_lag
            )));
        }
        if let Some(r) = self.rate {
            if !(r.is_finite() && r > 0.0) {
                return Err(crate::exit::usage(format!(
                    "invalid value `{r}` for `--rate`: expected a finite rate > 0 Hz"
                )));
            }
        }
        Ok(())
    }

    /// The decoder's options.
    pub fn decode_options(&self) -> DecodeOptions {
        DecodeOptions {
            mode: if self.strict {
                Mode::Strict
            } else {
                Mode::Lossy
            },
            rate_hz: self.rate,
            align_by_start_time: self.align_by_start_time,
            csv_units: self.csv_units(),
            csv_columns: self.csv_columns(),
            clock_maps: Vec::new(),
        }
    }

    /// The CSV column names (`--columns`, else the standard ones).
    pub fn csv_columns(&self) -> CsvColumns {
        self.columns.clone().unwrap_or_default()
    }
}

/// A file's bytes, or stdin's for `-`.
fn open(path: &Path) -> Result<FileBytes> {
    if crate::out::is_stdout(path) {
        let mut v = Vec::new();
        std::io::stdin()
            .read_to_end(&mut v)
            .context("reading stdin")?;
        return Ok(FileBytes::Read(v));
    }
    // The library's error names the file.
    FileBytes::open(path).map_err(anyhow::Error::new)
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "stdin".into())
}

/// One stream and, for a raw log, its decode report.
#[derive(Debug)]
pub struct Loaded {
    /// The samples.
    pub streams: Vec<ImuStream>,
    /// The decode report when raw logs were decoded.
    pub report: Option<DecodeReport>,
}

/// Read one IMU input (CSV or raw log).
pub fn read_one(path: &Path, args: &InputArgs, ui: &Ui) -> Result<Loaded> {
    read_many(&[path.to_path_buf()], args, ui)
}

/// Refuse a file given twice: it would decode as two units that agree exactly, and fail later
/// with a message about sync trains or hinge axes that does not say why. `twice(i, j)` says
/// how inputs `i` and `j` (from 0) were given.
pub fn check_distinct_inputs(paths: &[PathBuf], twice: impl Fn(usize, usize) -> String) -> Result<()> {
    let real: Vec<Option<PathBuf>> = paths.iter().map(|p| p.canonicalize().ok()).collect();
    for (j, b) in real.iter().enumerate() {
        if let Some(i) = real[..j].iter().position(|a| a.is_some() && a == b) {
            bail!("{}: {}: each unit has its own log or CSV", paths[j].display(), twice(i, j));
        }
    }
    Ok(())
}

/// How [`check_distinct_inputs`] names a file given twice among numbered inputs.
pub fn given_twice(i: usize, j: usize) -> String {
    format!("given twice (inputs {} and {})", i + 1, j + 1)
}

/// Read inputs that belong together: all CSVs are read as they are (they must already share
/// a time base); otherwise every input goes through the decoder together, aligned on the first
/// one's clock by the sync pulses.
pub fn read_many(paths: &[PathBuf], args: &InputArgs, ui: &Ui) -> Result<Loaded> {
    args.check()?;
    check_distinct_inputs(paths, given_twice)?;
    let bytes: Vec<FileBytes> = paths.iter().map(|p| open(p)).collect::<Result<_>>()?;
    let all_csv = bytes.iter().all(|b| Format::detect(b) == Format::Csv);
    let loaded = if args.align_by_motion {
        by_motion(paths, &bytes, args, ui)?
    } else if all_csv {
        // One file per core; the first file's error (in the order given) is the one reported.
        let columns = args.csv_columns();
        let parsed: Vec<Result<ImuStream>> = paths
            .par_iter()
            .zip(&bytes)
            .map(|(p, b)| {
                ImuStream::read_csv_with(&b[..], p, &stem(p), args.csv_units(), &columns)
                    .map_err(anyhow::Error::new)
            })
            .collect();
        Loaded {
            streams: parsed.into_iter().collect::<Result<_>>()?,
            report: None,
        }
    } else {
        let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        let inputs: Vec<LogInput<'_>> = names
            .iter()
            .zip(&bytes)
            .map(|(file, b)| LogInput {
                file,
                bytes: &b[..],
            })
            .collect();
        let aligned = kneel_sdlog::decode_logs(&inputs, &args.decode_options())
            .map_err(anyhow::Error::new)?;
        for w in decode_warnings(&aligned.report) {
            ui.warn(w);
        }
        Loaded {
            streams: aligned.streams,
            report: Some(aligned.report),
        }
    };
    let csv: Vec<bool> = match &loaded.report {
        None => vec![true; loaded.streams.len()],
        Some(r) => r.units.iter().map(|u| u.format == "csv").collect(),
    };
    for ((p, s), csv) in paths.iter().zip(&loaded.streams).zip(csv) {
        for w in unit_warnings(s, args, csv) {
            ui.warn(format!("{}: {w}", p.display()));
        }
    }
    Ok(loaded)
}

/// `--align-by-motion`: the two inputs through the decoder, the second aligned to the first
/// by their sync pulses or else by the knee's motion ([`kneel_sdlog::decode_logs_realigned`]
/// with [`kneel_knee::motion_clock`]).
fn by_motion(paths: &[PathBuf], bytes: &[FileBytes], args: &InputArgs, ui: &Ui) -> Result<Loaded> {
    if paths.len() != 2 {
        return Err(crate::exit::usage(format!(
            "--align-by-motion aligns two units joined by a knee (the thigh, then the shank): {} input{} given",
            paths.len(),
            if paths.len() == 1 { "" } else { "s" }
        )));
    }
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    let inputs: Vec<LogInput<'_>> =
        names.iter().zip(bytes).map(|(file, b)| LogInput { file, bytes: &b[..] }).collect();
    let params = kneel_knee::MotionSyncParams { max_lag_s: args.max_lag, ..Default::default() };
    // What the motion gave, when it was asked (the sync pulses did not match).
    let mut found = None;
    let (aligned, _) = kneel_sdlog::decode_logs_realigned(&inputs, &args.decode_options(), |thigh, shank| {
        let clock = kneel_knee::motion_clock(
            &thigh.t_s,
            &thigh.gyro_rad_s,
            &shank.gyro_rad_s,
            &kneel_knee::ImuCalibParams::default(),
            &params,
        )
        .map_err(|e| format!("aligning it to {} by the knee's motion: {e}", names[0]))?;
        let line = kneel_sdlog::LagLine {
            lag_s: clock.lag_s,
            drift_ppm: clock.drift_ppm,
            residual_rms_ms: clock.residual_rms_ms,
        };
        found = Some((clock, thigh.t_s.first().copied().unwrap_or(0.0)));
        Ok(line)
    })
    .map_err(anyhow::Error::new)?;
    match found {
        Some((clock, t0)) => ui.info(motion_line(&names, &clock, t0, aligned.report.units[1].clock_map.drift_ppm)),
        None => ui.info(format!("{}: its sync pulses match {}'s: aligned by them, not by the motion", names[1], names[0])),
    }
    for w in decode_warnings(&aligned.report) {
        ui.warn(w);
    }
    Ok(Loaded { streams: aligned.streams, report: Some(aligned.report) })
}

/// What `--align-by-motion` found, for the terminal.
/// `drift_ppm` is the clock map's (the report's sign: positive when the shank's clock runs
/// slow against the thigh's).
fn motion_line(names: &[String], clock: &kneel_knee::MotionClock, t0: f64, drift_ppm: f64) -> String {
    let n = clock.windows.len();
    format!(
        "{}: aligned to {} by the knee's motion: {:+.1} ms from the start times at the start, drift {:+.1} ppm ({n} window{}, {}); sync pulses align to a fraction of a millisecond, the motion to a few",
        names[1],
        names[0],
        clock.lag_at(t0) * 1e3,
        drift_ppm,
        if n == 1 { "" } else { "s" },
        if clock.residual_rms_ms.is_finite() {
            format!("{:.1} ms RMS about their line", clock.residual_rms_ms)
        } else {
            "drift unknown with one window: taken as 0".into()
        },
    )
}

/// The decode's warnings for the terminal: those about the whole decode as they are (they
/// name the unit and file), then each unit's prefixed with its file, since with several logs a
/// bare "header CRC mismatch" would not say which.
pub fn decode_warnings(report: &DecodeReport) -> Vec<String> {
    report
        .warnings
        .iter()
        .cloned()
        .chain(
            report
                .units
                .iter()
                .flat_map(|u| u.warnings.iter().map(move |w| format!("{}: {w}", u.file))),
        )
        .collect()
}

/// Look at the magnitudes for inputs given in the wrong unit ([`kneel_sdlog::unit_findings`],
/// the check the Python package makes too), as messages that say which option to change.
/// `csv`: the stream was read from an IMU CSV, whose time column's unit is the `--time-unit`
/// option's (raw logs carry their own time base).
pub fn unit_warnings(s: &ImuStream, args: &InputArgs, csv: bool) -> Vec<String> {
    let units = args.csv_units();
    let time = csv
        .then(|| kneel_sdlog::time_finding(&s.t_s, units.time))
        .flatten()
        .map(|f| time_warning(f, units.time));
    time.into_iter()
        .chain(kneel_sdlog::unit_findings(&s.gyro_rad_s, &s.accel_m_s2, units.gyro, units.accel)
        .into_iter()
        .map(|f| match f {
            UnitFinding::GyroLooksDps { p99_rad_s } => format!(
                "gyro norms reach {p99_rad_s:.0} rad/s (99th percentile), beyond any body-worn gyro: the gyro columns look like °/s; pass --gyro-unit dps"
            ),
            UnitFinding::GyroLooksRad { p99_rad_s, accel_norm_sd_m_s2 } => format!(
                "with --gyro-unit dps the gyro norms stay below {p99_rad_s:.2} rad/s (99th percentile) while the accelerometer norm varies by {accel_norm_sd_m_s2:.1} m/s² (SD): the gyro columns look like rad/s already; drop --gyro-unit dps"
            ),
            UnitFinding::AccelLooksG { median_m_s2 } => format!(
                "the median accelerometer norm is {median_m_s2:.2} m/s², about 1 g read as m/s²: the columns look like g; pass --acc-unit g"
            ),
            UnitFinding::AccelLooksMs2 { median_m_s2 } => format!(
                "the median accelerometer norm is {:.1} g: the columns look like m/s²; drop --acc-unit g",
                median_m_s2 / kneel_sdlog::cwa::STANDARD_GRAVITY_M_S2
            ),
            UnitFinding::AccelFarFromGravity { median_m_s2 } => format!(
                "the median accelerometer norm is {median_m_s2:.2} m/s², far from gravity ({} m/s²): check the units and the data",
                kneel_sdlog::cwa::STANDARD_GRAVITY_M_S2
            ),
        }))
        .collect()
}

/// The message of a [`kneel_sdlog::TimeFinding`] for times read in `unit`.
fn time_warning(f: kneel_sdlog::TimeFinding, unit: TimeUnit) -> String {
    let read = match unit {
        TimeUnit::S => String::new(),
        u => format!("with --time-unit {} ", u.symbol()),
    };
    let advice = match f.looks_like {
        TimeUnit::S => format!("drop --time-unit {}", unit.symbol()),
        u => format!("pass --time-unit {}", u.symbol()),
    };
    format!("{}; {advice}", time_evidence(f, &read))
}

/// What a [`kneel_sdlog::TimeFinding`] found, without the advice: `read` says how the times
/// were read (empty for seconds).
pub(crate) fn time_evidence(f: kneel_sdlog::TimeFinding, read: &str) -> String {
    let dt = f.median_interval_s;
    let name = f.looks_like.name();
    format!(
        "column `t`: {read}the median sample interval is {} s ({} Hz), outside what body-worn IMUs sample at (2 Hz to 10 kHz): the times look like {name}",
        short(dt),
        short(1.0 / dt)
    )
}

/// A number for a message: up to four decimals without trailing zeros in 0.001–10⁶, else in
/// exponent form.
pub(crate) fn short(x: f64) -> String {
    if (1e-3..1e6).contains(&x.abs()) {
        let s = format!("{x:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{x:.2e}")
    }
}

/// The human summary of what a decode lost or repaired (empty when nothing).
pub fn data_loss_lines(report: &DecodeReport) -> Vec<String> {
    let mut out = Vec::new();
    for u in report.units.iter().filter(|u| u.data_loss) {
        let mut parts = Vec::new();
        if u.samples_missing > 0 || !u.gaps.is_empty() {
            parts.push(format!(
                "{} samples missing in {} gaps",
                u.samples_missing,
                u.gaps.len()
            ));
        }
        if !u.crc_failures.is_empty() {
            let first: Vec<String> = u
                .crc_failures
                .iter()
                .take(3)
                .map(|o| o.to_string())
                .collect();
            parts.push(format!(
                "{} records failed their CRC (bytes {}{})",
                u.crc_failures.len(),
                first.join(", "),
                if u.crc_failures.len() > 3 {
                    ", …"
                } else {
                    ""
                }
            ));
        }
        if !u.bad_magic.is_empty() {
            parts.push(format!(
                "{} slots with a bad record magic",
                u.bad_magic.len()
            ));
        }
        if u.duplicates > 0 {
            parts.push(format!("{} duplicated records dropped", u.duplicates));
        }
        if !u.conflicts.is_empty() {
            parts.push(format!(
                "{} conflicting records (first copy kept)",
                u.conflicts.len()
            ));
        }
        if u.truncated {
            parts.push("truncated (no end-of-session record or a partial last record)".into());
        }
        if parts.is_empty() {
            parts.push("data repaired (see report.json)".into());
        }
        out.push(format!("{} ({}): {}", u.label, u.file, parts.join("; ")));
    }
    out
}
