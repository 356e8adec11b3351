//! `kneel demo`: the paper's protocol end to end on the simulator, scored like Table 2.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use kneel_knee::Calibration;
use serde::Serialize;

use super::{Ctx, data_loss_exit, write_calibration};
use crate::cli::{AccUnitArg, DemoArgs, GyroUnitArg, InputArgs, Method, TimeRange, TimeUnitArg};
use crate::eval::{self, Score};
use crate::exit::Exit;
use crate::plot::{KneeSeries, plot_knee};
use crate::{out, pipeline};

/// Knee RMS error of Cooper et al. 2009, Table 2 (mean over 7 subjects), degrees, at 1–5 mph.
pub const PAPER_TABLE2_KNEE_DEG: [(f64, f64); 5] =
    [(1.0, 0.7), (2.0, 0.8), (3.0, 1.0), (4.0, 2.3), (5.0, 3.4)];

/// One row of the demo's table.
#[derive(Debug, Clone, Serialize)]
pub struct DemoRow {
    /// `all`, or the speed in mph (0 = standing).
    pub speed: String,
    /// Samples.
    pub samples: usize,
    /// Knee RMS error, paper estimator, degrees.
    pub knee_paper_rms_deg: f64,
    /// Knee RMS error, fused estimator, degrees.
    pub knee_fused_rms_deg: f64,
    /// Knee RMS error, offline: smoothed inclinations and the fusion's smoother, degrees.
    pub knee_smoothed_rms_deg: f64,
    /// The paper's Table 2 knee RMS at this speed, degrees.
    pub cooper2009_knee_rms_deg: Option<f64>,
    /// Thigh inclination RMS error, degrees.
    pub thigh_inclination_rms_deg: f64,
    /// Shank inclination RMS error, degrees.
    pub shank_inclination_rms_deg: f64,
}

/// Everything the demo measured (report.json).
#[derive(Debug, Clone, Serialize)]
pub struct DemoReport {
    /// Simulation seed.
    pub seed: u64,
    /// Seconds per speed.
    pub segment_s: f64,
    /// Samples per unit after decoding.
    pub samples: usize,
    /// The calibration's static window (reference time), s.
    pub static_window_s: [f64; 2],
    /// Angle between the IMU-only and the true hinge axis, thigh and shank, degrees.
    pub hinge_axis_error_deg: [f64; 2],
    /// Rotation angle between the IMU-only and the true M12_0, degrees.
    pub m12_error_deg: f64,
    /// The calibration's own quality figures.
    pub calibration_quality: kneel_knee::CalibrationQuality,
    /// The mounting check of the calibration over the recording (`kneel check`).
    pub mounting: kneel_knee::MountingReport,
    /// The table.
    pub rows: Vec<DemoRow>,
    /// Wall time per stage, s.
    pub timings_s: Vec<(String, f64)>,
    /// Whether the decode reported data loss.
    pub data_loss: bool,
    /// The gait cycles per speed (`kneel gait` on the offline knee) against the truth's.
    pub gait: Vec<GaitRow>,
}

/// One speed's strides (`kneel gait` on the offline knee, contacts from the shank's gyro)
/// against the simulator's (its true knee cut at its true heel strikes).
#[derive(Debug, Clone, Serialize)]
pub struct GaitRow {
    /// Treadmill speed, mph.
    pub speed_mph: f64,
    /// Strides found at this speed.
    pub strides: usize,
    /// The truth's strides at this speed.
    pub true_strides: usize,
    /// Mean of contact − true heel strike, ms (strides matched within 0.15 s).
    pub contact_offset_ms: f64,
    /// Mean peak flexion in swing, estimated and true, degrees.
    pub swing_peak_deg: [f64; 2],
    /// Mean range of motion, estimated and true, degrees.
    pub rom_deg: [f64; 2],
}

