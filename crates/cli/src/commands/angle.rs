//! `kneel angle`: the knee angle from a thigh and a shank IMU.

use anyhow::Result;

use super::calibrate::{Filters, load_pair};
use super::{Ctx, data_loss_exit, write_calibration};
use crate::cli::AngleArgs;
use crate::exit::{Exit, usage};
use crate::{out, pipeline};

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
    let (t, s, inc_t, inc_s, report) = load_pair::<pipeline::Ups>(ctx, &a.thigh, &a.shank, &a.input, a.smoothing(), filters)?;
    let pair = pipeline::Pair::from_ups(&t, &s, inc_t, inc_s)?;
    let parts = super::calibrate::calibrated_parts(ctx, &pair, file_calib, &a.static_s, &a.functional)?;
    // (--save-calib and --quality go with one --static window, checked before.)
    if let [part @ pipeline::CalibratedPart { made: Some((w, q)), .. }] = parts.as_slice() {
        if let Some(p) = &a.save_calib {
            write_calibration(p, ctx.force, &part.calib)?;
        }
        if let Some(p) = &a.quality {
            super::write_quality(p, ctx.force, *w, q, &ctx.cfg)?;
        }
    }
    let knee = pair.knee_parts(&parts, a.method, &ctx.cfg, a.smoothing())?;
    out::write_with(&a.output, ctx.force, |w| {
        pipeline::write_knee_csv(w, &t.t_s, &knee)
    })?;
    let n = parts.len();
    for (k, report) in pair.check_parts(&parts, &ctx.cfg)?.iter().enumerate() {
        let label = (n > 1).then(|| kneel_knee::part_label(k, n));
        super::check::report_mounting(ctx, report, label.as_deref());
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
        if a.quality.is_some() {
            return Err(usage("--quality: only with --static A:B (a calibration file has no quality report)"));
        }
    }
    if several && (a.save_calib.is_some() || a.quality.is_some()) {
        return Err(usage(
            "--save-calib and --quality write one calibration: with several --static windows write each with `kneel calibrate --static A:B --functional C:D`",
        ));
    }
    // --functional without --static, and the windows' order and count.
    super::calibrate::check_windows(&a.static_s, &a.functional)
}
