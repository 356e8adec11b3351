//! Sync pulses: edge detection from the debounced SYNC_LEVEL bit (with 0x02 captures where
//! present), pulse trains decoded by their width code, train matching across units and the
//! clock map `t_ref = a · t_unit + b` (`docs/imul-v1.md`, "The sync protocol").

use serde::{Deserialize, Serialize};

/// Width of one unit of the train code: a pulse of `k · 100 ms` has code digit `k`.
pub const CODE_UNIT_S: f64 = 0.1;
/// Longest gap between two pulses of one train, s (the protocol's gap is 300 ms).
pub const MAX_TRAIN_GAP_S: f64 = 1.0;

/// What the detector needs from one unit, all on the unit's local time.
#[derive(Debug, Clone, Copy)]
pub struct SyncInput<'a> {
    /// Sample times, s (strictly increasing).
    pub t_s: &'a [f64],
    /// Sample seq numbers (a jump > 1 is a gap: no edge is taken across it).
    pub seq: &'a [u64],
    /// Sync level per sample (`true` = active).
    pub level: &'a [bool],
    /// Captured edges (time s, to_active), from 0x02 records.
    pub captures: &'a [(f64, bool)],
    /// Shortest valid pulse, s.
    pub min_width_s: f64,
    /// Longest valid pulse, s.
    pub max_width_s: f64,
}

/// One sync edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SyncEdge {
    /// Edge time, s (local).
    pub t_s: f64,
    /// `true` = to active.
    pub to_active: bool,
    /// Whether the time came from a 0x02 capture (else the midpoint of the samples around it).
    pub from_capture: bool,
    /// Time of the last sample before the edge, s.
    pub before_s: f64,
    /// Time of the first sample after the edge, s.
    pub after_s: f64,
    /// Whether the time was refined by the train's template (see [`refine_train`]).
    pub refined: bool,
}

/// A decoded pulse train.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Train {
    /// Width code: each pulse's width in units of 100 ms, rounded (protocol: `[1, 2, 3]`).
    pub code: Vec<u8>,
    /// Its edges, rising and falling alternately.
    pub edges: Vec<SyncEdge>,
}

impl Train {
    /// Time of the first rising edge, s.
    pub fn start_s(&self) -> f64 {
        self.edges.first().map(|e| e.t_s).unwrap_or(f64::NAN)
    }
}

/// What the detector found in one unit.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SyncDetection {
    /// Complete trains (two or more valid pulses).
    pub trains: Vec<Train>,
    /// Edges accepted after debouncing (rejected ones included).
    pub edges: u64,
    /// Edges not used: across a gap, unpaired, in a pulse of invalid width, or in a lone pulse.
    pub edges_rejected: u64,
    /// Level changes shorter than half the shortest pulse, ignored.
    pub glitches: u64,
    /// Edges whose time came from a capture record.
    pub edges_from_capture: u64,
    /// Capture records that matched no accepted edge.
    pub captures_unmatched: u64,
    /// Trains whose level-bit edge times were refined by the template.
    pub trains_refined: u64,
}

