//! `kneel check`: whether the units stayed where they were calibrated.

use anyhow::{Context, Result};
use kneel_knee::MountingReport;

use super::calibrate::{Filters, load_pair};
use super::{Ctx, data_loss_exit};
use crate::cli::CheckArgs;
use crate::exit::{Exit, usage};
use crate::{out, pipeline};

pub fn run(ctx: &Ctx, a: &CheckArgs) -> Result<Exit> {
    super::calibrate::check_windows(&a.static_s, &a.functional)?;
    let several = a.static_s.len() > 1;
    if several && a.output.as_deref().is_some_and(out::is_stdout) {
        return Err(usage("-o -: with several --static windows each part has its own report: give a file name (check.json, check_2.json, …)"));
    }
    let outputs: Vec<std::path::PathBuf> = match &a.output {
        Some(p) => (0..a.static_s.len().max(1)).map(|k| out::part_path(p, k)).collect(),
        None => Vec::new(),
    };
    for p in &outputs {
        out::check_new_file(p, ctx.force)?;
    }
    let file_calib = a.calib.as_deref().map(kneel_knee::Calibration::read).transpose()?;
    // The causal filters: the check reads the inclinations only over still stretches.
    let (t, s, inc_t, inc_s, report) = load_pair::<pipeline::Ups>(ctx, &a.thigh, &a.shank, &a.input, false, Filters::for_one_recording())?;
    let pair = pipeline::Pair::from_ups(&t, &s, inc_t, inc_s)?;
    let parts = super::calibrate::calibrated_parts(ctx, &pair, file_calib, &a.static_s, &a.functional)?;
    let reports = pair.check_parts(&parts, &ctx.cfg)?;
    let n = reports.len();
    // The tables on stdout, unless the JSON goes there.
    if !a.output.as_deref().is_some_and(out::is_stdout) {
        let mut text = String::new();
        for (k, (p, r)) in parts.iter().zip(&reports).enumerate() {
            if n > 1 {
                let [a, b] = pair.span_s(&p.range);
                text += &format!("{}{}: {a:.2}..{b:.2} s\n", if k > 0 { "\n" } else { "" }, kneel_knee::part_label(k, n));
            }
            text += &table(r);
        }
        out::print(&text)?;
    }
    for (p, r) in outputs.iter().zip(&reports) {
        out::write_bytes(p, ctx.force, report_json(r)?.as_bytes())?;
    }
    for (k, r) in reports.iter().enumerate() {
        let label = (n > 1).then(|| kneel_knee::part_label(k, n));
        report_mounting(ctx, r, label.as_deref());
    }
    Ok(data_loss_exit(&ctx.ui, report.as_ref()))
}

/// A check's summary line (info) and its warnings; `label` names one of several
/// calibrations (`kneel_knee::part_label`) in the summary line (the report's warnings begin
/// with it already: `MountingReport::with_label`).
pub fn report_mounting(ctx: &Ctx, report: &MountingReport, label: Option<&str>) {
    let of = label.map(|l| format!(" ({l})")).unwrap_or_default();
    ctx.ui.info(format!("mounting{of}: {}", report.summary));
    for w in &report.warnings {
        ctx.ui.warn(w.clone());
    }
    if let Some(w) = report.recalibrate_s {
        ctx.ui.warn(recalibration_hint(w));
    }
}

/// Where to calibrate again (`MountingReport::recalibrate_s`), as the options that do it;
/// the window rounded inwards to 0.1 s, so that it stays within the still samples.
pub fn recalibration_hint([a, b]: [f64; 2]) -> String {
    let (a, b) = ((a * 10.0).ceil() / 10.0, (b * 10.0).floor() / 10.0);
    format!(
        "the subject stands still at {a:.1}..{b:.1} s after it: to calibrate again there, give `kneel angle` that window too \
         (--static A:B --static {a:.1}:{b:.1}), or a batch recording's kneel.toml `static = [[A, B], [{a:.1}, {b:.1}]]`"
    )
}

/// The report as JSON: the check's windows and standing poses, its warnings and summary.
pub fn report_json(report: &MountingReport) -> Result<String> {
    let mut text = serde_json::to_string_pretty(report).context("serialising the mounting check")?;
    text.push('\n');
    Ok(text)
}

/// One line per window (the axes' change in each frame, the residual, or why it was
/// skipped), then the standing poses.
fn table(check: &MountingReport) -> String {
    let mut s = String::from("window_s          thigh_axis_deg  shank_axis_deg  residual_rad_s\n");
    for w in &check.windows {
        let span = format!("{:.1}..{:.1}", w.window_s[0], w.window_s[1]);
        match (w.axis_change_deg, w.residual_rms_rad_s) {
            (Some([a, b]), Some(r)) => s += &format!("{span:<18}{a:>14.2}  {b:>14.2}  {r:>14.4}\n"),
            _ => s += &format!("{span:<18}skipped: {}\n", w.skipped.as_deref().unwrap_or("not fitted")),
        }
    }
    if !check.standing.is_empty() {
        s += "\nstanding_s        knee_deg  change_deg\n";
        for p in &check.standing {
            let span = format!("{:.1}..{:.1}", p.window_s[0], p.window_s[1]);
            s += &format!("{span:<18}{:>8.2}  {:>10.2}\n", p.knee_deg, p.change_deg);
        }
    }
    s
}
