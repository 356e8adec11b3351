//! Gait cycles: the instrumented leg's initial contacts from the shank unit's gyro, the strides
//! between them, and the knee angle over each stride (normalised to 0–100 % of the cycle, and
//! the parameters a gait lab reads off it).
//!
//! The shank's forward rate is its rate about the hinge axis, with the sign that swings the
//! foot forward: `s = −h2·ω2` (flexion is a right-handed rotation of the shank about `h2`, so
//! the swing's extension is a rotation about `−h2`). Every stride has one large peak of `s`,
//! mid-swing, and the rate falls through zero as the leg lands.
//!
//! - **Mid-swing**: `s` smoothed over [`GaitParams::swing_smoothing_s`] peaks above
//!   [`GaitParams::min_swing_rate_rad_s`], is the largest within half the shortest stride either
//!   side, and reaches [`GaitParams::swing_fraction`] of the largest peak within the longest
//!   stride either side (the smaller peaks of stance at running speed are not swings).
//! - **Initial contact**: the first downward zero crossing of `s`, smoothed over
//!   [`GaitParams::contact_smoothing_s`], after the mid-swing, interpolated between samples.
//! - **Stride**: from one initial contact to the next, when the two follow consecutive swings.
//!   Strides shorter than [`GaitParams::min_stride_s`] or longer than
//!   [`GaitParams::max_stride_s`], far from their neighbours' length, over a gap or a missing
//!   gyro sample, or where the knee is not covered or not valid, are left out, each with the
//!   reason ([`RejectedStride`]).
//!
//! Samples may come at any (increasing) times: the smoothing is over time, not sample counts.
//!
//! Around it: [`strides_from_contacts`] cuts the knee at contacts measured otherwise (a foot
//! switch, a force plate, the simulator's heel strikes); [`gait_cycles_in_parts`] runs over a
//! recording calibrated again part-way through, each part with its own axis;
//! [`summarize_strides`] gives the mean ± SD; [`implausible_cycle`] says when the strides do
//! not look like gait cut at its contacts; [`write_strides_csv`], [`write_cycles_csv`] and
//! [`gait_report_json`] make the files of `kneel gait` and of a batch.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, Segment, check_positive, check_ranges};
use crate::imu_calib::check_time_axis;

/// How [`gait_cycles`] finds the events and which strides it keeps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaitParams {
    /// The least peak of the shank's smoothed forward rate that is a swing, rad/s (1 rad/s ≈
    /// 57 °/s; slow walking peaks near 4 rad/s, running near 15).
    pub min_swing_rate_rad_s: f64,
    /// A swing's peak must reach this fraction of the largest peak within
    /// [`Self::max_stride_s`] either side.
    pub swing_fraction: f64,
    /// The forward rate is averaged over this long, s, to find the swings.
    pub swing_smoothing_s: f64,
    /// ... and over this long, s, to find the zero crossing of the contact.
    pub contact_smoothing_s: f64,
    /// The shortest stride, s: of two swing peaks closer than this, the higher is kept.
    pub min_stride_s: f64,
    /// The longest stride, s: a longer interval between two contacts is a pause, not a stride.
    pub max_stride_s: f64,
    /// A stride whose length differs from the median of its neighbours' (five either side) by
    /// more than this fraction is left out (a swing missed, or one found where there was none).
    pub stride_tolerance: f64,
    /// A step between two samples longer than this, s, is a gap: a stride over it is left out.
    pub max_gap_s: f64,
    /// The stance phase's peak flexion is sought in the first this-many percent of the cycle,
    /// the swing's in the rest.
    pub stance_split_pct: f64,
    /// Points of each normalised cycle, 0 to 100 % inclusive (101: one per percent).
    pub cycle_points: usize,
    /// How an initial contact is timed: `"gyro"`, where the shank's forward rate falls through
    /// zero; or `"impact"`, the onset of the landing's impact in the shank's accelerometer
    /// within [`Self::impact_search_s`] of that crossing, and the crossing where there is no
    /// clear impact ([`GaitEvents::contact_by_impact`] says which).
    pub contact: ContactRule,
    /// How far either side of the rate's zero crossing the impact is sought, s.
    pub impact_search_s: f64,
    /// The impact must stand out: the largest high-passed accelerometer magnitude in the
    /// search window at least this many times the median over the late swing before it.
    pub impact_min_ratio: f64,
}

/// How [`gait_cycles`] times an initial contact ([`GaitParams::contact`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactRule {
    /// The shank's forward rate falling through zero after the swing.
    #[default]
    Gyro,
    /// The onset of the landing's impact in the shank's accelerometer near that crossing.
    Impact,
}

impl Default for GaitParams {
    fn default() -> Self {
        GaitParams {
            min_swing_rate_rad_s: 1.0,
            swing_fraction: 0.5,
            swing_smoothing_s: 0.1,
            contact_smoothing_s: 0.03,
            min_stride_s: 0.5,
            max_stride_s: 3.0,
            stride_tolerance: 0.4,
            max_gap_s: 0.1,
            stance_split_pct: 40.0,
            cycle_points: 101,
            contact: ContactRule::Gyro,
            impact_search_s: 0.12,
            impact_min_ratio: 4.0,
        }
    }
}

impl GaitParams {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<()> {
        check_positive(&[
            ("min_swing_rate_rad_s", self.min_swing_rate_rad_s),
            ("swing_smoothing_s", self.swing_smoothing_s),
            ("contact_smoothing_s", self.contact_smoothing_s),
            ("min_stride_s", self.min_stride_s),
            ("max_stride_s", self.max_stride_s),
            ("stride_tolerance", self.stride_tolerance),
            ("max_gap_s", self.max_gap_s),
            ("impact_search_s", self.impact_search_s),
            ("impact_min_ratio", self.impact_min_ratio),
        ])?;
        let split = self.stance_split_pct;
        check_ranges(&[
            ("swing_fraction", self.swing_fraction, self.swing_fraction > 0.0 && self.swing_fraction <= 1.0, "in (0, 1]"),
            ("max_stride_s", self.max_stride_s, self.max_stride_s > self.min_stride_s, "greater than min_stride_s"),
            ("stance_split_pct", split, split > 0.0 && split < 100.0, "in (0, 100)"),
            ("cycle_points", self.cycle_points as f64, self.cycle_points >= 2, "at least 2"),
        ])
    }
}

/// The events found in the shank unit's gyro.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GaitEvents {
    /// Times of the swings' peaks (mid-swing), s.
    pub mid_swing_s: Vec<f64>,
    /// The smoothed forward rate at each peak, rad/s.
    pub swing_rate_rad_s: Vec<f64>,
    /// The initial contact after each swing, s; NaN where the rate did not fall through zero
    /// before the next swing (or the recording's end).
    pub contact_s: Vec<f64>,
    /// Per contact, whether the impact timed it ([`ContactRule::Impact`]); false where the
    /// rate's zero crossing did.
    #[serde(default)]
    pub contact_by_impact: Vec<bool>,
}

impl GaitEvents {
    /// The initial contacts found (those after a swing that has one), s.
    pub fn initial_contacts_s(&self) -> Vec<f64> {
        self.contact_s.iter().copied().filter(|t| t.is_finite()).collect()
    }
}

/// One stride of the instrumented leg, from an initial contact to the next, and the knee over it.
///
/// Percentages are of the stride's duration from its first contact. Angles are the knee CSV's
/// (flexion positive, zero at the calibration pose), degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stride {
    /// The initial contact that starts it, s.
    pub start_s: f64,
    /// The next initial contact, s.
    pub end_s: f64,
    /// `end_s − start_s`, s.
    pub duration_s: f64,
    /// The knee at the initial contact, degrees.
    pub knee_contact_deg: f64,
    /// The largest flexion of stance (the loading response), within the first
    /// [`GaitParams::stance_split_pct`] of the cycle, degrees.
    pub stance_peak_deg: f64,
    /// Where it falls, % of the cycle.
    pub stance_peak_pct: f64,
    /// The least flexion between the stance peak and the swing peak (mid- to late stance),
    /// degrees.
    pub stance_min_deg: f64,
    /// Where it falls, % of the cycle.
    pub stance_min_pct: f64,
    /// The largest flexion of swing, after the first [`GaitParams::stance_split_pct`] of the
    /// cycle, degrees.
    pub swing_peak_deg: f64,
    /// Where it falls, % of the cycle.
    pub swing_peak_pct: f64,
    /// The knee's range over the stride (largest less least flexion), degrees.
    pub rom_deg: f64,
    /// The shank's peak forward rate in this stride's swing, rad/s.
    pub swing_rate_rad_s: f64,
    /// The knee at [`GaitParams::cycle_points`] equally spaced points from 0 to 100 % of the
    /// cycle, degrees (linear interpolation between the knee's samples).
    pub cycle_deg: Vec<f64>,
}