/// Detect sync edges, pulses and trains in one unit.
///
/// Debounce: a level change is accepted only when the new level persists for at least
/// `min_width_s / 2`. Edge time: the nearest capture of the same direction within ±1.5 sample
/// periods of the midpoint between the two samples around the change, else that midpoint. An
/// edge across a gap (seq jump) is rejected. Rising and falling edges pair into pulses whose
/// width lies in `[min_width_s, max_width_s]`; pulses no more than [`MAX_TRAIN_GAP_S`] apart
/// form a train; trains need two or more pulses.
pub fn detect(input: &SyncInput<'_>) -> SyncDetection {
    let n = input.t_s.len().min(input.seq.len()).min(input.level.len());
    let mut out = SyncDetection::default();
    if n < 2 {
        return out;
    }
    let t = &input.t_s[..n];
    let period_s = median_step(t);
    let window_s = 1.5 * period_s;
    let hold_s = 0.5 * input.min_width_s;
    let mut caps: Vec<(f64, bool)> = input
        .captures
        .iter()
        .copied()
        .filter(|c| c.0.is_finite())
        .collect();
    caps.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut cap_used = vec![false; caps.len()];

    // Edges: Some(edge) or None for a rejected one (direction kept for pairing).
    let mut edges: Vec<(bool, Option<SyncEdge>)> = Vec::new();
    let mut accepted = input.level[0];
    let mut i = 1;
    while i < n {
        if input.level[i] == accepted {
            i += 1;
            continue;
        }
        let new = input.level[i];
        let mut j = i;
        while j < n && input.level[j] == new {
            j += 1;
        }
        let until = if j < n { t[j] } else { t[n - 1] };
        if until - t[i] < hold_s {
            out.glitches += 1;
            i = j;
            continue;
        }
        accepted = new;
        out.edges += 1;
        if input.seq[i].wrapping_sub(input.seq[i - 1]) != 1 {
            edges.push((new, None));
            i = j;
            continue;
        }
        let mid = 0.5 * (t[i - 1] + t[i]);
        // Nearest capture of the same direction within the window.
        let a = caps.partition_point(|c| c.0 < mid - window_s);
        let mut best: Option<usize> = None;
        for k in a..caps.len() {
            if caps[k].0 > mid + window_s {
                break;
            }
            if caps[k].1 == new
                && !cap_used[k]
                && best.is_none_or(|b| (caps[k].0 - mid).abs() < (caps[b].0 - mid).abs())
            {
                best = Some(k);
            }
        }
        let edge = match best {
            Some(k) => {
                cap_used[k] = true;
                out.edges_from_capture += 1;
                SyncEdge {
                    t_s: caps[k].0,
                    to_active: new,
                    from_capture: true,
                    before_s: t[i - 1],
                    after_s: t[i],
                    refined: false,
                }
            }
            None => SyncEdge {
                t_s: mid,
                to_active: new,
                from_capture: false,
                before_s: t[i - 1],
                after_s: t[i],
                refined: false,
            },
        };
        edges.push((new, Some(edge)));
        i = j;
    }
    out.captures_unmatched = cap_used.iter().filter(|u| !**u).count() as u64;

    // Pulses: a rising edge followed by a falling edge, both known, of a valid width.
    let mut pulses: Vec<(SyncEdge, SyncEdge)> = Vec::new();
    let mut k = 0;
    while k < edges.len() {
        match (edges[k], edges.get(k + 1)) {
            ((true, Some(r)), Some((false, Some(f)))) => {
                let w = f.t_s - r.t_s;
                if w >= input.min_width_s && w <= input.max_width_s {
                    pulses.push((r, *f));
                } else {
                    out.edges_rejected += 2;
                }
                k += 2;
            }
            ((true, _), Some((false, _))) => {
                out.edges_rejected += 2;
                k += 2;
            }
            _ => {
                out.edges_rejected += 1;
                k += 1;
            }
        }
    }

    // Trains.
    let mut group: Vec<(SyncEdge, SyncEdge)> = Vec::new();
    let flush = |group: &mut Vec<(SyncEdge, SyncEdge)>, out: &mut SyncDetection| {
        if group.len() >= 2 {
            let code = group
                .iter()
                .map(|(r, f)| ((f.t_s - r.t_s) / CODE_UNIT_S).round().clamp(0.0, 255.0) as u8)
                .collect();
            let edges = group.iter().flat_map(|(r, f)| [*r, *f]).collect();
            let mut train = Train { code, edges };
            if refine_train(&mut train) {
                out.trains_refined += 1;
            }
            out.trains.push(train);
        } else {
            out.edges_rejected += 2 * group.len() as u64;
        }
        group.clear();
    };
    for p in pulses {
        if let Some(last) = group.last() {
            if p.0.t_s - last.1.t_s > MAX_TRAIN_GAP_S {
                flush(&mut group, &mut out);
            }
        }
        group.push(p);
    }
    flush(&mut group, &mut out);
    out
}

/// Gap between the pulses of a protocol train, s.
pub const TRAIN_GAP_S: f64 = 0.3;

