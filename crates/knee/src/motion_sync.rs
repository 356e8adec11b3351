//! Time alignment of a thigh and a shank unit that saw no common sync pulse (two Axivity
//! loggers, two CSV exports), by the knee's own motion.
//!
//! On a hinge the two segments' rotation rates off the axis are one physical rate, so
//! `|ω1 × j1| = |ω2 × j2|` at every instant (the constraint of [`crate::fit_hinge_axes`]). With
//! the shank's samples shifted against the thigh's by the wrong lag the two sides no longer
//! agree, and the mean square of their difference grows with the square of the lag's error.
//! The gyros' biases (rates off the axis that the other unit does not see) are taken off first,
//! from the stretches where both units are still. The lag is then the one that minimises the
//! mean square: first over a long span of the recording at a coarse step and over the whole
//! search range (the non-periodic parts of the movement — starts, stops, turns, changes of
//! speed — tell the right lag from one a stride away), then in equal windows over the whole
//! recording at the full rate, each to a fraction of a sample (a parabola through the mean
//! squares of the best lag and its two neighbours, each with the axes fitted again at that
//! lag). A straight line through the windows' lags, its slope drawn towards zero by a prior,
//! gives the offset and the drift of the shank's clock against the thigh's. `docs/knee.md`
//! has the accuracy on simulated recordings.

use crate::error::{Error, Result};
use crate::hinge::Vec3;
use crate::imu_calib::{ImuCalibParams, fit_from, fit_hinge_axes, median_dt};

/// How [`motion_clock`] searches.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionSyncParams {
    /// The largest lag looked for, either way, s (how far the units' start times may be off).
    pub max_lag_s: f64,
    /// The span of the recording searched first over the whole range, s (from its start; the
    /// whole recording when shorter).
    pub coarse_span_s: f64,
    /// The coarse search's step, s (its gyro samples are block means over one step).
    pub coarse_step_s: f64,
    /// The shortest window in which the lag is measured to a fraction of a sample, s: the
    /// recording is cut into equal windows at least this long, at most
    /// [`Self::max_windows`] of them.
    pub window_s: f64,
    /// At most this many windows.
    pub max_windows: usize,
    /// The largest clock drift between the units, ppm: how far from the coarse lag a window's
    /// search goes.
    pub max_drift_ppm: f64,
    /// The coarse search's best lag must beat every lag more than [`Self::exclusion_s`] from it
    /// by this factor in mean square, else the movement is ambiguous (steady periodic gait).
    pub min_sharpness: f64,
    /// What "away from the best lag" means for the sharpness (and how far apart the coarse
    /// search's candidates lie), s.
    pub exclusion_s: f64,
    /// How many of the coarse search's deepest minima are judged at the full rate.
    pub candidates: usize,
    /// Windows whose lag lies further than this from the line through the others are dropped,
    /// ms.
    pub max_scatter_ms: f64,
    /// The share of a window's samples whose squared residuals make its mean square: the
    /// largest are left out (the heel strikes' vibrations, which are not rigid-body motion and
    /// differ between the segments). The coarse search keeps every sample: the few it would
    /// leave out are the starts and stops that tell the right lag from one a stride away.
    pub window_keep: f64,
    /// Blocks of this length, s, in which both gyros stay below [`Self::still_rad_s`] are
    /// still: the gyros' means over them are their biases, taken off before the lag is sought
    /// (a bias is a rate off the knee's axis that the other unit does not see).
    pub still_block_s: f64,
    /// The largest rate of a still block, rad/s.
    pub still_rad_s: f64,
    /// How far one window's lag may be off, ms (on simulated gait 2–10 ms, depending on the
    /// speed): with [`Self::drift_prior_ppm`] it sets how much the windows are trusted for the
    /// drift.
    pub window_error_ms: f64,
    /// The drift expected between two loggers' clocks, ppm (1σ): the line's slope is drawn
    /// towards zero by as much as the windows leave it uncertain (ridge regression), so that a
    /// few minutes of windows a few milliseconds off do not make a drift of hundreds of ppm.
    /// Over an hour the windows decide.
    pub drift_prior_ppm: f64,
}

impl Default for MotionSyncParams {
    fn default() -> Self {
        MotionSyncParams {
            max_lag_s: 5.0,
            coarse_span_s: 7200.0,
            coarse_step_s: 0.02,
            window_s: 40.0,
            max_windows: 12,
            max_drift_ppm: 500.0,
            min_sharpness: 1.5,
            exclusion_s: 0.15,
            candidates: 5,
            max_scatter_ms: 8.0,
            window_keep: 0.95,
            still_block_s: 2.0,
            still_rad_s: 0.1,
            window_error_ms: 6.0,
            drift_prior_ppm: 50.0,
        }
    }
}

/// The lag measured in one window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagWindow {
    /// The window on the common time axis, s.
    pub window_s: [f64; 2],
    /// The shank's lag behind the thigh there, s.
    pub lag_s: f64,
    /// The hinge residual RMS at that lag, rad/s.
    pub residual_rms_rad_s: f64,
    /// How sharply the mean square grows away from that lag: its curvature, per sample²,
    /// over its least value. The line through the windows weights each by it (a window of slow
    /// walking, whose rates barely leave the knee's plane, tells the lag less well than one of
    /// running or turning).
    pub sharpness: f64,
}

