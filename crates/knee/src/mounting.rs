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
    Closed, ImuCalibParams, ImuRecording, StillFinder, best_of_starts, check_pair, finish_fit, fit_from, fit_samples,
    residuals, still_block, trimmed_mean_square,
};
use crate::paper::HingeModel;

/// The movement a standing pose needs after it (within a fitted window of the axis check) to
/// be offered for calibrating again ([`MountingCheck::recalibration_window`]), s.
pub const RECALIBRATION_MOVEMENT_S: f64 = 10.0;

/// At most this many samples of a window enter its axis fit (evenly spaced): every third
/// sample of the default 30-s windows at 100 Hz, at a third of the cost of them all.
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
    /// The fit's conditioning (least/largest eigenvalue of its normal matrix; 0: the axes
    /// undetermined).
    pub conditioning: Option<f64>,
    /// The window's hinge axes, in the thigh and the shank frame (unit vectors, on the side of
    /// the calibration's).
    pub axes: Option<[[f64; 3]; 2]>,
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
    /// [`MountingCheck::recalibration_window`]: a standing pose to calibrate again on (first
    /// and last sample time, s), or None.
    pub recalibrate_s: Option<[f64; 2]>,
}

impl MountingReport {
    /// The report of one of several parts of a recording, each with its own calibration: its
    /// warnings begin with `label` ([`part_label`]).
    pub fn with_label(mut self, label: &str) -> MountingReport {
        for w in &mut self.warnings {
            *w = format!("{label}: {w}");
        }
        self
    }
}

/// How the `k`-th (from 0) of `n` parts of a recording with a calibration each is named:
/// "calibration 2 of 3".
pub fn part_label(k: usize, n: usize) -> String {
    format!("calibration {} of {n}", k + 1)
}

impl MountingCheck {
    /// The report of this check by the limits of `params`.
    pub fn report(&self, params: &ImuCalibParams) -> MountingReport {
        MountingReport {
            windows: self.windows.clone(),
            standing: self.standing.clone(),
            warnings: self.warnings(params),
            summary: self.summary(),
            recalibrate_s: self.recalibration_window(params),
        }
    }

