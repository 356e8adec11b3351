//! `kneel simulate`: a recording with ground truth, as IMU CSVs or IMUL logs.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use kneel_sim::{ImulOptions, Recording, SimConfig, SpeedSegment};

use super::Ctx;
use crate::cli::{Protocol, SimFormat, SimulateArgs};
use crate::exit::Exit;
use crate::out;

/// The simulator configuration the options describe.
pub fn sim_config(a: &SimulateArgs) -> Result<SimConfig> {
    let cfg = match &a.sim_config {
        Some(p) => read_sim_config(p)?,
        None => {
            let mut cfg = SimConfig::paper_protocol(a.seed);
            cfg.rate_hz = a.rate;
            cfg.standing_s = a.standing_s;
            cfg.segments = a
                .speeds
                .iter()
                .map(|&speed_mph| SpeedSegment {
                    speed_mph,
                    duration_s: a.segment_s,
                })
                .collect();
            if a.random_mountings {
                cfg = cfg.with_random_mountings();
            }
            if a.ideal {
                cfg = cfg.with_ideal_sensors();
            }
            for sl in &a.slip {
                let unit = if sl.shank { &mut cfg.shank } else { &mut cfg.thigh };
                if unit.slip.is_some() {
                    return Err(crate::exit::usage(format!("--slip: one slip per unit, the {} unit has two", if sl.shank { "shank" } else { "thigh" })));
                }
                unit.slip = Some(sl.slip);
            }
            if a.protocol == Protocol::Turns {
                cfg.path = kneel_sim::Path::Turns {
                    turn_deg: 90.0,
                    interval_s: 20.0,
                    turn_s: 3.0,
                };
            }
            cfg
        }
    };
    cfg.validate().context("simulator configuration")?;
    Ok(cfg)
}

fn read_sim_config(p: &Path) -> Result<SimConfig> {
    let text =
        std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
    let is_toml = p
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    if is_toml {
        toml::from_str(&text)
            .with_context(|| format!("{}: not a simulator configuration", p.display()))
    } else {
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a simulator configuration", p.display()))
    }
}

/// The truth with its times moved onto the thigh unit's clock (the reference clock of the
/// IMUL logs), so that it lines up with decoded streams.
pub fn truth_on_clock(rec: &Recording, opts: &ImulOptions) -> kneel_sim::Truth {
    let mut truth = rec.truth.clone();
    for t in &mut truth.t_s {
        *t = opts.thigh_clock.local_s(*t);
    }
    truth
}

/// Write the truth CSV, the true heel strikes and the true calibration into `dir`; `clock`
/// maps the simulator's times onto the truth's (the thigh unit's clock for IMUL logs).
pub fn write_truth(
    dir: &Path,
    force: bool,
    truth: &kneel_sim::Truth,
    rec: &Recording,
    clock: impl Fn(f64) -> f64,
) -> Result<()> {
    out::write_with(&dir.join("truth.csv"), force, |w| {
        kneel_sim::write_truth_csv(truth, w).map_err(Into::into)
    })?;
    let strikes: Vec<f64> = rec.heel_strikes_s.iter().map(|&t| clock(t)).collect();
    out::write_with(&dir.join("heel_strikes.csv"), force, |w| {
        kneel_sim::write_heel_strikes_csv(&strikes, w).map_err(Into::into)
    })?;
    out::write_with(&dir.join("calibration.json"), force, |w| {
        kneel_sim::write_calibration_json(&rec.calibration, &mut *w)?;
        w.write_all(b"\n")?;
        Ok(())
    })?;
    out::write_with(&dir.join("config.json"), force, |w| {
        serde_json::to_writer_pretty(&mut *w, &rec.config)?;
        w.write_all(b"\n")?;
        Ok(())
    })
}

/// Write IMUL logs of a recording: `thigh.imul`, `shank.imul`.
pub fn write_imul(
    dir: &Path,
    force: bool,
    rec: &Recording,
    opts: &ImulOptions,
) -> Result<[PathBuf; 2]> {
    let logs = kneel_sim::to_imul(rec, opts).context("logging the simulated units as IMUL")?;
    let paths = [dir.join("thigh.imul"), dir.join("shank.imul")];
    out::write_bytes(&paths[0], force, &logs.thigh.bytes)?;
    out::write_bytes(&paths[1], force, &logs.shank.bytes)?;
    Ok(paths)
}

pub fn run(ctx: &Ctx, a: &SimulateArgs) -> Result<Exit> {
    let cfg = sim_config(a)?;
    if a.no_sync && a.format != SimFormat::Imul {
        return Err(crate::exit::usage("--no-sync is for IMUL logs (--format imul): CSVs carry no sync pulses anyway"));
    }
    let names: &[&str] = match a.format {
        SimFormat::Csv => &["thigh.csv", "shank.csv"],
        SimFormat::Imul => &["thigh.imul", "shank.imul"],
    };
    let targets: Vec<PathBuf> = names
        .iter()
        .chain(&["truth.csv", "heel_strikes.csv", "calibration.json", "config.json"])
        .map(|n| a.out.join(n))
        .collect();
    out::check_all_new(&targets, ctx.force)?;
    if a.out.is_file() {
        bail!("{}: is a file, expected a folder", a.out.display());
    }
    let bar = ctx.ui.bar(1, "simulate");
    let rec = kneel_sim::simulate(&cfg).context("simulation")?;
    bar.finish_and_clear();
    out::write_set(&a.out, &targets, || match a.format {
        SimFormat::Csv => {
            out::write_with(&targets[0], ctx.force, |w| {
                rec.thigh.write_csv_to(w).map_err(Into::into)
            })?;
            out::write_with(&targets[1], ctx.force, |w| {
                rec.shank.write_csv_to(w).map_err(Into::into)
            })?;
            write_truth(&a.out, ctx.force, &rec.truth, &rec, |t| t)
        }
        SimFormat::Imul => {
            let opts = ImulOptions { sync: a.no_sync.then(Vec::new), ..ImulOptions::default() };
            write_imul(&a.out, ctx.force, &rec, &opts)?;
            write_truth(&a.out, ctx.force, &truth_on_clock(&rec, &opts), &rec, |t| opts.thigh_clock.local_s(t))
        }
    })?;
    let (s0, s1) = rec.standing_window_s;
    ctx.ui.info(format!(
        "simulated {:.0} s at {} Hz ({} samples per unit, standing {s0}..{s1} s) into {}",
        cfg.duration_s(),
        cfg.rate_hz,
        rec.thigh.len(),
        a.out.display()
    ));
    Ok(Exit::Success)
}
