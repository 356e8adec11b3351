//! Scoring against a reference (DESIGN §6): the reference is interpolated onto the estimate's
//! times; knee error `knee_est − (knee_ref − knee_ref at calibration)`, inclination error the
//! angle between the `up` vectors; RMS overall and per value of a grouping column.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use crate::cli::TimeRange;

/// A numeric CSV read whole: named columns of f64 (empty cells are NaN).
#[derive(Debug, Clone)]
pub struct Table {
    /// The file, for messages.
    pub path: PathBuf,
    /// Header names.
    pub headers: Vec<String>,
    /// Columns, each as long as the table.
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// Read a CSV whose every cell is a number (or empty). Errors name the file, line and
    /// column.
    pub fn read(path: &Path) -> Result<Table> {
        let file = std::fs::File::open(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        // Cells are trimmed where they are read: the csv crate's own trimming copies each
        // record into a new allocation.
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::Headers)
            .from_reader(std::io::BufReader::new(file));
        let headers: Vec<String> = rdr
            .headers()
            .with_context(|| format!("{}: line 1: cannot read the header", path.display()))?
            .iter()
            .map(str::to_string)
            .collect();
        let mut columns = vec![Vec::new(); headers.len()];
        let mut record = csv::StringRecord::new();
        loop {
            let more = rdr.read_record(&mut record).map_err(|e| {
                let line = e.position().map(|p| p.line()).unwrap_or(0);
                anyhow::anyhow!(
                    "{}: line {line}: {}",
                    path.display(),
                    kneel_sdlog::stream::describe_csv_error(&e)
                )
            })?;
            if !more {
                break;
            }
            let line = record.position().map(|p| p.line()).unwrap_or(0);
            for (k, col) in columns.iter_mut().enumerate() {
                let text = record.get(k).map(str::trim).unwrap_or("");
                let v = if text.is_empty() {
                    f64::NAN
                } else {
                    text.parse::<f64>().map_err(|_| {
                        anyhow::anyhow!(
                            "{}: line {line}: column `{}`: expected a number, found `{text}`",
                            path.display(),
                            headers[k]
                        )
                    })?
                };
                col.push(v);
            }
        }
        Ok(Table {
            path: path.to_path_buf(),
            headers,
            columns,
        })
    }

    /// Whether a column exists.
    pub fn has(&self, name: &str) -> bool {
        self.headers.iter().any(|h| h == name)
    }

    /// A column by name.
    pub fn col(&self, name: &str) -> Result<&[f64]> {
        match self.headers.iter().position(|h| h == name) {
            Some(k) => Ok(&self.columns[k]),
            None => bail!(
                "{}: line 1: missing column `{name}`: found `{}`",
                self.path.display(),
                self.headers.join(",")
            ),
        }
    }

    /// The `t` column, checked finite and strictly increasing.
    pub fn time(&self) -> Result<&[f64]> {
        let t = self.col("t")?;
        for i in 0..t.len() {
            let ok = t[i].is_finite() && (i == 0 || t[i] > t[i - 1]);
            if !ok {
                bail!(
                    "{}: line {}: column `t`: expected a finite time after {} s, found {} s",
                    self.path.display(),
                    i + 2,
                    if i == 0 { f64::NEG_INFINITY } else { t[i - 1] },
                    t[i]
                );
            }
        }
        Ok(t)
    }

    /// Three columns `<prefix>_x,_y,_z` as vectors.
    pub fn vec3(&self, prefix: &str) -> Result<Vec<[f64; 3]>> {
        let (x, y, z) = (
            self.col(&format!("{prefix}_x"))?,
            self.col(&format!("{prefix}_y"))?,
            self.col(&format!("{prefix}_z"))?,
        );
        Ok((0..x.len()).map(|i| [x[i], y[i], z[i]]).collect())
    }
}

/// Where an estimate time falls in the reference: `(i, w)` with the value
/// `ref[i]·(1 − w) + ref[i+1]·w`; None outside the reference's time span.
fn locate(t_ref: &[f64], t: f64) -> Option<(usize, f64)> {
    let n = t_ref.len();
    if n == 0 || !(t >= t_ref[0] && t <= t_ref[n - 1]) {
        return None;
    }
    if n == 1 {
        return Some((0, 0.0));
    }
    let j = t_ref.partition_point(|&x| x <= t).clamp(1, n - 1);
    let i = j - 1;
    let w = (t - t_ref[i]) / (t_ref[j] - t_ref[i]);
    Some((i, w.clamp(0.0, 1.0)))
}