/// A stride left out, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RejectedStride {
    /// Its first contact, s.
    pub start_s: f64,
    /// Its end (the next contact, or the next swing when a contact is missing), s.
    pub end_s: f64,
    /// Why it was left out.
    pub reason: String,
}

/// The result of [`gait_cycles`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GaitCycles {
    /// The events the strides were cut at.
    pub events: GaitEvents,
    /// The strides kept, in time order.
    pub strides: Vec<Stride>,
    /// The strides left out, in time order.
    pub rejected: Vec<RejectedStride>,
}

/// Mean and standard deviation (n − 1; 0 for one value) of one stride parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
}

impl MeanSd {
    /// Of a set of values (NaN for both when there are none).
    pub fn of(v: impl IntoIterator<Item = f64>) -> MeanSd {
        let v: Vec<f64> = v.into_iter().collect();
        let n = v.len() as f64;
        if v.is_empty() {
            return MeanSd { mean: f64::NAN, sd: f64::NAN };
        }
        let mean = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
        MeanSd { mean, sd }
    }
}

/// The strides' parameters, mean ± SD, and their mean cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaitSummary {
    /// Strides summarised.
    pub strides: usize,
    /// Stride duration, s.
    pub duration_s: MeanSd,
    /// Cadence, steps per minute (two steps per stride: `120 / duration_s`).
    pub cadence_spm: MeanSd,
    /// [`Stride::knee_contact_deg`].
    pub knee_contact_deg: MeanSd,
    /// [`Stride::stance_peak_deg`].
    pub stance_peak_deg: MeanSd,
    /// [`Stride::stance_min_deg`].
    pub stance_min_deg: MeanSd,
    /// [`Stride::swing_peak_deg`].
    pub swing_peak_deg: MeanSd,
    /// [`Stride::swing_peak_pct`].
    pub swing_peak_pct: MeanSd,
    /// [`Stride::rom_deg`].
    pub rom_deg: MeanSd,
    /// The mean cycle, point by point, degrees.
    pub cycle_mean_deg: Vec<f64>,
    /// Its standard deviation over the strides, point by point, degrees.
    pub cycle_sd_deg: Vec<f64>,
}

/// Mean ± SD of every parameter over `strides` and their mean cycle; `None` when there are none.
pub fn summarize_strides(strides: &[Stride]) -> Option<GaitSummary> {
    let first = strides.first()?;
    let of = |f: &dyn Fn(&Stride) -> f64| MeanSd::of(strides.iter().map(f));
    let points = first.cycle_deg.len();
    let at = |k: usize| MeanSd::of(strides.iter().filter_map(|s| s.cycle_deg.get(k).copied()));
    Some(GaitSummary {
        strides: strides.len(),
        duration_s: of(&|s| s.duration_s),
        cadence_spm: of(&|s| 120.0 / s.duration_s),
        knee_contact_deg: of(&|s| s.knee_contact_deg),
        stance_peak_deg: of(&|s| s.stance_peak_deg),
        stance_min_deg: of(&|s| s.stance_min_deg),
        swing_peak_deg: of(&|s| s.swing_peak_deg),
        swing_peak_pct: of(&|s| s.swing_peak_pct),
        rom_deg: of(&|s| s.rom_deg),
        cycle_mean_deg: (0..points).map(|k| at(k).mean).collect(),
        cycle_sd_deg: (0..points).map(|k| at(k).sd).collect(),
    })
}

/// Whether strides look like gait cut at its initial contacts: in walking and running the
/// knee's largest flexion comes in swing, at 60–80 % of the cycle, above the stance's peak.
/// When fewer than half the strides have their largest flexion within 50–90 % of the cycle,
/// the contacts are elsewhere: most often a hinge axis of the wrong sign (a calibration from
/// another unit, or edited by hand), or a movement that is not gait. `None` when they look
/// right (or there are none), else what is wrong.
pub fn implausible_cycle(strides: &[Stride]) -> Option<String> {
    let inside = strides.iter().filter(|s| (50.0..=90.0).contains(&s.swing_peak_pct) && s.swing_peak_deg > s.stance_peak_deg).count();
    (2 * inside < strides.len()).then(|| {
        format!(
            "the knee's largest flexion comes within 50–90 % of the cycle in {inside} of {} strides, where gait has it at 60–80 %: the contacts are not at the heel strikes (is the calibration this shank unit's, its hinge axis pointing to the subject's left? is the movement gait?)",
            strides.len()
        )
    })
}

/// The strides CSV's header (`kneel gait -o`), without its newline.
pub const STRIDES_CSV_HEADER: &str = "stride,start_s,end_s,duration_s,cadence_spm,knee_contact_deg,stance_peak_deg,stance_peak_pct,stance_min_deg,stance_min_pct,swing_peak_deg,swing_peak_pct,rom_deg,swing_rate_rad_s";

fn num(x: f64, decimals: usize) -> String {
    if x.is_finite() { crate::Fixed(x, decimals).to_string() } else { String::new() }
}

/// The strides CSV ([`STRIDES_CSV_HEADER`]): one row per stride, numbered from 1; times to the
/// microsecond, angles to 4 decimals, percentages to 2, cadence (`120 / duration_s`, steps per
/// minute) to 3; a NaN is an empty cell.
pub fn write_strides_csv(w: &mut dyn std::io::Write, strides: &[Stride]) -> std::io::Result<()> {
    let mut text = format!("{STRIDES_CSV_HEADER}\n");
    for (k, s) in strides.iter().enumerate() {
        let cells = [
            num(s.start_s, 6),
            num(s.end_s, 6),
            num(s.duration_s, 6),
            num(120.0 / s.duration_s, 3),
            num(s.knee_contact_deg, 4),
            num(s.stance_peak_deg, 4),
            num(s.stance_peak_pct, 2),
            num(s.stance_min_deg, 4),
            num(s.stance_min_pct, 2),
            num(s.swing_peak_deg, 4),
            num(s.swing_peak_pct, 2),
            num(s.rom_deg, 4),
            num(s.swing_rate_rad_s, 4),
        ];
        text += &format!("{},{}\n", k + 1, cells.join(","));
    }
    w.write_all(text.as_bytes())
}

/// The column name of point `q` of `n` of the cycle: `p` and its percent (`p0` … `p100` for
/// 101 points; `p2.5` where it falls between whole percents).
fn point_name(q: usize, n: usize) -> String {
    let pct = 100.0 * q as f64 / (n - 1) as f64;
    let mut s = format!("{pct:.3}");
    while s.ends_with('0') {
        s.pop();
    }
    if s.ends_with('.') {
        s.pop();
    }
    format!("p{s}")
}

/// The cycles CSV (`kneel gait --cycles`): `stride,start_s,duration_s` and the knee at each
/// point of the stride's normalised cycle (`p0` … `p100`), degrees to 4 decimals, a row per
/// stride.
pub fn write_cycles_csv(w: &mut dyn std::io::Write, strides: &[Stride]) -> std::io::Result<()> {
    let n = strides.first().map_or(0, |s| s.cycle_deg.len());
    let mut text = String::from("stride,start_s,duration_s");
    for q in 0..n {
        text += ",";
        text += &point_name(q, n);
    }
    text.push('\n');
    for (k, s) in strides.iter().enumerate() {
        text += &format!("{},{},{}", k + 1, num(s.start_s, 6), num(s.duration_s, 6));
        for v in &s.cycle_deg {
            text.push(',');
            text += &num(*v, 4);
        }
        text.push('\n');
    }
    w.write_all(text.as_bytes())
}

