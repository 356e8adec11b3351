//! `kneel angle`: the knee angle from a thigh and a shank IMU.

use anyhow::Result;

use super::calibrate::{Filters, load_pair};
use super::{Ctx, data_loss_exit, write_calibration};
use crate::cli::AngleArgs;
use crate::exit::{Exit, usage};
use crate::{out, pipeline};

pub fn run(ctx: &Ctx, a: &AngleArgs) -> Result<Exit> {
    // (clap's `requires` does not see a field renamed by `long = "static"`.)
    if a.static_s.is_none() {
        if a.save_calib.is_some() {
            return Err(usage("--save-calib: only with --static A:B (with --calib the calibration is the file's)"));
        }
        if a.functional.is_some() {
            return Err(usage("--functional: only with --static A:B"));
        }
        if a.quality.is_some() {
            return Err(usage("--quality: only with --static A:B (a calibration file has no quality report)"));
        }
    }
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
    let (calib, reference) = match (file_calib, a.static_s) {
        (Some(c), _) => (c, None),
        (None, Some(w)) => {
            let (c, q) = pair.calibrate(w, a.functional, &ctx.cfg)?;
            super::calibrate::report_calibration(ctx, w, &q);
            if let Some(p) = &a.save_calib {
                write_calibration(p, ctx.force, &c)?;
            }
            if let Some(p) = &a.quality {
                super::write_quality(p, ctx.force, w, &q, &ctx.cfg)?;
            }
            (c, Some(pipeline::reference_window(w, &q)))
        }
        (None, None) => return Err(usage("give --calib FILE or --static A:B (or --static auto)")),
    };
    let knee = pair.knee(a.method, &calib, &ctx.cfg, a.smoothing(), reference)?;
    out::write_with(&a.output, ctx.force, |w| {
        pipeline::write_knee_csv(w, &t.t_s, &knee)
    })?;
    super::check::report_mounting(ctx, &pair.check_mounting(&calib, &ctx.cfg)?);
    Ok(data_loss_exit(&ctx.ui, report.as_ref()))
}
