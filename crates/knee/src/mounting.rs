//! The mounting check: whether the two units stayed where they were when the knee was
//! calibrated. A strap that slips or a unit knocked on its segment turns that unit's frame
//! against the segment, and every angle after it is off by up to the turn, with nothing in the
//! angle itself to show it. Two things are seen from the recording:
//!
//! - **The hinge axes.** In each window of movement the axes are fitted again from the gyros
//!   (as [`crate::calibrate_imu_only`] fits them, starting from the calibration's). A unit that
//!   turned about any line but the knee's axis moves the axis in its frame by the turn.
//! - **Later standing poses.** A turn about the knee's axis itself leaves the axes as they
//!   were but shifts the knee angle; where the subject stands still again, the knee reads that
//!   shift against the calibration pose (as does a different stance).
//!
//! ```
//! # use kneel_knee::{check_mounting, ImuCalibParams};
//! # fn demo(thigh: &kneel_knee::ImuRecording<'_>, shank: &kneel_knee::ImuRecording<'_>, calib: &kneel_knee::Calibration) -> kneel_knee::Result<()> {
//! let params = ImuCalibParams::default();
//! let check = check_mounting(thigh, shank, calib, &params)?;
//! for w in check.warnings(&params) {
//!     eprintln!("warning: {w}");
//! }
//! # Ok(()) }
//! ```

use serde::{Deserialize, Serialize};

use crate::calib::Calibration;
use crate::error::{Error, Result, Segment};
use crate::hinge::{Vec3, unit, wrap_pi};
use crate::imu_calib::{
    ImuCalibParams, ImuRecording, best_of_starts, check_pair, finish_fit, fit_from, fit_samples, residuals,
    still_windows, trimmed_mean_square,
};
use crate::paper::HingeModel;

/// At most this many samples of a window enter its axis fit (evenly spaced): 10 per second
/// of the default 30-s windows at 100 Hz, which fix the axes to a tenth of a degree or so,
/// at a third of the cost.
const WINDOW_FIT_SAMPLES: usize = 1000;

/// One window of the axis check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisWindow {
    /// First and last sample time, s.
    pub window_s: [f64; 2],
    /// The angle between the window's hinge axis and the calibration's, in the thigh and the
    /// shank frame, degrees; None when the window was not fitted (`skipped` says why).
    pub axis_change_deg: Option<[f64; 2]>,
    /// The window's hinge residual RMS `|ω1×h1| − |ω2×h2|` at its axes, rad/s.
    pub residual_rms_rad_s: Option<f64>,
    /// Why the window was not fitted (it does not move the knee enough to fix the axes).
    pub skipped: Option<String>,
}

/// A still standing pose after (or before) the calibration's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StandingPose {
    /// First and last sample time, s.
    pub window_s: [f64; 2],
    /// The knee angle there (the paper's estimator on the inclinations, median), degrees.
    pub knee_deg: f64,
    /// `knee_deg` minus the calibration pose's angle (`knee0_deg`), degrees.
    pub change_deg: f64,
}

/// What [`check_mounting`] found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountingCheck {
    /// The axis check's windows, in time order.
    pub windows: Vec<AxisWindow>,
    /// The still stretches whose pose passes as standing, in time order.
    pub standing: Vec<StandingPose>,
}

/// A [`MountingCheck`] with its warnings and summary line by the limits it was judged with:
/// the report `kneel check -o`, `kneel batch` (`mounting.json`) and the Python package give.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MountingReport {
    /// The axis check's windows, in time order.
    pub windows: Vec<AxisWindow>,
    /// The still stretches whose pose passes as standing, in time order.
    pub standing: Vec<StandingPose>,
    /// [`MountingCheck::warnings`].
    pub warnings: Vec<String>,
    /// [`MountingCheck::summary`].
    pub summary: String,
}

impl MountingCheck {
    /// The report of this check by the limits of `params`.
    pub fn report(&self, params: &ImuCalibParams) -> MountingReport {
        MountingReport { windows: self.windows.clone(), standing: self.standing.clone(), warnings: self.warnings(params), summary: self.summary() }
    }

    /// The windows whose axis moved by more than `params.max_axis_change_deg` in `segment`'s
    /// frame.
    fn moved(&self, segment: Segment, params: &ImuCalibParams) -> Vec<(&AxisWindow, f64)> {
        let k = usize::from(segment == Segment::Shank);
        self.windows
            .iter()
            .filter_map(|w| w.axis_change_deg.map(|c| (w, c[k])))
            .filter(|&(_, c)| c > params.max_axis_change_deg)
            .collect()
    }

    /// The largest axis change in either frame over the fitted windows, degrees (None when no
    /// window was fitted).
    pub fn max_axis_change_deg(&self) -> Option<[f64; 2]> {
        let fitted: Vec<[f64; 2]> = self.windows.iter().filter_map(|w| w.axis_change_deg).collect();
        (!fitted.is_empty()).then(|| [0, 1].map(|k| fitted.iter().map(|c| c[k]).fold(0.0, f64::max)))
    }

