//! `kneel calibrate`: the IMU-only knee calibration.

use anyhow::{Result, bail};
use kneel_sdlog::ImuStream;

use super::{Ctx, data_loss_exit, write_calibration};
use crate::cli::{CalibrateArgs, InputArgs, StaticWindow, TimeRange};
use crate::exit::{Exit, usage};
use crate::{out, pipeline};

/// A thigh and a shank stream, their inclinations (what `C` keeps of them), and the decode
/// report of raw inputs.
pub type LoadedPair<C = Vec<kneel_ekf::Output>> = (ImuStream, ImuStream, C, C, Option<kneel_sdlog::DecodeReport>);

/// How the two units' filters share the machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filters {
    /// One thread each (a single recording: the other core would be idle), and `smoother`
    /// threads for each unit's smoother (2: its backward and forward filters at once).
    Threads { smoother: usize },
    /// Both on this thread, the smoothers' four filters side by side in its vector lanes
    /// (`kneel batch` with at least as many recordings as threads, where every core has a
    /// recording of its own; one recording on a pool of one thread).
    Lanes,
}

impl Filters {
    /// For one recording with the whole pool (`RAYON_NUM_THREADS`, else the cores): a thread
    /// per unit, and two per smoother when there are two for each
    /// ([`pipeline::smoother_threads`]); with a pool of one thread, the lanes (both units'
    /// smoothers side by side on it, faster than one after the other). The same outputs.
    pub fn for_one_recording() -> Filters {
        if rayon::current_num_threads() < 2 {
            Filters::Lanes
        } else {
            Filters::Threads { smoother: pipeline::smoother_threads(2) }
        }
    }
}

/// Read the thigh and shank inputs (decoded together when raw) and run both filters.
pub fn load_pair<C: pipeline::Collect>(
    ctx: &Ctx,
    thigh: &std::path::Path,
    shank: &std::path::Path,
    input: &InputArgs,
    smooth: bool,
    filters: Filters,
) -> Result<LoadedPair<C>> {
    let paths = [thigh.to_path_buf(), shank.to_path_buf()];
    crate::input::check_distinct_inputs(&paths, |_, _| "given as both the thigh and the shank".into())?;
    let loaded = crate::input::read_many(&paths, input, &ctx.ui)?;
    let mut it = loaded.streams.into_iter();
    let (Some(t), Some(s)) = (it.next(), it.next()) else {
        bail!(
            "expected two IMU streams from {} and {}",
            thigh.display(),
            shank.display()
        );
    };
    let bar = ctx.ui.bar((t.len() + s.len()) as u64, "incline");
    let (inc_t, inc_s) = match filters {
        Filters::Threads { smoother } => {
            // The two filters are independent: one core each.
            let (inc_t, inc_s) = rayon::join(
                || pipeline::incline_on(&t, &ctx.cfg, smooth, smoother, &bar),
                || pipeline::incline_on(&s, &ctx.cfg, smooth, smoother, &bar),
            );
            (inc_t?, inc_s?)
        }
        Filters::Lanes => pipeline::incline_pair_in_lanes(&t, &s, &ctx.cfg, smooth, &bar)?,
    };
    bar.finish_and_clear();
    Ok((t, s, inc_t, inc_s, loaded.report))
}

pub fn run(ctx: &Ctx, a: &CalibrateArgs) -> Result<Exit> {
    let mut outputs = vec![("-o", a.output.as_path())];
    outputs.extend(a.quality.as_deref().map(|p| ("--quality", p)));
    out::check_distinct(&outputs)?;
    for (_, p) in &outputs {
        out::check_new_file(p, ctx.force)?;
    }
    let (t, s, inc_t, inc_s, report) = load_pair::<pipeline::Ups>(ctx, &a.thigh, &a.shank, &a.input, false, Filters::Threads { smoother: 1 })?;
    let pair = pipeline::Pair::from_ups(&t, &s, inc_t, inc_s)?;
    let (calib, quality) = pair.calibrate(a.static_s, a.functional, &ctx.cfg)?;
    write_calibration(&a.output, ctx.force, &calib)?;
    if let Some(p) = &a.quality {
        super::write_quality(p, ctx.force, a.static_s, &quality, &ctx.cfg)?;
    }
    report_calibration(ctx, a.static_s, &quality);
    Ok(data_loss_exit(&ctx.ui, report.as_ref()))
}