/// The reference scalar at each estimate time (linear interpolation, NaN outside).
pub fn interp(t_ref: &[f64], v_ref: &[f64], t_est: &[f64]) -> Vec<f64> {
    t_est
        .iter()
        .map(|&t| match locate(t_ref, t) {
            // w = 0 also covers a one-sample reference (no i + 1).
            Some((i, w)) => {
                if w == 0.0 {
                    v_ref[i]
                } else {
                    v_ref[i] * (1.0 - w) + v_ref[i + 1] * w
                }
            }
            None => f64::NAN,
        })
        .collect()
}

/// The reference value at the nearest reference sample (for grouping columns such as speed).
pub fn nearest(t_ref: &[f64], v_ref: &[f64], t_est: &[f64]) -> Vec<f64> {
    t_est
        .iter()
        .map(|&t| match locate(t_ref, t) {
            Some((i, w)) => v_ref[if w > 0.5 { i + 1 } else { i }],
            None => f64::NAN,
        })
        .collect()
}

/// Knee errors, degrees: `est − (ref − ref0)`.
pub fn knee_errors(est_deg: &[f64], ref_deg: &[f64], ref0_deg: f64) -> Vec<f64> {
    est_deg
        .iter()
        .zip(ref_deg)
        .map(|(e, r)| e - (r - ref0_deg))
        .collect()
}

/// Inclination errors, degrees: the angle between the estimated and the reference `up`
/// (the reference interpolated component-wise; the angle does not need it normalised).
pub fn up_errors(est: &[[f64; 3]], reference: &[[f64; 3]]) -> Vec<f64> {
    est.iter()
        .zip(reference)
        .map(|(a, b)| angle_deg(a, b))
        .collect()
}

/// Angle between two vectors, degrees (atan2 form, accurate near 0).
pub fn angle_deg(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let c = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let cn = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    let d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    cn.atan2(d).to_degrees()
}

/// Reference up vectors interpolated onto estimate times.
pub fn interp3(t_ref: &[f64], v_ref: &[[f64; 3]], t_est: &[f64]) -> Vec<[f64; 3]> {
    let comp = |k: usize| {
        interp(
            t_ref,
            &v_ref.iter().map(|v| v[k]).collect::<Vec<_>>(),
            t_est,
        )
    };
    let (x, y, z) = (comp(0), comp(1), comp(2));
    (0..t_est.len()).map(|i| [x[i], y[i], z[i]]).collect()
}

/// One row of a score table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// `all`, or the group's value as text.
    pub group: String,
    /// The group's value (None for `all`).
    pub value: Option<f64>,
    /// Samples scored.
    pub samples: usize,
    /// RMS error, degrees.
    pub rms_deg: f64,
    /// Mean error, degrees.
    pub mean_deg: f64,
    /// Largest |error|, degrees.
    pub max_abs_deg: f64,
}

/// A score table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// What was scored: `knee_deg` or `inclination_deg`.
    pub quantity: String,
    /// The grouping column, if any.
    pub by: Option<String>,
    /// Estimate samples not scored (outside the reference or the window, or NaN).
    pub skipped: usize,
    /// `all` first, then one row per group value in increasing order.
    pub rows: Vec<Row>,
}

fn row(group: String, value: Option<f64>, e: &[f64]) -> Row {
    let n = e.len();
    let (mut s2, mut s1, mut mx) = (0.0, 0.0, 0.0f64);
    for &x in e {
        s2 += x * x;
        s1 += x;
        mx = mx.max(x.abs());
    }
    let d = n.max(1) as f64;
    Row {
        group,
        value,
        samples: n,
        rms_deg: if n == 0 { f64::NAN } else { (s2 / d).sqrt() },
        mean_deg: if n == 0 { f64::NAN } else { s1 / d },
        max_abs_deg: mx,
    }
}

/// Summarise errors overall and by group (finite groups only); samples outside `window`
/// (by `t_s`) or with a NaN error are skipped.
pub fn summarize(
    quantity: &str,
    t_s: &[f64],
    errors: &[f64],
    groups: Option<(&str, &[f64])>,
    window: Option<TimeRange>,
) -> Score {
    let keep: Vec<usize> = (0..errors.len())
        .filter(|&i| errors[i].is_finite() && window.is_none_or(|w| w.contains(t_s[i])))
        .collect();
    let all: Vec<f64> = keep.iter().map(|&i| errors[i]).collect();
    let mut rows = vec![row("all".into(), None, &all)];
    if let Some((_, g)) = groups {
        let mut values: Vec<f64> = keep
            .iter()
            .map(|&i| g[i])
            .filter(|v| v.is_finite())
            .collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        for v in values {
            let e: Vec<f64> = keep
                .iter()
                .filter(|&&i| g[i] == v)
                .map(|&i| errors[i])
                .collect();
            rows.push(row(format!("{v}"), Some(v), &e));
        }
    }
    Score {
        quantity: quantity.into(),
        by: groups.map(|(n, _)| n.to_string()),
        skipped: errors.len() - keep.len(),
        rows,
    }
}

