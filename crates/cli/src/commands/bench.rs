//! `kneel bench`: this machine's throughput per stage, on a simulated walking recording.

use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;

use super::Ctx;
use crate::cli::{BenchArgs, Method, TimeRange};
use crate::exit::{Exit, usage};
use crate::pipeline::Pair;

/// One measured stage.
#[derive(Debug, Clone, Serialize)]
pub struct Stage {
    /// What was run.
    pub stage: String,
    /// What one "sample" is for this stage.
    pub unit: String,
    /// Samples per run.
    pub samples: usize,
    /// Runs timed.
    pub runs: usize,
    /// Throughput, samples per second.
    pub samples_per_s: f64,
    /// Throughput over the recording's sample rate: how many times faster than real time.
    pub realtime_factor: f64,
}

/// The whole measurement.
#[derive(Debug, Clone, Serialize)]
pub struct Bench {
    /// Sample rate of the simulated recording, Hz.
    pub rate_hz: f64,
    /// Its length, s.
    pub duration_s: f64,
    /// Whether this is an optimised build (debug numbers are not representative).
    pub optimized_build: bool,
    /// One thread per stage; cores available for `kneel batch`.
    pub cores: usize,
    /// The stages.
    pub stages: Vec<Stage>,
}

/// Run `f` until at least `min_time_s` has passed (at least twice), return runs per second.
fn time_it(min_time_s: f64, mut f: impl FnMut() -> Result<()>) -> Result<(usize, f64)> {
    f()?; // warm-up
    let t0 = Instant::now();
    let mut runs = 0usize;
    loop {
        f()?;
        runs += 1;
        let el = t0.elapsed().as_secs_f64();
        if runs >= 2 && el >= min_time_s {
            return Ok((runs, el));
        }
    }
}