/// The strides per speed, against the truth's.
fn gait_rows(found: &[kneel_knee::Stride], truth: &[kneel_knee::Stride], speed_at: impl Fn(f64) -> f64) -> Vec<GaitRow> {
    let mut speeds: Vec<f64> = truth.iter().map(|s| speed_at(s.start_s)).filter(|v| *v > 0.0).collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    speeds
        .into_iter()
        .map(|v| {
            let est: Vec<&kneel_knee::Stride> = found.iter().filter(|s| speed_at(s.start_s) == v).collect();
            let tru: Vec<&kneel_knee::Stride> = truth.iter().filter(|s| speed_at(s.start_s) == v).collect();
            let offsets: Vec<f64> = est
                .iter()
                .filter_map(|e| tru.iter().map(|t| e.start_s - t.start_s).find(|d| d.abs() < 0.15))
                .map(|d| d * 1e3)
                .collect();
            let pick = |set: &[&kneel_knee::Stride], f: fn(&kneel_knee::Stride) -> f64| mean(&set.iter().map(|s| f(s)).collect::<Vec<_>>());
            GaitRow {
                speed_mph: v,
                strides: est.len(),
                true_strides: tru.len(),
                contact_offset_ms: mean(&offsets),
                swing_peak_deg: [pick(&est, |s| s.swing_peak_deg), pick(&tru, |s| s.swing_peak_deg)],
                rom_deg: [pick(&est, |s| s.rom_deg), pick(&tru, |s| s.rom_deg)],
            }
        })
        .collect()
}

fn gait_text(rows: &[GaitRow], markdown: bool) -> String {
    let head = ["speed", "strides", "contact − heel strike", "swing peak est / true", "ROM est / true"];
    let mut s = if markdown {
        format!("| {} |\n|{}\n", head.join(" | "), "---|".repeat(head.len()))
    } else {
        format!("{:>10} {:>9} {:>22} {:>22} {:>18}\n", head[0], head[1], head[2], head[3], head[4])
    };
    for r in rows {
        let cells = [
            format!("{} mph", r.speed_mph),
            format!("{} / {}", r.strides, r.true_strides),
            format!("{:+.0} ms", r.contact_offset_ms),
            format!("{:.1} / {:.1}°", r.swing_peak_deg[0], r.swing_peak_deg[1]),
            format!("{:.1} / {:.1}°", r.rom_deg[0], r.rom_deg[1]),
        ];
        if markdown {
            s += &format!("| {} |\n", cells.join(" | "));
        } else {
            s += &format!("{:>10} {:>9} {:>22} {:>22} {:>18}\n", cells[0], cells[1], cells[2], cells[3], cells[4]);
        }
    }
    s
}

fn rotation_angle_deg(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    // trace(A·Bᵀ) = 1 + 2 cos θ
    let tr: f64 = (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| a[i][j] * b[i][j])
        .sum();
    ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

fn default_out() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from(format!("kneel-demo-{secs}"))
}

/// The table as aligned text (stdout) and as Markdown (report.md).
fn table_text(rows: &[DemoRow], markdown: bool) -> String {
    let mut s = String::new();
    let head = [
        "speed",
        "samples",
        "knee paper",
        "knee fused",
        "knee smoothed",
        "Cooper 2009",
        "thigh incl.",
        "shank incl.",
    ];
    if markdown {
        s.push_str(&format!(
            "| {} |\n|{}\n",
            head.join(" | "),
            "---|".repeat(head.len())
        ));
    } else {
        s.push_str(&format!(
            "{:>10} {:>8} {:>11} {:>11} {:>14} {:>12} {:>12} {:>12}\n",
            head[0], head[1], head[2], head[3], head[4], head[5], head[6], head[7]
        ));
    }
    for r in rows {
        let speed = match r.speed.as_str() {
            "all" => "all".to_string(),
            "0" => "standing".to_string(),
            v => format!("{v} mph"),
        };
        let paper = r
            .cooper2009_knee_rms_deg
            .map(|v| format!("{v:.1}"))
            .unwrap_or_else(|| "–".into());
        if markdown {
            s.push_str(&format!(
                "| {speed} | {} | {:.2} | {:.2} | {:.2} | {paper} | {:.2} | {:.2} |\n",
                r.samples,
                r.knee_paper_rms_deg,
                r.knee_fused_rms_deg,
                r.knee_smoothed_rms_deg,
                r.thigh_inclination_rms_deg,
                r.shank_inclination_rms_deg
            ));
        } else {
            s.push_str(&format!(
                "{speed:>10} {:>8} {:>11.2} {:>11.2} {:>14.2} {paper:>12} {:>12.2} {:>12.2}\n",
                r.samples,
                r.knee_paper_rms_deg,
                r.knee_fused_rms_deg,
                r.knee_smoothed_rms_deg,
                r.thigh_inclination_rms_deg,
                r.shank_inclination_rms_deg
            ));
        }
    }
    s
}