/// The shank unit's samples that [`gait_cycles`] finds the contacts in.
#[derive(Debug, Clone, Copy)]
pub struct ShankSeries<'a> {
    /// Sample times, s, strictly increasing.
    pub t_s: &'a [f64],
    /// Angular rate, rad/s, sensor frame.
    pub gyro_rad_s: &'a [[f64; 3]],
    /// Specific force, m/s², sensor frame (needed by [`ContactRule::Impact`] only).
    pub accel_m_s2: Option<&'a [[f64; 3]]>,
}

impl<'a> ShankSeries<'a> {
    /// The gyro alone.
    pub fn new(t_s: &'a [f64], gyro_rad_s: &'a [[f64; 3]]) -> Self {
        ShankSeries { t_s, gyro_rad_s, accel_m_s2: None }
    }

    /// With the accelerometer.
    pub fn with_accel(self, accel_m_s2: &'a [[f64; 3]]) -> Self {
        ShankSeries { accel_m_s2: Some(accel_m_s2), ..self }
    }

    fn check(&self, p: &GaitParams) -> Result<()> {
        let n = self.t_s.len();
        if self.gyro_rad_s.len() != n {
            return Err(Error::LengthMismatch { what: "shank gyro".into(), expected: n, found: self.gyro_rad_s.len() });
        }
        match self.accel_m_s2 {
            Some(a) if a.len() != n => return Err(Error::LengthMismatch { what: "shank accelerometer".into(), expected: n, found: a.len() }),
            None if p.contact == ContactRule::Impact => {
                return Err(Error::InvalidParameter {
                    name: "contact".into(),
                    found: f64::NAN,
                    expected: "\"gyro\" without the shank's accelerometer (\"impact\" times the contacts by it)".into(),
                });
            }
            _ => {}
        }
        check_time_axis(Segment::Shank, self.t_s)
    }

    fn range(&self, r: std::ops::Range<usize>) -> ShankSeries<'a> {
        ShankSeries { t_s: &self.t_s[r.clone()], gyro_rad_s: &self.gyro_rad_s[r.clone()], accel_m_s2: self.accel_m_s2.map(|a| &a[r]) }
    }
}

/// The knee series that [`gait_cycles`] cuts into strides.
#[derive(Debug, Clone, Copy)]
pub struct KneeSeries<'a> {
    /// Sample times, s, strictly increasing, on the shank unit's time base.
    pub t_s: &'a [f64],
    /// The knee angle, degrees.
    pub knee_deg: &'a [f64],
    /// Per sample, whether it is a measurement (`false`: the estimator held its previous value
    /// over an invalid input); `None` when every sample is.
    pub valid: Option<&'a [bool]>,
}

/// The shank's forward rate `−h2·ω` per sample (NaN where a gyro component is not finite).
fn forward_rate(gyro: &[[f64; 3]], h: [f64; 3]) -> Vec<f64> {
    gyro.iter()
        .map(|w| {
            let s = -(h[0] * w[0] + h[1] * w[1] + h[2] * w[2]);
            if s.is_finite() { s } else { f64::NAN }
        })
        .collect()
}

/// Centred moving average over `width_s` of time (samples within ±width/2 of each one, NaN
/// samples left out; NaN where none is left).
fn smooth(t: &[f64], x: &[f64], width_s: f64) -> Vec<f64> {
    let n = t.len();
    // Prefix sums of the finite values and of their count.
    let mut sum = vec![0.0; n + 1];
    let mut cnt = vec![0usize; n + 1];
    for i in 0..n {
        let ok = x[i].is_finite();
        sum[i + 1] = sum[i] + if ok { x[i] } else { 0.0 };
        cnt[i + 1] = cnt[i] + usize::from(ok);
    }
    let half = 0.5 * width_s;
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        while t[i] - t[lo] > half {
            lo += 1;
        }
        while hi < n && t[hi] - t[i] <= half {
            hi += 1;
        }
        let c = cnt[hi] - cnt[lo];
        out.push(if c > 0 { (sum[hi] - sum[lo]) / c as f64 } else { f64::NAN });
    }
    out
}

/// For every sample, the largest value of `x` within ±`half_s` of it (NaN ignored), by a
/// monotonic deque.
fn window_max(t: &[f64], x: &[f64], half_s: f64) -> Vec<f64> {
    let n = t.len();
    let mut out = vec![f64::NAN; n];
    let mut dq: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
    let mut hi = 0usize;
    for i in 0..n {
        while hi < n && t[hi] - t[i] <= half_s {
            if x[hi].is_finite() {
                while dq.back().is_some_and(|&b| x[b] <= x[hi]) {
                    dq.pop_back();
                }
                dq.push_back(hi);
            }
            hi += 1;
        }
        while dq.front().is_some_and(|&f| t[i] - t[f] > half_s) {
            dq.pop_front();
        }
        if let Some(&f) = dq.front() {
            out[i] = x[f];
        }
    }
    out
}

fn unit_axis(h: [f64; 3]) -> Result<[f64; 3]> {
    let n = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    if !(n.is_finite() && n > 0.0) {
        return Err(Error::DegenerateVector { what: "hinge axis in the shank frame (h2)".into(), found: h });
    }
    Ok([h[0] / n, h[1] / n, h[2] / n])
}

/// The swings and the initial contacts in the shank unit's samples (module docs):
/// `hinge_shank` the calibration's `h2`.
pub fn gait_events(shank: &ShankSeries<'_>, hinge_shank: [f64; 3], p: &GaitParams) -> Result<GaitEvents> {
    p.validate()?;
    shank.check(p)?;
    let h = unit_axis(hinge_shank)?;
    let s = forward_rate(shank.gyro_rad_s, h);
    Ok(events_of(shank, &s, p))
}

/// The high-passed magnitude of the accelerometer: each sample less the mean of its
/// neighbours within ±15 ms (the impact's ringing stands out of the swing's slower motion).
fn impact_signal(t: &[f64], a: &[[f64; 3]]) -> Vec<f64> {
    let comp: Vec<Vec<f64>> = (0..3).map(|k| smooth(t, &a.iter().map(|v| v[k]).collect::<Vec<_>>(), IMPACT_HIGHPASS_S)).collect();
    (0..t.len())
        .map(|i| {
            let d = [a[i][0] - comp[0][i], a[i][1] - comp[1][i], a[i][2] - comp[2][i]];
            let m = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if m.is_finite() { m } else { f64::NAN }
        })
        .collect()
}

/// The width of [`impact_signal`]'s moving average, s (three samples at 100 Hz).
const IMPACT_HIGHPASS_S: f64 = 0.03;
/// The late swing before the search window, where the impact signal's floor is measured, s.
const IMPACT_FLOOR_S: f64 = 0.25;

/// The impact's onset near a rate crossing at `zc` (between the swing at sample `lo` and the
/// next at `hi`): the first sample whose impact signal reaches half the window's largest, when
/// that stands out of the late swing; the contact is half a sample before it (the impact came
/// between the two samples).
fn impact_onset(t: &[f64], imp: &[f64], zc: f64, lo: usize, hi: usize, p: &GaitParams) -> Option<f64> {
    let a = t.partition_point(|&x| x < zc - p.impact_search_s).max(lo + 1);
    let b = t.partition_point(|&x| x <= zc + p.impact_search_s).min(hi);
    let f = t.partition_point(|&x| x < zc - p.impact_search_s - IMPACT_FLOOR_S).max(lo);
    if a >= b || f >= a {
        return None;
    }
    let peak = imp[a..b].iter().copied().filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, f64::max);
    let floor = median(imp[f..a].iter().copied().filter(|v| v.is_finite()).collect());
    if !(peak.is_finite() && floor.is_finite() && peak >= p.impact_min_ratio * floor && peak > 0.0) {
        return None;
    }
    let i = (a..b).find(|&i| imp[i] >= 0.5 * peak)?;
    Some(t[i] - 0.5 * (t[i] - t[i - 1]))
}