    /// Where to calibrate again when [`MountingCheck::warnings`] has something to say: the first
    /// still standing pose after the earliest change beyond the limits — for a unit whose axis
    /// moved, after the end of the earlier of the two windows between which its axis turned
    /// most (that window reads the mounting before the slip; it bounds the slip also when the
    /// calibration's own movement spanned it and the first window the warning names lies
    /// before the slip), or at the first standing pose whose angle moved — with at least `RECALIBRATION_MOVEMENT_S` (10 s) of a fitted
    /// window of movement after it, for the new calibration's axes. None when all is well, or
    /// no such pose exists. A suggestion: the check of the part calibrated there says whether
    /// the slip lies before it.
    pub fn recalibration_window(&self, params: &ImuCalibParams) -> Option<[f64; 2]> {
        let axes = [Segment::Thigh, Segment::Shank].into_iter().filter_map(|segment| {
            let first = self.moved(segment, params).first()?.0.window_s;
            Some(self.largest_turn(segment).map_or(first[0], |(_, w1, _)| w1[1]))
        });
        let poses = self.standing.iter().filter(|p| p.change_deg.abs() > params.max_standing_change_deg).map(|p| p.window_s[0]);
        let after = axes.chain(poses).reduce(f64::min)?;
        let moves_after = |end: f64| self.windows.iter().any(|w| w.axis_change_deg.is_some() && w.window_s[1] >= end + RECALIBRATION_MOVEMENT_S);
        self.standing.iter().map(|p| p.window_s).find(|w| w[0] >= after && moves_after(w[1]))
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

    /// The largest turn of `segment`'s axis between two fitted windows in a row (skipped ones
    /// between them passed over): the angle, degrees, and the two windows.
    pub fn largest_turn(&self, segment: Segment) -> Option<(f64, [f64; 2], [f64; 2])> {
        let k = usize::from(segment == Segment::Shank);
        let fitted: Vec<(&AxisWindow, Vec3)> = self.windows.iter().filter_map(|w| w.axes.map(|a| (w, Vec3::from(a[k])))).collect();
        fitted
            .windows(2)
            .map(|p| (line_angle_deg(&p[0].1, &p[1].1), p[0].0.window_s, p[1].0.window_s))
            .max_by(|a, b| a.0.total_cmp(&b.0))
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
            let turn = self
                .largest_turn(segment)
                .map(|(deg, w1, w2)| format!(", and it turns most, by {deg:.1}°, from {:.1}..{:.1} s to {:.1}..{:.1} s", w1[0], w1[1], w2[0], w2[1]))
                .unwrap_or_default();
            out.push(format!(
                "the {segment} unit may have moved on its segment: its hinge axis is up to {worst:.1}° from the calibration's \
                 (limit {}°) in {} of {fitted} windows of movement, the first {a:.1}..{b:.1} s{turn}; \
                 the angles after it are measured about a wrong axis: calibrate again on movement and a standing pose after it",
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
/// `params.mounting_window_s`, and the knee angle of every still stretch
/// ([`crate::still_windows`]) that passes as standing. The windows use the calibration's limits
/// of movement ([`ImuCalibParams::min_gyro_rms_rad_s`], `min_conditioning`,
/// `min_knee_rate_rms_rad_s`, `min_functional_samples`); those that fail them are listed as
/// skipped. [`MountingChecker`] is the same check fed in pieces.
pub fn check_mounting(thigh: &ImuRecording<'_>, shank: &ImuRecording<'_>, calib: &Calibration, params: &ImuCalibParams) -> Result<MountingCheck> {
    params.validate()?;
    check_pair(thigh, shank)?;
    let mut checker = MountingChecker::new(calib, params, still_block(thigh.t_s))?;
    checker.push(thigh, shank);
    Ok(checker.finish())
}

/// A window's fitted axes (thigh, shank) and the root of its trimmed mean square residual.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Fitted {
    axes: [[f64; 3]; 2],
    trimmed_rms: f64,
}

/// A still block's samples as the standing check needs them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct BlockUps {
    /// Sums of the unit `up` vectors of the thigh and the shank, and how many were valid.
    up: [[f64; 3]; 2],
    valid: [usize; 2],
    /// The block being filled: each sample's `up` pair (those with missing values left out,
    /// which give no angle); solved into `knee_rad` when the block turns out still.
    ups: Vec<[[f64; 3]; 2]>,
    /// Each sample's knee angle (the paper's, near knee0), rad.
    knee_rad: Vec<f64>,
}

/// A still stretch whose pose may be standing (judged at the end, against the movement's mean
/// thigh attitude).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Candidate {
    window_s: [f64; 2],
    /// The thigh's mean `up` over it.
    up_thigh: [f64; 3],
    knee_rad: f64,
}

/// What [`MountingChecker`] carries from one piece of a recording to the next (serde data).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountingState {
    /// The axis window being filled: its first sample time and its gyro samples (thigh, shank).
    window_start_s: Option<f64>,
    window_last_s: f64,
    /// (None for a sample with a missing value, which the fit leaves out.)
    window_gyro: Vec<Option<[[f64; 3]; 2]>>,
    previous: Option<Fitted>,
    windows: Vec<AxisWindow>,
    still: StillFinder,
    /// The block being filled, and those of the still run in progress.
    block: BlockUps,
    run: Vec<BlockUps>,
    candidates: Vec<Candidate>,
    /// The thigh's unit `up` vectors summed over every sample, and over the still stretches
    /// (with their counts): the movement's mean is the difference.
    up_all: ([f64; 3], usize),
    up_still: ([f64; 3], usize),
}

/// [`check_mounting`] fed in pieces, in time order: the same result for the same samples however
/// they are split ([`MountingChecker::state`], [`MountingChecker::from_state`] carry it across
/// processes).
#[derive(Debug, Clone)]
pub struct MountingChecker {
    model: HingeModel,
    params: ImuCalibParams,
    state: MountingState,
}

impl MountingChecker {
    /// A checker of `calib` by `params`; `block`: the still stretches' block in samples (half a
    /// second at the whole recording's median sample step, as [`crate::still_windows`] takes it).
    pub fn new(calib: &Calibration, params: &ImuCalibParams, block: usize) -> Result<MountingChecker> {
        params.validate()?;
        let state = MountingState {
            window_start_s: None,
            window_last_s: 0.0,
            window_gyro: Vec::new(),
            previous: None,
            windows: Vec::new(),
            still: StillFinder::new(block),
            block: BlockUps::default(),
            run: Vec::new(),
            candidates: Vec::new(),
            up_all: ([0.0; 3], 0),
            up_still: ([0.0; 3], 0),
        };
        Ok(MountingChecker { model: HingeModel::new(calib)?, params: *params, state })
    }

