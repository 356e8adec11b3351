//! One module per subcommand; [`run`] dispatches.

use std::path::Path;

use anyhow::{Context, Result};

use crate::cli::{Cli, Command};
use crate::config::Config;
use crate::exit::Exit;
use crate::ui::Ui;

mod angle;
mod batch;
mod bench;
mod calibrate;
mod check;
mod decode;
mod demo;
mod evaluate;
mod gait;
mod incline;
mod plot;
mod simulate;

/// What every subcommand gets besides its own arguments.
#[derive(Debug, Clone)]
pub struct Ctx {
    /// Messages and progress.
    pub ui: Ui,
    /// Overwrite existing outputs.
    pub force: bool,
    /// Parameters (defaults, --config, --set).
    pub cfg: Config,
}

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<Exit> {
    let cfg = Config::load(cli.global.config.as_deref(), &cli.global.set)?;
    let ctx = Ctx {
        ui: Ui {
            quiet: cli.global.quiet,
        },
        force: cli.global.force,
        cfg,
    };
    match cli.command {
        Command::Demo(a) => demo::run(&ctx, &a),
        Command::Simulate(a) => simulate::run(&ctx, &a),
        Command::Decode(a) => decode::run(&ctx, &a),
        Command::Incline(a) => incline::run(&ctx, &a),
        Command::Calibrate(a) => calibrate::run(&ctx, &a),
        Command::Angle(a) => angle::run(&ctx, &a),
        Command::Check(a) => check::run(&ctx, &a),
        Command::Gait(a) => gait::run(&ctx, &a),
        Command::Eval(a) => evaluate::run(&ctx, &a),
        Command::Plot(a) => plot::run(&ctx, &a),
        Command::Config => {
            crate::out::print(&ctx.cfg.to_toml()?)?;
            Ok(Exit::Success)
        }
        Command::Batch(a) => batch::run(&ctx, &a),
        Command::Bench(a) => bench::run(&ctx, &a),
    }
}

/// Write a calibration file (or stdout).
pub fn write_calibration(path: &Path, force: bool, calib: &kneel_knee::Calibration) -> Result<()> {
    let mut text = calib
        .to_json_string()
        .context("serialising the calibration")?;
    text.push('\n');
    crate::out::write_with(path, force, |w| {
        w.write_all(text.as_bytes()).map_err(Into::into)
    })
}

/// Write a calibration's quality report: `CalibrationQuality`'s fields, the static window as
/// asked (`A:B` or `auto`), and `not_standing` (null, or why the static pose does not pass as
/// standing).
pub fn write_quality(
    path: &Path,
    force: bool,
    static_s: crate::cli::StaticWindow,
    q: &kneel_knee::CalibrationQuality,
    cfg: &crate::config::Config,
) -> Result<()> {
    let mut v = serde_json::to_value(q).context("serialising the calibration quality")?;
    if let Some(m) = v.as_object_mut() {
        m.insert("static_asked".into(), serde_json::Value::String(static_s.to_string()));
        m.insert("not_standing".into(), q.not_standing(&cfg.calibrate).map_or(serde_json::Value::Null, serde_json::Value::String));
    }
    let mut text = serde_json::to_string_pretty(&v).context("serialising the calibration quality")?;
    text.push('\n');
    crate::out::write_bytes(path, force, text.as_bytes())
}

/// Exit 3 (and say what was lost) when a decode lost data.
pub fn data_loss_exit(ui: &Ui, report: Option<&kneel_sdlog::DecodeReport>) -> Exit {
    match report {
        Some(r) if r.data_loss => {
            for line in crate::input::data_loss_lines(r) {
                ui.warn(format!("data loss: {line}"));
            }
            Exit::DataLoss
        }
        _ => Exit::Success,
    }
}