/// The shank's clock against the thigh's, found from the motion: the shank's sample at time
/// `t + lag(t)` of the common axis was taken at the same instant as the thigh's at `t`, with
/// `lag(t) = lag_s + drift_ppm · 10⁻⁶ · t`.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionClock {
    /// The lag at time 0 of the common axis, s.
    pub lag_s: f64,
    /// How fast the lag grows, ppm (10⁻⁶ s per s); 0 when only one window could be measured.
    pub drift_ppm: f64,
    /// RMS of the windows' lags about the line, ms (NaN with one window).
    pub residual_rms_ms: f64,
    /// The coarse search's sharpness: the least mean square more than
    /// [`MotionSyncParams::exclusion_s`] from the best lag over the best one's.
    pub sharpness: f64,
    /// The windows the line goes through.
    pub windows: Vec<LagWindow>,
    /// Windows left out: too little movement, a failed axis fit, the best lag at the edge of
    /// their search, or off the line.
    pub windows_dropped: usize,
    /// The thigh's and the shank's gyro bias, rad/s, from the still stretches, taken off before
    /// the lag was sought (None without a still stretch).
    pub gyro_bias_rad_s: Option<[[f64; 3]; 2]>,
}

impl MotionClock {
    /// The lag at time `t_s` of the common axis, s.
    pub fn lag_at(&self, t_s: f64) -> f64 {
        self.lag_s + self.drift_ppm * 1e-6 * t_s
    }
}

fn no_sync(message: String) -> Error {
    Error::NoMotionSync { message }
}

