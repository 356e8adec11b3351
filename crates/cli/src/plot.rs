//! Knee-angle and inclination plots (plotters): per time window, the estimate and the reference
//! above and the error beneath. PNG or SVG by the output's extension; written atomically.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::cli::TimeRange;

/// What to draw: one time axis, the estimate, and optionally the reference on the same times.
#[derive(Debug, Clone, Copy)]
pub struct KneeSeries<'a> {
    /// Sample times, s.
    pub t_s: &'a [f64],
    /// Estimated knee angle, degrees.
    pub knee_deg: &'a [f64],
    /// Reference knee angle at the same times, degrees (NaN where unknown).
    pub reference_deg: Option<&'a [f64]>,
    /// Legend name of the estimate.
    pub label: &'a str,
}

/// One curve of a figure's upper panel.
#[derive(Debug, Clone, Copy)]
pub struct Line<'a> {
    /// Legend name (shown once, whatever the number of pieces the curve is drawn in; empty:
    /// no legend entry).
    pub label: &'a str,
    /// Values on the figure's times (NaN where unknown: the curve breaks there).
    pub values: &'a [f64],
    /// Colour.
    pub color: RGBColor,
    /// An angle that wraps at ±180°: the curve breaks where it jumps by more than 180°
    /// between samples, instead of drawing the jump.
    pub wraps: bool,
}

/// The error panel beneath a figure's curves.
#[derive(Debug, Clone, Copy)]
pub struct ErrorPanel<'a> {
    /// Errors on the figure's times, degrees (NaN where unknown).
    pub values: &'a [f64],
    /// Axis label.
    pub label: &'a str,
    /// Whether the errors take both signs (an axis about zero) or none (from zero up).
    pub signed: bool,
}

/// What to draw: one time axis, curves above (drawn in order, so the last is on top), and
/// optionally their error beneath.
#[derive(Debug, Clone)]
pub struct Figure<'a> {
    /// Sample times, s.
    pub t_s: &'a [f64],
    /// The curves of the upper panel.
    pub lines: Vec<Line<'a>>,
    /// Label of the upper panel's value axis.
    pub y_label: &'a str,
    /// The error panel, if any.
    pub error: Option<ErrorPanel<'a>>,
    /// Curves break wherever this changes from one sample to the next (the Euler sequence of
    /// an inclination, whose angles jump there).
    pub breaks: Option<&'a [u16]>,
}

/// Black, for references.
pub const REFERENCE_COLOR: RGBColor = RGBColor(0, 0, 0);
/// Blue, for the (first) estimate.
pub const ESTIMATE_COLOR: RGBColor = RGBColor(30, 100, 220);
/// Orange, for a second estimated quantity.
pub const SECOND_COLOR: RGBColor = RGBColor(230, 130, 20);

/// A subset of DejaVu Sans (licence in `assets/LICENSE-DejaVu.txt`), so that text needs no
/// system font in either format.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans-subset.ttf");

/// Register the embedded font as plotters' "sans-serif", once.
fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        bail!("the embedded plot font could not be loaded")
    }
}

/// Image formats by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ImageFormat {
    Png,
    Svg,
}

fn format_of(path: &Path) -> Result<ImageFormat> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok(ImageFormat::Png),
        Some("svg") => Ok(ImageFormat::Svg),
        other => Err(crate::exit::usage(format!(
            "{}: expected a .png or .svg file name, found extension {:?}",
            path.display(),
            other.unwrap_or("")
        ))),
    }
}

/// Parse `WxH`.
pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| crate::exit::usage(format!("--size: expected WIDTHxHEIGHT, found `{s}`")))?;
    let p = |x: &str| {
        x.trim()
            .parse::<u32>()
            .ok()
            .filter(|v| (100..=20000).contains(v))
    };
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(crate::exit::usage(format!(
            "--size: expected two whole numbers of pixels between 100 and 20000, found `{s}`"
        ))),
    }
}