/// Tell the user about a calibration: the window found (`--static auto`), its quality, and a
/// warning when its pose does not pass as standing.
pub fn report_calibration(ctx: &Ctx, static_s: crate::cli::StaticWindow, q: &kneel_knee::CalibrationQuality) {
    let [a, b] = q.static_window_s;
    if static_s == crate::cli::StaticWindow::Auto {
        ctx.ui.info(format!("standing window found: {a:.2}..{b:.2} s (--static auto)"));
    }
    ctx.ui.info(format!("calibration: {}", pipeline::quality_line(q)));
    if let Some(w) = q.standing_warning(&ctx.cfg.calibrate) {
        ctx.ui.warn(w);
    }
}

/// The --static windows and --functional ones checked before any work: a movement window goes
/// with a standing one, `auto` finds one window, and the planner of the parts checks the
/// windows' order and count.
pub fn check_windows(static_s: &[StaticWindow], functional: &[TimeRange]) -> Result<()> {
    // (clap's `requires` does not see a field renamed by `long = "static"`.)
    if static_s.is_empty() && !functional.is_empty() {
        return Err(usage("--functional: only with --static A:B"));
    }
    if static_s.len() > 1 && static_s.contains(&StaticWindow::Auto) {
        return Err(usage("--static auto finds one standing window: give several windows as A:B"));
    }
    if static_s.len() > 1 || functional.len() > 1 {
        let (windows, functional) = windows_of(static_s, functional);
        kneel_knee::calibration_parts(&[], &windows, functional.as_deref()).map_err(|e| usage(format!("--static, --functional: {e}")))?;
    }
    Ok(())
}

/// The --static ranges and the --functional ones (None when none is given), as the knee crate
/// takes them (`auto` is refused before, with several).
fn windows_of(static_s: &[StaticWindow], functional: &[TimeRange]) -> (Vec<[f64; 2]>, Option<Vec<[f64; 2]>>) {
    let windows = static_s
        .iter()
        .filter_map(|w| match w {
            StaticWindow::Range(r) => Some([r.start_s, r.end_s]),
            StaticWindow::Auto => None,
        })
        .collect();
    let functional = (!functional.is_empty()).then(|| functional.iter().map(|r| [r.start_s, r.end_s]).collect());
    (windows, functional)
}

/// The parts of a recording and their calibrations: the file's (`calib`), one made on the
/// --static window, or one per --static window; each calibration made here reported.
pub fn calibrated_parts(
    ctx: &Ctx,
    pair: &pipeline::Pair<'_>,
    calib: Option<kneel_knee::Calibration>,
    static_s: &[StaticWindow],
    functional: &[TimeRange],
) -> Result<Vec<pipeline::CalibratedPart>> {
    match (calib, static_s) {
        (None, []) => Err(usage("give --calib FILE or --static A:B (or --static auto)")),
        (None, [_, _, ..]) => calibrate_parts(ctx, pair, static_s, functional),
        (calib, w) => {
            let part = pair.calibrate_whole(calib, w.first().copied(), functional.first().copied(), &ctx.cfg)?;
            if let Some((w, q)) = &part.made {
                report_calibration(ctx, *w, q);
            }
            Ok(vec![part])
        }
    }
}

/// A calibration per --static window ([`pipeline::Pair::calibrate_parts`]), each part
/// announced and its calibration reported.
fn calibrate_parts(ctx: &Ctx, pair: &pipeline::Pair<'_>, static_s: &[StaticWindow], functional: &[TimeRange]) -> Result<Vec<pipeline::CalibratedPart>> {
    let (windows, functional) = windows_of(static_s, functional);
    let parts = pair.calibrate_parts(&windows, functional.as_deref(), &ctx.cfg, |k, n, p, done| {
        if let Some((w, q)) = done.and_then(|d| d.made.as_ref()) {
            report_calibration(ctx, *w, q);
            return;
        }
        let range = |[start_s, end_s]: [f64; 2]| TimeRange { start_s, end_s };
        let (from, to) = (p.range.start, p.range.end);
        let [a, b] = pair.span_s(&p.range);
        ctx.ui.info(format!(
            "{}: samples {from}..{to} ({a:.2}..{b:.2} s), standing {}, movement {}",
            kneel_knee::part_label(k, n),
            range(p.static_s),
            range(p.functional_s),
        ));
    });
    // The planner's refusals are the options' (checked before any work where they can be).
    parts.map_err(|e| match e.downcast_ref::<kneel_knee::Error>() {
        Some(kneel_knee::Error::BadWindows(_)) => usage(format!("--static, --functional: {e}")),
        _ => e,
    })
}