/// The thigh's and the shank's gyro on one uniform time axis (the decoder's common grid, the
/// shank aligned by whatever was known, e.g. the units' start times), and how the shank's
/// samples lag the thigh's, found from the knee's motion (module docs). Samples with a
/// non-finite gyro value (gaps) are left out. Errors when the movement does not determine the
/// lag: too short or too still, no hinge fit, or a movement so regular that a lag a stride away
/// fits nearly as well.
pub fn motion_clock(
    t_s: &[f64],
    gyro_thigh_rad_s: &[[f64; 3]],
    gyro_shank_rad_s: &[[f64; 3]],
    calib: &ImuCalibParams,
    params: &MotionSyncParams,
) -> Result<MotionClock> {
    let p = params;
    crate::error::check_ranges(&[
        ("max_lag_s", p.max_lag_s, p.max_lag_s.is_finite() && p.max_lag_s > 0.0, "a finite time > 0 s"),
        ("coarse_span_s", p.coarse_span_s, p.coarse_span_s > 0.0, "> 0 s"),
        ("coarse_step_s", p.coarse_step_s, p.coarse_step_s.is_finite() && p.coarse_step_s > 0.0, "a finite time > 0 s"),
        ("window_s", p.window_s, p.window_s.is_finite() && p.window_s > 0.0, "a finite time > 0 s"),
        ("max_windows", p.max_windows as f64, p.max_windows >= 1, "at least 1"),
        ("candidates", p.candidates as f64, p.candidates >= 1, "at least 1"),
        ("max_drift_ppm", p.max_drift_ppm, p.max_drift_ppm.is_finite() && p.max_drift_ppm >= 0.0, "a finite rate ≥ 0 ppm"),
        ("min_sharpness", p.min_sharpness, p.min_sharpness.is_finite() && p.min_sharpness >= 1.0, "≥ 1"),
        ("exclusion_s", p.exclusion_s, p.exclusion_s.is_finite() && p.exclusion_s > 0.0, "a finite time > 0 s"),
        ("window_keep", p.window_keep, p.window_keep > 0.0 && p.window_keep <= 1.0, "in (0, 1]"),
        ("max_scatter_ms", p.max_scatter_ms, p.max_scatter_ms.is_finite() && p.max_scatter_ms > 0.0, "a finite time > 0 ms"),
        ("still_block_s", p.still_block_s, p.still_block_s.is_finite() && p.still_block_s > 0.0, "a finite time > 0 s"),
        ("still_rad_s", p.still_rad_s, p.still_rad_s.is_finite() && p.still_rad_s > 0.0, "a finite rate > 0 rad/s"),
        ("window_error_ms", p.window_error_ms, p.window_error_ms.is_finite() && p.window_error_ms > 0.0, "a finite time > 0 ms"),
        ("drift_prior_ppm", p.drift_prior_ppm, p.drift_prior_ppm > 0.0, "> 0 ppm (infinite: no prior)"),
    ])?;
    let n = t_s.len();
    crate::paper::check_len("thigh gyro", n, gyro_thigh_rad_s.len())?;
    crate::paper::check_len("shank gyro", n, gyro_shank_rad_s.len())?;
    let dt = median_dt(t_s);
    if !(dt.is_finite() && dt > 0.0) {
        return Err(no_sync(format!("{n} samples: too few for a time axis")));
    }
    let mut w1: Vec<Vec3> = gyro_thigh_rad_s.iter().map(|&g| Vec3::from(g)).collect();
    let mut w2: Vec<Vec3> = gyro_shank_rad_s.iter().map(|&g| Vec3::from(g)).collect();
    let biases = still_biases(&w1, &w2, dt, p);
    if let Some((b1, b2)) = biases {
        w1.iter_mut().for_each(|v| *v -= b1);
        w2.iter_mut().for_each(|v| *v -= b2);
    }
    let t0 = t_s[0];

    // Coarse: block means over one step, the whole lag range, over the first span.
    let m = ((p.coarse_step_s / dt).round() as usize).max(1);
    let span = ((p.coarse_span_s / dt).ceil() as usize).min(n);
    let (c1, c2) = (block_means(&w1[..span], m), block_means(&w2[..span], m));
    let step_s = m as f64 * dt;
    let kmax = (p.max_lag_s / step_s).ceil() as i64;
    if c1.len() as i64 <= 4 * kmax {
        return Err(no_sync(format!(
            "{:.1} s of data, too short to search lags of ±{} s (give a smaller largest lag, or a longer recording)",
            span as f64 * dt,
            p.max_lag_s
        )));
    }
    let (a1, a2) = (principal_axis(&c1), principal_axis(&c2));
    let first = lag_curve(&c1, &c2, &a1, &a2, -kmax..=kmax);
    // The deepest local minima with the segments' own main axes (which only approximate
    // the hinge), each then judged at the full rate with the hinge axes fitted at it, to a
    // fraction of a sample: the coarse step alone cannot tell two near-equal minima apart.
    let mut found: Vec<(f64, f64, Vec<f64>)> = Vec::new(); // (lag in samples, mean square, curve)
    let apart = (p.exclusion_s / step_s).ceil() as usize;
    for k in deepest_minima(&first, p.candidates, apart) {
        let lag = k as i64 - kmax;
        let Ok((j1, j2)) = fit_at(&c1, &c2, lag, calib) else { continue };
        let curve = lag_curve(&c1, &c2, &j1, &j2, -kmax..=kmax);
        let (kb, _) = argmin(&curve);
        let around = (kb as i64 - kmax) * m as i64;
        if let Some((l, ms, _)) = fine_lag(&w1, &w2, 0..span, around, m as i64 + 1, 1.0, calib) {
            found.push((l, ms, curve));
        }
    }
    found.sort_by(|a, b| a.1.total_cmp(&b.1));
    let Some((best_lag, best_ms, curve)) = found.first().cloned() else {
        return Err(no_sync(format!(
            "no lag fits the hinge over the first {:.0} s: the knee must bend (walking, knee bends) while both units record",
            span as f64 * dt
        )));
    };
    // The best rival: another candidate more than the exclusion away, else the least of the
    // coarse curve there.
    let excl_samples = p.exclusion_s / dt;
    let (far_ms, far_at) = match found.iter().skip(1).find(|f| (f.0 - best_lag).abs() > excl_samples) {
        Some(f) => (f.1, (f.0 - best_lag) * dt),
        None => {
            // The coarse curve's least value away from the best lag, judged at the full rate
            // as the best one was.
            let coarse_best = (best_lag / m as f64).round() as i64;
            let excl = (p.exclusion_s / step_s).ceil() as i64;
            let lo = far_lag(&curve, kmax, coarse_best, excl) + coarse_best;
            let v = fine_lag(&w1, &w2, 0..span, lo * m as i64, m as i64 + 1, 1.0, calib).map_or(f64::NAN, |f| f.1);
            (v, (lo - coarse_best) as f64 * step_s)
        }
    };
    let sharpness = far_ms / best_ms.max(f64::MIN_POSITIVE);
    if sharpness.is_nan() || sharpness < p.min_sharpness {
        return Err(no_sync(format!(
            "the movement does not tell the lag apart: a lag {far_at:.2} s away fits nearly as well (mean square ratio {sharpness:.2}, need ≥ {}); the recording needs a start, a stop or a turn (steady strides repeat), and the lag must lie within the search (±{} s)",
            p.min_sharpness,
            p.max_lag_s
        )));
    }
    if (best_lag * dt).abs() >= p.max_lag_s - step_s {
        return Err(no_sync(format!(
            "the best lag is at the edge of the search (±{} s): the units' clocks may be further apart",
            p.max_lag_s
        )));
    }
    // Where the coarse lag holds: the span's middle.
    let coarse_t = t_s[span / 2];

    // Fine: equal windows over the whole recording (every sample counts), measured nearest
    // the coarse span first, each searched around the lag that the line through those already
    // measured predicts there, as far as the drift's prior and a window's error allow: a
    // search as wide as any drift would reach, over an hour, a lag a stride away.
    let win = ((p.window_s / dt).round() as usize).max(8);
    let segments = (n / win).clamp(1, p.max_windows);
    let bounds: Vec<(usize, usize)> = (0..segments).map(|s| (s * n / segments, ((s + 1) * n / segments).min(n))).collect();
    let mid = |&(lo, hi): &(usize, usize)| t_s[lo + (hi - lo) / 2];
    let mut order: Vec<usize> = (0..segments).collect();
    order.sort_by(|&a, &b| (mid(&bounds[a]) - coarse_t).abs().total_cmp(&(mid(&bounds[b]) - coarse_t).abs()));
    let mut windows: Vec<LagWindow> = Vec::new();
    let mut dropped = 0usize;
    for s in order {
        let (lo, hi) = bounds[s];
        if !moves(&w1[lo..hi], &w2[lo..hi], calib.min_gyro_rms_rad_s) {
            dropped += 1;
            continue;
        }
        let mid_t = mid(&bounds[s]);
        let (predicted, from_t) = if windows.is_empty() {
            (best_lag * dt, coarse_t)
        } else {
            let (a, b, _, _, _) = fit_line(&windows, 0.0, f64::INFINITY, p.window_error_ms * 1e-3, p.drift_prior_ppm * 1e-6);
            let nearest = windows
                .iter()
                .map(|w| 0.5 * (w.window_s[0] + w.window_s[1]))
                .min_by(|x, y| (x - mid_t).abs().total_cmp(&(y - mid_t).abs()))
                .unwrap_or(coarse_t);
            (a + b * mid_t, nearest)
        };
        let reach = (3.0 * (p.window_error_ms * 1e-3 + p.drift_prior_ppm * 1e-6 * (mid_t - from_t).abs()))
            .min(p.max_drift_ppm * 1e-6 * (mid_t - coarse_t).abs() + 3.0 * p.window_error_ms * 1e-3);
        let r = (reach / dt).ceil() as i64 + 2;
        match fine_lag(&w1, &w2, lo..hi, (predicted / dt).round() as i64, r, p.window_keep, calib) {
            Some((k, ms, c2)) => windows.push(LagWindow {
                window_s: [t_s[lo], t_s[hi - 1]],
                lag_s: k * dt,
                residual_rms_rad_s: ms.sqrt(),
                sharpness: c2 / ms.max(f64::MIN_POSITIVE),
            }),
            None => dropped += 1,
        }
    }
    windows.sort_by(|a, b| a.window_s[0].total_cmp(&b.window_s[0]));
    if windows.is_empty() {
        return Err(no_sync(format!(
            "none of {segments} windows of {:.0} s moved enough to measure the lag in",
            n as f64 * dt / segments as f64
        )));
    }
    let (lag_s, slope, rms, kept, off) =
        fit_line(&windows, t0, p.max_scatter_ms * 1e-3, p.window_error_ms * 1e-3, p.drift_prior_ppm * 1e-6);
    Ok(MotionClock {
        gyro_bias_rad_s: biases.map(|(b1, b2)| [b1.into(), b2.into()]),
        lag_s,
        drift_ppm: slope * 1e6,
        residual_rms_ms: rms * 1e3,
        sharpness,
        windows: kept,
        windows_dropped: dropped + off,
    })
}