/// Draw a knee plot into `path` (.png or .svg): the estimate and the reference above, the
/// error (estimate − reference) beneath. `windows` empty: the whole recording.
///
/// `captions` name the panels (one per window, or none).
pub fn plot_knee(
    path: &Path,
    force: bool,
    size: (u32, u32),
    title: &str,
    series: &KneeSeries<'_>,
    windows: &[TimeRange],
    captions: &[String],
) -> Result<()> {
    let err: Option<Vec<f64>> = series
        .reference_deg
        .map(|r| series.knee_deg.iter().zip(r).map(|(k, r)| k - r).collect());
    let mut lines = Vec::new();
    if let Some(r) = series.reference_deg {
        lines.push(Line {
            label: "reference",
            values: r,
            color: REFERENCE_COLOR,
            wraps: false,
        });
    }
    lines.push(Line {
        label: series.label,
        values: series.knee_deg,
        color: ESTIMATE_COLOR,
        wraps: false,
    });
    let figure = Figure {
        t_s: series.t_s,
        lines,
        y_label: "knee (deg)",
        error: err.as_deref().map(|values| ErrorPanel {
            values,
            label: "error (deg)",
            signed: true,
        }),
        breaks: None,
    };
    plot_figure(path, force, size, title, &figure, windows, captions)
}

/// Draw `figure` into `path` (.png or .svg). `windows` empty: the whole recording.
///
/// `captions` name the panels (one per window, or none).
pub fn plot_figure(
    path: &Path,
    force: bool,
    size: (u32, u32),
    title: &str,
    series: &Figure<'_>,
    windows: &[TimeRange],
    captions: &[String],
) -> Result<()> {
    crate::out::check_new_file(path, force)?;
    format_of(path)?;
    let (Some(&t0), Some(&t1)) = (series.t_s.first(), series.t_s.last()) else {
        bail!("{}: nothing to plot: the series is empty", path.display());
    };
    let whole = [TimeRange {
        start_s: t0,
        end_s: t1,
    }];
    let asked = if windows.is_empty() { &whole[..] } else { windows };
    let clamp = |w: &TimeRange| TimeRange {
        start_s: w.start_s.max(t0),
        end_s: w.end_s.min(t1),
    };
    if let Some(w) = asked.iter().find(|w| {
        let c = clamp(w);
        c.end_s.partial_cmp(&c.start_s) != Some(std::cmp::Ordering::Greater)
    }) {
        return Err(crate::exit::usage(format!(
            "--window {w}: outside the series, which spans {t0}..{t1} s"
        )));
    }
    let windows: Vec<TimeRange> = asked.iter().map(clamp).collect();
    render(path, force, size, &FigureScene { title, figure: series, windows: &windows, captions })
}

/// Something drawn on a whole image, by any backend.
trait Scene {
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

struct FigureScene<'a> {
    title: &'a str,
    figure: &'a Figure<'a>,
    windows: &'a [TimeRange],
    captions: &'a [String],
}

impl Scene for FigureScene<'_> {
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.title, self.figure, self.windows, self.captions)
    }
}

/// Draw `scene` into `path` (.png or .svg), atomically.
fn render(path: &Path, force: bool, size: (u32, u32), scene: &impl Scene) -> Result<()> {
    crate::out::check_new_file(path, force)?;
    let format = format_of(path)?;
    register_font()?;
    match format {
        ImageFormat::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                scene.draw_on(&root)?;
                root.present().map_err(|e| anyhow!("{e:?}"))?;
            }
            crate::out::write_bytes(path, force, text.as_bytes())
        }
        ImageFormat::Png => {
            // The bitmap encoder picks the format by extension and writes on present(): draw
            // into a temporary .png beside the destination, then rename it into place.
            let dir = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let tmp = dir.join(format!(".{name}.{}.tmp.png", std::process::id()));
            let result = (|| -> Result<()> {
                let root = BitMapBackend::new(&tmp, size).into_drawing_area();
                scene.draw_on(&root)?;
                root.present()
                    .map_err(|e| anyhow!("{}: cannot write the image: {e:?}", path.display()))?;
                Ok(())
            })();
            if let Err(e) = result {
                let _ = std::fs::remove_file(&tmp);
                return Err(e.context(format!("{}: drawing failed", path.display())));
            }
            std::fs::rename(&tmp, path).with_context(|| {
                format!(
                    "{}: cannot move the finished image into place",
                    path.display()
                )
            })
        }
    }
}

/// Gait cycles to draw (`kneel gait --cycles`): every stride's knee over its cycle, and their
/// mean ± SD; optionally a reference set's mean ± SD.
#[derive(Debug, Clone, Copy)]
pub struct Cycles<'a> {
    /// The cycle's points, % of the stride.
    pub percent: &'a [f64],
    /// Each stride's knee at those points, degrees.
    pub strides: &'a [Vec<f64>],
    /// A reference set of strides on the same points (NaN-free rows), degrees.
    pub reference: Option<&'a [Vec<f64>]>,
}

