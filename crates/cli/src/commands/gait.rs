//! `kneel gait`: the instrumented leg's strides and the knee over each one.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result, bail};
use kneel_knee::{GaitCycles, GaitSummary, KneeFlags, KneeSeries, Stride};

use super::Ctx;
use crate::cli::GaitArgs;
use crate::eval::Table;
use crate::exit::Exit;
use crate::out;

/// The strides CSV's header.
pub const STRIDES_HEADER: &str = "stride,start_s,end_s,duration_s,cadence_spm,knee_contact_deg,stance_peak_deg,stance_peak_pct,stance_min_deg,stance_min_pct,swing_peak_deg,swing_peak_pct,rom_deg,swing_rate_rad_s";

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
    let valid: Option<Vec<bool>> = table.has("flags").then(|| {
        let f = &table.columns[table.headers.iter().position(|h| h == "flags").unwrap_or(0)];
        f.iter().map(|v| !(v.is_finite() && (*v as u32) & KneeFlags::INVALID_INPUT.0 != 0)).collect()
    });
    if t.is_empty() {
        bail!("{}: no knee samples", a.knee.display());
    }
    let knee = KneeSeries { t_s: &t, knee_deg: &knee_deg, valid: valid.as_deref() };
    let p = &ctx.cfg.gait;
    let mut exit = Exit::Success;
    let mut cycles = match (&a.shank, &a.contacts) {
        (Some(shank), _) => {
            let calib_path = a.calib.as_deref().context("--shank needs --calib (its hinge axis in the shank frame)")?;
            let calib = kneel_knee::Calibration::read(calib_path)?;
            let loaded = crate::input::read_one(shank, &a.input_opts, &ctx.ui)?;
            let Some(s) = loaded.streams.first() else {
                bail!("{}: no IMU stream found", shank.display());
            };
            if s.is_empty() {
                bail!("{}: no samples", shank.display());
            }
            check_overlap(&a.knee, &t, shank, &s.t_s)?;
            exit = super::data_loss_exit(&ctx.ui, loaded.report.as_ref());
            kneel_knee::gait_cycles(&s.t_s, &s.gyro_rad_s, calib.hinge_shank, &knee, p)
                .with_context(|| format!("{}: gait cycles", shank.display()))?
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
    if let Some(w) = a.window {
        cycles.strides.retain(|s| w.contains(s.start_s) && w.contains(s.end_s));
        cycles.rejected.retain(|s| w.contains(s.start_s) && w.contains(s.end_s));
    }
    if cycles.strides.is_empty() {
        bail!("{}", no_strides_message(a, &cycles, p));
    }
    let summary = kneel_knee::summarize_strides(&cycles.strides).context("summarising the strides")?;
    if !out::is_stdout(&a.output) && !a.cycles.as_deref().is_some_and(out::is_stdout) && !a.json.as_deref().is_some_and(out::is_stdout) {
        out::print(&summary_table(&summary, cycles.rejected.len()))?;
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
    out::write_with(&a.output, ctx.force, |w| write_strides(w, &cycles.strides).map_err(Into::into))?;
    if let Some(path) = &a.cycles {
        out::write_with(path, ctx.force, |w| write_cycles(w, &cycles.strides).map_err(Into::into))?;
    }
    if let Some(path) = &a.json {
        let doc = serde_json::json!({
            "knee": a.knee.display().to_string(),
            "events_from": if a.shank.is_some() { "shank gyro" } else { "contacts file" },
            "params": p,
            "summary": summary,
            "strides": cycles.strides.iter().map(|s| { let mut v = serde_json::to_value(s).unwrap_or_default(); if let Some(o) = v.as_object_mut() { o.remove("cycle_deg"); } v }).collect::<Vec<_>>(),
            "rejected": cycles.rejected,
            "events": cycles.events,
        });
        let mut text = serde_json::to_string_pretty(&doc).context("serialising the gait report")?;
        text.push('\n');
        out::write_bytes(path, ctx.force, text.as_bytes())?;
    }
    Ok(exit)
}

/// The knee series and the shank stream must share their time base: refuse two spans that
/// barely overlap (a raw log on its own clock, or the wrong file).
fn check_overlap(knee_path: &Path, t: &[f64], shank_path: &Path, ts: &[f64]) -> Result<()> {
    let (a0, a1) = (t[0], t[t.len() - 1]);
    let (b0, b1) = (ts[0], ts[ts.len() - 1]);
    let overlap = (a1.min(b1) - a0.max(b0)).max(0.0);
    if overlap < 0.5 * (a1 - a0) {
        bail!(
            "{} spans {a0:.2}–{a1:.2} s and {} spans {b0:.2}–{b1:.2} s: they are not on one time base (give the shank CSV the knee was computed from, as `kneel decode` writes it)",
            knee_path.display(),
            shank_path.display()
        );
    }
    Ok(())
}

fn no_strides_message(a: &GaitArgs, c: &GaitCycles, p: &kneel_knee::GaitParams) -> String {
    let window = a.window.map(|w| format!(" in {w}")).unwrap_or_default();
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

fn num(x: f64, decimals: usize) -> String {
    if x.is_finite() { kneel_knee::Fixed(x, decimals).to_string() } else { String::new() }
}

/// The strides CSV ([`STRIDES_HEADER`]): one row per stride, numbered from 1.
pub(crate) fn write_strides(w: &mut dyn Write, strides: &[Stride]) -> std::io::Result<()> {
    let mut text = format!("{STRIDES_HEADER}\n");
    for (k, s) in strides.iter().enumerate() {
        let cells = [
            num(s.start_s, 6),
            num(s.end_s, 6),
            num(s.duration_s, 6),
            num(120.0 / s.duration_s, 3),
            num(s.knee_contact_deg, 4),
            num(s.stance_peak_deg, 4),
            num(s.stance_peak_pct, 2),
            num(s.stance_min_deg, 4),
            num(s.stance_min_pct, 2),
            num(s.swing_peak_deg, 4),
            num(s.swing_peak_pct, 2),
            num(s.rom_deg, 4),
            num(s.swing_rate_rad_s, 4),
        ];
        text += &format!("{},{}\n", k + 1, cells.join(","));
    }
    w.write_all(text.as_bytes())
}

/// The percent of the cycle of point `q` of `n`, as a column name (`p0`, `p1`, …, `p100` for
/// 101 points; `p2.5` where it falls between whole percents).
fn point_name(q: usize, n: usize) -> String {
    let pct = 100.0 * q as f64 / (n - 1) as f64;
    let mut s = format!("{pct:.3}");
    while s.ends_with('0') {
        s.pop();
    }
    if s.ends_with('.') {
        s.pop();
    }
    format!("p{s}")
}

/// The cycles CSV: `stride,start_s,duration_s` and the knee at each point of the normalised
/// cycle, one row per stride.
pub(crate) fn write_cycles(w: &mut dyn Write, strides: &[Stride]) -> std::io::Result<()> {
    let n = strides.first().map_or(0, |s| s.cycle_deg.len());
    let mut text = String::from("stride,start_s,duration_s");
    for q in 0..n {
        text += ",";
        text += &point_name(q, n);
    }
    text.push('\n');
    for (k, s) in strides.iter().enumerate() {
        text += &format!("{},{},{}", k + 1, num(s.start_s, 6), num(s.duration_s, 6));
        for v in &s.cycle_deg {
            text.push(',');
            text += &num(*v, 4);
        }
        text.push('\n');
    }
    w.write_all(text.as_bytes())
}