    /// A checker that goes on from `state` (of a checker of the same calibration and settings).
    pub fn from_state(calib: &Calibration, params: &ImuCalibParams, state: MountingState) -> Result<MountingChecker> {
        params.validate()?;
        Ok(MountingChecker { model: HingeModel::new(calib)?, params: *params, state })
    }

    /// What it carries on to the next piece.
    pub fn state(&self) -> &MountingState {
        &self.state
    }

    /// The next piece of the recording (both units on one time base, after the last piece's).
    pub fn push(&mut self, thigh: &ImuRecording<'_>, shank: &ImuRecording<'_>) {
        for i in 0..thigh.t_s.len().min(shank.t_s.len()) {
            self.push_axis_sample(thigh.t_s[i], [thigh.gyro_rad_s[i], shank.gyro_rad_s[i]]);
            self.push_still_sample(thigh, shank, i);
        }
    }

    /// The check of everything pushed.
    pub fn finish(mut self) -> MountingCheck {
        self.close_axis_window();
        if let Some(c) = self.state.still.finish(&self.params) {
            self.closed(&c);
        }
        let st = &self.state;
        let moving = (st.up_all.1 > st.up_still.1)
            .then(|| Vec3::from(st.up_all.0) - Vec3::from(st.up_still.0))
            .filter(|m| m.norm() > 0.0)
            .map(|m| m.normalize());
        let standing = st
            .candidates
            .iter()
            .filter(|c| moving.is_none_or(|m| angle_deg(&Vec3::from(c.up_thigh), &m) <= self.params.standing_max_thigh_tilt_deg))
            .map(|c| StandingPose {
                window_s: c.window_s,
                knee_deg: c.knee_rad.to_degrees(),
                change_deg: (c.knee_rad - self.model.knee0_rad).to_degrees(),
            })
            .collect();
        MountingCheck { windows: self.state.windows, standing }
    }

    fn push_axis_sample(&mut self, t: f64, gyro: [[f64; 3]; 2]) {
        match self.state.window_start_s {
            Some(start) if t < start + self.params.mounting_window_s => {}
            Some(_) => {
                self.close_axis_window();
                self.state.window_start_s = Some(t);
            }
            None => self.state.window_start_s = Some(t),
        }
        let finite = gyro.iter().flatten().all(|x| x.is_finite());
        self.state.window_gyro.push(finite.then_some(gyro));
        self.state.window_last_s = t;
    }

    fn close_axis_window(&mut self) {
        let Some(start) = self.state.window_start_s.take() else { return };
        let gyro = std::mem::take(&mut self.state.window_gyro);
        let (g1, g2): (Vec<[f64; 3]>, Vec<[f64; 3]>) =
            gyro.into_iter().map(|g| g.map_or(([f64::NAN; 3], [f64::NAN; 3]), |[a, b]| (a, b))).unzip();
        let (window, fitted) = axis_window([start, self.state.window_last_s], &g1, &g2, [self.model.h1, self.model.h2], self.state.previous, &self.params);
        self.state.previous = fitted.or(self.state.previous);
        self.state.windows.push(window);
    }

    fn push_still_sample(&mut self, thigh: &ImuRecording<'_>, shank: &ImuRecording<'_>, i: usize) {
        let b = &mut self.state.block;
        for (k, up) in [thigh.up[i], shank.up[i]].into_iter().enumerate() {
            if let Ok(u) = unit(up, "up") {
                b.up[k] = (Vec3::from(b.up[k]) + u).into();
                b.valid[k] += 1;
                if k == 0 {
                    let (s, n) = self.state.up_all;
                    self.state.up_all = ((Vec3::from(s) + u).into(), n + 1);
                }
            }
        }
        let pair = [thigh.up[i], shank.up[i]];
        if pair.iter().flatten().all(|x| x.is_finite()) {
            b.ups.push(pair);
        }
        let units = [(thigh.gyro_rad_s[i], thigh.accel_m_s2[i]), (shank.gyro_rad_s[i], shank.accel_m_s2[i])];
        let Some(end) = self.state.still.push(thigh.t_s[i], units, &self.params) else { return };
        let mut block = std::mem::take(&mut self.state.block);
        if let Some(c) = &end.closed {
            self.closed(c);
        }
        if end.still {
            // The angles only of the blocks that may stand: the moving ones need none.
            let model = &self.model;
            block.knee_rad = std::mem::take(&mut block.ups)
                .into_iter()
                .filter_map(|[u1, u2]| model.raw(u1, u2, 0.0, 0.0, 1.0))
                .map(|a| model.knee0_rad + wrap_pi(a.knee_rad - model.knee0_rad))
                .collect();
            self.state.run.push(block);
        }
    }

