//! `kneel decode`: raw logs → aligned IMU CSVs and report.json.

use std::collections::HashSet;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use super::{Ctx, data_loss_exit};
use crate::cli::DecodeArgs;
use crate::exit::Exit;
use crate::out;

/// A label made safe as a file name, distinct from those already taken.
pub fn file_label(label: &str, taken: &mut HashSet<String>) -> String {
    let mut base: String = label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    base = base.trim_start_matches('.').to_string();
    if base.is_empty() || base == "report" {
        base = format!("unit_{base}");
    }
    let mut name = base.clone();
    let mut k = 2;
    while !taken.insert(name.clone()) {
        name = format!("{base}_{k}");
        k += 1;
    }
    name
}

pub fn run(ctx: &Ctx, a: &DecodeArgs) -> Result<Exit> {
    if a.out.is_file() {
        bail!("{}: is a file, expected a folder", a.out.display());
    }
    a.input.check()?;
    if a.input.align_by_motion {
        // Read (and warned about) as `kneel angle` reads its two units.
        let loaded = crate::input::read_many(&a.logs, &a.input, &ctx.ui)?;
        let report = loaded.report.context("inputs aligned by motion go through the decoder")?;
        return write_all(ctx, a, loaded.streams, report);
    }
    crate::input::check_distinct_inputs(&a.logs, crate::input::given_twice)?;
    let aligned = kneel_sdlog::decode_files(&a.logs, &a.input.decode_options())
        .map_err(anyhow::Error::new)?;
    for w in crate::input::decode_warnings(&aligned.report) {
        ctx.ui.warn(w);
    }
    for ((p, s), u) in a.logs.iter().zip(&aligned.streams).zip(&aligned.report.units) {
        for w in crate::input::unit_warnings(s, &a.input, u.format == "csv") {
            ctx.ui.warn(format!("{}: {w}", p.display()));
        }
    }
    write_all(ctx, a, aligned.streams, aligned.report)
}

fn write_all(
    ctx: &Ctx,
    a: &DecodeArgs,
    streams: Vec<kneel_sdlog::ImuStream>,
    report: kneel_sdlog::DecodeReport,
) -> Result<Exit> {
    let mut taken = HashSet::new();
    let paths: Vec<PathBuf> = streams
        .iter()
        .map(|s| {
            a.out
                .join(format!("{}.csv", file_label(&s.label, &mut taken)))
        })
        .collect();
    let report_path = a.out.join("report.json");
    out::check_all_new(&paths, ctx.force)?;
    out::check_new(&report_path, ctx.force)?;
    let files: Vec<PathBuf> = paths.iter().chain([&report_path]).cloned().collect();
    out::write_set(&a.out, &files, || {
        // One CSV per core; the first file's failure (in order) is the one reported.
        let written: Vec<Result<()>> = streams
            .par_iter()
            .zip(&paths)
            .map(|(s, p)| out::write_with(p, ctx.force, |w| s.write_csv_to(w).map_err(Into::into)))
            .collect();
        written.into_iter().collect::<Result<()>>()?;
        let mut json = report.to_json();
        json.push('\n');
        out::write_bytes(&report_path, ctx.force, json.as_bytes())
    })?;
    for ((u, p), s) in report.units.iter().zip(&paths).zip(&streams) {
        // The rows written, which after resampling onto the common grid differ from the
        // samples decoded (the warnings say what lay outside the common span).
        let rows = if u.resampled.is_some() {
            format!("{} samples decoded, {} rows written", u.samples, s.len())
        } else {
            format!("{} samples, {} rows written", u.samples, s.len())
        };
        ctx.ui.info(format!(
            "{}: {} ({}), {rows}, {:.3} Hz effective, clock drift {:+.1} ppm → {}",
            u.label,
            u.file,
            u.format,
            u.effective_rate_hz,
            u.clock_map.drift_ppm,
            p.display()
        ));
    }
    Ok(data_loss_exit(&ctx.ui, Some(&report)))
}