fn events_of(shank: &ShankSeries<'_>, s: &[f64], p: &GaitParams) -> GaitEvents {
    let t = shank.t_s;
    let n = t.len();
    let imp = match (p.contact, shank.accel_m_s2) {
        (ContactRule::Impact, Some(a)) => Some(impact_signal(t, a)),
        _ => None,
    };
    let sw = smooth(t, s, p.swing_smoothing_s);
    let sc = smooth(t, s, p.contact_smoothing_s);
    let near = window_max(t, &sw, 0.5 * p.min_stride_s);
    let wide = window_max(t, &sw, p.max_stride_s);
    let mut peaks: Vec<usize> = Vec::new();
    for i in 0..n {
        let v = sw[i];
        // The first sample of a plateau is the peak; a later equal one is not.
        if v >= p.min_swing_rate_rad_s && v >= near[i] && v >= p.swing_fraction * wide[i] && peaks.last().is_none_or(|&j| t[i] - t[j] > 0.5 * p.min_stride_s) {
            peaks.push(i);
        }
    }
    let mut ev = GaitEvents::default();
    for (k, &i) in peaks.iter().enumerate() {
        let end = peaks.get(k + 1).copied().unwrap_or(n);
        let mut contact = f64::NAN;
        let mut prev = i;
        for j in i + 1..end {
            if !sc[j].is_finite() {
                continue;
            }
            if sc[j] <= 0.0 {
                let (a, b) = (sc[prev], sc[j]);
                let f = if a > b { a / (a - b) } else { 1.0 };
                contact = t[prev] + f * (t[j] - t[prev]);
                break;
            }
            prev = j;
        }
        let by_impact = match &imp {
            Some(imp) if contact.is_finite() => impact_onset(t, imp, contact, i, end, p),
            _ => None,
        };
        ev.mid_swing_s.push(t[i]);
        ev.swing_rate_rad_s.push(sw[i]);
        ev.contact_s.push(by_impact.unwrap_or(contact));
        ev.contact_by_impact.push(by_impact.is_some());
    }
    ev
}

/// Linear interpolation of `(t, v)` at `x` (inside `t`'s span), from the index `i` with
/// `t[i] ≤ x` found by the caller.
fn lerp_at(t: &[f64], v: &[f64], i: usize, x: f64) -> f64 {
    if i + 1 >= t.len() || x <= t[i] {
        return v[i];
    }
    let f = (x - t[i]) / (t[i + 1] - t[i]);
    v[i] + f * (v[i + 1] - v[i])
}

/// The largest step between consecutive shank samples over `[a, b]` and whether a sample's rate
/// there is missing.
fn shank_gap(t: &[f64], s: &[f64], a: f64, b: f64) -> (f64, bool) {
    let i0 = t.partition_point(|&x| x < a).saturating_sub(1);
    let i1 = t.partition_point(|&x| x <= b).min(t.len() - 1);
    let mut gap: f64 = 0.0;
    let mut missing = false;
    for i in i0..=i1 {
        if i > i0 {
            gap = gap.max(t[i] - t[i - 1]);
        }
        missing |= !s[i].is_finite();
    }
    (gap, missing)
}

