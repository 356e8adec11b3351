//! Simulated recordings as IMUL v1 logs (`docs/imul-v1.md`), written through kneel-sdlog's
//! logger model: each unit's samples, at their true times, get the unit's clock ticks, are
//! quantised to raw counts through a calibration whose full scale is the unit's range, and
//! carry the sync pulse trains the units saw; faults can be injected.

use std::path::Path as FsPath;

use serde::{Deserialize, Serialize};

use kneel_sdlog::ImuStream;
use kneel_sdlog::imul::logger::{
    ClockModel, Fault, LoggedUnit, LoggerConfig, SyncTrain, log_unit, start_and_end_trains,
};
use kneel_sdlog::imul::{Calibration, Header};

use crate::config::UnitConfig;
use crate::error::{Error, Result, invalid};
use crate::recording::Recording;

/// How the two units log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImulOptions {
    /// Thigh unit's clock. Default: local time = true time, +15 ppm, 32768 Hz ticks.
    pub thigh_clock: ClockModel,
    /// Shank unit's clock. Default: switched on 4.2 s before the thigh unit (local time at true
    /// time 0 is 4.2 s), −12 ppm, 32768 Hz ticks starting at 1000.
    pub shank_clock: ClockModel,
    /// Sync trains both units see (true times). None: the standard trains 1 s after the start
    /// and ending 1 s before the end of the recording.
    pub sync: Option<Vec<SyncTrain>>,
    /// Session id written in both headers. Default 1.
    pub session_id: u32,
    /// Faults injected into the thigh log.
    pub thigh_faults: Vec<Fault>,
    /// Faults injected into the shank log.
    pub shank_faults: Vec<Fault>,
}

impl Default for ImulOptions {
    fn default() -> Self {
        ImulOptions {
            thigh_clock: ClockModel {
                offset_s: 0.0,
                drift_ppm: 15.0,
                tick_hz: 32768,
                start_ticks: 0,
            },
            shank_clock: ClockModel {
                offset_s: 4.2,
                drift_ppm: -12.0,
                tick_hz: 32768,
                start_ticks: 1000,
            },
            sync: None,
            session_id: 1,
            thigh_faults: Vec::new(),
            shank_faults: Vec::new(),
        }
    }
}

/// Both units' logs: the IMUL bytes and the logger model's ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct ImulRecording {
    /// Thigh unit.
    pub thigh: LoggedUnit,
    /// Shank unit.
    pub shank: LoggedUnit,
}

/// A calibration `SI = M·(raw − b)` with `M = diag(range / 32767)`, `b = 0`, raw limits
/// ±32767 (symmetric, so that a clipped value of either sign reads as saturated).
fn full_scale(range_si: f64) -> Calibration {
    Calibration {
        raw_min: -i16::MAX,
        ..Calibration::diagonal((range_si / f64::from(i16::MAX)) as f32, range_si as f32)
    }
}

fn header(
    unit: &UnitConfig,
    unit_id: u32,
    rate_hz: f64,
    opts: &ImulOptions,
    seed: u64,
    which: &str,
) -> Result<Header> {
    if unit.label.len() > 16 {
        return Err(invalid(
            format!("{which}.label"),
            "at most 16 bytes for an IMUL header",
            &unit.label,
        ));
    }
    // The nominal rate as a fraction num / den.
    let (num, den) = if rate_hz.fract() == 0.0 && rate_hz <= f64::from(u32::MAX) {
        (rate_hz as u32, 1)
    } else {
        ((rate_hz * 1000.0).round() as u32, 1000)
    };
    Ok(Header {
        unit_id,
        session_id: opts.session_id,
        unit_label: unit.label.clone(),
        nominal_rate_num: num,
        nominal_rate_den: den,
        accel_cal: full_scale(unit.errors.accel_range_m_s2),
        gyro_cal: full_scale(unit.errors.gyro_range_rad_s),
        firmware: "kneel-sim".into(),
        metadata: format!("source=kneel-sim&seed={seed}&segment={which}"),
        ..Header::default()
    })
}

/// Log both units of a recording through the logger model.
pub fn to_imul(rec: &Recording, opts: &ImulOptions) -> Result<ImulRecording> {
    let cfg = &rec.config;
    let sync = opts
        .sync
        .clone()
        .unwrap_or_else(|| start_and_end_trains(0.0, cfg.duration_s()));
    let log = |stream: &ImuStream,
               unit: &UnitConfig,
               id: u32,
               clock: ClockModel,
               faults: &[Fault],
               which: &str|
     -> Result<LoggedUnit> {
        let lc = LoggerConfig {
            header: header(unit, id, cfg.rate_hz, opts, cfg.seed, which)?,
            clock,
            sync: sync.clone(),
            edge_records: true,
            faults: faults.to_vec(),
        };
        Ok(log_unit(stream, &lc)?)
    };
    Ok(ImulRecording {
        thigh: log(
            &rec.thigh,
            &cfg.thigh,
            1,
            opts.thigh_clock,
            &opts.thigh_faults,
            "thigh",
        )?,
        shank: log(
            &rec.shank,
            &cfg.shank,
            2,
            opts.shank_clock,
            &opts.shank_faults,
            "shank",
        )?,
    })
}

/// Log both units and write `thigh.imul` and `shank.imul` into `dir` (created if needed).
pub fn write_imul(rec: &Recording, opts: &ImulOptions, dir: &FsPath) -> Result<ImulRecording> {
    let logs = to_imul(rec, opts)?;
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for (name, unit) in [("thigh.imul", &logs.thigh), ("shank.imul", &logs.shank)] {
        let path = dir.join(name);
        std::fs::write(&path, &unit.bytes).map_err(|source| Error::Io { path, source })?;
    }
    Ok(logs)
}