/// Refine the edge times of a train timed from level bits alone, using the protocol's
/// template: pulse `j` is `code_j · 100 ms` wide and pulses are 300 ms apart, so edge `k` lies
/// at `T + d_k` for one train start `T`. Each edge's two samples bound it,
/// `before_k < T + d_k ≤ after_k`, so `T ∈ [max(before_k − d_k), min(after_k − d_k)]`; with
/// the phases of six edges spread over the sample period this interval is a fraction of a
/// period, and its midpoint replaces the per-edge midpoints. Trains with captured edges are
/// left alone, and so is a train whose bounds contradict the template (a box off the
/// protocol's timing). Returns whether the train was refined.
pub fn refine_train(train: &mut Train) -> bool {
    if train.edges.iter().any(|e| e.from_capture) || train.edges.len() != 2 * train.code.len() {
        return false;
    }
    let mut d = Vec::with_capacity(train.edges.len());
    let mut at = 0.0;
    for c in &train.code {
        d.push(at);
        at += f64::from(*c) * CODE_UNIT_S;
        d.push(at);
        at += TRAIN_GAP_S;
    }
    let lo = train
        .edges
        .iter()
        .zip(&d)
        .map(|(e, d)| e.before_s - d)
        .fold(f64::NEG_INFINITY, f64::max);
    let hi = train
        .edges
        .iter()
        .zip(&d)
        .map(|(e, d)| e.after_s - d)
        .fold(f64::INFINITY, f64::min);
    // Ticks quantise sample times: allow 0.1 ms of slack before calling the bounds inconsistent.
    if !(lo <= hi + 1e-4) {
        return false;
    }
    let t0 = 0.5 * (lo + hi);
    for (e, d) in train.edges.iter_mut().zip(&d) {
        e.t_s = t0 + d;
        e.refined = true;
    }
    true
}

/// The (lower) median of the positive time steps of `t`, s; 0 without any. The lower median,
/// so that with few steps a gap does not become the typical step.
pub(crate) fn median_step(t: &[f64]) -> f64 {
    let mut d: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    let m = (d.len() - 1) / 2;
    *d.select_nth_unstable_by(m, f64::total_cmp).1
}

/// How a clock map was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockMethod {
    /// The reference unit itself (`a = 1, b = 0`).
    Reference,
    /// Least squares over the edges of two matched trains.
    EdgesLsq,
    /// Least squares over the edges of three or more matched trains, outliers rejected.
    EdgesRobust,
    /// One matched train: offset only (`a = 1`), error bounded by the clock tolerances.
    OffsetOnly,
    /// No sync: aligned by the units' start times (a warning is given).
    StartTime,
    /// Found from the data outside the decoder and given in [`crate::DecodeOptions`]'s
    /// `clock_maps` (the CLI's `--align-by-motion`: the knee's motion, `kneel_knee::motion_clock`).
    Motion,
}

/// `t_ref = a · t_local + b`, with its quality.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClockMap {
    /// Rate factor.
    pub a: f64,
    /// Offset, s.
    pub b: f64,
    /// `(a − 1) · 10⁶`: the unit's clock rate relative to the reference's, ppm (positive = the
    /// unit runs slow against the reference).
    pub drift_ppm: f64,
    /// RMS of the edge residuals `t_ref − (a·t + b)`, ms (NaN without edges).
    pub residual_rms_ms: f64,
    /// How the map was obtained.
    pub method: ClockMethod,
    /// Edges used in the fit.
    pub edges_used: u64,
    /// Edges rejected as outliers by the robust fit.
    pub edges_outliers: u64,
    /// Trains matched with the reference.
    pub trains_matched: u64,
    /// Bound on the alignment error, ms, where the method has one (offset only: sum of the
    /// declared tolerances × the recording's duration; start time: unknown = NaN).
    pub error_bound_ms: Option<f64>,
}

impl ClockMap {
    /// The identity map of the reference unit.
    pub fn reference() -> Self {
        ClockMap {
            a: 1.0,
            b: 0.0,
            drift_ppm: 0.0,
            residual_rms_ms: 0.0,
            method: ClockMethod::Reference,
            edges_used: 0,
            edges_outliers: 0,
            trains_matched: 0,
            error_bound_ms: None,
        }
    }

    /// `a · t_local_s + b`.
    pub fn apply(&self, t_local_s: f64) -> f64 {
        self.a * t_local_s + self.b
    }