/// The two gyros' means over the blocks of [`MotionSyncParams::still_block_s`] in which both
/// stay below [`MotionSyncParams::still_rad_s`], their gaps left out (None without such a
/// block).
fn still_biases(w1: &[Vec3], w2: &[Vec3], dt: f64, p: &MotionSyncParams) -> Option<(Vec3, Vec3)> {
    let b = ((p.still_block_s / dt).round() as usize).max(1);
    let (mut s1, mut s2, mut n1, mut n2) = (Vec3::zeros(), Vec3::zeros(), 0usize, 0usize);
    for (c1, c2) in w1.chunks_exact(b).zip(w2.chunks_exact(b)) {
        // Gaps (NaN, or the ends where the other unit has no samples) left out; a block needs
        // both units in at least half of it.
        let f1: Vec<&Vec3> = c1.iter().filter(|v| v.iter().all(|x| x.is_finite())).collect();
        let f2: Vec<&Vec3> = c2.iter().filter(|v| v.iter().all(|x| x.is_finite())).collect();
        if f1.len() * 2 >= b && f2.len() * 2 >= b && f1.iter().chain(&f2).all(|v| v.norm() < p.still_rad_s) {
            s1 += f1.iter().fold(Vec3::zeros(), |a, v| a + **v);
            s2 += f2.iter().fold(Vec3::zeros(), |a, v| a + **v);
            n1 += f1.len();
            n2 += f2.len();
        }
    }
    (n1 > 0 && n2 > 0).then(|| (s1 / n1 as f64, s2 / n2 as f64))
}

/// Means over consecutive blocks of `m` samples (blocks with a non-finite value give NaN).
fn block_means(w: &[Vec3], m: usize) -> Vec<Vec3> {
    w.chunks_exact(m)
        .map(|c| c.iter().fold(Vec3::zeros(), |s, v| s + v) / m as f64)
        .collect()
}

/// The dominant eigenvector of `Σ ω ωᵀ` over the finite samples.
fn principal_axis(w: &[Vec3]) -> Vec3 {
    let mut s = nalgebra::Matrix3::<f64>::zeros();
    for v in w.iter().filter(|v| v.iter().all(|x| x.is_finite())) {
        s += v * v.transpose();
    }
    let e = nalgebra::SymmetricEigen::new(s);
    let i = e.eigenvalues.imax();
    e.eigenvectors.column(i).into_owned()
}

