//! `kneel plot`: a knee or inclination CSV (with the reference and the error) as PNG or SVG.

use anyhow::Result;
use kneel_ekf::Sequence;

use super::Ctx;
use super::evaluate::{Compared, compare, is_knee, warn_time_columns};
use crate::cli::PlotArgs;
use crate::eval::Table;
use crate::exit::{Exit, usage};
use crate::plot::{
    Cycles, ESTIMATE_COLOR, ErrorPanel, Figure, KneeSeries, Line, REFERENCE_COLOR, SECOND_COLOR,
    parse_size, plot_cycles, plot_figure, plot_knee,
};

pub fn run(ctx: &Ctx, a: &PlotArgs) -> Result<Exit> {
    let size = parse_size(&a.size)?;
    crate::out::check_new_file(&a.output, ctx.force)?;
    let is_json = a.input.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if is_json {
        return plot_mounting(ctx, a, size);
    }
    let est = Table::read(&a.input)?;
    if est.has("stride") && est.has("p0") {
        return plot_gait_cycles(ctx, a, size, &est);
    }
    let t = est.time()?;
    let knee = is_knee(&est, &a.input)?;
    if a.reference.is_none() && (a.segment.is_some() || a.zero.is_some()) {
        return Err(usage(format!(
            "{}: --segment and --zero apply to a --reference, and none is given",
            a.input.display()
        )));
    }
    if knee && a.segment.is_some() {
        return Err(usage(format!(
            "{}: --segment picks an inclination reference, but this is a knee CSV",
            a.input.display()
        )));
    }
    if !knee && a.zero.is_some() {
        return Err(usage(format!(
            "{}: --zero shifts a knee reference, but this is an inclination CSV",
            a.input.display()
        )));
    }
    let compared = match &a.reference {
        Some(p) => {
            let r = Table::read(p)?;
            warn_time_columns(&ctx.ui, &[(&a.input, t), (p, r.time()?)]);
            Some(compare(&est, &a.input, &r, p, a.segment, a.zero)?)
        }
        None => None,
    };
    let drawn = if knee {
        let title = a
            .title
            .clone()
            .unwrap_or_else(|| format!("knee angle: {}", a.input.display()));
        let reference = match &compared {
            Some(Compared::Knee { reference, .. }) => Some(reference.as_slice()),
            _ => None,
        };
        let series = KneeSeries {
            t_s: t,
            knee_deg: est.col("knee_deg")?,
            reference_deg: reference,
            label: "estimate",
        };
        plot_knee(&a.output, ctx.force, size, &title, &series, &a.window, &[])
    } else {
        let title = a
            .title
            .clone()
            .unwrap_or_else(|| format!("inclination: {}", a.input.display()));
        let roll = est.col("roll_deg")?;
        let pitch = est.col("pitch_deg")?;
        let seq = sequences(&est, &a.input)?;
        let reference = match &compared {
            Some(Compared::Up { reference, .. }) => Some(reference_angles(reference, &seq)),
            _ => None,
        };
        let errors = compared.as_ref().map(Compared::errors);
        let mut lines = Vec::new();
        if let Some((r_roll, r_pitch)) = &reference {
            // One legend entry for the two reference curves.
            lines.push(Line { label: "reference", values: r_roll, color: REFERENCE_COLOR, wraps: true });
            lines.push(Line { label: "", values: r_pitch, color: REFERENCE_COLOR, wraps: true });
        }
        lines.push(Line { label: "roll", values: roll, color: ESTIMATE_COLOR, wraps: true });
        lines.push(Line { label: "pitch", values: pitch, color: SECOND_COLOR, wraps: true });
        let figure = Figure {
            t_s: t,
            lines,
            y_label: "angle (deg)",
            error: errors.as_deref().map(|values| ErrorPanel {
                values,
                label: "inclination error (deg)",
                signed: false,
            }),
            breaks: Some(&seq),
        };
        plot_figure(&a.output, ctx.force, size, &title, &figure, &a.window, &[])
    };
    drawn.map_err(|e| {
        let usage = e.downcast_ref::<crate::exit::UsageError>().is_some();
        let e = e.context(format!("{}", a.input.display()));
        if usage { crate::exit::usage(crate::exit::describe(&e)) } else { e }
    })?;
    ctx.ui.info(format!("wrote {}", a.output.display()));
    Ok(Exit::Success)
}

/// A cycles CSV's points (`p0` … `p100`: % of the cycle) and each stride's row of them.
fn cycles_of(t: &Table) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
    let cols: Vec<(usize, f64)> = t
        .headers
        .iter()
        .enumerate()
        .filter_map(|(k, h)| h.strip_prefix('p').and_then(|v| v.parse::<f64>().ok()).map(|pct| (k, pct)))
        .collect();
    if cols.len() < 2 || cols.windows(2).any(|w| w[1].1 <= w[0].1) {
        anyhow::bail!("{}: line 1: expected the cycle's points p0 … p100 in increasing order (as `kneel gait --cycles` writes them), found `{}`", t.path.display(), t.headers.join(","));
    }
    let rows = (0..t.columns[0].len()).map(|i| cols.iter().map(|&(k, _)| t.columns[k][i]).collect()).collect();
    Ok((cols.iter().map(|c| c.1).collect(), rows))
}