    /// This map corrected by a lag found on its output: when the unit's sample that this map
    /// puts at reference time `u` was in truth taken at `t`, with `u = t + lag_s + drift_ppm ·
    /// 10⁻⁶ · t`, the corrected map gives `t`: `(a·t_local + b − lag_s) / (1 + drift_ppm ·
    /// 10⁻⁶)`. Its method is [`ClockMethod::Motion`], its residual the one given (ms, of the lag
    /// measurements about their line).
    pub fn corrected_by_lag(&self, lag_s: f64, drift_ppm: f64, residual_rms_ms: f64) -> ClockMap {
        let k = 1.0 + drift_ppm * 1e-6;
        let a = self.a / k;
        ClockMap {
            a,
            b: (self.b - lag_s) / k,
            drift_ppm: (a - 1.0) * 1e6,
            residual_rms_ms,
            method: ClockMethod::Motion,
            edges_used: 0,
            edges_outliers: 0,
            trains_matched: 0,
            error_bound_ms: None,
        }
    }
}

/// Match the unit's trains to the reference's: same code and start times consistent with one
/// common offset (the offset that matches the most trains, within 0.25 s + 200 ppm of the
/// time). Returns (reference train index, unit train index) pairs in time order.
pub fn match_trains(reference: &[Train], unit: &[Train]) -> Vec<(usize, usize)> {
    let tol = |t: f64| 0.25 + 200e-6 * t.abs();
    // Reference trains by start time, for a binary search per unit train.
    let mut order: Vec<usize> = (0..reference.len())
        .filter(|&i| reference[i].start_s().is_finite())
        .collect();
    order.sort_by(|&a, &b| reference[a].start_s().total_cmp(&reference[b].start_s()));
    let starts: Vec<f64> = order.iter().map(|&i| reference[i].start_s()).collect();
    let match_with = |off: f64| -> Vec<(usize, usize)> {
        let mut used = vec![false; reference.len()];
        let mut pairs = Vec::new();
        for (uj, u2) in unit.iter().enumerate() {
            let want = u2.start_s() + off;
            if !want.is_finite() {
                continue;
            }
            let w = tol(want);
            let lo = starts.partition_point(|&s| s < want - w);
            let hi = starts.partition_point(|&s| s <= want + w);
            let cand = order[lo..hi]
                .iter()
                .copied()
                .filter(|&rj| !used[rj] && reference[rj].code == u2.code)
                .min_by(|&a, &b| {
                    (reference[a].start_s() - want)
                        .abs()
                        .total_cmp(&(reference[b].start_s() - want).abs())
                });
            if let Some(rj) = cand {
                used[rj] = true;
                pairs.push((rj, uj));
            }
        }
        pairs
    };
    // Candidate offsets: every same-code pair among the first few unit trains (a unit that saw
    // any train saw the first ones; this bounds the work on pathological inputs).
    let mut best: (usize, f64, Vec<(usize, usize)>) = (0, f64::INFINITY, Vec::new());
    for u in unit.iter().take(8) {
        for r in reference.iter().take(2000) {
            if r.code != u.code {
                continue;
            }
            let off = r.start_s() - u.start_s();
            if !off.is_finite() {
                continue;
            }
            let pairs = match_with(off);
            if pairs.len() > best.0 || (pairs.len() == best.0 && off.abs() < best.1) {
                best = (pairs.len(), off.abs(), pairs);
            }
        }
    }
    best.2
}