fn rows(
    paper: &Score,
    fused: &Score,
    smoothed: &Score,
    thigh: &Score,
    shank: &Score,
) -> Vec<DemoRow> {
    let find = |s: &Score, g: &str| {
        s.rows
            .iter()
            .find(|r| r.group == g)
            .map_or(f64::NAN, |r| r.rms_deg)
    };
    let mut order: Vec<&eval::Row> = paper.rows.iter().skip(1).collect();
    order.extend(paper.rows.first());
    order
        .iter()
        .map(|r| DemoRow {
            speed: r.group.clone(),
            samples: r.samples,
            knee_paper_rms_deg: r.rms_deg,
            knee_fused_rms_deg: find(fused, &r.group),
            knee_smoothed_rms_deg: find(smoothed, &r.group),
            cooper2009_knee_rms_deg: r.value.and_then(|v| {
                PAPER_TABLE2_KNEE_DEG
                    .iter()
                    .find(|(s, _)| *s == v)
                    .map(|(_, k)| *k)
            }),
            thigh_inclination_rms_deg: find(thigh, &r.group),
            shank_inclination_rms_deg: find(shank, &r.group),
        })
        .collect()
}

pub fn run(ctx: &Ctx, a: &DemoArgs) -> Result<Exit> {
    let started = Instant::now();
    if !(a.segment_s >= 5.0 && a.segment_s.is_finite()) {
        return Err(crate::exit::usage(format!(
            "--segment-s: expected at least 5 s per speed, found {}",
            a.segment_s
        )));
    }
    let dir = a.out.clone().unwrap_or_else(default_out);
    if dir.is_file() {
        bail!("{}: is a file, expected a folder", dir.display());
    }
    if dir.is_dir()
        && std::fs::read_dir(&dir)
            .map(|mut d| d.next().is_some())
            .unwrap_or(false)
        && !ctx.force
    {
        bail!(
            "{}: already exists and is not empty; pass --force to overwrite its files",
            dir.display()
        );
    }
    // 1. Simulate the protocol and log both units as IMUL (clock drift, offset, sync pulses).
    let mut sim = kneel_sim::SimConfig::paper_protocol(a.seed);
    for s in &mut sim.segments {
        s.duration_s = a.segment_s;
    }
    sim.validate()
        .map_err(|e| crate::exit::usage(format!("--segment-s {}: {e}", a.segment_s)))?;
    // A run that fails leaves no folder behind that it created.
    out::write_set(&dir, &[], || run_in(ctx, a, &dir, &sim, started))
}

