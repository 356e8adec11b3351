//! `kneel eval`: RMS error of a knee or inclination estimate against a reference.

use std::path::Path;

use anyhow::{Context, Result};

use super::Ctx;
use crate::cli::{EvalArgs, SegmentArg, TimeRange};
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

/// An estimate and its reference on the estimate's times.
pub enum Compared {
    /// Knee angles, degrees; the reference less its mean over `--zero` (or as it is).
    Knee {
        estimate: Vec<f64>,
        reference: Vec<f64>,
    },
    /// Up vectors; the reference interpolated component-wise (not normalised).
    Up {
        estimate: Vec<[f64; 3]>,
        reference: Vec<[f64; 3]>,
    },
}

impl Compared {
    /// The quantity's name in score tables.
    pub fn quantity(&self) -> &'static str {
        match self {
            Compared::Knee { .. } => "knee_deg",
            Compared::Up { .. } => "inclination_deg",
        }
    }

    /// Per-sample errors, degrees: `est − ref` for the knee, the angle between the up vectors
    /// for an inclination.
    pub fn errors(&self) -> Vec<f64> {
        match self {
            Compared::Knee { estimate, reference } => eval::knee_errors(estimate, reference, 0.0),
            Compared::Up { estimate, reference } => eval::up_errors(estimate, reference),
        }
    }
}

/// What an estimate file is: a knee CSV (`knee_deg`) or an inclination CSV (`up_x,up_y,up_z`).
pub fn is_knee(est: &Table, path: &Path) -> Result<bool> {
    if est.has("knee_deg") {
        Ok(true)
    } else if est.has("up_x") {
        Ok(false)
    } else {
        anyhow::bail!(
            "{}: line 1: expected a knee CSV (knee_deg) or an inclination CSV (up_x,up_y,up_z), found `{}`",
            path.display(),
            est.headers.join(",")
        )
    }
}

/// The estimate and the reference on the estimate's times, as `kneel eval` scores them and
/// `kneel plot` draws them: the reference's `knee_deg` less its mean over `zero` (default 0),
/// or its `up1_*`/`up2_*` (by `segment`) or plain `up_*`.
pub fn compare(
    est: &Table,
    est_path: &Path,
    reference: &Table,
    ref_path: &Path,
    segment: Option<SegmentArg>,
    zero: Option<TimeRange>,
) -> Result<Compared> {
    let t_est = est.time()?;
    let t_ref = reference.time()?;
    if is_knee(est, est_path)? {
        let k = reference.col("knee_deg")?;
        let ref0 = match zero {
            Some(w) => {
                let v: Vec<f64> = (0..t_ref.len())
                    .filter(|&i| w.contains(t_ref[i]) && k[i].is_finite())
                    .map(|i| k[i])
                    .collect();
                if v.is_empty() {
                    anyhow::bail!(
                        "{}: no reference samples in the --zero window {w}",
                        ref_path.display()
                    );
                }
                v.iter().sum::<f64>() / v.len() as f64
            }
            None => 0.0,
        };
        Ok(Compared::Knee {
            estimate: est.col("knee_deg")?.to_vec(),
            reference: eval::interp(t_ref, k, t_est)
                .into_iter()
                .map(|r| r - ref0)
                .collect(),
        })
    } else {
        let prefix = match segment {
            Some(SegmentArg::Thigh) => "up1",
            Some(SegmentArg::Shank) => "up2",
            // A one-IMU reference (e.g. optical truth) has plain up_x,up_y,up_z.
            None if reference.has("up_x") => "up",
            None => {
                return Err(usage(format!(
                    "{}: an inclination estimate needs --segment thigh|shank to pick the reference's up1 or up2",
                    est_path.display()
                )));
            }
        };
        Ok(Compared::Up {
            estimate: est.vec3("up")?,
            reference: eval::interp3(t_ref, &reference.vec3(prefix)?, t_est),
        })
    }
}

/// Score an estimate file against a reference file; warnings go to `ui`.
pub fn score_files(a: &EvalArgs, ui: &crate::ui::Ui) -> Result<Score> {
    let est = Table::read(&a.estimate)?;
    let reference = Table::read(&a.reference)?;
    let t_est = est.time()?;
    let t_ref = reference.time()?;
    warn_time_columns(ui, &[(&a.estimate, t_est), (&a.reference, t_ref)]);
    let compared = compare(&est, &a.estimate, &reference, &a.reference, a.segment, a.zero)?;
    let (quantity, errors) = (compared.quantity(), compared.errors());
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