/// Gait cycles (`kneel gait --cycles`) drawn: every stride over its cycle and their mean ±
/// SD, and a reference set's (another cycles CSV, e.g. the true knee cut at the true heel
/// strikes) mean ± SD.
fn plot_gait_cycles(ctx: &Ctx, a: &PlotArgs, size: (u32, u32), est: &Table) -> Result<Exit> {
    if a.segment.is_some() || a.zero.is_some() || !a.window.is_empty() {
        return Err(usage(format!("{}: gait cycles are drawn over the cycle: --segment, --zero and --window do not apply", a.input.display())));
    }
    let (percent, strides) = cycles_of(est)?;
    let reference = match &a.reference {
        Some(p) => {
            let r = Table::read(p)?;
            let (rp, rows) = cycles_of(&r)?;
            if rp != percent {
                anyhow::bail!("{}: its cycle has {} points, {} has {}: write both with the same gait.cycle_points", p.display(), rp.len(), a.input.display(), percent.len());
            }
            Some(rows)
        }
        None => None,
    };
    let title = a.title.clone().unwrap_or_else(|| format!("gait cycles: {}", a.input.display()));
    let cycles = Cycles { percent: &percent, strides: &strides, reference: reference.as_deref() };
    plot_cycles(&a.output, ctx.force, size, &title, &cycles).map_err(|e| e.context(format!("{}", a.input.display())))?;
    ctx.ui.info(format!("wrote {}", a.output.display()));
    Ok(Exit::Success)
}

/// The windows of a mounting report (`kneel check -o`, `mounting.json`); its other fields are
/// not drawn.
#[derive(serde::Deserialize)]
struct Report {
    windows: Vec<kneel_knee::AxisWindow>,
}

/// A mounting report drawn: each window's hinge-axis change in the thigh's and the shank's
/// frame at its middle (gaps where a window was skipped), and the warning limit.
fn plot_mounting(ctx: &Ctx, a: &PlotArgs, size: (u32, u32)) -> Result<Exit> {
    if a.reference.is_some() || a.segment.is_some() || a.zero.is_some() {
        return Err(usage(format!("{}: a mounting report is drawn alone: --reference, --segment and --zero do not apply", a.input.display())));
    }
    let text = std::fs::read_to_string(&a.input).map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", a.input.display()))?;
    let report: Report = serde_json::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: not a mounting report of `kneel check -o` (mounting.json): {e}", a.input.display()))?;
    if report.windows.is_empty() {
        anyhow::bail!("{}: the mounting report has no windows to plot", a.input.display());
    }
    let t: Vec<f64> = report.windows.iter().map(|w| 0.5 * (w.window_s[0] + w.window_s[1])).collect();
    let change = |k: usize| -> Vec<f64> { report.windows.iter().map(|w| w.axis_change_deg.map_or(f64::NAN, |c| c[k])).collect() };
    let (thigh, shank) = (change(0), change(1));
    let limit = vec![ctx.cfg.calibrate.max_axis_change_deg; t.len()];
    let title = a.title.clone().unwrap_or_else(|| format!("mounting check: {}", a.input.display()));
    let figure = Figure {
        t_s: &t,
        lines: vec![
            Line { label: "limit (calibrate.max_axis_change_deg)", values: &limit, color: REFERENCE_COLOR, wraps: false },
            Line { label: "thigh", values: &thigh, color: ESTIMATE_COLOR, wraps: false },
            Line { label: "shank", values: &shank, color: SECOND_COLOR, wraps: false },
        ],
        y_label: "hinge axis from the calibration's (deg)",
        error: None,
        breaks: None,
    };
    plot_figure(&a.output, ctx.force, size, &title, &figure, &a.window, &[]).map_err(|e| e.context(format!("{}", a.input.display())))?;
    ctx.ui.info(format!("wrote {}", a.output.display()));
    Ok(Exit::Success)
}

/// The Euler sequence of each row (321 or 312), naming the first row that has another.
fn sequences(est: &Table, path: &std::path::Path) -> Result<Vec<u16>> {
    est.col("seq")?
        .iter()
        .enumerate()
        .map(|(i, &s)| match s {
            321.0 => Ok(321),
            312.0 => Ok(312),
            x => anyhow::bail!(
                "{}: line {}: column `seq`: expected 321 or 312, found {x}",
                path.display(),
                i + 2
            ),
        })
        .collect()
}

/// The reference's roll and pitch, degrees, in each sample's sequence of the estimate (NaN
/// where the reference is unknown or not a direction).
fn reference_angles(up: &[[f64; 3]], seq: &[u16]) -> (Vec<f64>, Vec<f64>) {
    up.iter()
        .zip(seq)
        .map(|(u, &s)| {
            let v = nalgebra::Vector3::new(u[0], u[1], u[2]);
            let n = v.norm();
            if !(n.is_finite() && n > 0.0) {
                return (f64::NAN, f64::NAN);
            }
            let s = if s == 312 { Sequence::E312 } else { Sequence::E321 };
            let (roll, pitch) = kneel_ekf::euler::angles_from_up(s, &v);
            (roll.to_degrees(), pitch.to_degrees())
        })
        .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_angles_are_the_estimates_sequence_and_any_length() {
        // Each sequence's singular angle within ±90°, the other anywhere.
        let cases = [
            (Sequence::E321, 321u16, [(10.0f64, -20.0f64), (-170.0, 45.0), (5.0, 80.0)]),
            (Sequence::E312, 312, [(10.0, -20.0), (45.0, -170.0), (80.0, 5.0)]),
        ];
        for (seq, code, angles) in cases {
            for (roll, pitch) in angles {
                let u = kneel_ekf::euler::up(seq, roll.to_radians(), pitch.to_radians()) * 3.0;
                let (r, p) = reference_angles(&[[u.x, u.y, u.z]], &[code]);
                assert!((r[0] - roll).abs() < 1e-9 && (p[0] - pitch).abs() < 1e-9, "{seq:?} {roll} {pitch}: {r:?} {p:?}");
            }
        }
        let (r, p) = reference_angles(&[[0.0; 3], [f64::NAN, 0.0, 1.0]], &[321, 321]);
        assert!(r.iter().chain(&p).all(|v| v.is_nan()));
    }
}
