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
mod decode;
mod demo;
mod evaluate;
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
