//! `kneel eval`: RMS error of a knee or inclination estimate against a reference.

use anyhow::{Context, Result};

use super::Ctx;
use crate::cli::{EvalArgs, SegmentArg};
use crate::eval::{self, Score, Table};
use crate::exit::{Exit, usage};
use crate::out;

/// Warn about each file whose time column looks like ms, µs or ns: the estimate and the
/// reference are both read in seconds, and one in ms (a reference exported by another system,
/// say) would be interpolated against the other as if it were seconds.
pub fn warn_time_columns(ui: &crate::ui::Ui, files: &[(&std::path::Path, &[f64])]) {
    for (path, t) in files {
        if let Some(f) = kneel_sdlog::time_finding(t, kneel_sdlog::TimeUnit::S) {
            ui.warn(format!(
                "{}: {}; both files are read in seconds: convert the column (divide it by {})",
                path.display(),
                crate::input::time_evidence(f, ""),
                f.looks_like.per_second()
            ));
        }
    }
}

/// Score an estimate file against a reference file; warnings go to `ui`.
pub fn score_files(a: &EvalArgs, ui: &crate::ui::Ui) -> Result<Score> {
    let est = Table::read(&a.estimate)?;
    let reference = Table::read(&a.reference)?;
    let t_est = est.time()?;
    let t_ref = reference.time()?;
    warn_time_columns(ui, &[(&a.estimate, t_est), (&a.reference, t_ref)]);
    let (quantity, errors) = if est.has("knee_deg") {
        let r = eval::interp(t_ref, reference.col("knee_deg")?, t_est);
        let ref0 = match a.zero {
            Some(w) => {
                let k = reference.col("knee_deg")?;
                let v: Vec<f64> = (0..t_ref.len())
                    .filter(|&i| w.contains(t_ref[i]) && k[i].is_finite())
                    .map(|i| k[i])
                    .collect();
                if v.is_empty() {
                    anyhow::bail!(
                        "{}: no reference samples in the --zero window {w}",
                        a.reference.display()
                    );
                }
                v.iter().sum::<f64>() / v.len() as f64
            }
            None => 0.0,
        };
        (
            "knee_deg",
            eval::knee_errors(est.col("knee_deg")?, &r, ref0),
        )
    } else if est.has("up_x") {
        let prefix = match a.segment {
            Some(SegmentArg::Thigh) => "up1",
            Some(SegmentArg::Shank) => "up2",
            // A one-IMU reference (e.g. optical truth) has plain up_x,up_y,up_z.
            None if reference.has("up_x") => "up",
            None => {
                return Err(usage(format!(
                    "{}: an inclination estimate needs --segment thigh|shank to pick the reference's up1 or up2",
                    a.estimate.display()
                )));
            }
        };
        let r = eval::interp3(t_ref, &reference.vec3(prefix)?, t_est);
        ("inclination_deg", eval::up_errors(&est.vec3("up")?, &r))
    } else {
        anyhow::bail!(
            "{}: line 1: expected a knee CSV (knee_deg) or an inclination CSV (up_x,up_y,up_z), found `{}`",
            a.estimate.display(),
            est.headers.join(",")
        );
    };
    let groups = match &a.by {
        Some(col) => Some((
            col.as_str(),
            eval::nearest(t_ref, reference.col(col)?, t_est),
        )),
        None => None,
    };
    let score = eval::summarize(
        quantity,
        t_est,
        &errors,
        groups.as_ref().map(|(n, g)| (*n, g.as_slice())),
        a.window,
    );
    if score.rows[0].samples == 0 {
        anyhow::bail!(
            "{} and {}: no estimate sample lies within the reference's time span{} ({} skipped)",
            a.estimate.display(),
            a.reference.display(),
            a.window
                .map(|w| format!(" and the window {w}"))
                .unwrap_or_default(),
            score.skipped
        );
    }
    Ok(score)
}

pub fn run(ctx: &Ctx, a: &EvalArgs) -> Result<Exit> {
    if let (Some(j), Some(c)) = (&a.json, &a.csv) {
        if j == c {
            return Err(crate::exit::usage(format!(
                "--json and --csv both name {}: give them different files",
                j.display()
            )));
        }
    }
    for p in a.json.iter().chain(&a.csv) {
        out::check_new_file(p, ctx.force)?;
    }
    let score = score_files(a, &ctx.ui)?;
    let to_stdout = a.json.as_deref().is_some_and(out::is_stdout)
        || a.csv.as_deref().is_some_and(out::is_stdout);
    if let Some(p) = &a.json {
        let mut text = serde_json::to_string_pretty(&score).context("serialising the score")?;
        text.push('\n');
        out::write_bytes(p, ctx.force, text.as_bytes())?;
    }
    if let Some(p) = &a.csv {
        out::write_with(p, ctx.force, |w| score.write_csv(w).map_err(Into::into))?;
    }
    if !to_stdout {
        out::print(&score.to_text())?;
    }
    if score.skipped > 0 {
        ctx.ui.info(format!(
            "{} estimate samples not scored (outside the reference or the window, or NaN)",
            score.skipped
        ));
    }
    Ok(Exit::Success)
}
