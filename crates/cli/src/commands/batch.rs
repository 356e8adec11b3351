//! `kneel batch`: every recording in a folder tree, in parallel (rayon), one result folder per
//! recording and one summary CSV. A recording that fails is reported; the rest go on.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::Deserialize;

use super::calibrate::Filters;
use super::{Ctx, write_calibration};
use crate::cli::{BatchArgs, Method, StaticWindow, TimeRange};
use crate::eval::{self, Table};
use crate::exit::Exit;
use crate::{out, pipeline};

/// The manifest a recording folder may hold (`kneel.toml`); paths are relative to the folder.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Manifest {
    /// Thigh log or IMU CSV.
    pub thigh: Option<PathBuf>,
    /// Shank log or IMU CSV.
    pub shank: Option<PathBuf>,
    /// Still standing window `[A, B]`, s, or `"auto"`; or several, `[[A, B], [C, D], …]`, to
    /// calibrate again at each (a unit strapped on again, or moved, while the subject stood).
    #[serde(rename = "static")]
    pub static_s: Option<ManifestStatic>,
    /// Movement window `[C, D]`, s; with several standing windows, one per standing window
    /// (or none: each part's movement after its standing window).
    pub functional: Option<ManifestFunctional>,
    /// A calibration file to use instead of calibrating from the static window.
    pub calib: Option<PathBuf>,
    /// `fused` or `paper`.
    pub method: Option<Method>,
    /// A truth CSV to score against (default `truth.csv` when present).
    pub truth: Option<PathBuf>,
}

/// A manifest's `static`: `[A, B]` or `"auto"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ManifestStatic {
    /// `[A, B]`, s.
    Range([f64; 2]),
    /// `[[A, B], [C, D], …]`: several windows, a calibration each.
    Several(Vec<[f64; 2]>),
    /// A word: `"auto"` (anything else is refused when the recording runs).
    Word(String),
}

/// A manifest's `functional`: `[C, D]`, or one per standing window.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ManifestFunctional {
    /// `[C, D]`, s.
    Range([f64; 2]),
    /// `[[C, D], [E, F], …]`.
    Several(Vec<[f64; 2]>),
}

/// How a recording of a batch is calibrated, from its manifest and the command line.
#[derive(Debug, Clone)]
enum Calibrate {
    /// A calibration file.
    File(PathBuf),
    /// One standing window (and movement window) for the whole recording.
    Once(StaticWindow, Option<TimeRange>),
    /// A calibration per standing window (and per movement window, when given).
    Parts(Vec<[f64; 2]>, Option<Vec<[f64; 2]>>),
}

impl Calibrate {
    /// How many calibrations (and so sets of calibration files) it makes.
    fn count(&self) -> usize {
        match self {
            Calibrate::Parts(w, _) => w.len(),
            _ => 1,
        }
    }
}

/// The manifest's calibration, else the command line's; the windows' order and count are
/// checked here, before any work.
fn calibration_of(m: &Manifest, calib_file: Option<PathBuf>, a: &BatchArgs) -> Result<Calibrate> {
    let functional = match &m.functional {
        Some(ManifestFunctional::Range([a, b])) => Some(vec![[*a, *b]]),
        Some(ManifestFunctional::Several(w)) => Some(w.clone()),
        None => None,
    };
    if let Some(p) = calib_file {
        return Ok(Calibrate::File(p));
    }
    match &m.static_s {
        Some(ManifestStatic::Several(w)) => {
            kneel_knee::calibration_parts(&[], w, functional.as_deref())
                .with_context(|| format!("{MANIFEST}: static = {w:?}, functional = {:?}", functional.as_deref().unwrap_or_default()))?;
            Ok(Calibrate::Parts(w.clone(), functional))
        }
        other => {
            let one = match functional.as_deref() {
                None => a.functional,
                Some([[c, d]]) => Some(TimeRange { start_s: *c, end_s: *d }),
                Some(f) => bail!("{MANIFEST}: functional = {f:?}: several movement windows go with as many standing windows (static = [[A, B], [C, D], …])"),
            };
            let w = match other {
                Some(ManifestStatic::Range([a, b])) => StaticWindow::Range(TimeRange { start_s: *a, end_s: *b }),
                Some(ManifestStatic::Word(w)) if w.trim().eq_ignore_ascii_case("auto") => StaticWindow::Auto,
                Some(ManifestStatic::Word(w)) => bail!("{MANIFEST}: static = {w:?}: expected [A, B] (seconds), \"auto\", or several [[A, B], [C, D], …]"),
                Some(ManifestStatic::Several(_)) => unreachable!("matched above"),
                None => match a.static_s {
                    Some(w) => w,
                    None => bail!("no calibration: pass --static A:B (or auto) or give `static` or `calib` in {MANIFEST}"),
                },
            };
            Ok(Calibrate::Once(w, one))
        }
    }
}