    /// The warnings, one per unit whose axis moved and one per standing pose whose knee angle
    /// differs from the calibration pose's, by the limits of `params`. Empty when all is well.
    pub fn warnings(&self, params: &ImuCalibParams) -> Vec<String> {
        let mut out = Vec::new();
        let fitted = self.windows.iter().filter(|w| w.axis_change_deg.is_some()).count();
        for segment in [Segment::Thigh, Segment::Shank] {
            let moved = self.moved(segment, params);
            let Some(&(first, _)) = moved.first() else { continue };
            let worst = moved.iter().map(|&(_, c)| c).fold(0.0, f64::max);
            let [a, b] = first.window_s;
            out.push(format!(
                "the {segment} unit may have moved on its segment: its hinge axis is up to {worst:.1}° from the calibration's \
                 (limit {}°) in {} of {fitted} windows of movement, the first {a:.1}..{b:.1} s; \
                 angles after it may be off by as much; calibrate again on a standing pose after it",
                params.max_axis_change_deg,
                moved.len(),
            ));
        }
        for p in &self.standing {
            if p.change_deg.abs() > params.max_standing_change_deg {
                let [a, b] = p.window_s;
                out.push(format!(
                    "standing still at {a:.1}..{b:.1} s the knee reads {:.1}°, {:+.1}° from the calibration pose (limit {}°): \
                     the stance differs, or a unit turned on its segment about the knee's axis, which shifts every angle by that much",
                    p.knee_deg, p.change_deg, params.max_standing_change_deg
                ));
            }
        }
        out
    }

    /// One line for a report: the axes' largest change and the standing poses' largest
    /// difference.
    pub fn summary(&self) -> String {
        let fitted = self.windows.iter().filter(|w| w.axis_change_deg.is_some()).count();
        let axes = match self.max_axis_change_deg() {
            Some([t, s]) => format!(
                "hinge axes within {t:.1}° (thigh) and {s:.1}° (shank) of the calibration's over {fitted} of {} windows",
                self.windows.len()
            ),
            None => format!("no window of movement to check the axes in ({} windows)", self.windows.len()),
        };
        let standing = match self.standing.iter().map(|p| p.change_deg.abs()).reduce(f64::max) {
            Some(m) => {
                let n = self.standing.len();
                format!("{n} standing pose{}, the knee within {m:.1}° of the calibration pose", if n == 1 { "" } else { "s" })
            }
            None => "no standing pose to compare".into(),
        };
        format!("{axes}; {standing}")
    }
}

/// Whether the units stayed where they were at the calibration `calib` (module
/// documentation): the hinge axes fitted again over consecutive windows of
/// `params.mounting_window_s`, and the knee angle of every still stretch that passes as
/// standing. The windows use the calibration's limits of movement
/// ([`ImuCalibParams::min_gyro_rms_rad_s`], `min_conditioning`, `min_knee_rate_rms_rad_s`,
/// `min_functional_samples`); those that fail them are listed as skipped.
pub fn check_mounting(thigh: &ImuRecording<'_>, shank: &ImuRecording<'_>, calib: &Calibration, params: &ImuCalibParams) -> Result<MountingCheck> {
    params.validate()?;
    check_pair(thigh, shank)?;
    let model = HingeModel::new(calib)?;
    let (h1, h2) = (model.h1, model.h2);
    let t = thigh.t_s;
    let mut windows = Vec::new();
    let (mut start, mut previous) = (0, None);
    while start < t.len() {
        let end = t.partition_point(|&x| x < t[start] + params.mounting_window_s).max(start + 1);
        let (w, fitted) = axis_window(thigh, shank, start..end, [h1, h2], previous, params);
        windows.push(w);
        previous = fitted.or(previous);
        start = end;
    }
    Ok(MountingCheck { windows, standing: standing_poses(thigh, shank, &model, params)? })
}

/// A window's fitted axes (thigh, shank) and the root of its trimmed mean square residual.
#[derive(Debug, Clone, Copy)]
struct Fitted {
    axes: (Vec3, Vec3),
    trimmed_rms: f64,
}