pub fn run(ctx: &Ctx, a: &BenchArgs) -> Result<Exit> {
    let valid = a.seconds.is_finite()
        && a.seconds >= 5.0
        && a.rate.is_finite()
        && a.rate > 0.0
        && a.min_time_s.is_finite()
        && a.min_time_s >= 0.0;
    if !valid {
        return Err(usage(
            "bench: expected --seconds ≥ 5, --rate > 0 and --min-time-s ≥ 0",
        ));
    }
    if cfg!(debug_assertions) {
        ctx.ui.warn("this is a debug build: the numbers are far below a release build's (cargo run --release -p kneel-cli -- bench)");
    }
    let mut sim = kneel_sim::SimConfig::walking(3.0, a.seconds, 1);
    sim.rate_hz = a.rate;
    let rec = kneel_sim::simulate(&sim).context("simulating the benchmark recording")?;
    let logs = kneel_sim::to_imul(&rec, &kneel_sim::ImulOptions::default())
        .context("logging the benchmark recording")?;
    let n = rec.thigh.len();
    let cfg = &ctx.cfg;
    let hidden = indicatif::ProgressBar::hidden();
    let inc_t = crate::pipeline::incline(&rec.thigh, cfg, false, &hidden)?;
    let inc_s = crate::pipeline::incline(&rec.shank, cfg, false, &hidden)?;
    let pair = Pair::new(&rec.thigh, &rec.shank, &inc_t, &inc_s)?;
    let static_s = TimeRange {
        start_s: 1.0,
        end_s: sim.standing_s - 0.5,
    };
    let (calib, _) = pair.calibrate(crate::cli::StaticWindow::Range(static_s), None, cfg)?;
    let decode_opts = kneel_sdlog::DecodeOptions::default();
    let inputs = [
        kneel_sdlog::LogInput {
            file: "thigh.imul",
            bytes: &logs.thigh.bytes,
        },
        kneel_sdlog::LogInput {
            file: "shank.imul",
            bytes: &logs.shank.bytes,
        },
    ];

    let bar = ctx.ui.bar(8, "bench");
    let mut stages = Vec::new();
    let mut add = |stage: &str, unit: &str, samples: usize, (runs, el): (usize, f64)| {
        let sps = samples as f64 * runs as f64 / el;
        stages.push(Stage {
            stage: stage.into(),
            unit: unit.into(),
            samples,
            runs,
            samples_per_s: sps,
            realtime_factor: sps / a.rate,
        });
        bar.inc(1);
    };
    let t = a.min_time_s;
    add(
        "inclination EKF",
        "samples of one IMU",
        n,
        time_it(t, || {
            crate::pipeline::incline(&rec.thigh, cfg, false, &hidden).map(drop)
        })?,
    );
    let four: Vec<kneel_ekf::Recording<'_>> = [&rec.thigh, &rec.shank, &rec.thigh, &rec.shank]
        .iter()
        .map(|s| kneel_ekf::Recording {
            t_s: &s.t_s,
            gyro_rad_s: &s.gyro_rad_s,
            accel_m_s2: &s.accel_m_s2,
        })
        .collect();
    add(
        "inclination EKF, 4 recordings at once",
        "samples of one IMU",
        4 * n,
        time_it(t, || {
            kneel_ekf::incline_many(&four, &cfg.ekf)
                .map(drop)
                .context("inclination filter over four recordings")
        })?,
    );
    add(
        "knee, paper estimator",
        "sample pairs",
        n,
        time_it(t, || {
            pair.knee(Method::Paper, &calib, cfg, false, None).map(drop)
        })?,
    );
    add(
        "knee, fused estimator",
        "sample pairs",
        n,
        time_it(t, || {
            pair.knee(Method::Fused, &calib, cfg, false, None).map(drop)
        })?,
    );
    add(
        "IMU-only calibration",
        "sample pairs",
        n,
        time_it(t, || pair.calibrate(crate::cli::StaticWindow::Range(static_s), None, cfg).map(drop))?,
    );
    add(
        "mounting check",
        "sample pairs",
        n,
        time_it(t, || pair.check_mounting(&calib, cfg).map(drop))?,
    );
    // The decoder reads several logs on a core each: one thread here, as every stage.
    let one_core = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("starting a worker thread")?;
    add(
        "IMUL decode + align (2 units)",
        "sample pairs",
        n,
        one_core.install(|| time_it(t, || {
            kneel_sdlog::decode_logs(&inputs, &decode_opts)
                .map(drop)
                .map_err(Into::into)
        }))?,
    );
    add(
        "whole pipeline",
        "sample pairs",
        n,
        one_core.install(|| time_it(t, || {
            let al = kneel_sdlog::decode_logs(&inputs, &decode_opts)?;
            let [th, sh] = al.streams.as_slice() else {
                anyhow::bail!("expected two decoded units")
            };
            let it = crate::pipeline::incline(th, cfg, false, &hidden)?;
            let is = crate::pipeline::incline(sh, cfg, false, &hidden)?;
            let p = Pair::new(th, sh, &it, &is)?;
            let (c, _) = p.calibrate(crate::cli::StaticWindow::Range(static_s), None, cfg)?;
            p.knee(Method::Fused, &c, cfg, false, None).map(drop)
        }))?,
    );
    bar.finish_and_clear();
    let b = Bench {
        rate_hz: a.rate,
        duration_s: sim.duration_s(),
        optimized_build: !cfg!(debug_assertions),
        cores: rayon::current_num_threads(),
        stages,
    };
    if a.json {
        crate::out::print(&format!("{}\n", serde_json::to_string_pretty(&b)?))?;
    } else {
        let mut s = format!(
            "Throughput on one core, simulated walking at {} Hz ({:.0} s, {n} samples per IMU); {} cores for `kneel batch`\n",
            b.rate_hz, b.duration_s, b.cores
        );
        let w = b.stages.iter().map(|st| st.stage.chars().count()).max().unwrap_or(0).max(5);
        s.push_str(&format!(
            "{:<w$} {:>14} {:>12}  {}\n",
            "stage", "samples/s", "x real time", "per"
        ));
        for st in &b.stages {
            s.push_str(&format!(
                "{:<w$} {:>14.0} {:>12.0}  {}\n",
                st.stage, st.samples_per_s, st.realtime_factor, st.unit
            ));
        }
        crate::out::print(&s)?;
    }
    Ok(Exit::Success)
}