impl Score {
    /// The table as aligned text.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let head = self.by.as_deref().unwrap_or("group");
        s.push_str(&format!(
            "{:>12}  {:>8}  {:>8}  {:>8}  {:>9}\n",
            head, "samples", "rms_deg", "mean_deg", "max_abs_deg"
        ));
        for r in &self.rows {
            s.push_str(&format!(
                "{:>12}  {:>8}  {:>8.3}  {:>8.3}  {:>9.3}\n",
                r.group, r.samples, r.rms_deg, r.mean_deg, r.max_abs_deg
            ));
        }
        s
    }

    /// The table as CSV.
    pub fn write_csv(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(
            w,
            "{},samples,rms_deg,mean_deg,max_abs_deg",
            self.by.as_deref().unwrap_or("group")
        )?;
        for r in &self.rows {
            writeln!(
                w,
                "{},{},{:.6},{:.6},{:.6}",
                r.group, r.samples, r.rms_deg, r.mean_deg, r.max_abs_deg
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_and_nearest() {
        let t = [0.0, 1.0, 2.0];
        let v = [0.0, 10.0, 30.0];
        let r = interp(&t, &v, &[-0.1, 0.0, 0.5, 1.5, 2.0, 2.1]);
        assert!(r[0].is_nan() && r[5].is_nan());
        assert_eq!(&r[1..5], &[0.0, 5.0, 20.0, 30.0]);
        assert_eq!(nearest(&t, &v, &[0.4, 0.6, 1.9]), vec![0.0, 10.0, 30.0]);
    }

    #[test]
    fn summary_groups_and_skips() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let e = [1.0, -1.0, 3.0, f64::NAN, 4.0];
        let g = [1.0, 1.0, 2.0, 2.0, 2.0];
        let s = summarize("knee_deg", &t, &e, Some(("speed_mph", &g)), None);
        assert_eq!(s.skipped, 1);
        assert_eq!(s.rows.len(), 3);
        assert_eq!(s.rows[1].group, "1");
        assert!((s.rows[1].rms_deg - 1.0).abs() < 1e-12 && s.rows[1].mean_deg.abs() < 1e-12);
        assert!((s.rows[2].rms_deg - 12.5f64.sqrt()).abs() < 1e-12 && s.rows[2].max_abs_deg == 4.0);
        let w = summarize(
            "knee_deg",
            &t,
            &e,
            None,
            Some(TimeRange {
                start_s: 0.5,
                end_s: 2.5,
            }),
        );
        assert_eq!(w.rows[0].samples, 2);
        assert!((w.rows[0].rms_deg - 5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn angles_between_vectors() {
        assert!(angle_deg(&[0.0, 0.0, 1.0], &[0.0, 0.0, 2.0]).abs() < 1e-12);
        assert!((angle_deg(&[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0]) - 90.0).abs() < 1e-12);
        assert!((knee_errors(&[10.0], &[12.0], 1.0)[0] + 1.0).abs() < 1e-12);
    }

    #[test]
    fn table_errors_name_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.csv");
        std::fs::write(&p, "t,knee_deg\n0,1\n0.01,x\n").unwrap();
        let e = Table::read(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 3") && e.contains("knee_deg") && e.contains("`x`"),
            "{e}"
        );
        std::fs::write(&p, "t,knee_deg\n0,1\n0,2\n").unwrap();
        let t = Table::read(&p).unwrap();
        let e = t.time().unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
        let e = t.col("speed_mph").unwrap_err().to_string();
        assert!(e.contains("missing column `speed_mph`"), "{e}");
        std::fs::write(&p, "t,knee_deg\n0,1\n0.01\n").unwrap();
        let e = Table::read(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("1 cell where the header has 2"), "{e}");
    }

    #[test]
    fn table_cells_and_header_names_may_have_surrounding_whitespace() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.csv");
        std::fs::write(&p, " t , knee_deg \n 0 ,  1.5\n0.01\t, -2 \n0.02,  \n").unwrap();
        let t = Table::read(&p).unwrap();
        assert_eq!(t.time().unwrap(), &[0.0, 0.01, 0.02]);
        let k = t.col("knee_deg").unwrap();
        assert_eq!(&k[..2], &[1.5, -2.0]);
        assert!(k[2].is_nan(), "a blank cell is a gap, not a zero");
    }
}