/// Fit the clock map of a unit onto the reference from matched trains.
///
/// Two trains: least squares over all matched edges. Three or more: least squares, then edges
/// whose residual exceeds max(5 × 1.4826 × MAD, 0.2 ms) are dropped and the fit repeated.
/// One train: offset only, `a = 1`, `b` the mean edge difference, error bound
/// `(tol_ref + tol_unit) · 10⁻⁶ · duration_s`. None when no train matched.
pub fn fit_clock_map(
    reference: &[Train],
    unit: &[Train],
    pairs: &[(usize, usize)],
    tolerance_sum_ppm: f64,
    duration_s: f64,
) -> Option<ClockMap> {
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for &(ri, ui) in pairs {
        let (r, u) = (reference.get(ri)?, unit.get(ui)?);
        for (er, eu) in r.edges.iter().zip(&u.edges) {
            pts.push((eu.t_s, er.t_s));
        }
    }
    if pts.is_empty() {
        return None;
    }
    let trains = pairs.len() as u64;
    if pairs.len() == 1 {
        let b = pts.iter().map(|(u, r)| r - u).sum::<f64>() / pts.len() as f64;
        let rms =
            (pts.iter().map(|(u, r)| (r - u - b).powi(2)).sum::<f64>() / pts.len() as f64).sqrt();
        return Some(ClockMap {
            a: 1.0,
            b,
            drift_ppm: 0.0,
            residual_rms_ms: rms * 1e3,
            method: ClockMethod::OffsetOnly,
            edges_used: pts.len() as u64,
            edges_outliers: 0,
            trains_matched: trains,
            error_bound_ms: Some(tolerance_sum_ppm * 1e-6 * duration_s * 1e3),
        });
    }
    let (mut a, mut b) = lsq(&pts)?;
    let mut outliers = 0u64;
    let method = if pairs.len() >= 3 {
        let res: Vec<f64> = pts.iter().map(|(u, r)| r - (a * u + b)).collect();
        let mut abs: Vec<f64> = res.iter().map(|x| x.abs()).collect();
        let m = abs.len() / 2;
        abs.select_nth_unstable_by(m, f64::total_cmp);
        let thr = (5.0 * 1.4826 * abs[m]).max(2e-4);
        let kept: Vec<(f64, f64)> = pts
            .iter()
            .zip(&res)
            .filter(|(_, r)| r.abs() <= thr)
            .map(|(p, _)| *p)
            .collect();
        outliers = (pts.len() - kept.len()) as u64;
        if kept.len() >= 2 {
            if let Some((a2, b2)) = lsq(&kept) {
                a = a2;
                b = b2;
                pts = kept;
            }
        }
        ClockMethod::EdgesRobust
    } else {
        ClockMethod::EdgesLsq
    };
    let rms = (pts
        .iter()
        .map(|(u, r)| (r - (a * u + b)).powi(2))
        .sum::<f64>()
        / pts.len() as f64)
        .sqrt();
    Some(ClockMap {
        a,
        b,
        drift_ppm: (a - 1.0) * 1e6,
        residual_rms_ms: rms * 1e3,
        method,
        edges_used: pts.len() as u64,
        edges_outliers: outliers,
        trains_matched: trains,
        error_bound_ms: None,
    })
}

