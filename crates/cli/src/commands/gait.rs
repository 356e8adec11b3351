//! `kneel gait`: the instrumented leg's strides and the knee over each one.

use std::path::Path;

use anyhow::{Context, Result, bail};
use kneel_knee::{GaitCycles, GaitSummary, KneeFlags, KneeSeries, Stride};

use super::Ctx;
use crate::cli::{GaitArgs, TimeRange};
use crate::eval::Table;
use crate::exit::Exit;
use crate::out;

/// Rejected strides listed one by one on stderr; the rest are counted (all are in --json).
const LISTED: usize = 10;

pub fn run(ctx: &Ctx, a: &GaitArgs) -> Result<Exit> {
    let mut outputs: Vec<(&str, &Path)> = vec![("-o", &a.output)];
    if let Some(p) = &a.cycles {
        outputs.push(("--cycles", p));
    }
    if let Some(p) = &a.json {
        outputs.push(("--json", p));
    }
    out::check_distinct(&outputs)?;
    for (_, p) in &outputs {
        out::check_new_file(p, ctx.force)?;
    }
    let table = Table::read(&a.knee)?;
    let t = table.time()?.to_vec();
    let knee_deg = table.col("knee_deg")?.to_vec();
    let held = |v: &f64| v.is_finite() && (*v as u32) & KneeFlags::INVALID_INPUT.0 != 0;
    let valid: Option<Vec<bool>> = if table.has("flags") { Some(table.col("flags")?.iter().map(|v| !held(v)).collect()) } else { None };
    if t.is_empty() {
        bail!("{}: no knee samples", a.knee.display());
    }
    let knee = KneeSeries { t_s: &t, knee_deg: &knee_deg, valid: valid.as_deref() };
    let p = &ctx.cfg.gait;
    let mut cycles = match (&a.shank, &a.contacts) {
        (Some(shank), _) => {
            let calib_path = a.calib.as_deref().context("--shank needs --calib (its hinge axis in the shank frame)")?;
            let calib = kneel_knee::Calibration::read(calib_path)?;
            let loaded = crate::input::read_one(shank, &a.input_opts, &ctx.ui)?;
            if loaded.report.is_some() {
                // Decoded alone, a log is on its unit's own clock, not the knee's (the thigh
                // unit's, after a decode of the pair): the contacts would be off by the clocks'
                // offset, seconds, and still overlap the knee.
                bail!(
                    "{}: a raw log decoded alone is on its unit's own clock, not the knee CSV's: decode it with the thigh's log (`kneel decode THIGH SHANK --out dec`) and give the shank's CSV from there",
                    shank.display()
                );
            }
            let Some(s) = loaded.streams.first() else {
                bail!("{}: no IMU stream found", shank.display());
            };
            if s.is_empty() {
                bail!("{}: no samples", shank.display());
            }
            kneel_knee::gait_cycles(&kneel_knee::ShankSeries::new(&s.t_s, &s.gyro_rad_s).with_accel(&s.accel_m_s2), calib.hinge_shank, &knee, p)
                .with_context(|| format!("{} and {}: gait cycles", a.knee.display(), shank.display()))?
        }
        (None, Some(path)) => {
            let c = Table::read(path)?;
            let contacts = c.time()?.to_vec();
            let (strides, rejected) = kneel_knee::strides_from_contacts(&contacts, &knee, p).with_context(|| format!("{}: strides", path.display()))?;
            let events = kneel_knee::GaitEvents { contact_s: contacts, ..Default::default() };
            GaitCycles { events, strides, rejected }
        }
        (None, None) => unreachable!("clap requires --shank or --contacts"),
    };
    let inside = |w: &TimeRange, a: f64, b: f64| w.contains(a) && w.contains(b);
    if !a.window.is_empty() {
        cycles.strides.retain(|s| a.window.iter().any(|w| inside(w, s.start_s, s.end_s)));
        cycles.rejected.retain(|s| a.window.iter().any(|w| inside(w, s.start_s, s.end_s)));
    }
    if cycles.strides.is_empty() {
        bail!("{}", no_strides_message(a, &cycles, p));
    }
    let summary = kneel_knee::summarize_strides(&cycles.strides).context("summarising the strides")?;
    // With several windows (the speeds of a treadmill protocol, trials), a summary each.
    let per_window: Vec<(TimeRange, Option<GaitSummary>, usize)> = if a.window.len() > 1 {
        a.window
            .iter()
            .map(|w| {
                let here: Vec<Stride> = cycles.strides.iter().filter(|s| inside(w, s.start_s, s.end_s)).cloned().collect();
                let left = cycles.rejected.iter().filter(|s| inside(w, s.start_s, s.end_s)).count();
                (*w, kneel_knee::summarize_strides(&here), left)
            })
            .collect()
    } else {
        Vec::new()
    };
    if !out::is_stdout(&a.output) && !a.cycles.as_deref().is_some_and(out::is_stdout) && !a.json.as_deref().is_some_and(out::is_stdout) {
        let mut text = String::new();
        for (w, s, left) in &per_window {
            text += &format!("window {w}: ");
            text += &match s {
                Some(s) => summary_table(s, *left) + "\n",
                None => format!("no strides ({left} left out)\n\n"),
            };
        }
        if per_window.is_empty() {
            text = summary_table(&summary, cycles.rejected.len());
        } else {
            text += &format!("all windows: {}", summary_table(&summary, cycles.rejected.len()));
        }
        out::print(&text)?;
    }
    if let Some(w) = kneel_knee::implausible_cycle(&cycles.strides) {
        ctx.ui.warn(w);
    }
    for r in cycles.rejected.iter().take(LISTED) {
        ctx.ui.warn(format!("stride {:.2}–{:.2} s left out: {}", r.start_s, r.end_s, r.reason));
    }
    if cycles.rejected.len() > LISTED {
        let more = cycles.rejected.len() - LISTED;
        ctx.ui.warn(format!("… and {more} more strides left out{}", if a.json.is_some() { " (every one is in the --json report)" } else { " (--json lists every one)" }));
    }
    out::write_with(&a.output, ctx.force, |w| kneel_knee::write_strides_csv(w, &cycles.strides).map_err(Into::into))?;
    if let Some(path) = &a.cycles {
        out::write_with(path, ctx.force, |w| kneel_knee::write_cycles_csv(w, &cycles.strides).map_err(Into::into))?;
    }
    if let Some(path) = &a.json {
        let mut doc = kneel_knee::gait_report_json(&cycles, p);
        if let Some(o) = doc.as_object_mut() {
            if !per_window.is_empty() {
                let windows: Vec<serde_json::Value> = per_window
                    .iter()
                    .map(|(w, s, left)| serde_json::json!({ "window_s": [w.start_s, w.end_s], "summary": s, "left_out": left }))
                    .collect();
                o.insert("windows".into(), windows.into());
            }
            o.insert("knee".into(), a.knee.display().to_string().into());
            o.insert("events_from".into(), if a.shank.is_some() { "shank gyro" } else { "contacts file" }.into());
        }
        let mut text = serde_json::to_string_pretty(&doc).context("serialising the gait report")?;
        text.push('\n');
        out::write_bytes(path, ctx.force, text.as_bytes())?;
    }
    Ok(Exit::Success)
}