/// Cut a stride `[a, b]` out of the knee series: its parameters, or why it cannot be.
fn stride_of(k: &KneeSeries<'_>, a: f64, b: f64, rate: f64, p: &GaitParams) -> std::result::Result<Stride, String> {
    let t = k.t_s;
    let (first, last) = (t[0], t[t.len() - 1]);
    if a < first || b > last {
        return Err(format!("the knee series ({first:.2}–{last:.2} s) does not cover it"));
    }
    let i0 = t.partition_point(|&x| x <= a) - 1;
    let i1 = t.partition_point(|&x| x < b).min(t.len() - 1);
    for i in i0..=i1 {
        if !k.knee_deg[i].is_finite() {
            return Err(format!("the knee is not finite at {:.3} s", t[i]));
        }
        if k.valid.is_some_and(|v| !v[i]) {
            return Err(format!("the knee was held over an invalid input at {:.3} s", t[i]));
        }
        if i > i0 && t[i] - t[i - 1] > p.max_gap_s {
            return Err(format!("the knee has a gap of {:.3} s at {:.3} s", t[i] - t[i - 1], t[i - 1]));
        }
    }
    let dur = b - a;
    let pct = |x: f64| 100.0 * (x - a) / dur;
    // The stride's knee samples with the two ends interpolated.
    let mut pts: Vec<(f64, f64)> = Vec::with_capacity(i1 - i0 + 2);
    pts.push((a, lerp_at(t, k.knee_deg, i0, a)));
    pts.extend((i0 + 1..=i1).map(|i| (t[i], k.knee_deg[i])).filter(|&(x, _)| x > a && x < b));
    let end_i = t.partition_point(|&x| x <= b).saturating_sub(1);
    pts.push((b, lerp_at(t, k.knee_deg, end_i, b)));
    let split = a + dur * p.stance_split_pct / 100.0;
    let argmax = |it: &mut dyn Iterator<Item = (usize, &(f64, f64))>| it.fold(None::<(usize, f64)>, |m, (i, &(_, v))| if m.is_none_or(|(_, mv)| v > mv) { Some((i, v)) } else { m });
    let stance = argmax(&mut pts.iter().enumerate().filter(|(_, q)| q.0 <= split));
    let swing = argmax(&mut pts.iter().enumerate().filter(|(_, q)| q.0 >= split));
    let (Some((si, sv)), Some((wi, wv))) = (stance, swing) else {
        return Err("too few knee samples in it".into());
    };
    let (mi, mv) = pts[si..=wi].iter().enumerate().fold((si, pts[si].1), |m, (j, &(_, v))| if v < m.1 { (si + j, v) } else { m });
    let (lo, hi) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, v)| (lo.min(v), hi.max(v)));
    let n = p.cycle_points;
    let mut cycle = Vec::with_capacity(n);
    let mut j = 0usize;
    for q in 0..n {
        let x = a + dur * q as f64 / (n - 1) as f64;
        while j + 1 < pts.len() - 1 && pts[j + 1].0 <= x {
            j += 1;
        }
        let (ta, va) = pts[j];
        let (tb, vb) = pts[(j + 1).min(pts.len() - 1)];
        cycle.push(if tb > ta { va + (x - ta).clamp(0.0, tb - ta) / (tb - ta) * (vb - va) } else { va });
    }
    Ok(Stride {
        start_s: a,
        end_s: b,
        duration_s: dur,
        knee_contact_deg: pts[0].1,
        stance_peak_deg: sv,
        stance_peak_pct: pct(pts[si].0),
        stance_min_deg: mv,
        stance_min_pct: pct(pts[mi].0),
        swing_peak_deg: wv,
        swing_peak_pct: pct(pts[wi].0),
        rom_deg: hi - lo,
        swing_rate_rad_s: rate,
        cycle_deg: cycle,
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The instrumented leg's strides and the knee over each (module docs).
///
/// `shank_t_s` and `shank_gyro_rad_s` are the shank unit's samples, `hinge_shank` the
/// calibration's `h2`; `knee` the knee angle on the same time base (the knee CSV of the same
/// recording; spans that barely overlap are [`Error::NotOneTimeBase`]). A recording without
/// swings gives no strides, not an error.
pub fn gait_cycles(shank: &ShankSeries<'_>, hinge_shank: [f64; 3], knee: &KneeSeries<'_>, p: &GaitParams) -> Result<GaitCycles> {
    p.validate()?;
    check_knee(knee)?;
    shank.check(p)?;
    check_time_base(knee.t_s, shank.t_s)?;
    let shank_t_s = shank.t_s;
    let h = unit_axis(hinge_shank)?;
    let s = forward_rate(shank.gyro_rad_s, h);
    let events = events_of(shank, &s, p);
    let mut out = GaitCycles { events, ..GaitCycles::default() };
    if knee.t_s.is_empty() || shank_t_s.is_empty() {
        return Ok(out);
    }
    let ev = &out.events;
    // Candidate strides: contact k to contact k + 1 (swing k + 1 lies between them).
    let mut cands: Vec<Candidate> = Vec::new();
    for k in 0..ev.mid_swing_s.len().saturating_sub(1) {
        let (a, b) = (ev.contact_s[k], ev.contact_s[k + 1]);
        let rate = ev.swing_rate_rad_s[k + 1];
        if !a.is_finite() {
            continue; // no contact after swing k: nothing starts here
        }
        if !b.is_finite() {
            let why = match ev.mid_swing_s.get(k + 2) {
                Some(&end) => (end, "the next contact was not found (the rate did not fall through zero after the swing)"),
                None => (shank_t_s[shank_t_s.len() - 1], RECORDING_ENDS),
            };
            cands.push((a, why.0, rate, Some(why.1.into())));
            continue;
        }
        let why = duration_check(b - a, p).or_else(|| {
            let (gap, missing) = shank_gap(shank_t_s, &s, a, b);
            if missing {
                Some("a shank gyro sample in it is missing".into())
            } else if gap > p.max_gap_s {
                Some(format!("the shank's samples have a gap of {gap:.3} s in it"))
            } else {
                None
            }
        });
        cands.push((a, b, rate, why));
    }
    let (strides, rejected) = cut(&cands, knee, p);
    out.strides = strides;
    out.rejected = rejected;
    Ok(out)
}

/// Why the last stride of a recording is left out.
const RECORDING_ENDS: &str = "the recording ends before the next contact";

/// Candidate strides `(start, end, swing rate, why not)` checked against their neighbours'
/// length, then cut out of the knee series.
type Candidate = (f64, f64, f64, Option<String>);

fn cut(cands: &[Candidate], knee: &KneeSeries<'_>, p: &GaitParams) -> (Vec<Stride>, Vec<RejectedStride>) {
    let (mut strides, mut rejected) = (Vec::new(), Vec::new());
    let durs: Vec<Option<f64>> = cands.iter().map(|c| c.3.is_none().then_some(c.1 - c.0)).collect();
    for (i, c) in cands.iter().enumerate() {
        let (a, b, rate) = (c.0, c.1, c.2);
        let mut why = c.3.clone();
        if why.is_none() {
            let lo = i.saturating_sub(5);
            let hi = (i + 6).min(cands.len());
            let around: Vec<f64> = (lo..hi).filter(|&j| j != i).filter_map(|j| durs[j]).collect();
            if around.len() >= 2 {
                let m = median(around);
                let dur = b - a;
                if (dur - m).abs() > p.stride_tolerance * m {
                    why = Some(format!("{dur:.3} s is far from its neighbours' {m:.3} s (stride_tolerance {})", p.stride_tolerance));
                }
            }
        }
        let result = match why {
            Some(w) => Err(w),
            None => stride_of(knee, a, b, rate, p),
        };
        match result {
            Ok(stride) => strides.push(stride),
            Err(reason) => rejected.push(RejectedStride { start_s: a, end_s: b, reason }),
        }
    }
    (strides, rejected)
}

fn duration_check(dur: f64, p: &GaitParams) -> Option<String> {
    if dur < p.min_stride_s {
        Some(format!("{dur:.3} s is shorter than min_stride_s = {} s", p.min_stride_s))
    } else if dur > p.max_stride_s {
        Some(format!("{dur:.3} s is longer than max_stride_s = {} s (a pause?)", p.max_stride_s))
    } else {
        None
    }
}

/// The knee series and the shank's samples on one time base: their spans overlap by at least
/// half the knee's (a raw log decoded alone, on its unit's own clock, or the wrong file, does
/// not). Empty series pass.
fn check_time_base(knee_t: &[f64], shank_t: &[f64]) -> Result<()> {
    let (Some(&a0), Some(&a1), Some(&b0), Some(&b1)) = (knee_t.first(), knee_t.last(), shank_t.first(), shank_t.last()) else {
        return Ok(());
    };
    let overlap = (a1.min(b1) - a0.max(b0)).max(0.0);
    if overlap < 0.5 * (a1 - a0) {
        return Err(Error::NotOneTimeBase { knee_s: [a0, a1], shank_s: [b0, b1] });
    }
    Ok(())
}

fn check_knee(knee: &KneeSeries<'_>) -> Result<()> {
    if knee.knee_deg.len() != knee.t_s.len() {
        return Err(Error::LengthMismatch { what: "knee angle".into(), expected: knee.t_s.len(), found: knee.knee_deg.len() });
    }
    if let Some(v) = knee.valid.filter(|v| v.len() != knee.t_s.len()) {
        return Err(Error::LengthMismatch { what: "knee validity".into(), expected: knee.t_s.len(), found: v.len() });
    }
    check_time_axis(Segment::Shank, knee.t_s).map_err(|e| match e {
        Error::NonMonotonicTime { index, t_s, previous_s, .. } => Error::InvalidParameter {
            name: format!("knee time at sample {index}"),
            found: t_s,
            expected: format!("after the previous sample's {previous_s} s (strictly increasing)"),
        },
        other => other,
    })
}

/// The strides between initial contacts found elsewhere (a foot switch, a force plate, another
/// detector): consecutive contacts make a stride, kept or left out by the same rules as in
/// [`gait_cycles`] (length, neighbours, the knee's coverage and validity). `contacts_s` must be
/// increasing; their strides' `swing_rate_rad_s` is NaN.
pub fn strides_from_contacts(contacts_s: &[f64], knee: &KneeSeries<'_>, p: &GaitParams) -> Result<(Vec<Stride>, Vec<RejectedStride>)> {
    p.validate()?;
    check_knee(knee)?;
    for (i, w) in contacts_s.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]) {
            return Err(Error::InvalidParameter {
                name: format!("contact {}", i + 1),
                found: w[1],
                expected: format!("finite and after contact {i} at {} s", w[0]),
            });
        }
    }
    if knee.t_s.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let cands: Vec<Candidate> = contacts_s.windows(2).map(|w| (w[0], w[1], f64::NAN, duration_check(w[1] - w[0], p))).collect();
    Ok(cut(&cands, knee, p))
}

/// [`gait_cycles`] over a recording calibrated again part-way through: part `k` runs from
/// `parts[k].0` (s; the first from the recording's start) to the next part's start, with its
/// own hinge axis `parts[k].1` (a unit strapped on again turns the axis in its frame). Each
/// part's strides are cut within it; the events, strides and rejections are joined in time
/// order. One part is [`gait_cycles`] itself.
pub fn gait_cycles_in_parts(shank: &ShankSeries<'_>, parts: &[(f64, [f64; 3])], knee: &KneeSeries<'_>, p: &GaitParams) -> Result<GaitCycles> {
    let Some(first) = parts.first() else {
        return Err(Error::BadWindows("gait cycles: no calibration part given".into()));
    };
    if parts.len() == 1 {
        return gait_cycles(shank, first.1, knee, p);
    }
    p.validate()?;
    shank.check(p)?;
    check_knee(knee)?;
    let mut out = GaitCycles::default();
    for (k, &(start, h)) in parts.iter().enumerate() {
        let lo = if k == 0 { f64::NEG_INFINITY } else { start };
        let hi = parts.get(k + 1).map_or(f64::INFINITY, |q| q.0);
        let range = |t: &[f64]| t.partition_point(|&x| x < lo)..t.partition_point(|&x| x < hi);
        let (rs, rk) = (range(shank.t_s), range(knee.t_s));
        let sub = KneeSeries { t_s: &knee.t_s[rk.clone()], knee_deg: &knee.knee_deg[rk.clone()], valid: knee.valid.map(|v| &v[rk]) };
        let c = gait_cycles(&shank.range(rs), h, &sub, p)?;
        out.events.mid_swing_s.extend(c.events.mid_swing_s);
        out.events.swing_rate_rad_s.extend(c.events.swing_rate_rad_s);
        out.events.contact_s.extend(c.events.contact_s);
        out.events.contact_by_impact.extend(c.events.contact_by_impact);
        out.strides.extend(c.strides);
        let end = c.rejected.iter().map(|r| RejectedStride {
            reason: if hi.is_finite() && r.reason == RECORDING_ENDS { format!("the next contact falls after {hi} s, where the next calibration starts") } else { r.reason.clone() },
            ..r.clone()
        });
        out.rejected.extend(end);
    }
    Ok(out)
}

/// The text of a batch's `gait.json`: [`gait_report_json`], pretty-printed, with a newline.
pub fn gait_report_text(c: &GaitCycles, p: &GaitParams) -> String {
    let mut text = serde_json::to_string_pretty(&gait_report_json(c, p)).unwrap_or_default();
    text.push('\n');
    text
}

