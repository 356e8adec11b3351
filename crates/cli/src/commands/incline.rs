//! `kneel incline`: one IMU's inclination by the EKF.

use anyhow::{Result, bail};

use super::{Ctx, data_loss_exit};
use crate::cli::InclineArgs;
use crate::exit::Exit;
use crate::{out, pipeline};

pub fn run(ctx: &Ctx, a: &InclineArgs) -> Result<Exit> {
    out::check_new_file(&a.output, ctx.force)?;
    let loaded = crate::input::read_one(&a.input, &a.input_opts, &ctx.ui)?;
    let Some(stream) = loaded.streams.first() else {
        bail!("{}: no IMU stream found", a.input.display());
    };
    let bar = ctx.ui.bar(stream.len() as u64, "incline");
    let inc: Vec<kneel_ekf::Output> = pipeline::incline_on(stream, &ctx.cfg, a.smooth, pipeline::smoother_threads(1), &bar)?;
    bar.finish_and_clear();
    out::write_with(&a.output, ctx.force, |w| {
        pipeline::write_inclination_csv(w, &stream.t_s, &inc).map_err(Into::into)
    })?;
    Ok(data_loss_exit(&ctx.ui, loaded.report.as_ref()))
}