/// Point-by-point mean and SD (n − 1) of a set of curves, over the finite values at each point
/// (as `kneel gait`'s summary has them).
fn mean_sd_curve(curves: &[Vec<f64>], points: usize) -> (Vec<f64>, Vec<f64>) {
    (0..points)
        .map(|k| {
            let m = kneel_knee::MeanSd::of(curves.iter().filter_map(|c| c.get(k).copied()).filter(|x| x.is_finite()));
            (m.mean, m.sd)
        })
        .unzip()
}

struct CyclesScene<'a> {
    title: &'a str,
    cycles: &'a Cycles<'a>,
}

impl Scene for CyclesScene<'_> {
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let e = |err: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plotting: {err:?}");
        let c = self.cycles;
        root.fill(&WHITE).map_err(e)?;
        let root = root.titled(self.title, ("sans-serif", 28)).map_err(e)?;
        let points = c.percent.len();
        let all = c.strides.iter().chain(c.reference.into_iter().flatten());
        let (lo, hi) = range_of(all.flat_map(|v| v.iter().copied())).unwrap_or((0.0, 1.0));
        let pad = ((hi - lo) * 0.05).max(1.0);
        let pad_top = ((hi - lo) * 0.25).max(2.0);
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..100.0, (lo - pad)..(hi + pad_top))
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("gait cycle (% of the stride, from initial contact)")
            .y_desc("knee flexion (deg)")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(e)?;
        let curve = |v: &[f64]| -> Vec<(f64, f64)> { c.percent.iter().copied().zip(v.iter().copied()).filter(|p| p.1.is_finite()).collect() };
        let band = |m: &[f64], sd: &[f64]| -> Vec<(f64, f64)> {
            let upper = (0..points).map(|k| (c.percent[k], m[k] + sd[k]));
            let lower = (0..points).rev().map(|k| (c.percent[k], m[k] - sd[k]));
            upper.chain(lower).filter(|p| p.1.is_finite()).collect()
        };
        let light = ESTIMATE_COLOR.mix(0.18);
        for (n, s) in c.strides.iter().enumerate() {
            let drawn = chart.draw_series(LineSeries::new(curve(s), light.stroke_width(1))).map_err(e)?;
            if n == 0 {
                let label = format!("strides ({})", c.strides.len());
                drawn.label(label).legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], light.stroke_width(2)));
            }
        }
        if let Some(r) = c.reference {
            let (m, sd) = mean_sd_curve(r, points);
            chart.draw_series(std::iter::once(Polygon::new(band(&m, &sd), REFERENCE_COLOR.mix(0.12)))).map_err(e)?;
            chart
                .draw_series(LineSeries::new(curve(&m), REFERENCE_COLOR.stroke_width(2)))
                .map_err(e)?
                .label(format!("reference mean ± SD ({})", r.len()))
                .legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], REFERENCE_COLOR.stroke_width(2)));
        }
        let (m, sd) = mean_sd_curve(c.strides, points);
        chart.draw_series(std::iter::once(Polygon::new(band(&m, &sd), ESTIMATE_COLOR.mix(0.2)))).map_err(e)?;
        chart
            .draw_series(LineSeries::new(curve(&m), ESTIMATE_COLOR.stroke_width(3)))
            .map_err(e)?
            .label("mean ± SD")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], ESTIMATE_COLOR.stroke_width(3)));
        legend(&mut chart).map_err(e)?;
        Ok(())
    }
}

/// Draw gait cycles into `path` (.png or .svg).
pub fn plot_cycles(path: &Path, force: bool, size: (u32, u32), title: &str, cycles: &Cycles<'_>) -> Result<()> {
    if cycles.strides.is_empty() || cycles.percent.len() < 2 {
        bail!("{}: nothing to plot: no strides", path.display());
    }
    render(path, force, size, &CyclesScene { title, cycles })
}

/// The legend of a chart's labelled series, upper left, as every plot draws it.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 16))
        .draw()
}

fn range_of(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo <= hi).then_some((lo, hi))
}