/// The gait report of `kneel gait --json` and of a batch's `gait.json`: the parameters, the
/// summary (null without strides), [`implausible_cycle`]'s warning (or null), every stride
/// (without its cycle), the strides left out with their reasons, and the events.
pub fn gait_report_json(c: &GaitCycles, p: &GaitParams) -> serde_json::Value {
    let strides: Vec<serde_json::Value> = c
        .strides
        .iter()
        .map(|s| {
            let mut v = serde_json::to_value(s).unwrap_or_default();
            if let Some(o) = v.as_object_mut() {
                o.remove("cycle_deg");
            }
            v
        })
        .collect();
    serde_json::json!({
        "params": p,
        "summary": summarize_strides(&c.strides),
        "warning": implausible_cycle(&c.strides),
        "strides": strides,
        "rejected": c.rejected,
        "events": c.events,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic gait: stride period `period`, the shank's forward rate a swing bump at 70 %
    /// of the cycle and a small stance wave, crossing zero downwards exactly at every contact
    /// (phase 0), about the axis `h`; the knee a stance bump (15° at 15 %) and a swing bump
    /// (60° at 72 %).
    struct Gait {
        t: Vec<f64>,
        gyro: Vec<[f64; 3]>,
        knee: Vec<f64>,
        contacts: Vec<f64>,
    }

    fn rate(phase: f64, amp: f64) -> f64 {
        // A von Mises swing bump at 70 % less its value at the contact, so that the rate falls
        // through zero at phase 0; a stance wave that keeps it negative after the contact.
        let x = phase.rem_euclid(1.0);
        let tau = std::f64::consts::TAU;
        let vm = |x: f64| (8.0 * ((tau * (x - 0.7)).cos() - 1.0)).exp();
        let stance = -0.3 * amp * (tau * x).sin() * (10.0 * ((tau * (x - 0.1)).cos() - 1.0)).exp();
        amp * (vm(x) - vm(0.0)) + stance
    }

    fn knee_at(phase: f64) -> f64 {
        let x = phase.rem_euclid(1.0);
        let vm = |c: f64, k: f64| (k * ((std::f64::consts::TAU * (x - c)).cos() - 1.0)).exp();
        5.0 + 15.0 * vm(0.15, 14.0) + 60.0 * vm(0.72, 12.0)
    }

    fn gait(period: f64, fs: f64, seconds: f64, h: [f64; 3]) -> Gait {
        let n = (seconds * fs) as usize;
        let (mut t, mut gyro, mut knee) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            let ti = i as f64 / fs;
            let phase = ti / period;
            let s = rate(phase, 5.0);
            // ω = −s·h plus a rate off the axis.
            let off = 0.3 * (ti * 3.1).sin();
            let perp = [h[1], -h[0], 0.0];
            let pn = (perp[0] * perp[0] + perp[1] * perp[1]).sqrt().max(1e-12);
            gyro.push([0, 1, 2].map(|k| -s * h[k] + off * perp[k] / pn));
            t.push(ti);
            knee.push(knee_at(phase));
        }
        let contacts = (1..).map(|k| k as f64 * period).take_while(|&c| c < seconds).collect();
        Gait { t, gyro, knee, contacts }
    }

    trait Bits {
        fn map_bits(&self) -> Vec<u64>;
    }
    impl Bits for Vec<f64> {
        fn map_bits(&self) -> Vec<u64> {
            self.iter().map(|v| v.to_bits()).collect()
        }
    }

    fn series(g: &Gait) -> KneeSeries<'_> {
        KneeSeries { t_s: &g.t, knee_deg: &g.knee, valid: None }
    }

    #[test]
    fn contacts_and_strides_of_a_synthetic_gait() {
        let h = [0.0, 0.6, 0.8];
        let g = gait(1.1, 100.0, 30.0, h);
        let p = GaitParams::default();
        let c = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &series(&g), &p).unwrap();
        let ics = c.events.initial_contacts_s();
        // The rate does not fall through zero before the first swing: contacts from 1.1 s on.
        assert_eq!(ics.len(), g.contacts.len(), "{ics:?}");
        for (a, b) in ics.iter().zip(&g.contacts) {
            // The 30-ms average of a rate falling through zero shifts the crossing a little.
            assert!((a - b).abs() < 0.005, "contact {a} vs {b}");
        }
        assert_eq!(c.strides.len(), ics.len() - 1);
        assert!(c.rejected.is_empty(), "{:?}", c.rejected);
        for s in &c.strides {
            assert!((s.duration_s - 1.1).abs() < 0.005);
            assert!((s.swing_peak_deg - knee_at(0.72)).abs() < 0.1, "{}", s.swing_peak_deg);
            assert!((s.swing_peak_pct - 72.0).abs() < 1.0, "{}", s.swing_peak_pct);
            assert!((s.stance_peak_pct - 15.0).abs() < 1.5, "{}", s.stance_peak_pct);
            assert!((s.knee_contact_deg - knee_at(0.0)).abs() < 0.2);
            assert_eq!(s.cycle_deg.len(), 101);
            for (q, v) in s.cycle_deg.iter().enumerate() {
                assert!((v - knee_at(q as f64 / 100.0 + (s.start_s - 1.1 * (s.start_s / 1.1).round()) / 1.1)).abs() < 0.8, "point {q}: {v}");
            }
            let lo = (0..1000).map(|k| knee_at(k as f64 / 1000.0)).fold(f64::INFINITY, f64::min);
            assert!((s.rom_deg - (knee_at(0.72) - lo)).abs() < 0.2);
        }
        let sum = summarize_strides(&c.strides).unwrap();
        assert!((sum.cadence_spm.mean - 120.0 / 1.1).abs() < 0.5);
        assert!(sum.duration_s.sd < 0.005);
        assert_eq!(sum.cycle_mean_deg.len(), 101);
    }

    #[test]
    fn the_axis_sign_matters_and_its_length_does_not() {
        let h = [0.0, 1.0, 0.0];
        let g = gait(1.0, 100.0, 12.0, h);
        let p = GaitParams::default();
        let long = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), [0.0, 3.0, 0.0], &series(&g), &p).unwrap();
        let unit = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &series(&g), &p).unwrap();
        assert_eq!(long.strides, unit.strides);
        assert_eq!(long.events.mid_swing_s, unit.events.mid_swing_s);
        assert_eq!(long.events.contact_s.map_bits(), unit.events.contact_s.map_bits());
        // The wrong sign makes the stance wave the "swing": the contacts land elsewhere.
        let flipped = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), [0.0, -1.0, 0.0], &series(&g), &p).unwrap();
        let ok = flipped.events.initial_contacts_s().iter().filter(|&&a| g.contacts.iter().any(|b| (a - b).abs() < 0.02)).count();
        assert_eq!(ok, 0, "{:?}", flipped.events);
        // Contacts half a stride off put the swing's peak at 22 % of the cycle: the strides
        // say so.
        assert!(implausible_cycle(&unit.strides).is_none());
        let off: Vec<f64> = g.contacts.iter().map(|c| c + 0.5).collect();
        let (wrong, _) = strides_from_contacts(&off, &series(&g), &p).unwrap();
        assert!(wrong.len() >= 9);
        let w = implausible_cycle(&wrong).unwrap();
        assert!(w.contains(&format!("in 0 of {} strides", wrong.len())), "{w}");
    }

    #[test]
    fn standing_has_no_strides() {
        let n = 1000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let gyro = vec![[0.01, -0.02, 0.005]; n];
        let knee = vec![1.0; n];
        let c = gait_cycles(&ShankSeries::new(&t, &gyro), [0.0, 1.0, 0.0], &KneeSeries { t_s: &t, knee_deg: &knee, valid: None }, &GaitParams::default()).unwrap();
        assert!(c.events.mid_swing_s.is_empty() && c.strides.is_empty() && c.rejected.is_empty());
        assert!(summarize_strides(&c.strides).is_none());
    }

    #[test]
    fn strides_over_gaps_pauses_and_invalid_knee_samples_are_left_out_with_a_reason() {
        let h = [0.0, 1.0, 0.0];
        let mut g = gait(1.0, 100.0, 20.0, h);
        // A missing gyro sample in the stride from 5 s, a gap in the one from 10 s (shank and
        // knee), an invalid knee sample in the one from 14 s.
        g.gyro[550] = [f64::NAN, 0.0, 0.0];
        let keep: Vec<usize> = (0..g.t.len()).filter(|&i| !(1040..1060).contains(&i)).collect();
        let t: Vec<f64> = keep.iter().map(|&i| g.t[i]).collect();
        let gyro: Vec<[f64; 3]> = keep.iter().map(|&i| g.gyro[i]).collect();
        let knee: Vec<f64> = keep.iter().map(|&i| g.knee[i]).collect();
        let mut valid = vec![true; t.len()];
        let i14 = t.partition_point(|&x| x < 14.5);
        valid[i14] = false;
        let c = gait_cycles(&ShankSeries::new(&t, &gyro), h, &KneeSeries { t_s: &t, knee_deg: &knee, valid: Some(&valid) }, &GaitParams::default()).unwrap();
        let reason = |at: f64| c.rejected.iter().find(|r| (r.start_s - at).abs() < 0.02).map(|r| r.reason.clone());
        assert!(reason(5.0).is_some_and(|r| r.contains("missing")), "{:?}", c.rejected);
        assert!(reason(10.0).is_some_and(|r| r.contains("gap")), "{:?}", c.rejected);
        assert!(reason(14.0).is_some_and(|r| r.contains("invalid")), "{:?}", c.rejected);
        // The last swing's contact falls after the recording's end.
        assert!(c.rejected.last().is_some_and(|r| r.reason.contains("recording ends")), "{:?}", c.rejected);
        assert_eq!(c.rejected.len(), 4, "{:?}", c.rejected);
        assert_eq!(c.strides.len() + 3, c.events.initial_contacts_s().len() - 1);
        // A pause: no swing for 4 s.
        let mut g = gait(1.0, 100.0, 20.0, h);
        for w in &mut g.gyro[800..1200] {
            *w = [0.0; 3];
        }
        let c = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &series(&g), &GaitParams::default()).unwrap();
        assert!(c.rejected.iter().any(|r| r.reason.contains("longer than max_stride_s")), "{:?}", c.rejected);
        // (The zeroed rate lands the contact at 8.0 s 10 ms late: the stride before it is 1.013 s.)
        assert!(c.strides.iter().all(|s| s.duration_s < 1.02), "{:?} {:?}", c.strides.iter().map(|s| (s.start_s, s.duration_s)).collect::<Vec<_>>(), c.rejected);
    }

    #[test]
    fn a_missed_swing_makes_a_stride_far_from_its_neighbours() {
        let h = [0.0, 1.0, 0.0];
        let mut g = gait(1.0, 100.0, 20.0, h);
        // Flatten one swing (9.5–10.0 s) below the threshold, and the stance wave with it.
        for w in &mut g.gyro[930..1010] {
            *w = [0.0, -0.2, 0.0];
        }
        let c = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &series(&g), &GaitParams::default()).unwrap();
        assert!(c.rejected.iter().any(|r| r.reason.contains("far from its neighbours")), "{:?}", c.rejected);
        assert!(c.strides.iter().all(|s| (s.duration_s - 1.0).abs() < 0.01));
    }

    #[test]
    fn knee_series_shorter_than_the_strides_and_bad_inputs() {
        let h = [0.0, 1.0, 0.0];
        let g = gait(1.0, 100.0, 12.0, h);
        let n = 600;
        let short = KneeSeries { t_s: &g.t[..n], knee_deg: &g.knee[..n], valid: None };
        let c = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &short, &GaitParams::default()).unwrap();
        assert!(c.rejected.iter().any(|r| r.reason.contains("does not cover")));
        assert!(c.strides.iter().all(|s| s.end_s <= g.t[n - 1]));
        let p = GaitParams::default();
        assert!(matches!(gait_cycles(&ShankSeries::new(&g.t, &g.gyro[..5]), h, &series(&g), &p), Err(Error::LengthMismatch { .. })));
        assert!(matches!(gait_cycles(&ShankSeries::new(&g.t, &g.gyro), [0.0; 3], &series(&g), &p), Err(Error::DegenerateVector { .. })));
        let mut t = g.t.clone();
        t[7] = t[6];
        assert!(matches!(gait_events(&ShankSeries::new(&t, &g.gyro), h, &p), Err(Error::NonMonotonicTime { index: 7, .. })));
        let later: Vec<f64> = g.t.iter().map(|x| x + 1000.0).collect();
        let e = gait_cycles(&ShankSeries::new(&later, &g.gyro), h, &series(&g), &p).unwrap_err();
        assert!(matches!(e, Error::NotOneTimeBase { .. }) && e.to_string().contains("not on one time base"), "{e}");
        let bad = KneeSeries { t_s: &t, knee_deg: &g.knee, valid: None };
        let e = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &bad, &p).unwrap_err().to_string();
        assert!(e.contains("knee time at sample 7"), "{e}");
        for q in [
            GaitParams { min_stride_s: 4.0, ..p },
            GaitParams { swing_fraction: 0.0, ..p },
            GaitParams { cycle_points: 1, ..p },
            GaitParams { stance_split_pct: 100.0, ..p },
            GaitParams { contact_smoothing_s: f64::NAN, ..p },
        ] {
            assert!(matches!(gait_events(&ShankSeries::new(&g.t, &g.gyro), h, &q), Err(Error::InvalidParameter { .. })), "{q:?}");
        }
    }

    #[test]
    fn strides_from_given_contacts_follow_the_same_rules() {
        let h = [0.0, 1.0, 0.0];
        let g = gait(1.1, 100.0, 30.0, h);
        let p = GaitParams::default();
        let found = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &series(&g), &p).unwrap();
        let (strides, rejected) = strides_from_contacts(&found.events.initial_contacts_s(), &series(&g), &p).unwrap();
        assert_eq!(strides.len(), found.strides.len());
        for (a, b) in strides.iter().zip(&found.strides) {
            assert_eq!(a.cycle_deg, b.cycle_deg);
            assert_eq!((a.start_s, a.swing_peak_deg, a.rom_deg), (b.start_s, b.swing_peak_deg, b.rom_deg));
            assert!(a.swing_rate_rad_s.is_nan());
        }
        assert!(rejected.is_empty(), "{rejected:?}");
        // The true contacts, one left out (a stride twice as long) and a pause.
        let mut c: Vec<f64> = g.contacts.iter().copied().filter(|&x| (x - 11.0).abs() > 0.01).collect();
        c.push(40.0);
        let (strides, rejected) = strides_from_contacts(&c, &series(&g), &p).unwrap();
        assert!(strides.iter().all(|s| (s.duration_s - 1.1).abs() < 1e-9));
        let reasons: Vec<&str> = rejected.iter().map(|r| r.reason.as_str()).collect();
        assert_eq!(reasons.len(), 2, "{reasons:?}");
        assert!(reasons[0].contains("far from its neighbours"), "{reasons:?}");
        assert!(reasons[1].contains("longer than max_stride_s"), "{reasons:?}");
        let e = strides_from_contacts(&[1.0, 2.0, 2.0], &series(&g), &p).unwrap_err().to_string();
        assert!(e.contains("contact 2") && e.contains("after contact 1"), "{e}");
        assert!(strides_from_contacts(&[1.0, f64::NAN], &series(&g), &p).is_err());
    }

    #[test]
    fn uneven_sampling_gives_the_same_contacts() {
        let h = [0.0, 1.0, 0.0];
        let g = gait(1.2, 100.0, 15.0, h);
        // Every third sample dropped: 67 Hz on average, uneven.
        let keep: Vec<usize> = (0..g.t.len()).filter(|i| i % 3 != 2).collect();
        let t: Vec<f64> = keep.iter().map(|&i| g.t[i]).collect();
        let gyro: Vec<[f64; 3]> = keep.iter().map(|&i| g.gyro[i]).collect();
        let a = gait_events(&ShankSeries::new(&g.t, &g.gyro), h, &GaitParams::default()).unwrap().initial_contacts_s();
        let b = gait_events(&ShankSeries::new(&t, &gyro), h, &GaitParams::default()).unwrap().initial_contacts_s();
        assert_eq!(a.len(), b.len());
        // Within half the thinned samples' mean period (15 ms): a 30-ms average holds two or
        // three of them.
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 0.0075, "{x} vs {y}");
        }
    }

    #[test]
    fn parts_cut_their_own_strides_with_their_own_axes() {
        // The shank unit turned half-way: its rates about another axis from 15 s on.
        let h = [0.0, 1.0, 0.0];
        let turned = [0.0, 0.0, 1.0];
        let g = gait(1.0, 100.0, 30.0, h);
        let g2 = gait(1.0, 100.0, 30.0, turned);
        let split = g.t.partition_point(|&x| x < 15.0);
        let gyro: Vec<[f64; 3]> = g.gyro[..split].iter().chain(&g2.gyro[split..]).copied().collect();
        let p = GaitParams::default();
        let one = gait_cycles(&ShankSeries::new(&g.t, &gyro), h, &series(&g), &p).unwrap();
        let two = gait_cycles_in_parts(&ShankSeries::new(&g.t, &gyro), &[(0.0, h), (15.0, turned)], &series(&g), &p).unwrap();
        assert!(one.strides.iter().all(|s| s.start_s < 15.0), "{:?}", one.strides.last());
        assert!(two.strides.iter().any(|s| s.start_s > 15.0));
        assert!(two.strides.iter().all(|s| s.end_s <= 15.0 || s.start_s >= 15.0));
        assert_eq!(two.strides.len(), 26, "{:?}", two.rejected);
        assert!(two.rejected[0].reason.contains("after 15 s, where the next calibration starts"), "{:?}", two.rejected);
        assert!(two.rejected[1].reason.contains("recording ends"), "{:?}", two.rejected);
        assert!(two.strides.windows(2).all(|w| w[1].start_s >= w[0].end_s));
        // One part is gait_cycles.
        let single = gait_cycles_in_parts(&ShankSeries::new(&g.t, &g.gyro), &[(0.0, h)], &series(&g), &p).unwrap();
        assert_eq!(single.strides, gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &series(&g), &p).unwrap().strides);
        assert!(gait_cycles_in_parts(&ShankSeries::new(&g.t, &g.gyro), &[], &series(&g), &p).is_err());
        let doc = gait_report_json(&two, &p);
        assert_eq!(doc["strides"].as_array().unwrap().len(), 26);
        assert!(doc["strides"][0].get("cycle_deg").is_none());
        assert!(doc["warning"].is_null() && doc["summary"]["strides"] == 26);
    }

    /// The accelerometer of [`gait`]: gravity, a slow swing of ±8 m/s², and (with `burst`) the
    /// landing's damped 28-Hz ringing from each contact on; each sample the mean over the
    /// 10 ms before it, as a sensor's averaging has it.
    fn accel(g: &Gait, period: f64, burst: f64) -> Vec<[f64; 3]> {
        let at = |t: f64| {
            let swing = 8.0 * (std::f64::consts::TAU * t / period).sin();
            let since = t - (t / period).floor() * period;
            let ring = if t >= period { burst * (-since / 0.025).exp() * (std::f64::consts::TAU * 28.0 * since).cos() } else { 0.0 };
            [swing + ring, 0.3 * ring, 9.81 + 0.5 * ring]
        };
        g.t.iter()
            .map(|&t| {
                let m = 20;
                let mut sum = [0.0; 3];
                for j in 0..m {
                    let v = at(t - 0.01 * (j as f64 + 0.5) / m as f64);
                    (0..3).for_each(|k| sum[k] += v[k] / m as f64);
                }
                sum
            })
            .collect()
    }

    #[test]
    fn the_impact_times_the_contacts_and_the_rate_stands_in_without_one() {
        let h = [0.0, 1.0, 0.0];
        // Contacts between samples: 1.1037 s apart.
        let period = 1.1037;
        let g = gait(period, 100.0, 30.0, h);
        let rule = GaitParams { contact: ContactRule::Impact, ..GaitParams::default() };
        let with = accel(&g, period, 10.0);
        let e = gait_events(&ShankSeries::new(&g.t, &g.gyro).with_accel(&with), h, &rule).unwrap();
        assert!(e.contact_by_impact.iter().filter(|&&b| b).count() >= g.contacts.len() - 1, "{:?}", e.contact_by_impact);
        // Within two samples: the impact falls between two samples, and the first sample after
        // it may hold too little of the ringing to count (its averaging, the ringing's phase).
        let errors: Vec<f64> = e
            .initial_contacts_s()
            .iter()
            .map(|&c| c - g.contacts.iter().copied().min_by(|a, b| (a - c).abs().total_cmp(&(b - c).abs())).unwrap())
            .collect();
        assert!(errors.iter().all(|d| d.abs() <= 0.0201), "{errors:?}");
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        assert!(mean.abs() < 0.005, "mean offset {mean}: {errors:?}");
        // No impact: the rate's crossing, as the gyro rule has it.
        let without = accel(&g, period, 0.0);
        let e = gait_events(&ShankSeries::new(&g.t, &g.gyro).with_accel(&without), h, &rule).unwrap();
        let gyro = gait_events(&ShankSeries::new(&g.t, &g.gyro), h, &GaitParams::default()).unwrap();
        assert!(e.contact_by_impact.iter().all(|&b| !b));
        assert_eq!(e.contact_s.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), gyro.contact_s.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
        // The gyro rule ignores the accelerometer; the impact rule needs it.
        let gyro_with = gait_events(&ShankSeries::new(&g.t, &g.gyro).with_accel(&with), h, &GaitParams::default()).unwrap();
        assert_eq!(gyro_with.initial_contacts_s(), gyro.initial_contacts_s());
        assert!(matches!(gait_events(&ShankSeries::new(&g.t, &g.gyro), h, &rule), Err(Error::InvalidParameter { .. })));
        assert!(matches!(gait_events(&ShankSeries::new(&g.t, &g.gyro).with_accel(&with[..9]), h, &rule), Err(Error::LengthMismatch { .. })));
    }

    #[test]
    fn the_csv_files() {
        let h = [0.0, 1.0, 0.0];
        let g = gait(1.1, 100.0, 8.0, h);
        let c = gait_cycles(&ShankSeries::new(&g.t, &g.gyro), h, &series(&g), &GaitParams::default()).unwrap();
        let mut out = Vec::new();
        write_strides_csv(&mut out, &c.strides).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], STRIDES_CSV_HEADER);
        assert_eq!(lines.len(), c.strides.len() + 1);
        let cells: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(cells.len(), 14);
        assert_eq!(cells[0], "1");
        assert_eq!(cells[1], format!("{:.6}", c.strides[0].start_s));
        assert_eq!(cells[4], format!("{:.3}", 120.0 / c.strides[0].duration_s));
        let mut out = Vec::new();
        write_cycles_csv(&mut out, &c.strides).unwrap();
        let text = String::from_utf8(out).unwrap();
        let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        assert_eq!(head.len(), 3 + 101);
        assert_eq!((head[3], head[53], head[103]), ("p0", "p50", "p100"));
        assert_eq!((point_name(1, 201), point_name(3, 7)), ("p0.5".to_string(), "p50".to_string()));
        // Given contacts have no swing rate: an empty cell.
        let (s, _) = strides_from_contacts(&g.contacts, &series(&g), &GaitParams::default()).unwrap();
        let mut out = Vec::new();
        write_strides_csv(&mut out, &s).unwrap();
        assert!(String::from_utf8(out).unwrap().lines().nth(1).unwrap().ends_with(','));
    }

    #[test]
    fn smoothing_and_window_max_over_time() {
        let t = [0.0, 1.0, 2.0, 3.0, 10.0];
        let x = [1.0, f64::NAN, 3.0, 5.0, 7.0];
        let s = smooth(&t, &x, 2.0);
        assert_eq!(s[0], 1.0);
        assert_eq!(s[1], 2.0);
        assert_eq!(s[2], 4.0);
        assert_eq!(s[4], 7.0);
        let m = window_max(&t, &x, 1.0);
        assert_eq!(m, vec![1.0, 3.0, 5.0, 5.0, 7.0]);
    }
}