/// The mean square of `|ω1[i]×j1| − |ω2[i+k]×j2|` over the pairs that exist and are finite,
/// for each lag `k` of `lags` (NaN for a lag with too few pairs).
fn lag_curve(w1: &[Vec3], w2: &[Vec3], j1: &Vec3, j2: &Vec3, lags: std::ops::RangeInclusive<i64>) -> Vec<f64> {
    let s1: Vec<f64> = w1.iter().map(|v| v.cross(j1).norm()).collect();
    let s2: Vec<f64> = w2.iter().map(|v| v.cross(j2).norm()).collect();
    lags.map(|k| mean_square_at(&s1, &s2, k)).collect()
}

fn mean_square_at(s1: &[f64], s2: &[f64], k: i64) -> f64 {
    let n = s1.len() as i64;
    let (lo, hi) = ((-k).max(0), (n - k).min(n));
    let (mut sum, mut count) = (0.0, 0usize);
    for i in lo..hi {
        let d = s1[i as usize] - s2[(i + k) as usize];
        if d.is_finite() {
            sum += d * d;
            count += 1;
        }
    }
    if count * 2 < s1.len() { f64::NAN } else { sum / count as f64 }
}

fn argmin(v: &[f64]) -> (usize, f64) {
    v.iter()
        .enumerate()
        .filter(|(_, x)| x.is_finite())
        .fold((0, f64::INFINITY), |b, (i, &x)| if x < b.1 { (i, x) } else { b })
}

/// The indices of up to `count` deepest local minima of `v`, each more than `apart` from the
/// deeper ones (a noisy curve has several minima in one valley).
fn deepest_minima(v: &[f64], count: usize, apart: usize) -> Vec<usize> {
    let mut mins: Vec<usize> = (0..v.len())
        .filter(|&i| {
            v[i].is_finite()
                && (i == 0 || v[i - 1].partial_cmp(&v[i]) != Some(std::cmp::Ordering::Less))
                && (i + 1 == v.len() || v[i + 1].partial_cmp(&v[i]) != Some(std::cmp::Ordering::Less))
        })
        .collect();
    mins.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut kept: Vec<usize> = Vec::new();
    for i in mins {
        if kept.iter().all(|&k| k.abs_diff(i) > apart) {
            kept.push(i);
            if kept.len() == count {
                break;
            }
        }
    }
    kept
}

/// Where the least mean square away from the best lag lies, in steps from lag 0.
fn far_lag(curve: &[f64], kmax: i64, best: i64, excl: i64) -> i64 {
    curve
        .iter()
        .enumerate()
        .filter(|(k, v)| (*k as i64 - kmax - best).abs() > excl && v.is_finite())
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(k, _)| k as i64 - kmax - best)
}

/// The hinge axes fitted to the pairs `(ω1[i], ω2[i+k])` where both exist.
fn fit_at(w1: &[Vec3], w2: &[Vec3], k: i64, calib: &ImuCalibParams) -> Result<(Vec3, Vec3)> {
    let (a, b): (Vec<[f64; 3]>, Vec<[f64; 3]>) = w1
        .iter()
        .enumerate()
        .filter_map(|(i, w)| {
            let j = usize::try_from(i as i64 + k).ok()?;
            Some((<[f64; 3]>::from(*w), <[f64; 3]>::from(*w2.get(j)?)))
        })
        .unzip();
    let fit = fit_hinge_axes(&a, &b, calib)?;
    Ok((Vec3::from(fit.hinge_thigh), Vec3::from(fit.hinge_shank)))
}

/// Whether both gyros' RMS over the finite samples reaches `min_rms` (and half the samples
/// are finite).
fn moves(w1: &[Vec3], w2: &[Vec3], min_rms: f64) -> bool {
    let rms = |w: &[Vec3]| {
        let (sum, c) = w
            .iter()
            .filter(|v| v.iter().all(|x| x.is_finite()))
            .fold((0.0, 0usize), |(a, c), v| (a + v.norm_squared(), c + 1));
        if c * 2 < w.len() { 0.0 } else { (sum / c as f64).sqrt() }
    };
    rms(w1) >= min_rms && rms(w2) >= min_rms
}