/// The axis check of the samples `r` (at most [`WINDOW_FIT_SAMPLES`] of them enter the fit).
fn axis_window(
    thigh: &ImuRecording<'_>,
    shank: &ImuRecording<'_>,
    r: std::ops::Range<usize>,
    [h1, h2]: [Vec3; 2],
    previous: Option<Fitted>,
    params: &ImuCalibParams,
) -> (AxisWindow, Option<Fitted>) {
    let window_s = [thigh.t_s[r.start], thigh.t_s[r.end - 1]];
    let skipped = |e: Error| {
        let why = match e {
            Error::NotExcited { message, .. } => message,
            other => other.to_string(),
        };
        (AxisWindow { window_s, axis_change_deg: None, residual_rms_rad_s: None, skipped: Some(why) }, None)
    };
    let params = &ImuCalibParams { max_fit_samples: params.max_fit_samples.min(WINDOW_FIT_SAMPLES), ..*params };
    let (w1, w2) = match fit_samples(&thigh.gyro_rad_s[r.clone()], &shank.gyro_rad_s[r], params) {
        Ok(w) => w,
        Err(e) => return skipped(e),
    };
    let rate_sq: f64 = w1.iter().zip(&w2).map(|(a, b)| (h2.dot(b) - h1.dot(a)).powi(2)).sum();
    let rate_rms = (rate_sq / w1.len() as f64).sqrt();
    if rate_rms < params.min_knee_rate_rms_rad_s {
        return skipped(Error::NotExcited {
            window_s: None,
            message: format!("the knee barely moves: knee-rate RMS {rate_rms:.3} rad/s, need ≥ {} rad/s", params.min_knee_rate_rms_rad_s),
        });
    }
    // From the calibration's axes and from the previous window's (a unit that moved stays
    // moved), the better by the trimmed residual. A start near the old axes can end in a
    // local minimum after a turn: where the residual rose by half over the previous window's,
    // or the axes moved by half the limit (and in the first window), the calibration's own
    // fit from every start is tried as well.
    let change = |j: &Vec3, h: &Vec3| j.dot(h).abs().min(1.0).acos().to_degrees();
    let cost = |(j1, j2): (Vec3, Vec3)| trimmed_mean_square(&residuals(&w1, &w2, &j1, &j2));
    let near = |(s1, s2): (Vec3, Vec3)| {
        let (j1, j2, _) = fit_from(&w1, &w2, s1, s2, params);
        ((j1, j2), cost((j1, j2)))
    };
    let better = |a: ((Vec3, Vec3), f64), b: ((Vec3, Vec3), f64)| if b.1 < a.1 { b } else { a };
    let mut best = near((h1, h2));
    if let Some(p) = previous {
        best = better(best, near(p.axes));
    }
    let rms = best.1.sqrt();
    let (j1, j2) = best.0;
    let suspicious = previous.is_none_or(|p| rms > 1.5 * p.trimmed_rms)
        || change(&j1, &h1).max(change(&j2, &h2)) > 0.5 * params.max_axis_change_deg;
    if suspicious {
        if let Ok(j) = best_of_starts(&w1, &w2, params) {
            best = better(best, (j, cost(j)));
        }
    }
    let ((j1, j2), best_cost) = best;
    match finish_fit(&w1, &w2, j1, j2, params) {
        Ok(fit) => (
            AxisWindow {
                window_s,
                axis_change_deg: Some([change(&j1, &h1), change(&j2, &h2)]),
                residual_rms_rad_s: Some(fit.residual_rms_rad_s),
                skipped: None,
            },
            Some(Fitted { axes: (j1, j2), trimmed_rms: best_cost.sqrt() }),
        ),
        Err(e) => skipped(e),
    }
}

/// The still stretches ([`still_windows`]) whose pose passes as standing, with their knee
/// angle: gravity makes one angle with the calibration's hinge axis in both frames (within
/// `standing_max_mismatch_deg`: the leg whole, the units not lying apart), and the thigh is
/// within `standing_max_thigh_tilt_deg` of its mean attitude over the movement (not sitting).
fn standing_poses(thigh: &ImuRecording<'_>, shank: &ImuRecording<'_>, model: &HingeModel, params: &ImuCalibParams) -> Result<Vec<StandingPose>> {
    let stretches = still_windows(thigh, shank, params)?;
    let t = thigh.t_s;
    let mean_up = |r: &mut dyn Iterator<Item = usize>| {
        let s = r.filter_map(|i| unit(thigh.up[i], "up").ok()).fold(Vec3::zeros(), |a, u| a + u);
        (s.norm() > 0.0).then(|| s.normalize())
    };
    let ranges: Vec<_> = stretches.iter().map(|w| crate::imu_calib::window(t, *w)).collect();
    let moving = mean_up(&mut (0..t.len()).filter(|i| !ranges.iter().any(|r| r.contains(i))));
    let angle = |a: &Vec3, b: &Vec3| a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
    let mut out = Vec::new();
    for (w, r) in stretches.iter().zip(ranges) {
        let (Some(u1), Some(u2)) = (mean_up(&mut r.clone()), {
            let s = r.clone().filter_map(|i| unit(shank.up[i], "up").ok()).fold(Vec3::zeros(), |a, u| a + u);
            (s.norm() > 0.0).then(|| s.normalize())
        }) else {
            continue;
        };
        if (angle(&u1, &model.h1) - angle(&u2, &model.h2)).abs() > params.standing_max_mismatch_deg {
            continue;
        }
        if moving.is_some_and(|m| angle(&u1, &m) > params.standing_max_thigh_tilt_deg) {
            continue;
        }
        let mut knees: Vec<f64> = r
            .filter_map(|i| model.raw(thigh.up[i], shank.up[i], 0.0, 0.0, 1.0))
            .map(|a| model.knee0_rad + wrap_pi(a.knee_rad - model.knee0_rad))
            .collect();
        if knees.is_empty() {
            continue;
        }
        let mid = knees.len() / 2;
        let knee = *knees.select_nth_unstable_by(mid, f64::total_cmp).1;
        out.push(StandingPose { window_s: *w, knee_deg: knee.to_degrees(), change_deg: (knee - model.knee0_rad).to_degrees() });
    }
    Ok(out)
}
