//! Knee-angle plots (plotters): per time window, the estimate and the reference above and
//! the error beneath. PNG or SVG by the output's extension; written atomically.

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

/// Draw the plot into `path` (.png or .svg). `windows` empty: the whole recording.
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
    crate::out::check_new_file(path, force)?;
    let format = format_of(path)?;
    register_font()?;
    let (Some(&t0), Some(&t1)) = (series.t_s.first(), series.t_s.last()) else {
        bail!(
            "{}: nothing to plot: the knee series is empty",
            path.display()
        );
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
            "--window {w}: outside the knee series, which spans {t0}..{t1} s"
        )));
    }
    let windows: Vec<TimeRange> = asked.iter().map(clamp).collect();
    match format {
        ImageFormat::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                draw(&root, title, series, &windows, captions)?;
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
                draw(&root, title, series, &windows, captions)?;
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

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    s: &KneeSeries<'_>,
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
        let err: Option<Vec<f64>> = s
            .reference_deg
            .map(|r| s.knee_deg.iter().zip(r).map(|(k, r)| k - r).collect());
        let columns = area.dim_in_pixel().0 as usize;
        // Wide strokes are drawn as polygons with mitred joins, which spike at the sharp turns
        // of a dense signal's envelope: thin lines there.
        let width = if idx.len() > 2 * columns { 1 } else { 2 };
        let (ylo, yhi) = range_of(
            idx.iter().map(|&i| s.knee_deg[i]).chain(
                s.reference_deg
                    .into_iter()
                    .flat_map(|r| idx.iter().map(move |&i| r[i])),
            ),
        )
        .unwrap_or((-1.0, 1.0));
        // Headroom above for the legend.
        let pad = ((yhi - ylo) * 0.08).max(1.0);
        let pad_top = ((yhi - ylo) * 0.3).max(2.0);
        let (top, bottom) = if err.is_some() {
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
            .x_label_area_size(if err.is_some() { 8 } else { 36 })
            .y_label_area_size(64)
            .build_cartesian_2d(w.start_s..w.end_s, (ylo - pad)..(yhi + pad_top))
            .map_err(e)?;
        let mut mesh = chart.configure_mesh();
        mesh.y_desc("knee (deg)")
            .y_labels(6)
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(WHITE.mix(0.0));
        if err.is_some() {
            mesh.x_labels(0);
        } else {
            mesh.x_desc("time (s)");
        }
        mesh.draw().map_err(e)?;
        if let Some(r) = s.reference_deg {
            chart
                .draw_series(LineSeries::new(
                    decimate(s.t_s, r, &idx, columns),
                    BLACK.stroke_width(width),
                ))
                .map_err(e)?
                .label("reference")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], BLACK.stroke_width(2)));
        }
        let blue = RGBColor(30, 100, 220);
        chart
            .draw_series(LineSeries::new(
                decimate(s.t_s, s.knee_deg, &idx, columns),
                blue.stroke_width(width),
            ))
            .map_err(e)?
            .label(s.label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], blue.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(e)?;

        if let (Some(err), Some(bottom)) = (err, bottom) {
            let m = range_of(idx.iter().map(|&i| err[i].abs()))
                .map_or(1.0, |(_, hi)| hi)
                .max(1.0)
                * 1.1;
            let mut ec = ChartBuilder::on(&bottom)
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(w.start_s..w.end_s, -m..m)
                .map_err(e)?;
            ec.configure_mesh()
                .x_desc("time (s)")
                .y_desc("error (deg)")
                .y_labels(5)
                .y_label_formatter(&|v| format!("{v:.1}"))
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 18))
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(e)?;
            ec.draw_series(LineSeries::new(
                [(w.start_s, 0.0), (w.end_s, 0.0)],
                BLACK.mix(0.5),
            ))
            .map_err(e)?;
            let red = RGBColor(210, 40, 40);
            ec.draw_series(LineSeries::new(
                decimate(s.t_s, &err, &idx, columns),
                red.stroke_width(1),
            ))
            .map_err(e)?;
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
}
