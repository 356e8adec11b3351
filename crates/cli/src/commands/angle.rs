//! `kneel angle`: the knee angle from a thigh and a shank IMU.

use anyhow::Result;

use super::calibrate::{Filters, load_pair};
use super::{Ctx, data_loss_exit, write_calibration};
use crate::cli::{AngleArgs, StaticWindow, TimeRange};
use crate::exit::{Exit, usage};
use crate::{out, pipeline};

/// One stretch of the recording with its calibration: the samples, the calibration, and the
/// fusion's reference pose.
struct Part {
    range: std::ops::Range<usize>,
    calib: kneel_knee::Calibration,
    reference: Option<TimeRange>,
}

pub fn run(ctx: &Ctx, a: &AngleArgs) -> Result<Exit> {
    check_options(a)?;
    let mut outputs = vec![("-o", a.output.as_path())];
    outputs.extend(a.save_calib.as_deref().map(|p| ("--save-calib", p)));
    outputs.extend(a.quality.as_deref().map(|p| ("--quality", p)));
    out::check_distinct(&outputs)?;
    for (_, p) in &outputs {
        out::check_new_file(p, ctx.force)?;
    }
    let file_calib = match &a.calib {
        Some(p) => Some(
            // The library's error names the file.
            kneel_knee::Calibration::read(p)?,
        ),
        None => None,
    };
    let filters = Filters::for_one_recording();
    let (t, s, inc_t, inc_s, report) = load_pair(ctx, &a.thigh, &a.shank, &a.input, a.smoothing(), filters)?;
    let pair = pipeline::Pair::new(&t, &s, &inc_t, &inc_s)?;
    let all = 0..t.len();
    let parts = match (file_calib, a.static_s.as_slice()) {
        (Some(calib), _) => vec![Part { range: all, calib, reference: None }],
        (None, [w]) => {
            let (c, q) = pair.calibrate(*w, a.functional.first().copied(), &ctx.cfg)?;
            super::calibrate::report_calibration(ctx, *w, &q);
            if let Some(p) = &a.save_calib {
                write_calibration(p, ctx.force, &c)?;
            }
            if let Some(p) = &a.quality {
                super::write_quality(p, ctx.force, *w, &q, &ctx.cfg)?;
            }
            vec![Part { range: all, calib: c, reference: Some(pipeline::reference_window(*w, &q)) }]
        }
        (None, []) => return Err(usage("give --calib FILE or --static A:B (or --static auto)")),
        (None, windows) => calibrate_parts(ctx, &pair, &t.t_s, windows, &a.functional)?,
    };
    let mut knee = Vec::with_capacity(t.len());
    for p in &parts {
        knee.extend(pair.knee_in(p.range.clone(), a.method, &p.calib, &ctx.cfg, a.smoothing(), p.reference)?);
    }
    out::write_with(&a.output, ctx.force, |w| {
        pipeline::write_knee_csv(w, &t.t_s, &knee)
    })?;
    for (k, p) in parts.iter().enumerate() {
        let check = pair.check_mounting_in(p.range.clone(), &p.calib, &ctx.cfg)?;
        let label = (parts.len() > 1).then(|| format!("calibration {} of {}", k + 1, parts.len()));
        super::check::report_mounting_of(ctx, &check, label.as_deref());
    }
    Ok(data_loss_exit(&ctx.ui, report.as_ref()))
}

/// The options' consistency, before any work.
fn check_options(a: &AngleArgs) -> Result<()> {
    // (clap's `requires` does not see a field renamed by `long = "static"`.)
    let several = a.static_s.len() > 1;
    if a.static_s.is_empty() {
        if a.save_calib.is_some() {
            return Err(usage("--save-calib: only with --static A:B (with --calib the calibration is the file's)"));
        }
        if !a.functional.is_empty() {
            return Err(usage("--functional: only with --static A:B"));
        }
        if a.quality.is_some() {
            return Err(usage("--quality: only with --static A:B (a calibration file has no quality report)"));
        }
    }
    if several {
        if a.static_s.contains(&StaticWindow::Auto) {
            return Err(usage("--static auto finds one standing window: give several windows as A:B"));
        }
        if a.save_calib.is_some() || a.quality.is_some() {
            return Err(usage(
                "--save-calib and --quality write one calibration: with several --static windows write each with `kneel calibrate --static A:B --functional C:D`",
            ));
        }
        let ranges: Vec<TimeRange> = a.static_s.iter().filter_map(|w| match w {
            StaticWindow::Range(r) => Some(*r),
            StaticWindow::Auto => None,
        }).collect();
        for w in ranges.windows(2) {
            if w[1].start_s < w[0].end_s {
                return Err(usage(format!("--static: the windows must follow one another in time, found {} after {}", w[1], w[0])));
            }
        }
        if let Some(r) = ranges.iter().find(|r| !r.start_s.is_finite()) {
            return Err(usage(format!("--static: with several windows each needs its start, found {r}")));
        }
    }
    if !a.functional.is_empty() && a.functional.len() != a.static_s.len() {
        return Err(usage(format!(
            "--functional: give one per --static window ({} given for {} windows), or none",
            a.functional.len(),
            a.static_s.len()
        )));
    }
    Ok(())
}

/// A calibration per standing window: each serves from its window's start (the first from
/// the recording's) to the next window's start; its movement window is the one given, or
/// the movement after its standing window up to the next.
fn calibrate_parts(ctx: &Ctx, pair: &pipeline::Pair<'_>, t: &[f64], windows: &[StaticWindow], functional: &[TimeRange]) -> Result<Vec<Part>> {
    let starts: Vec<f64> = windows.iter().map(|w| match w {
        StaticWindow::Range(r) => r.start_s,
        StaticWindow::Auto => f64::NAN,
    }).collect();
    let mut parts = Vec::new();
    for (k, w) in windows.iter().enumerate() {
        let StaticWindow::Range(r) = w else { return Err(usage("--static auto finds one standing window")) };
        let from = if k == 0 { 0 } else { t.partition_point(|&x| x < starts[k]) };
        let to_s = starts.get(k + 1).copied().unwrap_or(f64::INFINITY);
        let to = t.partition_point(|&x| x < to_s);
        let fw = functional.get(k).copied().unwrap_or(TimeRange { start_s: r.end_s, end_s: to_s });
        ctx.ui.info(format!(
            "calibration {} of {}: samples {from}..{to} ({:.2}..{:.2} s), standing {w}, movement {fw}",
            k + 1,
            windows.len(),
            t.get(from).copied().unwrap_or(f64::NAN),
            t.get(to.saturating_sub(1)).copied().unwrap_or(f64::NAN),
        ));
        let (c, q) = pair.calibrate(*w, Some(fw), &ctx.cfg)?;
        super::calibrate::report_calibration(ctx, *w, &q);
        parts.push(Part { range: from..to, calib: c, reference: Some(pipeline::reference_window(*w, &q)) });
    }
    Ok(parts)
}