/// The name of the `k`-th (from 0) calibration's file `name`: `calib.json` for the first,
/// `calib_2.json` for the second, … ([`out::part_path`]).
fn part_file(name: &str, k: usize) -> String {
    out::part_path(Path::new(name), k).to_string_lossy().into_owned()
}

/// The files of an earlier run that this one does not write: the quality reports when the
/// calibration comes from a file, and the files of calibrations past this run's `count`
/// (`calib_3.json`, …). Only there with --force.
fn remove_stale(out_dir: &Path, count: usize, quality: bool) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(out_dir) else { return Ok(()) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let stale = PER_PART.iter().any(|base| {
            let stem = base.trim_end_matches(".json");
            let k = if name == *base {
                Some(1)
            } else {
                name.strip_prefix(stem)
                    .and_then(|r| r.strip_prefix('_'))
                    .and_then(|r| r.strip_suffix(".json"))
                    .filter(|n| n.bytes().all(|b| b.is_ascii_digit()) && !n.starts_with('0'))
                    .and_then(|n| n.parse::<usize>().ok())
                    .filter(|&k| k >= 2)
            };
            k.is_some_and(|k| k > count || (!quality && *base == "calib_quality.json"))
        });
        if stale {
            match std::fs::remove_file(e.path()) {
                Err(err) if err.kind() != std::io::ErrorKind::NotFound => {
                    return Err(anyhow::Error::new(err).context(format!("removing {}", e.path().display())));
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// The files a recording gets once per calibration.
const PER_PART: [&str; 3] = ["calib.json", "calib_quality.json", "mounting.json"];

/// Name of the manifest file.
pub const MANIFEST: &str = "kneel.toml";

/// One recording found in the tree.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Its folder.
    pub dir: PathBuf,
    /// Path relative to the batch root (`.` for the root itself).
    pub name: String,
    /// The manifest, or what the file names gave.
    pub manifest: Manifest,
    /// Why the folder cannot be processed, found while searching (several candidates, …).
    pub problem: Option<String>,
}

fn is_input(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| ["csv", "imul", "cwa"].contains(&e.to_ascii_lowercase().as_str()))
}

/// Pick the one file whose name contains `word`; raw logs win over CSVs (a folder holding a
/// log and its decoded CSV is one recording).
fn pick(files: &[PathBuf], word: &str) -> std::result::Result<Option<PathBuf>, String> {
    let name = |p: &PathBuf| {
        p.file_name()
            .map(|n| n.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default()
    };
    let hits: Vec<&PathBuf> = files
        .iter()
        .filter(|p| is_input(p) && name(p).contains(word) && !name(p).starts_with('.'))
        .collect();
    let raw: Vec<&PathBuf> = hits
        .iter()
        .copied()
        .filter(|p| !name(p).ends_with(".csv"))
        .collect();
    let pool = if raw.is_empty() { hits } else { raw };
    match pool.len() {
        0 => Ok(None),
        // Relative to the recording's folder, like a manifest's entries.
        1 => Ok(pool[0].file_name().map(PathBuf::from)),
        _ => Err(format!(
            "several {word} files ({}): name the pair in a {MANIFEST}",
            pool.iter().map(|p| name(p)).collect::<Vec<_>>().join(", ")
        )),
    }
}

/// Whether `dir` is the output of an earlier `kneel batch` (its `summary.csv` starts with the
/// summary's header): its per-recording `thigh_inclination.csv`, … are results, not inputs.
fn is_batch_output(dir: &Path) -> bool {
    use std::io::BufRead;
    let Ok(f) = std::fs::File::open(dir.join("summary.csv")) else { return false };
    let mut first = String::new();
    std::io::BufReader::new(f).read_line(&mut first).is_ok() && first.starts_with("recording,status,samples,")
}

/// Find the recordings under `root` (skipping `skip`, the output folder, earlier batch outputs
/// and hidden folders).
pub fn discover(root: &Path, skip: &Path) -> Result<Vec<Recording>> {
    let skip = skip.canonicalize().ok();
    let mut found = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if skip
            .as_ref()
            .is_some_and(|s| dir.canonicalize().ok().as_ref() == Some(s))
            || (dir != root && is_batch_output(&dir))
        {
            continue;
        }
        let mut files = Vec::new();
        let entries = std::fs::read_dir(&dir)
            .with_context(|| format!("{}: cannot list the folder", dir.display()))?;
        for e in entries {
            let e = e.with_context(|| format!("{}: cannot list the folder", dir.display()))?;
            let p = e.path();
            let hidden = e.file_name().to_string_lossy().starts_with('.');
            if p.is_dir() {
                if !hidden {
                    stack.push(p);
                }
            } else {
                files.push(p);
            }
        }
        files.sort();
        let name = match dir.strip_prefix(root) {
            Ok(r) if !r.as_os_str().is_empty() => r.display().to_string(),
            _ => ".".to_string(),
        };
        let manifest_path = dir.join(MANIFEST);
        if manifest_path.is_file() {
            let (manifest, problem) = match std::fs::read_to_string(&manifest_path)
                .map_err(|e| e.to_string())
                .and_then(|t| toml::from_str::<Manifest>(&t).map_err(|e| e.to_string()))
            {
                Ok(m) if m.thigh.is_some() && m.shank.is_some() => (m, None),
                Ok(m) => (
                    m,
                    Some(format!(
                        "{}: expected keys `thigh` and `shank`",
                        manifest_path.display()
                    )),
                ),
                Err(e) => (
                    Manifest::default(),
                    Some(format!("{}: {e}", manifest_path.display())),
                ),
            };
            found.push(Recording {
                dir: dir.clone(),
                name,
                manifest,
                problem,
            });
            continue;
        }
        match (pick(&files, "thigh"), pick(&files, "shank")) {
            (Ok(Some(t)), Ok(Some(s))) => {
                let manifest = Manifest {
                    thigh: Some(t),
                    shank: Some(s),
                    ..Manifest::default()
                };
                found.push(Recording {
                    dir: dir.clone(),
                    name,
                    manifest,
                    problem: None,
                });
            }
            (Ok(None), Ok(None)) => {}
            (Err(e), _) | (_, Err(e)) => found.push(Recording {
                dir: dir.clone(),
                name,
                manifest: Manifest::default(),
                problem: Some(e),
            }),
            (Ok(t), Ok(_)) => {
                let missing = if t.is_none() { "thigh" } else { "shank" };
                found.push(Recording {
                    dir: dir.clone(),
                    name,
                    manifest: Manifest::default(),
                    problem: Some(format!("no {missing} file beside the other one")),
                });
            }
        }
    }
    found.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(found)
}

/// The outcome of one recording.
#[derive(Debug, Clone)]
struct Outcome {
    name: String,
    status: Exit,
    samples: usize,
    duration_s: f64,
    method: Method,
    knee_rms_deg: Option<f64>,
    wall_s: f64,
    message: String,
    /// The mounting check's warnings (in the summary's message, after what the decode lost).
    warnings: Vec<String>,
    /// Where the check offers to calibrate again (stderr only).
    hints: Vec<String>,
}

/// What processing one recording gave.
struct Processed {
    samples: usize,
    duration_s: f64,
    method: Method,
    /// Against a truth, if there was one.
    knee_rms_deg: Option<f64>,
    /// What the decode lost.
    loss: Vec<String>,
    /// The mounting checks' warnings.
    warnings: Vec<String>,
    /// Where the checks offer to calibrate again.
    hints: Vec<String>,
}

/// Process one recording into `out_dir`.
fn process(ctx: &Ctx, a: &BatchArgs, rec: &Recording, out_dir: &Path, filters: Filters) -> Result<Processed> {
    if let Some(p) = &rec.problem {
        bail!("{p}");
    }
    let m = &rec.manifest;
    let rel = |p: &Option<PathBuf>| {
        p.as_ref().map(|p| {
            if p.is_absolute() {
                p.clone()
            } else {
                rec.dir.join(p)
            }
        })
    };
    let (Some(thigh), Some(shank)) = (rel(&m.thigh), rel(&m.shank)) else {
        bail!("no thigh and shank inputs")
    };
    let method = m.method.unwrap_or(a.method);
    let how = calibration_of(m, rel(&m.calib), a)?;
    let n = how.count();
    let names = [
        "thigh_inclination.csv",
        "shank_inclination.csv",
        "knee.csv",
        "report.json",
        "eval.json",
        "strides.csv",
        "cycles.csv",
        "gait.json",
    ];
    let mut paths: Vec<PathBuf> = names.iter().map(|n| out_dir.join(n)).collect();
    for k in 0..n {
        paths.extend(PER_PART.iter().map(|f| out_dir.join(part_file(f, k))));
    }
    out::check_all_new(&paths, ctx.force)?;
    let file = |name: &str| out_dir.join(name);

    // Quiet inside the workers: progress is per recording, messages are collected.
    let inner = super::Ctx {
        ui: crate::ui::Ui { quiet: true },
        ..ctx.clone()
    };
    let (t, s, inc_t, inc_s, report) =
        super::calibrate::load_pair::<Vec<kneel_ekf::Output>>(&inner, &thigh, &shank, &a.input, !a.causal, filters)?;
    let pair = pipeline::Pair::new(&t, &s, &inc_t, &inc_s)?;
    let parts = match &how {
        // The library's error names the file.
        Calibrate::File(p) => vec![pair.calibrate_whole(Some(kneel_knee::Calibration::read(p)?), None, None, &ctx.cfg)?],
        Calibrate::Once(w, f) => vec![pair.calibrate_whole(None, Some(*w), *f, &ctx.cfg)?],
        Calibrate::Parts(w, f) => pair.calibrate_parts(w, f.as_deref(), &ctx.cfg, |_, _, _, _| {})?,
    };
    let knee = pair.knee_parts(&parts, method, &ctx.cfg, !a.causal)?;
    let mounting = pair.check_parts(&parts, &ctx.cfg)?;
    out::create_dir(out_dir)?;
    out::write_with(&file(names[0]), ctx.force, |w| {
        pipeline::write_inclination_csv(w, &t.t_s, &inc_t).map_err(Into::into)
    })?;
    out::write_with(&file(names[1]), ctx.force, |w| {
        pipeline::write_inclination_csv(w, &s.t_s, &inc_s).map_err(Into::into)
    })?;
    out::write_with(&file(names[2]), ctx.force, |w| {
        pipeline::write_knee_csv(w, &t.t_s, &knee)
    })?;
    remove_stale(out_dir, n, parts[0].made.is_some())?;
    for (k, (p, m)) in parts.iter().zip(&mounting).enumerate() {
        write_calibration(&file(&part_file("calib.json", k)), ctx.force, &p.calib)?;
        if let Some((w, q)) = &p.made {
            super::write_quality(&file(&part_file("calib_quality.json", k)), ctx.force, *w, q, &ctx.cfg)?;
        }
        out::write_bytes(&file(&part_file("mounting.json", k)), ctx.force, super::check::report_json(m)?.as_bytes())?;
    }
    // The gait cycles, each calibration part with its own hinge axis (as `kneel gait`).
    let knee_deg: Vec<f64> = knee.iter().map(|k| k.knee_deg).collect();
    let valid: Vec<bool> = knee.iter().map(|k| !k.flags.contains(kneel_knee::KneeFlags::INVALID_INPUT)).collect();
    let starts: Vec<(f64, [f64; 3])> = parts.iter().map(|p| (pair.span_s(&p.range)[0], p.calib.hinge_shank)).collect();
    let series = kneel_knee::KneeSeries { t_s: &t.t_s, knee_deg: &knee_deg, valid: Some(&valid) };
    let gait = kneel_knee::gait_cycles_in_parts(&kneel_knee::ShankSeries::new(&s.t_s, &s.gyro_rad_s).with_accel(&s.accel_m_s2), &starts, &series, &ctx.cfg.gait)?;
    out::write_with(&file(names[5]), ctx.force, |w| kneel_knee::write_strides_csv(w, &gait.strides).map_err(Into::into))?;
    out::write_with(&file(names[6]), ctx.force, |w| kneel_knee::write_cycles_csv(w, &gait.strides).map_err(Into::into))?;
    out::write_bytes(&file(names[7]), ctx.force, kneel_knee::gait_report_text(&gait, &ctx.cfg.gait).as_bytes())?;
    let mut loss = Vec::new();
    if let Some(r) = &report {
        out::write_bytes(
            &file(names[3]),
            ctx.force,
            format!("{}\n", r.to_json()).as_bytes(),
        )?;
        if r.data_loss {
            loss = crate::input::data_loss_lines(r);
        }
    }
    let truth = rel(&m.truth).or_else(|| Some(rec.dir.join("truth.csv")).filter(|p| p.is_file()));
    let mut knee_rms = None;
    if let Some(tp) = truth {
        let reference = Table::read(&tp)?;
        let t_ref = reference.time()?;
        let r = eval::interp(t_ref, reference.col("knee_deg")?, &t.t_s);
        let errors = eval::knee_errors(&knee_deg, &r, 0.0);
        let groups = if reference.has("speed_mph") {
            Some(eval::nearest(t_ref, reference.col("speed_mph")?, &t.t_s))
        } else {
            None
        };
        let score = eval::summarize(
            "knee_deg",
            &t.t_s,
            &errors,
            groups.as_deref().map(|g| ("speed_mph", g)),
            None,
        );
        knee_rms = score.rows.first().map(|r| r.rms_deg);
        out::write_bytes(
            &file(names[4]),
            ctx.force,
            format!("{}\n", serde_json::to_string_pretty(&score)?).as_bytes(),
        )?;
    }
    let duration_s = match (t.t_s.first(), t.t_s.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    let hints = mounting.iter().filter_map(|m| m.recalibrate_s).map(super::check::recalibration_hint).collect();
    let mut warnings: Vec<String> = mounting.into_iter().flat_map(|m| m.warnings).collect();
    warnings.extend(kneel_knee::implausible_cycle(&gait.strides).map(|w| format!("gait cycles: {w}")));
    Ok(Processed { samples: t.len(), duration_s, method, knee_rms_deg: knee_rms, loss, warnings, hints })
}

pub fn run(ctx: &Ctx, a: &BatchArgs) -> Result<Exit> {
    a.input.check()?;
    if !a.dir.is_dir() {
        bail!("{}: expected a folder of recordings", a.dir.display());
    }
    let summary = a.out.join("summary.csv");
    out::check_new(&summary, ctx.force)?;
    let recs = discover(&a.dir, &a.out)?;
    if recs.is_empty() {
        bail!(
            "{}: no recordings found (a folder with a thigh and a shank log or IMU CSV, or a {MANIFEST})",
            a.dir.display()
        );
    }
    out::create_dir(&a.out)?;
    let threads = a.jobs.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting the worker threads")?;
    // With a recording for every thread, each thread's two filters share its vector lanes
    // (faster than taking turns with the other recordings for the cores); with fewer, the
    // spare threads take a unit each (and no more: other recordings run beside).
    let filters = if recs.len() >= pool.current_num_threads() {
        Filters::Lanes
    } else {
        Filters::Threads { smoother: 1 }
    };
    let bar = ctx.ui.bar(recs.len() as u64, "batch");
    let started = Instant::now();
    let outcomes: Vec<Outcome> = pool.install(|| {
        recs.par_iter()
            .map(|rec| {
                let t0 = Instant::now();
                let out_dir = if rec.name == "." {
                    a.out.clone()
                } else {
                    a.out.join(&rec.name)
                };
                let r = process(ctx, a, rec, &out_dir, filters);
                bar.inc(1);
                let wall_s = t0.elapsed().as_secs_f64();
                match r {
                    Ok(Processed { samples, duration_s, method, knee_rms_deg, loss, warnings, hints }) => Outcome {
                        name: rec.name.clone(),
                        status: if loss.is_empty() {
                            Exit::Success
                        } else {
                            Exit::DataLoss
                        },
                        samples,
                        duration_s,
                        method,
                        knee_rms_deg,
                        wall_s,
                        message: loss.join("; "),
                        warnings,
                        hints,
                    },
                    Err(e) => Outcome {
                        name: rec.name.clone(),
                        status: Exit::Error,
                        samples: 0,
                        duration_s: 0.0,
                        method: a.method,
                        knee_rms_deg: None,
                        wall_s,
                        message: crate::exit::describe(&e),
                        warnings: Vec::new(),
                        hints: Vec::new(),
                    },
                }
            })
            .collect()
    });
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    out::write_with(&summary, ctx.force, |w| {
        let mut c = csv::Writer::from_writer(w);
        c.write_record([
            "recording",
            "status",
            "samples",
            "duration_s",
            "method",
            "knee_rms_deg",
            "wall_s",
            "message",
        ])?;
        for o in &outcomes {
            let status = match o.status {
                Exit::Success => "ok",
                Exit::DataLoss => "data_loss",
                _ => "error",
            };
            c.write_record([
                o.name.clone(),
                status.to_string(),
                o.samples.to_string(),
                format!("{:.3}", o.duration_s),
                o.method.name().to_string(),
                o.knee_rms_deg
                    .map(|v| format!("{v:.4}"))
                    .unwrap_or_default(),
                format!("{:.3}", o.wall_s),
                std::iter::once(&o.message).filter(|m| !m.is_empty()).chain(&o.warnings).cloned().collect::<Vec<_>>().join("; "),
            ])?;
        }
        c.flush()?;
        Ok(())
    })?;
    let mut exit = Exit::Success;
    for o in &outcomes {
        match o.status {
            Exit::Error => ctx.ui.warn(format!("{}: failed: {}", o.name, o.message)),
            Exit::DataLoss => ctx.ui.warn(format!("{}: data loss: {}", o.name, o.message)),
            _ => {}
        }
        for w in o.warnings.iter().chain(&o.hints) {
            ctx.ui.warn(format!("{}: {w}", o.name));
        }
        exit = exit.worst(o.status);
    }
    let ok = outcomes.iter().filter(|o| o.status != Exit::Error).count();
    let samples: usize = outcomes.iter().map(|o| o.samples).sum();
    ctx.ui.info(format!(
        "{ok} of {} recordings processed in {wall_s:.2} s ({} threads): {samples} sample pairs, {:.0} sample pairs/s; summary in {}",
        outcomes.len(),
        pool.current_num_threads(),
        samples as f64 / wall_s.max(1e-9),
        summary.display()
    ));
    Ok(exit)
}