fn run_in(ctx: &Ctx, a: &DemoArgs, dir: &Path, sim: &kneel_sim::SimConfig, started: Instant) -> Result<Exit> {
    let dir = dir.to_path_buf();
    let mut timings: Vec<(String, f64)> = Vec::new();
    let mut lap = {
        let mut last = Instant::now();
        move |what: &str, timings: &mut Vec<(String, f64)>| {
            timings.push((what.to_string(), last.elapsed().as_secs_f64()));
            last = Instant::now();
        }
    };
    let p = |name: &str| dir.join(name);
    ctx.ui.info(format!(
        "simulating the paper's protocol: standing {} s, then 1–5 mph × {} s (seed {})",
        sim.standing_s, a.segment_s, a.seed
    ));
    let rec = kneel_sim::simulate(sim).context("simulation")?;
    let opts = kneel_sim::ImulOptions::default();
    let logs = super::simulate::write_imul(&dir, ctx.force, &rec, &opts)?;
    let truth = super::simulate::truth_on_clock(&rec, &opts);
    super::simulate::write_truth(&dir, ctx.force, &truth, &rec, |t| opts.thigh_clock.local_s(t))?;
    lap("simulate + log", &mut timings);

    // 2. Decode and align the two logs on the thigh unit's clock.
    let input = InputArgs {
        gyro_unit: GyroUnitArg::Rad,
        acc_unit: AccUnitArg::Ms2,
        time_unit: TimeUnitArg::S,
        columns: None,
        strict: false,
        rate: None,
        align_by_start_time: false,
        align_by_motion: false,
        max_lag: 5.0,
    };
    let loaded = crate::input::read_many(&logs, &input, &ctx.ui)?;
    let report = loaded.report.context("the demo's logs were not decoded")?;
    let [thigh, shank] = <[kneel_sdlog::ImuStream; 2]>::try_from(loaded.streams)
        .map_err(|_| anyhow::anyhow!("expected two decoded units"))?;
    out::write_with(&p("thigh.csv"), ctx.force, |w| {
        thigh.write_csv_to(w).map_err(Into::into)
    })?;
    out::write_with(&p("shank.csv"), ctx.force, |w| {
        shank.write_csv_to(w).map_err(Into::into)
    })?;
    out::write_bytes(
        &p("decode_report.json"),
        ctx.force,
        format!("{}\n", report.to_json()).as_bytes(),
    )?;
    for u in &report.units {
        ctx.ui.info(format!(
            "decoded {}: {} samples, clock drift {:+.1} ppm ({:?}), {} sync trains",
            u.label, u.samples, u.clock_map.drift_ppm, u.clock_map.method, u.sync.trains
        ));
    }
    lap("decode + align", &mut timings);

    // 3. Inclination of both units.
    let bar = ctx.ui.bar((thigh.len() + shank.len()) as u64, "incline");
    let inc_t = pipeline::incline(&thigh, &ctx.cfg, false, &bar)?;
    let inc_s = pipeline::incline(&shank, &ctx.cfg, false, &bar)?;
    bar.finish_and_clear();
    out::write_with(&p("thigh_inclination.csv"), ctx.force, |w| {
        pipeline::write_inclination_csv(w, &thigh.t_s, &inc_t).map_err(Into::into)
    })?;
    out::write_with(&p("shank_inclination.csv"), ctx.force, |w| {
        pipeline::write_inclination_csv(w, &shank.t_s, &inc_s).map_err(Into::into)
    })?;
    lap("inclination (2 EKFs)", &mut timings);

    // 4. Calibrate from the IMUs alone: the standing window (after the filters settle, before
    //    the gait starts) and the walking after it.
    let pair = pipeline::Pair::new(&thigh, &shank, &inc_t, &inc_s)?;
    let t0 = thigh.t_s.first().copied().unwrap_or(0.0);
    let static_s = TimeRange {
        start_s: t0 + 1.0,
        end_s: opts.thigh_clock.local_s(rec.standing_window_s.1) - 0.5,
    };
    let (calib, quality) = pair.calibrate(crate::cli::StaticWindow::Range(static_s), None, &ctx.cfg)?;
    write_calibration(&p("calib.json"), ctx.force, &calib)?;
    let true_cal = Calibration {
        hinge_thigh: rec.calibration.hinge_thigh,
        hinge_shank: rec.calibration.hinge_shank,
        m12_0: rec.calibration.m12_0,
        knee0_deg: rec.calibration.knee0_deg,
    };
    let hinge_axis_error_deg = [
        eval::angle_deg(&calib.hinge_thigh, &true_cal.hinge_thigh),
        eval::angle_deg(&calib.hinge_shank, &true_cal.hinge_shank),
    ];
    let m12_error_deg = rotation_angle_deg(&calib.m12_0, &true_cal.m12_0);
    ctx.ui.info(format!(
        "IMU-only calibration from {static_s} s + walking: hinge axis error thigh {:.2}°, shank {:.2}°, M12_0 error {m12_error_deg:.2}° ({})",
        hinge_axis_error_deg[0],
        hinge_axis_error_deg[1],
        pipeline::quality_line(&quality)
    ));
    lap("calibrate", &mut timings);
    // The units stayed put on the simulator: the check says so (`kneel check`).
    let mounting = pair.check_mounting(&calib, &ctx.cfg)?.report(&ctx.cfg.calibrate);
    out::write_bytes(&p("mounting.json"), ctx.force, super::check::report_json(&mounting)?.as_bytes())?;
    super::check::report_mounting(ctx, &mounting, None);
    lap("mounting check", &mut timings);

    // 5. Knee angle, both estimators.
    let knee_paper = pair.knee(Method::Paper, &calib, &ctx.cfg, false, None)?;
    let knee_fused = pair.knee(Method::Fused, &calib, &ctx.cfg, false, Some(static_s))?;
    out::write_with(&p("knee_paper.csv"), ctx.force, |w| {
        pipeline::write_knee_csv(w, &thigh.t_s, &knee_paper)
    })?;
    out::write_with(&p("knee_fused.csv"), ctx.force, |w| {
        pipeline::write_knee_csv(w, &thigh.t_s, &knee_fused)
    })?;
    lap("knee angle (2 estimators)", &mut timings);

    // 5b. Offline, as `kneel angle` does on whole files: smoothed inclinations and the
    //     fusion's smoother (same calibration).
    let bar = ctx.ui.bar((thigh.len() + shank.len()) as u64, "smooth");
    let threads = pipeline::smoother_threads(1);
    let inc_t_sm = pipeline::incline_on(&thigh, &ctx.cfg, true, threads, &bar)?;
    let inc_s_sm = pipeline::incline_on(&shank, &ctx.cfg, true, threads, &bar)?;
    bar.finish_and_clear();
    let pair_sm = pipeline::Pair::from_ups(&thigh, &shank, inc_t_sm, inc_s_sm)?;
    let knee_smoothed = pair_sm.knee(Method::Fused, &calib, &ctx.cfg, true, Some(static_s))?;
    out::write_with(&p("knee_smoothed.csv"), ctx.force, |w| {
        pipeline::write_knee_csv(w, &thigh.t_s, &knee_smoothed)
    })?;
    lap("offline: smoothed inclinations + knee", &mut timings);

    // 5c. Gait cycles on the offline knee, as `kneel gait` finds them, and the truth's: its
    //     knee cut at its heel strikes (both on the thigh unit's clock).
    let ks_deg: Vec<f64> = knee_smoothed.iter().map(|k| k.knee_deg).collect();
    let knee_series = kneel_knee::KneeSeries { t_s: &thigh.t_s, knee_deg: &ks_deg, valid: None };
    let cycles = kneel_knee::gait_cycles(&kneel_knee::ShankSeries::new(&shank.t_s, &shank.gyro_rad_s).with_accel(&shank.accel_m_s2), calib.hinge_shank, &knee_series, &ctx.cfg.gait)?;
    let true_knee: Vec<f64> = truth.knee_deg.iter().map(|k| k - rec.calibration.knee0_deg).collect();
    let strikes: Vec<f64> = rec.heel_strikes_s.iter().map(|&t| opts.thigh_clock.local_s(t)).collect();
    let (true_strides, _) = kneel_knee::strides_from_contacts(&strikes, &kneel_knee::KneeSeries { t_s: &truth.t_s, knee_deg: &true_knee, valid: None }, &ctx.cfg.gait)?;
    out::write_with(&p("strides.csv"), ctx.force, |w| kneel_knee::write_strides_csv(w, &cycles.strides).map_err(Into::into))?;
    out::write_with(&p("cycles.csv"), ctx.force, |w| kneel_knee::write_cycles_csv(w, &cycles.strides).map_err(Into::into))?;
    let gait = gait_rows(&cycles.strides, &true_strides, |t| {
        let i = truth.t_s.partition_point(|&x| x < t).min(truth.t_s.len().saturating_sub(1));
        truth.speed_mph.get(i).copied().unwrap_or(f64::NAN)
    });
    lap("gait cycles", &mut timings);

    // 6. Score against the truth (interpolated onto the decoded grid), per speed.
    let t = &thigh.t_s;
    let ref_knee = eval::interp(&truth.t_s, &truth.knee_deg, t);
    let speed = eval::nearest(&truth.t_s, &truth.speed_mph, t);
    let by = Some(("speed_mph", speed.as_slice()));
    let kp: Vec<f64> = knee_paper.iter().map(|k| k.knee_deg).collect();
    let kf: Vec<f64> = knee_fused.iter().map(|k| k.knee_deg).collect();
    let ref0 = rec.calibration.knee0_deg;
    let s_paper = eval::summarize(
        "knee_deg",
        t,
        &eval::knee_errors(&kp, &ref_knee, ref0),
        by,
        None,
    );
    let s_fused = eval::summarize(
        "knee_deg",
        t,
        &eval::knee_errors(&kf, &ref_knee, ref0),
        by,
        None,
    );
    let up_t: Vec<[f64; 3]> = inc_t.iter().map(|o| o.up).collect();
    let up_s: Vec<[f64; 3]> = inc_s.iter().map(|o| o.up).collect();
    let s_thigh = eval::summarize(
        "inclination_deg",
        t,
        &eval::up_errors(&up_t, &eval::interp3(&truth.t_s, &truth.up_thigh, t)),
        by,
        None,
    );
    let s_shank = eval::summarize(
        "inclination_deg",
        t,
        &eval::up_errors(&up_s, &eval::interp3(&truth.t_s, &truth.up_shank, t)),
        by,
        None,
    );
    let s_smoothed = eval::summarize(
        "knee_deg",
        t,
        &eval::knee_errors(&ks_deg, &ref_knee, ref0),
        by,
        None,
    );
    let table = rows(&s_paper, &s_fused, &s_smoothed, &s_thigh, &s_shank);
    lap("score", &mut timings);

    // 7. Plots: one panel per speed (5 s from the middle of each), and the whole recording.
    let series = KneeSeries {
        t_s: t,
        knee_deg: &kf,
        reference_deg: Some(&ref_knee),
        label: "fused estimate",
    };
    let mut windows = Vec::new();
    let captions: Vec<String> = sim
        .segments
        .iter()
        .map(|s| format!("{} mph", s.speed_mph))
        .collect();
    let mut start = rec.standing_window_s.1;
    for seg in &sim.segments {
        let mid = opts.thigh_clock.local_s(start + seg.duration_s / 2.0);
        windows.push(TimeRange {
            start_s: mid - 2.5,
            end_s: mid + 2.5,
        });
        start += seg.duration_s;
    }
    let panel_h = 340;
    plot_knee(
        &p("knee.png"),
        ctx.force,
        (1600, panel_h * windows.len() as u32 + 60),
        "knee angle, 5 s at each speed (1–5 mph): fused estimate, truth, error",
        &series,
        &windows,
        &captions,
    )?;
    plot_knee(
        &p("knee_full.png"),
        ctx.force,
        (1800, 700),
        "knee angle over the whole protocol: fused estimate, truth, error",
        &series,
        &[],
        &[],
    )?;
    lap("plot", &mut timings);

    let total_s = started.elapsed().as_secs_f64();
    timings.push(("total".into(), total_s));
    let demo = DemoReport {
        seed: a.seed,
        segment_s: a.segment_s,
        samples: t.len(),
        static_window_s: [static_s.start_s, static_s.end_s],
        hinge_axis_error_deg,
        m12_error_deg,
        calibration_quality: quality,
        mounting: mounting.clone(),
        rows: table.clone(),
        timings_s: timings.clone(),
        data_loss: report.data_loss,
        gait: gait.clone(),
    };
    out::write_bytes(
        &p("report.json"),
        ctx.force,
        format!("{}\n", serde_json::to_string_pretty(&demo)?).as_bytes(),
    )?;
    out::write_with(&p("table.csv"), ctx.force, |w| {
        writeln!(
            w,
            "speed_mph,samples,knee_paper_rms_deg,knee_fused_rms_deg,knee_smoothed_rms_deg,cooper2009_knee_rms_deg,thigh_inclination_rms_deg,shank_inclination_rms_deg"
        )?;
        for r in &table {
            writeln!(
                w,
                "{},{},{:.4},{:.4},{:.4},{},{:.4},{:.4}",
                r.speed,
                r.samples,
                r.knee_paper_rms_deg,
                r.knee_fused_rms_deg,
                r.knee_smoothed_rms_deg,
                r.cooper2009_knee_rms_deg
                    .map(|v| v.to_string())
                    .unwrap_or_default(),
                r.thigh_inclination_rms_deg,
                r.shank_inclination_rms_deg
            )?;
        }
        Ok(())
    })?;
    let heading = format!(
        "RMS error (degrees) per treadmill speed, simulated protocol, seed {}, {} s per speed; IMU-only calibration",
        a.seed, a.segment_s
    );
    let md = format!(
        "# kneel demo\n\n{heading}.\n\n{}\nknee: RMS of knee_est − knee_true; inclination: RMS angle between the estimated and true `up`.\n\
         Cooper 2009 is the paper's Table 2 (7 subjects, camera calibration).\n\n\
         IMU-only calibration: hinge axis error thigh {:.2}°, shank {:.2}°; M12_0 error {:.2}°.\n\n\
         Mounting check (`kneel check`): {}.\n\n\
         Gait cycles (`kneel gait` on the offline knee, contacts from the shank's gyro) against the truth's (its knee cut at its heel strikes):\n\n{}\n\
         Files: thigh.imul, shank.imul (raw logs), thigh.csv, shank.csv (decoded, aligned), decode_report.json,\n\
         thigh_inclination.csv, shank_inclination.csv, calib.json, mounting.json, knee_paper.csv, knee_fused.csv, knee_smoothed.csv,\n\
         strides.csv, cycles.csv,\n\
         truth.csv, heel_strikes.csv, calibration.json (true), config.json, table.csv, report.json, report.md, knee.png, knee_full.png.\n\n\
         Wall time: {total_s:.2} s.\n",
        table_text(&table, true),
        hinge_axis_error_deg[0],
        hinge_axis_error_deg[1],
        m12_error_deg,
        mounting.summary,
        gait_text(&gait, true)
    );
    out::write_bytes(&p("report.md"), ctx.force, md.as_bytes())?;
    out::print(&format!("{heading}\n{}\nGait cycles (kneel gait) against the simulator's strides:\n{}", table_text(&table, false), gait_text(&gait, false)))?;
    ctx.ui
        .info(format!("wrote {} in {total_s:.2} s", display_dir(&dir)));
    Ok(data_loss_exit(&ctx.ui, Some(&report)))
}

fn display_dir(dir: &Path) -> String {
    format!("{}/", dir.display())
}
