//! `kneel plot`: a knee CSV (with the reference and the error) as PNG or SVG.

use anyhow::Result;

use super::Ctx;
use crate::cli::PlotArgs;
use crate::eval::{self, Table};
use crate::exit::Exit;
use crate::plot::{KneeSeries, parse_size, plot_knee};

pub fn run(ctx: &Ctx, a: &PlotArgs) -> Result<Exit> {
    let size = parse_size(&a.size)?;
    crate::out::check_new_file(&a.output, ctx.force)?;
    let est = Table::read(&a.input)?;
    let t = est.time()?;
    let knee = est.col("knee_deg")?;
    let reference = match &a.reference {
        Some(p) => {
            let r = Table::read(p)?;
            let t_ref = r.time()?;
            super::evaluate::warn_time_columns(&ctx.ui, &[(&a.input, t), (p, t_ref)]);
            Some(eval::interp(t_ref, r.col("knee_deg")?, t))
        }
        None => None,
    };
    let title = a
        .title
        .clone()
        .unwrap_or_else(|| format!("knee angle: {}", a.input.display()));
    let series = KneeSeries {
        t_s: t,
        knee_deg: knee,
        reference_deg: reference.as_deref(),
        label: "estimate",
    };
    plot_knee(&a.output, ctx.force, size, &title, &series, &a.window, &[]).map_err(|e| {
        let usage = e.downcast_ref::<crate::exit::UsageError>().is_some();
        let e = e.context(format!("{}", a.input.display()));
        if usage { crate::exit::usage(crate::exit::describe(&e)) } else { e }
    })?;
    ctx.ui.info(format!("wrote {}", a.output.display()));
    Ok(Exit::Success)
}