/// The points of `v` over `idx` to draw in `buckets` pixel columns: all of them when there
/// are few, else each column's minimum and maximum in time order, so that a dense signal is
/// drawn as its envelope instead of aliasing into a moiré.
fn decimate(t: &[f64], v: &[f64], idx: &[usize], buckets: usize) -> Vec<(f64, f64)> {
    let buckets = buckets.max(1);
    let finite: Vec<usize> = idx.iter().copied().filter(|&i| v[i].is_finite()).collect();
    if finite.len() <= 2 * buckets {
        return finite.iter().map(|&i| (t[i], v[i])).collect();
    }
    let (t0, t1) = (t[finite[0]], t[finite[finite.len() - 1]]);
    let width = (t1 - t0) / buckets as f64;
    // The last sample (at t1) belongs to the last column, not one past it.
    let bucket = |x: f64| (((x - t0) / width).floor() as usize).min(buckets - 1);
    let mut out = Vec::with_capacity(2 * buckets);
    let mut k = 0;
    while k < finite.len() {
        let b = bucket(t[finite[k]]);
        let (mut lo, mut hi) = (finite[k], finite[k]);
        let mut j = k;
        while j < finite.len() && bucket(t[finite[j]]) == b {
            let i = finite[j];
            if v[i] < v[lo] {
                lo = i;
            }
            if v[i] > v[hi] {
                hi = i;
            }
            j += 1;
        }
        let (a, c) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((t[a], v[a]));
        if c != a {
            out.push((t[c], v[c]));
        }
        k = j;
    }
    out
}

/// `idx` (increasing sample indices) cut into runs over which a curve is drawn unbroken: a run
/// ends where `breaks` changes.
fn runs(idx: &[usize], breaks: Option<&[u16]>) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..=idx.len() {
        let cut = k == idx.len() || breaks.is_some_and(|b| b[idx[k]] != b[idx[k - 1]]);
        if cut {
            if k > start {
                out.push(start..k);
            }
            start = k;
        }
    }
    out
}