    /// A still run has ended: its kept blocks, when long enough, are a candidate standing pose
    /// if gravity makes one angle with the hinge axis in both frames.
    fn closed(&mut self, c: &Closed) {
        let run = std::mem::take(&mut self.state.run);
        let Some(window_s) = c.window_s else { return };
        // (A state from elsewhere whose run does not match its blocks counts nothing.)
        let Some(kept) = run.get(c.kept.clone()) else { return };
        let mut ups = [Vec3::zeros(); 2];
        let mut valid = [0usize; 2];
        for b in kept {
            for k in 0..2 {
                ups[k] += Vec3::from(b.up[k]);
                valid[k] += b.valid[k];
            }
        }
        let (s, n) = self.state.up_still;
        self.state.up_still = ((Vec3::from(s) + ups[0]).into(), n + valid[0]);
        if valid.contains(&0) || ups.iter().any(|u| u.norm() == 0.0) {
            return;
        }
        let [u1, u2] = ups.map(|u| u.normalize());
        let mismatch = (angle_deg(&u1, &self.model.h1) - angle_deg(&u2, &self.model.h2)).abs();
        let mut knees: Vec<f64> = kept.iter().flat_map(|b| b.knee_rad.iter().copied()).collect();
        if mismatch > self.params.standing_max_mismatch_deg || knees.is_empty() {
            return;
        }
        let mid = knees.len() / 2;
        let knee_rad = *knees.select_nth_unstable_by(mid, f64::total_cmp).1;
        self.state.candidates.push(Candidate { window_s, up_thigh: u1.into(), knee_rad });
    }
}

/// The angle between two axes (lines: the sign of either does not count), degrees.
fn line_angle_deg(a: &Vec3, b: &Vec3) -> f64 {
    a.dot(b).abs().min(1.0).acos().to_degrees()
}

fn angle_deg(a: &Vec3, b: &Vec3) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The axis check of one window's gyro samples (at most [`WINDOW_FIT_SAMPLES`] of them enter
/// the fit).
fn axis_window(
    window_s: [f64; 2],
    g1: &[[f64; 3]],
    g2: &[[f64; 3]],
    [h1, h2]: [Vec3; 2],
    previous: Option<Fitted>,
    params: &ImuCalibParams,
) -> (AxisWindow, Option<Fitted>) {
    let skipped = |e: Error| {
        let why = match e {
            Error::NotExcited { message, .. } => message,
            other => other.to_string(),
        };
        (AxisWindow { window_s, axis_change_deg: None, residual_rms_rad_s: None, conditioning: None, axes: None, skipped: Some(why) }, None)
    };
    let params = &ImuCalibParams { max_fit_samples: params.max_fit_samples.min(WINDOW_FIT_SAMPLES), ..*params };
    let (w1, w2) = match fit_samples(g1, g2, params) {
        Ok(w) => w,
        Err(e) => return skipped(e),
    };
    let rates: Vec<f64> = w1.iter().zip(&w2).map(|(a, b)| h2.dot(b) - h1.dot(a)).collect();
    let rate_rms = (rates.iter().map(|r| r * r).sum::<f64>() / rates.len() as f64).sqrt();
    if rate_rms < params.min_knee_rate_rms_rad_s {
        return skipped(Error::NotExcited {
            window_s: None,
            message: format!("the knee barely moves: knee-rate RMS {rate_rms:.3} rad/s, need ≥ {} rad/s", params.min_knee_rate_rms_rad_s),
        });
    }
    let moving = rates.iter().filter(|r| r.abs() >= params.min_knee_rate_rms_rad_s).count() as f64 / rates.len() as f64;
    if moving < params.mounting_min_moving_fraction {
        return skipped(Error::NotExcited {
            window_s: None,
            message: format!(
                "the knee moves in {:.0} % of the window, need {:.0} % (mounting_min_moving_fraction)",
                100.0 * moving,
                100.0 * params.mounting_min_moving_fraction
            ),
        });
    }
    // From the calibration's axes and from the previous window's (a unit that moved stays
    // moved), the better by the trimmed residual. A start near the old axes can end in a
    // local minimum after a turn: where the residual rose by half over the previous window's,
    // or the axes moved by half the limit (and in the first window), the calibration's own
    // fit from every start is tried as well.
    let change = line_angle_deg;
    let cost = |(j1, j2): (Vec3, Vec3)| trimmed_mean_square(&residuals(&w1, &w2, &j1, &j2));
    let near = |(s1, s2): (Vec3, Vec3)| {
        let (j1, j2, _) = fit_from(&w1, &w2, s1, s2, params);
        ((j1, j2), cost((j1, j2)))
    };
    let better = |a: ((Vec3, Vec3), f64), b: ((Vec3, Vec3), f64)| if b.1 < a.1 { b } else { a };
    let mut best = near((h1, h2));
    if let Some(p) = previous {
        // (Where the previous window's axes are the calibration's, within half a degree, the
        // same fit again would be the same answer.)
        let (p1, p2) = (Vec3::from(p.axes[0]), Vec3::from(p.axes[1]));
        if change(&p1, &h1).max(change(&p2, &h2)) > 0.5 {
            best = better(best, near((p1, p2)));
        }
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
    let side = |j: Vec3, h: &Vec3| -> [f64; 3] { if j.dot(h) < 0.0 { (-j).into() } else { j.into() } };
    match finish_fit(&w1, &w2, j1, j2, params) {
        Ok(fit) => (
            AxisWindow {
                window_s,
                axis_change_deg: Some([change(&j1, &h1), change(&j2, &h2)]),
                residual_rms_rad_s: Some(fit.residual_rms_rad_s),
                conditioning: Some(fit.conditioning),
                axes: Some([side(j1, &h1), side(j2, &h2)]),
                skipped: None,
            },
            Some(Fitted { axes: [j1.into(), j2.into()], trimmed_rms: best_cost.sqrt() }),
        ),
        Err(e) => skipped(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{SynthOptions, synth};

    /// The check fed in pieces of any size, its state through JSON between them, equals the
    /// check of the whole: the same windows, poses and numbers to the bit.
    #[test]
    fn pieces_through_json_equal_the_whole() {
        let mut s = synth(&SynthOptions { seed: 4, moving_s: 40.0, ..Default::default() });
        // Missing values in the movement (one in the standing window would cut it in two,
        // each too short to count).
        for i in [1500, 1501, 3333, 4000] {
            s.gyro1[i][1] = f64::NAN;
            s.acc2[i + 7][0] = f64::NAN;
            s.up2[i + 20] = [f64::NAN; 3];
        }
        let rec = |k: usize| {
            let (g, a, u) = if k == 0 { (&s.gyro1, &s.acc1, &s.up1) } else { (&s.gyro2, &s.acc2, &s.up2) };
            ImuRecording { t_s: &s.t_s, gyro_rad_s: g, accel_m_s2: a, up: u }
        };
        let params = ImuCalibParams { mounting_window_s: 10.0, ..Default::default() };
        let whole = check_mounting(&rec(0), &rec(1), &s.truth, &params).unwrap();
        assert_eq!(whole.windows.len(), 5, "{whole:?}");
        assert_eq!(whole.standing.len(), 1, "{whole:?}");
        assert!(whole.warnings(&params).is_empty(), "{:?}", whole.warnings(&params));
        let block = still_block(&s.t_s);
        for piece in [1, 7, 50, 997, 2500] {
            let mut state = serde_json::to_string(MountingChecker::new(&s.truth, &params, block).unwrap().state()).unwrap();
            for start in (0..s.t_s.len()).step_by(piece) {
                let r = start..(start + piece).min(s.t_s.len());
                let part = |k: usize| rec(k).range(r.clone());
                let mut c = MountingChecker::from_state(&s.truth, &params, serde_json::from_str(&state).unwrap()).unwrap();
                c.push(&part(0), &part(1));
                state = serde_json::to_string(c.state()).unwrap();
            }
            let c = MountingChecker::from_state(&s.truth, &params, serde_json::from_str(&state).unwrap()).unwrap();
            assert_eq!(c.finish(), whole, "pieces of {piece}");
        }
    }
}