/// The lag in the window `range`, in (fractional) samples, searched within `r` samples of
/// `around`, with its mean square (over the smallest share `keep` of the squares); None when
/// the axes cannot be fitted there or the best lag lies further than the search reaches. Axes fitted at one lag favour that lag (they
/// absorb part of the mismatch), so each lag is judged by its profile: the mean square with the
/// axes fitted again at that lag (Levenberg–Marquardt from the axes fitted at `around`). The
/// integer lag first, then the fraction of a sample from a parabola. Returns the lag, the least
/// mean square and the parabola's curvature (per sample²).
fn fine_lag(w1: &[Vec3], w2: &[Vec3], range: std::ops::Range<usize>, around: i64, r: i64, keep: f64, calib: &ImuCalibParams) -> Option<(f64, f64, f64)> {
    let (start, end) = (range.start, range.end.min(w1.len()));
    let stride = (end - start).div_ceil(calib.max_fit_samples.max(1)).max(1);
    // The pairs (ω1[i], ω2[i+k]), evenly thinned to at most `max_fit_samples`.
    let pairs_at = |k: i64| -> (Vec<Vec3>, Vec<Vec3>) {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (i, w) in w1.iter().enumerate().take(end).skip(start).step_by(stride) {
            let j = i as i64 + k;
            if j < 0 || j as usize >= w2.len() {
                continue;
            }
            let v = w2[j as usize];
            if w.iter().chain(v.iter()).all(|x| x.is_finite()) {
                a.push(*w);
                b.push(v);
            }
        }
        (a, b)
    };
    let (a, b) = pairs_at(around);
    let a3: Vec<[f64; 3]> = a.iter().map(|&v| v.into()).collect();
    let b3: Vec<[f64; 3]> = b.iter().map(|&v| v.into()).collect();
    let f = fit_hinge_axes(&a3, &b3, calib).ok()?;
    let warm = (Vec3::from(f.hinge_thigh), Vec3::from(f.hinge_shank));
    let profile = |k: i64| -> f64 {
        let (a, b) = pairs_at(k);
        if a.len() < calib.min_functional_samples.max(4) {
            return f64::NAN;
        }
        let (j1, j2, _) = fit_from(&a, &b, warm.0, warm.1, calib);
        ms_at(w1, w2, [&j1, &j2], start..end, k, keep)
    };
    // The profile at integer lags, each computed once.
    let mut memo: std::collections::BTreeMap<i64, f64> = std::collections::BTreeMap::new();
    let mut at = |k: i64| *memo.entry(k).or_insert_with(|| profile(k));
    let scan: Vec<f64> = (around - r..=around + r).map(&mut at).collect();
    let (i, _) = argmin(&scan);
    let mut k = around - r + i as i64;
    // Downhill from there, as far again as the search reached: a coarse start may be a few
    // samples off.
    let limit = 2 * r + 4;
    loop {
        let (v, l, h) = (at(k), at(k - 1), at(k + 1));
        if !v.is_finite() {
            return None;
        }
        let step = if l < v && l <= h { -1 } else if h < v { 1 } else { 0 };
        if step == 0 {
            break;
        }
        k += step;
        if (k - around).abs() > limit {
            return None;
        }
    }
    // The fraction of a sample: the parabola through the profile at the best lag and its two
    // neighbours (no interpolation between samples, which would smooth the shank's signal by an
    // amount that depends on the fraction, and so favour half samples where the movement leaves
    // the curve flat; five points would let the curve's quartic term pull the vertex).
    let near: Vec<(f64, f64)> = (-1i64..=1)
        .filter_map(|d| {
            let v = at(k + d);
            v.is_finite().then_some((d as f64, v))
        })
        .collect();
    let (c2, c1, c0) = parabola(&near)?;
    if c2.is_nan() || c2 <= 0.0 {
        return None;
    }
    let x = -c1 / (2.0 * c2);
    if x.is_nan() || x.abs() > 1.0 {
        return None;
    }
    let floor = (c0 - c1 * c1 / (4.0 * c2)).max(0.0);
    Some((k as f64 + x, floor, c2))
}

/// The (least-squares) parabola `c2·x² + c1·x + c0` through the points; None with fewer than 3.
fn parabola(p: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    if p.len() < 3 {
        return None;
    }
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut y = nalgebra::Vector3::<f64>::zeros();
    for &(x, v) in p {
        let row = nalgebra::Vector3::new(x * x, x, 1.0);
        a += row * row.transpose();
        y += row * v;
    }
    let c = a.lu().solve(&y)?;
    Some((c[0], c[1], c[2]))
}

/// The mean square of `|ω1[i]×j1| − |ω2[i+k]×j2|` for `i` in `start..end`, over the smallest
/// share `keep` of the squares; NaN when fewer than half the pairs exist.
fn ms_at(w1: &[Vec3], w2: &[Vec3], [j1, j2]: [&Vec3; 2], range: std::ops::Range<usize>, k: i64, keep: f64) -> f64 {
    let (start, end) = (range.start, range.end);
    let mut sq: Vec<f64> = Vec::with_capacity(end.saturating_sub(start));
    for (i, a) in w1.iter().enumerate().take(end).skip(start) {
        let j = i as i64 + k;
        if j < 0 || j as usize >= w2.len() {
            continue;
        }
        let d = a.cross(j1).norm() - w2[j as usize].cross(j2).norm();
        if d.is_finite() {
            sq.push(d * d);
        }
    }
    if sq.len() * 2 < end - start {
        return f64::NAN;
    }
    if keep < 1.0 {
        let kn = (((sq.len() as f64) * keep).ceil() as usize).clamp(1, sq.len());
        sq.select_nth_unstable_by(kn - 1, f64::total_cmp);
        return sq[..kn].iter().sum::<f64>() / kn as f64;
    }
    sq.iter().sum::<f64>() / sq.len() as f64
}