/// The pieces of a curve to draw: within each run, the stretches of finite values (cut where
/// a wrapping angle jumps by more than 180°), each decimated to its share of the `columns` pixel
/// columns of a window `span_s` long.
fn pieces(
    t: &[f64],
    v: &[f64],
    wraps: bool,
    idx: &[usize],
    runs: &[std::ops::Range<usize>],
    columns: usize,
    span_s: f64,
) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut push = |stretch: &[usize]| {
        if stretch.is_empty() {
            return;
        }
        let share = (t[stretch[stretch.len() - 1]] - t[stretch[0]]) / span_s;
        let buckets = ((columns as f64) * share).ceil().max(1.0) as usize;
        out.push(decimate(t, v, stretch, buckets));
    };
    for r in runs {
        let run = &idx[r.clone()];
        for stretch in run.split(|&i| !v[i].is_finite()) {
            let mut start = 0;
            for k in 1..stretch.len() {
                if wraps && (v[stretch[k]] - v[stretch[k - 1]]).abs() > 180.0 {
                    push(&stretch[start..k]);
                    start = k;
                }
            }
            push(&stretch[start..]);
        }
    }
    out
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    s: &Figure<'_>,
    windows: &[TimeRange],
    captions: &[String],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plotting: {err:?}");
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 28)).map_err(e)?;
    let rows = root.split_evenly((windows.len(), 1));
    for (k, (area, w)) in rows.iter().zip(windows).enumerate() {
        let idx: Vec<usize> = (0..s.t_s.len()).filter(|&i| w.contains(s.t_s[i])).collect();
        let runs = runs(&idx, s.breaks);
        let span_s = (w.end_s - w.start_s).max(f64::MIN_POSITIVE);
        let columns = area.dim_in_pixel().0 as usize;
        // Wide strokes are drawn as polygons with mitred joins, which spike at the sharp turns
        // of a dense signal's envelope: thin lines there.
        let width = if idx.len() > 2 * columns { 1 } else { 2 };
        let (ylo, yhi) = range_of(
            s.lines
                .iter()
                .flat_map(|l| idx.iter().map(move |&i| l.values[i])),
        )
        .unwrap_or((-1.0, 1.0));
        // Headroom above for the legend.
        let pad = ((yhi - ylo) * 0.08).max(1.0);
        let pad_top = ((yhi - ylo) * 0.3).max(2.0);
        let (top, bottom) = if s.error.is_some() {
            let h = area.dim_in_pixel().1;
            let (a, b) = area.split_vertically((f64::from(h) * 0.64) as u32);
            (a, Some(b))
        } else {
            (area.clone(), None)
        };
        let mut builder = ChartBuilder::on(&top);
        builder.margin(8);
        if let Some(c) = captions.get(k) {
            builder.caption(c, ("sans-serif", 20));
        }
        let mut chart = builder
            .x_label_area_size(if s.error.is_some() { 8 } else { 36 })
            .y_label_area_size(64)
            .build_cartesian_2d(w.start_s..w.end_s, (ylo - pad)..(yhi + pad_top))
            .map_err(e)?;
        let mut mesh = chart.configure_mesh();
        mesh.y_desc(s.y_label)
            .y_labels(6)
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(WHITE.mix(0.0));
        if s.error.is_some() {
            mesh.x_labels(0);
        } else {
            mesh.x_desc("time (s)");
        }
        mesh.draw().map_err(e)?;
        for line in &s.lines {
            let color = line.color;
            for (n, piece) in pieces(s.t_s, line.values, line.wraps, &idx, &runs, columns, span_s)
                .into_iter()
                .enumerate()
            {
                let drawn = chart
                    .draw_series(LineSeries::new(piece, color.stroke_width(width)))
                    .map_err(e)?;
                if n == 0 && !line.label.is_empty() {
                    drawn.label(line.label).legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 24, y)], color.stroke_width(2))
                    });
                }
            }
        }
        legend(&mut chart).map_err(e)?;

        if let (Some(err), Some(bottom)) = (&s.error, bottom) {
            let m = range_of(idx.iter().map(|&i| err.values[i].abs()))
                .map_or(1.0, |(_, hi)| hi)
                .max(1.0)
                * 1.1;
            let lo = if err.signed { -m } else { 0.0 };
            let mut ec = ChartBuilder::on(&bottom)
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(w.start_s..w.end_s, lo..m)
                .map_err(e)?;
            ec.configure_mesh()
                .x_desc("time (s)")
                .y_desc(err.label)
                .y_labels(5)
                .y_label_formatter(&|v| format!("{v:.1}"))
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 18))
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(e)?;
            if err.signed {
                ec.draw_series(LineSeries::new(
                    [(w.start_s, 0.0), (w.end_s, 0.0)],
                    BLACK.mix(0.5),
                ))
                .map_err(e)?;
            }
            let red = RGBColor(210, 40, 40);
            // The error is one quantity across sequence switches: broken only at gaps.
            for piece in pieces(s.t_s, err.values, false, &idx, &self::runs(&idx, None), columns, span_s) {
                ec.draw_series(LineSeries::new(piece, red.stroke_width(1)))
                    .map_err(e)?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_the_envelope_and_small_series_whole() {
        let t: Vec<f64> = (0..1000).map(|i| f64::from(i) * 0.01).collect();
        let v: Vec<f64> = t.iter().map(|x| (x * 40.0).sin()).collect();
        let idx: Vec<usize> = (0..1000).collect();
        assert_eq!(decimate(&t, &v, &idx, 600).len(), 1000);
        let d = decimate(&t, &v, &idx, 50);
        assert!(d.len() <= 100 && d.len() >= 50, "{}", d.len());
        assert!(d.windows(2).all(|w| w[1].0 >= w[0].0), "time order");
        let hi = d.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let lo = d.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert!(hi > 0.999 && lo < -0.999, "{lo} {hi}");
    }

    #[test]
    fn curves_break_at_sequence_switches_gaps_and_wraps_only() {
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let idx: Vec<usize> = (0..10).collect();
        // No breaks: one run; a sequence switch after sample 3 and after 6: three runs.
        assert_eq!(runs(&idx, None), vec![0..10]);
        let seq = [321u16, 321, 321, 321, 312, 312, 312, 321, 321, 321];
        let r = runs(&idx, Some(&seq));
        assert_eq!(r, vec![0..4, 4..7, 7..10]);
        // Within runs: NaN cuts, and (for a wrapping angle) jumps past 180°.
        let v = [170.0, 175.0, 179.0, -179.0, 10.0, f64::NAN, 12.0, 1.0, 2.0, 3.0];
        let lens = |p: Vec<Vec<(f64, f64)>>| p.iter().map(Vec::len).collect::<Vec<_>>();
        assert_eq!(lens(pieces(&t, &v, true, &idx, &r, 100, 9.0)), vec![3, 1, 1, 1, 3]);
        assert_eq!(lens(pieces(&t, &v, false, &idx, &r, 100, 9.0)), vec![4, 1, 1, 3]);
        let whole = runs(&idx, None);
        assert_eq!(lens(pieces(&t, &v, false, &idx, &whole, 100, 9.0)), vec![5, 4]);
        // A window's subset keeps the samples' own times.
        let sub = [6usize, 7, 8];
        let p = pieces(&t, &v, true, &sub, &runs(&sub, Some(&seq)), 100, 2.0);
        assert_eq!(p, vec![vec![(6.0, 12.0)], vec![(7.0, 1.0), (8.0, 2.0)]]);
    }
}