/// Least-squares line `y = a·x + b` (centred for accuracy). None if x has no spread.
fn lsq(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let a = sxy / sxx;
    Some((a, my - a * mx))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(rate_hz: f64, n: usize, pulses: &[(f64, f64)]) -> (Vec<f64>, Vec<u64>, Vec<bool>) {
        let t: Vec<f64> = (0..n).map(|k| k as f64 / rate_hz).collect();
        let seq: Vec<u64> = (0..n as u64).collect();
        let level = t
            .iter()
            .map(|&x| pulses.iter().any(|(a, b)| x >= *a && x < *b))
            .collect();
        (t, seq, level)
    }

    /// Detect with the protocol's width limits (50–400 ms).
    fn run(t: &[f64], seq: &[u64], level: &[bool], captures: &[(f64, bool)]) -> SyncDetection {
        detect(&SyncInput {
            t_s: t,
            seq,
            level,
            captures,
            min_width_s: 0.05,
            max_width_s: 0.4,
        })
    }

    fn standard(at: f64) -> Vec<(f64, f64)> {
        vec![(at, at + 0.1), (at + 0.4, at + 0.6), (at + 0.9, at + 1.2)]
    }

    #[test]
    fn a_standard_train_is_found_with_its_code() {
        let (t, seq, level) = unit(100.0, 500, &standard(1.003));
        let d = run(&t, &seq, &level, &[]);
        assert_eq!(d.trains.len(), 1);
        assert_eq!(d.trains[0].code, vec![1, 2, 3]);
        assert_eq!(d.edges, 6);
        assert_eq!(d.edges_rejected, 0);
        assert!((d.trains[0].start_s() - 1.003).abs() <= 0.005 + 1e-9);
    }

    #[test]
    fn a_glitch_is_debounced_and_a_gap_rejects_its_edge() {
        let mut p = standard(1.0);
        p.push((3.0, 3.015));
        let (t, mut seq, level) = unit(100.0, 500, &p);
        let d = run(&t, &seq, &level, &[]);
        assert_eq!(d.glitches, 1);
        assert_eq!(d.trains.len(), 1);
        // A seq jump right at the second pulse's rising edge (t = 1.4 s, sample 140).
        for s in seq.iter_mut().skip(140) {
            *s += 5;
        }
        let d = run(&t, &seq, &level, &[]);
        assert!(d.edges_rejected >= 2, "{d:?}");
        assert!(d.trains.iter().all(|tr| tr.code != vec![1, 2, 3]));
    }

    #[test]
    fn the_template_narrows_level_bit_edges() {
        let at = 1.00437;
        let (t, seq, level) = unit(101.3, 500, &standard(at));
        let d = run(&t, &seq, &level, &[]);
        assert_eq!(d.trains_refined, 1);
        let tr = &d.trains[0];
        assert!(
            tr.edges
                .iter()
                .all(|e| e.refined && e.before_s < e.t_s && e.t_s <= e.after_s + 1e-4)
        );
        // Six phases spread over the period bound the start far tighter than one period.
        assert!(
            (tr.start_s() - at).abs() < 0.25 / 101.3,
            "{} vs {at}",
            tr.start_s()
        );
        // Inconsistent with the template (a 350 ms gap): left as midpoints.
        let odd = vec![
            (at, at + 0.1),
            (at + 0.45, at + 0.65),
            (at + 0.95, at + 1.25),
        ];
        let (t, seq, level) = unit(101.3, 500, &odd);
        let d = run(&t, &seq, &level, &[]);
        assert_eq!(d.trains.len(), 1);
        assert_eq!(d.trains_refined, 0);
    }

    #[test]
    fn captures_replace_midpoints() {
        let at = 1.0037;
        let (t, seq, level) = unit(100.0, 500, &standard(at));
        let caps: Vec<(f64, bool)> = standard(at)
            .iter()
            .flat_map(|(a, b)| [(*a, true), (*b, false)])
            .collect();
        let d = run(&t, &seq, &level, &caps);
        assert_eq!(d.edges_from_capture, 6);
        assert_eq!(d.captures_unmatched, 0);
        assert!((d.trains[0].start_s() - at).abs() < 1e-12);
    }

    #[test]
    fn clock_map_from_two_trains_recovers_a_and_b() {
        let mk = |f: &dyn Fn(f64) -> f64, at: f64| Train {
            code: vec![1, 2, 3],
            edges: standard(at)
                .iter()
                .flat_map(|(a, b)| [(*a, true), (*b, false)])
                .map(|(x, up)| SyncEdge {
                    t_s: f(x),
                    to_active: up,
                    from_capture: true,
                    before_s: 0.0,
                    after_s: 0.0,
                    refined: false,
                })
                .collect(),
        };
        let r = vec![mk(&|x| x, 10.0), mk(&|x| x, 600.0)];
        let u = vec![
            mk(&|x| (x - 3.0) / (1.0 + 40e-6), 10.0),
            mk(&|x| (x - 3.0) / (1.0 + 40e-6), 600.0),
        ];
        let pairs = match_trains(&r, &u);
        assert_eq!(pairs, vec![(0, 0), (1, 1)]);
        let m = fit_clock_map(&r, &u, &pairs, 40.0, 600.0).unwrap();
        assert_eq!(m.method, ClockMethod::EdgesLsq);
        assert!((m.drift_ppm - 40.0).abs() < 1e-3, "{m:?}");
        assert!((m.b - 3.0).abs() < 1e-6);
        let one = fit_clock_map(&r, &u, &pairs[..1], 40.0, 600.0).unwrap();
        assert_eq!(one.method, ClockMethod::OffsetOnly);
        assert!((one.error_bound_ms.unwrap() - 24.0).abs() < 1e-9);
    }
}
