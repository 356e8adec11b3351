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
    /// Still standing window `[A, B]`, s, or `"auto"`.
    #[serde(rename = "static")]
    pub static_s: Option<ManifestStatic>,
    /// Movement window `[C, D]`, s.
    pub functional: Option<[f64; 2]>,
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
    /// `[[A, B], [C, D], …]`: several windows, which a batch does not take (refused with why).
    Several(Vec<[f64; 2]>),
    /// A word: `"auto"` (anything else is refused when the recording runs).
    Word(String),
}

impl ManifestStatic {
    fn window(&self) -> Result<StaticWindow> {
        match self {
            ManifestStatic::Range([a, b]) => Ok(StaticWindow::Range(TimeRange { start_s: *a, end_s: *b })),
            ManifestStatic::Word(w) if w.trim().eq_ignore_ascii_case("auto") => Ok(StaticWindow::Auto),
            ManifestStatic::Word(w) => bail!("{MANIFEST}: static = {w:?}: expected [A, B] (seconds) or \"auto\""),
            ManifestStatic::Several(w) => bail!(
                "{MANIFEST}: static = {w:?}: one standing window per recording in a batch; to calibrate again part-way through, run `kneel angle --static A:B --static C:D` on the recording"
            ),
        }
    }
}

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
}

fn range(v: Option<[f64; 2]>) -> Option<TimeRange> {
    v.map(|[a, b]| TimeRange {
        start_s: a,
        end_s: b,
    })
}

/// What processing one recording gave: (samples, duration s, method, knee RMS vs a truth
/// if there was one, what the decode lost, the mounting check's warnings).
type Processed = (usize, f64, Method, Option<f64>, Vec<String>, Vec<String>);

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
    let static_s = match &m.static_s {
        Some(w) => Some(w.window()?),
        None => a.static_s,
    };
    let functional = range(m.functional).or(a.functional);
    let calib_file = rel(&m.calib);
    if calib_file.is_none() && static_s.is_none() {
        bail!("no calibration: pass --static A:B (or auto) or give `static` or `calib` in {MANIFEST}");
    }
    let names = [
        "thigh_inclination.csv",
        "shank_inclination.csv",
        "knee.csv",
        "calib.json",
        "report.json",
        "eval.json",
        "calib_quality.json",
        "mounting.json",
    ];
    let paths: Vec<PathBuf> = names.iter().map(|n| out_dir.join(n)).collect();
    out::check_all_new(&paths, ctx.force)?;

    // Quiet inside the workers: progress is per recording, messages are collected.
    let inner = super::Ctx {
        ui: crate::ui::Ui { quiet: true },
        ..ctx.clone()
    };
    let (t, s, inc_t, inc_s, report) =
        super::calibrate::load_pair(&inner, &thigh, &shank, &a.input, !a.causal, filters)?;
    let pair = pipeline::Pair::new(&t, &s, &inc_t, &inc_s)?;
    let (calib, reference, quality) = match (&calib_file, static_s) {
        // The library's error names the file.
        (Some(p), _) => (kneel_knee::Calibration::read(p)?, None, None),
        (None, Some(w)) => {
            let (c, q) = pair.calibrate(w, functional, &ctx.cfg)?;
            (c, Some(pipeline::reference_window(w, &q)), Some((w, q)))
        }
        (None, None) => bail!("no calibration"),
    };
    let knee = pair.knee(method, &calib, &ctx.cfg, !a.causal, reference)?;
    let mounting = pair.check_mounting(&calib, &ctx.cfg)?.report(&ctx.cfg.calibrate);
    out::create_dir(out_dir)?;
    out::write_with(&paths[0], ctx.force, |w| {
        pipeline::write_inclination_csv(w, &t.t_s, &inc_t).map_err(Into::into)
    })?;
    out::write_with(&paths[1], ctx.force, |w| {
        pipeline::write_inclination_csv(w, &s.t_s, &inc_s).map_err(Into::into)
    })?;
    out::write_with(&paths[2], ctx.force, |w| {
        pipeline::write_knee_csv(w, &t.t_s, &knee)
    })?;
    write_calibration(&paths[3], ctx.force, &calib)?;
    match &quality {
        Some((w, q)) => super::write_quality(&paths[6], ctx.force, *w, q, &ctx.cfg)?,
        // An earlier run's, calibrated from a static window (only there with --force): not
        // this run's output.
        None => match std::fs::remove_file(&paths[6]) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(anyhow::Error::new(e).context(format!("removing {}", paths[6].display())));
            }
            _ => {}
        },
    }
    out::write_bytes(&paths[7], ctx.force, super::check::report_json(&mounting)?.as_bytes())?;
    let mut loss = Vec::new();
    if let Some(r) = &report {
        out::write_bytes(
            &paths[4],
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
        let est: Vec<f64> = knee.iter().map(|k| k.knee_deg).collect();
        let errors = eval::knee_errors(&est, &r, 0.0);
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
            &paths[5],
            ctx.force,
            format!("{}\n", serde_json::to_string_pretty(&score)?).as_bytes(),
        )?;
    }
    let duration_s = match (t.t_s.first(), t.t_s.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    Ok((t.len(), duration_s, method, knee_rms, loss, mounting.warnings))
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
                    Ok((samples, duration_s, method, knee_rms_deg, loss, warnings)) => Outcome {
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
        for w in &o.warnings {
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