fn no_strides_message(a: &GaitArgs, c: &GaitCycles, p: &kneel_knee::GaitParams) -> String {
    let window = if a.window.is_empty() {
        String::new()
    } else {
        format!(" in {}", a.window.iter().map(ToString::to_string).collect::<Vec<_>>().join(", "))
    };
    if !c.rejected.is_empty() {
        let first: Vec<String> = c.rejected.iter().take(3).map(|r| format!("{:.2}–{:.2} s: {}", r.start_s, r.end_s, r.reason)).collect();
        return format!("no stride kept{window}: {} left out ({}{})", c.rejected.len(), first.join("; "), if c.rejected.len() > 3 { "; …" } else { "" });
    }
    if a.shank.is_some() {
        format!(
            "no strides found{window}: the shank's forward rate about the hinge axis never peaked above gait.min_swing_rate_rad_s = {} rad/s in a swing (no walking, or a calibration from another shank unit)",
            p.min_swing_rate_rad_s
        )
    } else {
        format!("no strides found{window}: fewer than two contacts")
    }
}

fn summary_table(s: &GaitSummary, left_out: usize) -> String {
    let mut t = format!(
        "{} strides{}, {:.3} ± {:.3} s, cadence {:.1} ± {:.1} steps/min\n\n| parameter | mean | SD |\n|---|---|---|\n",
        s.strides,
        if left_out > 0 { format!(" ({left_out} left out)") } else { String::new() },
        s.duration_s.mean,
        s.duration_s.sd,
        s.cadence_spm.mean,
        s.cadence_spm.sd
    );
    for (name, m) in [
        ("knee at initial contact, °", s.knee_contact_deg),
        ("peak flexion in stance, °", s.stance_peak_deg),
        ("least flexion in stance, °", s.stance_min_deg),
        ("peak flexion in swing, °", s.swing_peak_deg),
        ("timing of the swing peak, % of the cycle", s.swing_peak_pct),
        ("range of motion, °", s.rom_deg),
    ] {
        t += &format!("| {name} | {:.1} | {:.1} |\n", m.mean, m.sd);
    }
    t
}