/// The line `lag = a + b·(t − t0)` through the windows' lags (at their middles), least
/// squares weighted by the windows' sharpness, its slope drawn towards 0 by the prior
/// `drift_prior` (ridge regression: by a window's error `window_error`, s, over the prior,
/// squared; the windows' scatter about the line would not do, since a window's error depends
/// on the movement, and a run of speeds makes a slope of it). Drops the window furthest off the line while one lies more than `max_off`
/// off. Returns `(lag at t = 0, b, RMS about the line, the windows kept, how many dropped)`.
fn fit_line(w: &[LagWindow], t0: f64, max_off: f64, window_error: f64, drift_prior: f64) -> (f64, f64, f64, Vec<LagWindow>, usize) {
    let mut kept: Vec<LagWindow> = w.to_vec();
    loop {
        let x: Vec<f64> = kept.iter().map(|w| 0.5 * (w.window_s[0] + w.window_s[1]) - t0).collect();
        let y: Vec<f64> = kept.iter().map(|w| w.lag_s).collect();
        let raw: Vec<f64> = kept.iter().map(|w| w.sharpness.max(f64::MIN_POSITIVE)).collect();
        // Weights of mean 1: each window counts as one measurement.
        let mean_w = raw.iter().sum::<f64>() / raw.len() as f64;
        let wt: Vec<f64> = raw.iter().map(|w| w / mean_w).collect();
        let sw: f64 = wt.iter().sum();
        let mx = x.iter().zip(&wt).map(|(a, w)| a * w).sum::<f64>() / sw;
        let my = y.iter().zip(&wt).map(|(a, w)| a * w).sum::<f64>() / sw;
        let sxx: f64 = x.iter().zip(&wt).map(|(v, w)| w * (v - mx) * (v - mx)).sum();
        let sxy: f64 = x.iter().zip(&y).zip(&wt).map(|((a, b), w)| w * (a - mx) * (b - my)).sum();
        let line = |ridge: f64| {
            let b = if kept.len() >= 2 && sxx > 0.0 { sxy / (sxx + ridge) } else { 0.0 };
            let a = my - b * mx;
            let res: Vec<f64> = x.iter().zip(&y).map(|(xi, yi)| yi - (a + b * xi)).collect();
            (a, b, res)
        };
        let n = kept.len();
        let (a, b, res) = line((window_error / drift_prior).powi(2));
        let rms = if n >= 2 {
            (res.iter().zip(&wt).map(|(r, w)| w * r * r).sum::<f64>() / sw).sqrt()
        } else {
            f64::NAN
        };
        let (worst, off) = res
            .iter()
            .enumerate()
            .map(|(i, r)| (i, r.abs()))
            .fold((0, 0.0), |b, c| if c.1 > b.1 { c } else { b });
        if off > max_off && n > 2 {
            kept.remove(worst);
            continue;
        }
        return (a - b * t0, b, rms, kept.clone(), w.len() - kept.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{SynthOptions, synth};

    /// The shank's gyro as the shank unit would have logged it with its samples `lag(t)` late:
    /// sample `i` of the common axis holds the shank's rate at `t_i − lag(t_i)` (linear
    /// interpolation of a finely sampled truth).
    fn delayed(t: &[f64], g: &[[f64; 3]], lag: impl Fn(f64) -> f64) -> Vec<[f64; 3]> {
        let dt = t[1] - t[0];
        t.iter()
            .map(|&ti| {
                let x = (ti - lag(ti) - t[0]) / dt;
                if x < 0.0 || x >= (t.len() - 1) as f64 {
                    return [f64::NAN; 3];
                }
                let (i, f) = (x.floor() as usize, x - x.floor());
                std::array::from_fn(|k| g[i][k] * (1.0 - f) + g[i + 1][k] * f)
            })
            .collect()
    }

    /// Gait-like movement, at 400 Hz for the delays between samples, its stride frequency
    /// varying slowly by a few per cent, and the thigh's rotation out of the plane not
    /// repeating every half stride: as in real gait, no other lag fits as well as the right one.
    fn recording(seed: u64, moving_s: f64) -> crate::synth::Synth {
        synth(&SynthOptions {
            seed,
            fs_hz: 400.0,
            moving_s,
            stride_variation: 0.03,
            odd_rotation_deg: 3.0,
            ..SynthOptions::default()
        })
    }

    /// Every fourth sample: 100 Hz from the 400-Hz truth.
    fn decimate<T: Copy>(v: &[T]) -> Vec<T> {
        v.iter().step_by(4).copied().collect()
    }

    #[test]
    fn finds_an_offset_and_a_drift_to_a_fraction_of_a_sample() {
        // Twenty minutes: the windows, not the drift's prior, decide the drift.
        let s = recording(3, 1200.0);
        let (lag0, drift) = (0.4137, 80e-6);
        let g2 = delayed(&s.t_s, &s.gyro2, |t| lag0 + drift * t);
        let (t, g1, g2) = (decimate(&s.t_s), decimate(&s.gyro1), decimate(&g2));
        let c = motion_clock(&t, &g1, &g2, &ImuCalibParams::default(), &MotionSyncParams::default()).unwrap();
        assert!((c.lag_s - lag0).abs() < 1e-3, "{c:?}");
        assert!((c.drift_ppm - drift * 1e6).abs() < 5.0, "{c:?}");
        assert!(c.windows.len() >= 10, "{c:?}");
        assert!(c.sharpness >= MotionSyncParams::default().min_sharpness, "{c:?}");
        // The shank's first 0.41 s have no samples: the standing start still gives the biases.
        assert!(c.gyro_bias_rad_s.is_some(), "{c:?}");
        // Four minutes of it: the prior (50 ppm) draws the drift towards 0, the lag stays right
        // where the windows are.
        let m = t.partition_point(|&x| x < 240.0);
        let c = motion_clock(&t[..m], &g1[..m], &g2[..m], &ImuCalibParams::default(), &MotionSyncParams::default()).unwrap();
        assert!(c.drift_ppm > 20.0 && c.drift_ppm < drift * 1e6 + 5.0, "{c:?}");
        assert!((c.lag_at(120.0) - (lag0 + drift * 120.0)).abs() < 1e-3, "{c:?}");
        // A shank ahead of the thigh, and no drift.
        let s2 = delayed(&s.t_s, &s.gyro2, |_| -1.2345);
        let c = motion_clock(&t, &decimate(&s.gyro1), &decimate(&s2), &ImuCalibParams::default(), &MotionSyncParams::default()).unwrap();
        assert!((c.lag_s + 1.2345).abs() < 1e-3, "{c:?}");
        assert!(c.drift_ppm.abs() < 15.0, "{c:?}");
    }

    #[test]
    fn in_step_units_give_no_lag() {
        let s = recording(5, 120.0);
        let (t, g1, g2) = (decimate(&s.t_s), decimate(&s.gyro1), decimate(&s.gyro2));
        let c = motion_clock(&t, &g1, &g2, &ImuCalibParams::default(), &MotionSyncParams::default()).unwrap();
        assert!(c.lag_s.abs() < 1e-3 && c.drift_ppm.abs() < 15.0, "{c:?}");
        assert!(c.lag_at(60.0).abs() < 1e-3);
        // The biases, from the standing seconds at the start (the synthetic units' own).
        let [b1, b2] = c.gyro_bias_rad_s.unwrap();
        let want1 = Vec3::new(1.0, -0.5, 0.7).normalize() * 0.02;
        let want2 = Vec3::new(-0.3, 0.8, 0.4).normalize() * 0.02;
        assert!((Vec3::from(b1) - want1).norm() < 2e-3 && (Vec3::from(b2) - want2).norm() < 2e-3, "{b1:?} {b2:?}");
        // Without the standing start there is nothing to take them from.
        let cut = t.partition_point(|&x| x < 5.0);
        let c = motion_clock(&t[cut..], &g1[cut..], &g2[cut..], &ImuCalibParams::default(), &MotionSyncParams::default()).unwrap();
        assert!(c.gyro_bias_rad_s.is_none(), "{c:?}");
    }

    #[test]
    fn refuses_a_lag_beyond_the_search_and_a_leg_that_does_not_bend() {
        let s = recording(3, 120.0);
        let g2 = delayed(&s.t_s, &s.gyro2, |_| 2.5);
        let (t, g1, g2) = (decimate(&s.t_s), decimate(&s.gyro1), decimate(&g2));
        let p = MotionSyncParams { max_lag_s: 1.0, ..MotionSyncParams::default() };
        let e = motion_clock(&t, &g1, &g2, &ImuCalibParams::default(), &p).unwrap_err();
        assert!(matches!(e, Error::NoMotionSync { .. }), "{e}");
        // Standing still: nothing to align by.
        let still = vec![[0.001, -0.002, 0.0005]; t.len()];
        let e = motion_clock(&t, &still, &still, &ImuCalibParams::default(), &MotionSyncParams::default()).unwrap_err();
        assert!(e.to_string().contains("aligned by their motion"), "{e}");
        // Bad parameters name themselves.
        let p = MotionSyncParams { max_lag_s: f64::NAN, ..MotionSyncParams::default() };
        let e = motion_clock(&t, &g1, &g1, &ImuCalibParams::default(), &p).unwrap_err();
        assert!(e.to_string().contains("max_lag_s"), "{e}");
    }

    #[test]
    fn refuses_a_strictly_periodic_movement_as_ambiguous() {
        // Every stride alike, and the rates off the axis alike every half stride: without the
        // start (standing, then the first strides), a lag half a stride off fits as well as
        // the right one.
        let s = synth(&SynthOptions { seed: 5, fs_hz: 100.0, moving_s: 120.0, ..SynthOptions::default() });
        let cut = 1000; // 10 s
        let e = motion_clock(&s.t_s[cut..], &s.gyro1[cut..], &s.gyro2[cut..], &ImuCalibParams::default(), &MotionSyncParams::default()).unwrap_err();
        assert!(e.to_string().contains("does not tell the lag apart"), "{e}");
        // With the start it is told apart.
        let c = motion_clock(&s.t_s, &s.gyro1, &s.gyro2, &ImuCalibParams::default(), &MotionSyncParams::default()).unwrap();
        assert!(c.lag_s.abs() < 1e-3, "{c:?}");
    }
}
