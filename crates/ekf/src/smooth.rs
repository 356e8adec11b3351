//! Offline smoothing: a two-filter (forward–backward) smoother over the inclination EKF.
//!
//! For recordings processed after the fact, each sample's inclination can use the data after it
//! as well as before. The filter runs forward in time and, independently, backward over the
//! time-reversed recording (time reversal negates the body rate and keeps the specific force:
//! `ω(−t) = −ω(t)`, `f(−t) = f(t)`); the two estimates of `up` are combined per sample in
//! information form, `up ∝ up_f/σ_f² + up_b/σ_b²`, `σ = (σ_f⁻² + σ_b⁻²)^(−½)` (the Fraser–Potter
//! form of the fixed-interval smoother). The 321/312 switching needs no special care because
//! the combination works on the sequence-free `up` vector.
//!
//! A filter that starts in motion (not from a still window) needs time to converge — tens of
//! seconds while running — and its covariance does not show how far off it still is. So each
//! filter's weight is scaled by `(τ/T)²` (capped at 1), τ the time since that filter started and
//! T = `smooth_converge_s` (112 s), unless it started from a still window (then T = 0): at the end of a
//! recording that stops while running, the smoothed estimate leans on the forward filter.
//!
//! A zero-phase gyro stage follows (`smooth_gyro_tau_s` > 0; `docs/ekf.md`): the gyro's
//! attitude, pulled to the forward–backward low-passed accelerometer, gives a second `up`, and
//! the output is the mean of the two.
//!
//! Memory: the backward pass keeps 40 bytes per sample (and, for a recording that does not
//! start still, its bias estimates, 12), the stage 32 (an hour at 100 Hz: 26–30 MB), besides
//! the reversed copy of the input while the backward pass runs. [`smooth_many`] runs the two
//! filters of two recordings together and so also holds their forward outputs (about 120 bytes
//! per sample) until it combines them.

use crate::batch::{check_inputs, incline_into, initial_conditions};
use crate::error::Result;
use crate::euler;
use crate::filter::{Flags, Output};
use crate::params::{AngleIntegration, Params};
use nalgebra::{UnitQuaternion, Vector3};

/// What the backward pass keeps of each sample.
#[derive(Clone, Copy)]
struct Backward {
    up: [f64; 3],
    sigma_rad: f64,
    flags: u16,
}

/// Smoothed inclination over a whole recording: the same inputs and outputs as
/// [`crate::incline`], each output combining the forward and the backward filter
/// (flagged [`Flags::SMOOTHED`]) and, with `smooth_gyro_tau_s` > 0, the gyro stage. Roll and
/// pitch are given in the forward filter's sequence; σ is the two filters'; the rate and bias
/// fields are the forward filter's.
pub fn smooth(t_s: &[f64], gyro_rad_s: &[[f64; 3]], accel_m_s2: &[[f64; 3]], params: &Params) -> Result<Vec<Output>> {
    let mut out = Vec::with_capacity(t_s.len());
    smooth_into(t_s, gyro_rad_s, accel_m_s2, params, |o| out.push(o))?;
    Ok(out)
}

/// [`smooth`], handing each output to `sink` in time order.
pub fn smooth_into(
    t_s: &[f64],
    gyro_rad_s: &[[f64; 3]],
    accel_m_s2: &[[f64; 3]],
    params: &Params,
    mut sink: impl FnMut(Output),
) -> Result<()> {
    smooth_dyn(t_s, gyro_rad_s, accel_m_s2, params, false, &mut sink)
}

/// How many threads each of `smoothers_at_once` smoothers running side by side should take
/// from a pool of `pool_threads`: two ([`smooth_into_two_threads`]) when the pool has two for
/// each, else one ([`smooth_into`]). The outputs are the same either way; the second thread
/// only pays where it would otherwise sit idle.
///
/// ```
/// assert_eq!(kneel_ekf::smoother_threads(2, 1), 2); // one smoother on two cores
/// assert_eq!(kneel_ekf::smoother_threads(2, 2), 1); // two smoothers share two cores
/// assert_eq!(kneel_ekf::smoother_threads(4, 2), 2);
/// ```
pub fn smoother_threads(pool_threads: usize, smoothers_at_once: usize) -> usize {
    if pool_threads >= 2 * smoothers_at_once.max(1) { 2 } else { 1 }
}

/// [`smooth_into`] with the backward and the forward filter on two threads at once: the same
/// outputs, value for value, in about the time of one filter and the combination, for the
/// forward filter's outputs held until the backward one is done (about 110 bytes per sample).
/// For a caller with a core to spare; the errors are those of [`smooth_into`] (the backward
/// filter's first).
pub fn smooth_into_two_threads(
    t_s: &[f64],
    gyro_rad_s: &[[f64; 3]],
    accel_m_s2: &[[f64; 3]],
    params: &Params,
    mut sink: impl FnMut(Output),
) -> Result<()> {
    smooth_dyn(t_s, gyro_rad_s, accel_m_s2, params, true, &mut sink)
}

/// [`smooth_into`] (or with `two_threads` [`smooth_into_two_threads`]) with the sink behind a
/// pointer: the smoother is compiled once, here.
fn smooth_dyn(t_s: &[f64], gyro_rad_s: &[[f64; 3]], accel_m_s2: &[[f64; 3]], params: &Params, two_threads: bool, sink: &mut dyn FnMut(Output)) -> Result<()> {
    check_inputs(t_s, gyro_rad_s, accel_m_s2)?;
    if t_s.is_empty() {
        return Ok(());
    }
    let mut prep = Prepared::new(t_s, gyro_rad_s, accel_m_s2, params)?;
    let mut back = prep.collector();
    let forward = |sink: &mut dyn FnMut(Output)| incline_into(t_s, gyro_rad_s, accel_m_s2, params, sink);
    // With two threads the forward filter runs beside the backward one and its outputs wait.
    let held = if two_threads {
        let (backward, held) = std::thread::scope(|s| {
            let held = s.spawn(|| {
                let mut out = Vec::with_capacity(t_s.len());
                forward(&mut |o| out.push(o)).map(|()| out)
            });
            let backward = incline_into(&prep.t_rev, &prep.g_rev, &prep.a_rev, params, |o| back.push(o));
            (backward, held.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
        });
        backward?;
        Some(held?)
    } else {
        incline_into(&prep.t_rev, &prep.g_rev, &prep.a_rev, params, |o| back.push(o))?;
        None
    };
    let back = back.done(prep.t_conv_b);
    prep.free_reversed();
    finish(t_s, gyro_rad_s, accel_m_s2, params, &prep.start, back, |f| match held {
        Some(outputs) => {
            outputs.into_iter().for_each(f);
            Ok(())
        }
        None => forward(f),
    }, sink)
}

/// A non-empty, checked recording made ready for the two filters: its start and the
/// time-reversed copy the backward filter runs on.
struct Prepared {
    start: crate::batch::InitialConditions,
    keep_bias: bool,
    t_rev: Vec<f64>,
    g_rev: Vec<[f64; 3]>,
    a_rev: Vec<[f64; 3]>,
    t_conv_b: f64,
}

impl Prepared {
    fn new(t_s: &[f64], gyro_rad_s: &[[f64; 3]], accel_m_s2: &[[f64; 3]], params: &Params) -> Result<Prepared> {
        let start = initial_conditions(t_s, gyro_rad_s, accel_m_s2, params)?;
        let staged = params.smooth_gyro_tau_s > 0.0;
        // The backward filter's bias estimates, for a gyro stage without a still start to take
        // its bias from (12 bytes per sample).
        let keep_bias = staged && start.still_samples < 10;
        let t_rev: Vec<f64> = t_s.iter().rev().map(|t| -t).collect();
        let g_rev = reversed(gyro_rad_s, params.angle_integration, |g| [-g[0], -g[1], -g[2]]);
        let a_rev = reversed(accel_m_s2, params.angle_integration, |a| *a);
        let t_conv_b = converge(params, initial_conditions(&t_rev, &g_rev, &a_rev, params)?.still_samples >= 10);
        Ok(Prepared { start, keep_bias, t_rev, g_rev, a_rev, t_conv_b })
    }

    /// Collects the backward filter's outputs.
    fn collector(&self) -> BackwardRun {
        let n = self.t_rev.len();
        BackwardRun { samples: Vec::with_capacity(n), bias: Vec::with_capacity(if self.keep_bias { n } else { 0 }), keep_bias: self.keep_bias, t_conv: 0.0 }
    }

    /// Free the reversed copy once the backward filter has run.
    fn free_reversed(&mut self) {
        (self.t_rev, self.g_rev, self.a_rev) = (Vec::new(), Vec::new(), Vec::new());
    }
}

/// The convergence time of a filter's weight: 0 when it started from a still window.
fn converge(params: &Params, still: bool) -> f64 {
    if still {
        0.0
    } else {
        params.smooth_converge_s
    }
}

/// What the backward filter left, in reversed time order until [`BackwardRun::done`].
struct BackwardRun {
    samples: Vec<Backward>,
    bias: Vec<[f32; 3]>,
    keep_bias: bool,
    t_conv: f64,
}

impl BackwardRun {
    fn push(&mut self, o: Output) {
        self.samples.push(Backward { up: o.up, sigma_rad: o.sigma_deg.to_radians(), flags: o.flags.0 });
        // Time reversal negates the gyro, and with it the bias the backward filter sees.
        if self.keep_bias && o.gyro_bias_rad_s.iter().all(|v| v.is_finite()) {
            self.bias.push(o.gyro_bias_rad_s.map(|v| -v as f32));
        }
    }

    fn done(mut self, t_conv: f64) -> BackwardRun {
        self.samples.reverse();
        self.t_conv = t_conv;
        self
    }
}

/// Combine the forward filter's outputs, which `forward` hands to its sink in time order,
/// with the backward filter's, and add the gyro stage.
#[allow(clippy::too_many_arguments)]
fn finish(
    t_s: &[f64],
    gyro_rad_s: &[[f64; 3]],
    accel_m_s2: &[[f64; 3]],
    params: &Params,
    start: &crate::batch::InitialConditions,
    back: BackwardRun,
    forward: impl FnOnce(&mut dyn FnMut(Output)) -> Result<()>,
    mut sink: impl FnMut(Output),
) -> Result<()> {
    let n = t_s.len();
    let staged = params.smooth_gyro_tau_s > 0.0;
    let still_start = start.still_samples >= 10;
    let BackwardRun { samples: backward, bias: mut backward_bias, t_conv: t_conv_b, .. } = back;
    let t_conv_f = converge(params, still_start);
    let (t_first, t_last) = (t_s[0], t_s[n - 1]);
    let ramp = |tau: f64, t_conv: f64| if t_conv <= 0.0 { 1.0 } else { (tau / t_conv).clamp(0.0, 1.0).powi(2) };
    let mut i = 0usize;
    let mut two_filter = |f: Output| {
        let b = backward[i];
        let t = t_s[i];
        i += 1;
        combine(&f, &b, ramp(t - t_first, t_conv_f), ramp(t_last - t, t_conv_b))
    };
    if !staged {
        return forward(&mut |f| sink(two_filter(f)));
    }
    // The stage's gyro bias: the mean over the still start when there is one (the forward
    // filter's own initial estimate), else the median of the backward filter's estimates.
    let bias = if still_start { Vector3::from(start.gyro_bias_rad_s) } else { median(&mut backward_bias) };
    drop(backward_bias);
    let stage = GyroStage::new(t_s, gyro_rad_s, accel_m_s2, params, bias, start.first_valid);
    let accel = stage.filtered_accel();
    let mut attitude = stage.attitudes().zip(&accel);
    forward(&mut |f| {
        let mut o = two_filter(f);
        let (q, filtered) = attitude.next().expect("one attitude per sample");
        stage.blend(&mut o, &q, filtered);
        sink(o)
    })
}

/// [`smooth`] over several recordings, the forward and backward filters of two recordings at a
/// time stepped together in the vector lanes ([`crate::incline_many`]): the outputs of each
/// recording equal [`smooth`]'s, value for value. A recording that [`smooth`] would refuse makes
/// the call fail with [`crate::Error::InRecording`] naming it. The input checks (lengths, times,
/// a usable accelerometer sample) are made for every recording before any output; only a
/// recording whose one usable accelerometer sample is its first, which the backward filter does
/// not see under the default latest-sample rule, is refused when its turn comes.
pub fn smooth_many(recordings: &[crate::Recording<'_>], params: &Params) -> Result<Vec<Vec<Output>>> {
    let mut out: Vec<Vec<Output>> = recordings.iter().map(|r| Vec::with_capacity(r.t_s.len())).collect();
    smooth_many_into(recordings, params, |k, o| out[k].push(o))?;
    Ok(out)
}

/// [`smooth_many`], handing each output to `sink` with its recording's index: each
/// recording's outputs in time order, the recordings in order.
pub fn smooth_many_into(recordings: &[crate::Recording<'_>], params: &Params, mut sink: impl FnMut(usize, Output)) -> Result<()> {
    smooth_many_dyn(recordings, params, &mut sink)
}

/// [`smooth_many_into`] with the sink behind a pointer: the lanes are compiled once, here.
fn smooth_many_dyn(recordings: &[crate::Recording<'_>], params: &Params, sink: &mut dyn FnMut(usize, Output)) -> Result<()> {
    params.validate()?;
    let wrap = |k: usize| move |e: crate::Error| crate::Error::InRecording { index: k, source: Box::new(e) };
    for (k, r) in recordings.iter().enumerate() {
        check_inputs(r.t_s, r.gyro_rad_s, r.accel_m_s2).map_err(wrap(k))?;
        if !r.t_s.is_empty() {
            initial_conditions(r.t_s, r.gyro_rad_s, r.accel_m_s2, params).map_err(wrap(k))?;
        }
    }
    // Two recordings at a time: their forward and backward filters fill the four lanes, and only
    // two recordings' reversed copies and forward outputs are held at once.
    let todo: Vec<usize> = (0..recordings.len()).filter(|&k| !recordings[k].t_s.is_empty()).collect();
    for pair in todo.chunks(2) {
        let mut preps = Vec::with_capacity(2);
        for &k in pair {
            let r = &recordings[k];
            preps.push(Prepared::new(r.t_s, r.gyro_rad_s, r.accel_m_s2, params).map_err(wrap(k))?);
        }
        let mut runs = Vec::with_capacity(4);
        for (&k, prep) in pair.iter().zip(&preps) {
            let r = &recordings[k];
            runs.push(*r);
            runs.push(crate::Recording { t_s: &prep.t_rev, gyro_rad_s: &prep.g_rev, accel_m_s2: &prep.a_rev });
        }
        let mut fwd: Vec<Vec<Output>> = pair.iter().map(|&k| Vec::with_capacity(recordings[k].t_s.len())).collect();
        let mut back: Vec<BackwardRun> = preps.iter().map(Prepared::collector).collect();
        crate::lanes::many_into(&runs, params, &mut |j, o| if j % 2 == 0 { fwd[j / 2].push(o) } else { back[j / 2].push(o) })
            .map_err(|e| match e {
                crate::Error::InRecording { index, source } => crate::Error::InRecording { index: pair[index / 2], source },
                e => e,
            })?;
        drop(runs);
        for (((&k, mut prep), back), fwd) in pair.iter().zip(preps).zip(back).zip(fwd) {
            prep.free_reversed();
            let r = &recordings[k];
            let back = back.done(prep.t_conv_b);
            finish(r.t_s, r.gyro_rad_s, r.accel_m_s2, params, &prep.start, back, |f| {
                fwd.into_iter().for_each(f);
                Ok(())
            }, |o| sink(k, o))?;
        }
    }
    Ok(())
}

/// The per-axis median of bias estimates (zero where there are none).
fn median(bias: &mut [[f32; 3]]) -> Vector3<f64> {
    let mut m = Vector3::zeros();
    if bias.is_empty() {
        return m;
    }
    let mid = bias.len() / 2;
    for k in 0..3 {
        let (_, v, _) = bias.select_nth_unstable_by(mid, |a, b| a[k].total_cmp(&b[k]));
        m[k] = f64::from(v[k]);
    }
    m
}

/// The zero-phase gyro stage of the smoother (`smooth_gyro_tau_s` > 0).
///
/// Within each stretch of usable gyro samples, the gyro less one constant bias is integrated
/// into the attitude `R_k` of the sensor in a frame that turns with the integration's error
/// only; the accelerometer samples expressed in that
/// frame, `R_k f_k`, are low-passed forward and backward (twice, first order, time constant τ),
/// which keeps their mean, gravity, without lag; `R_kᵀ` of its direction is the stage's `up`.
/// Over a few τ the gyro's integration error is small, and because the averaging window is
/// symmetric a slow drift of the frame (a residual bias) cancels to first order. The result is
/// averaged with the two-filter estimate: the stage takes the accelerometer's linear
/// accelerations out by averaging where the EKF models them, and each is better on different
/// motions (`docs/ekf.md`).
struct GyroStage<'a> {
    t_s: &'a [f64],
    gyro_rad_s: &'a [[f64; 3]],
    accel_m_s2: &'a [[f64; 3]],
    bias: Vector3<f64>,
    means: bool,
    tau_s: f64,
    accel_range: f64,
    gravity_m_s2: f64,
    mean_step_s: f64,
    /// Per sample: whether the stage's attitude restarts here (no usable step to it).
    restart: Vec<bool>,
}

impl<'a> GyroStage<'a> {
    /// `first_valid`: the forward filter's first sample (where it initialises).
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(Δt ≤ max_gap)` is also true for a NaN step
    fn new(t_s: &'a [f64], gyro_rad_s: &'a [[f64; 3]], accel_m_s2: &'a [[f64; 3]], params: &Params, bias: Vector3<f64>, first_valid: usize) -> GyroStage<'a> {
        let gyro_range = params.gyro_range_rad_s();
        let usable = |k: usize| gyro_rad_s[k].iter().all(|x| x.is_finite() && x.abs() < gyro_range);
        let means = params.samples_are_means();
        let n = t_s.len();
        let mean_step_s = if n > 1 { (t_s[n - 1] - t_s[0]) / (n - 1) as f64 } else { 0.0 };
        // The stage restarts where the filter starts or re-initialises after a gap, and where
        // the rotation over the step to a sample is not known.
        let restart = (0..n)
            .map(|k| k <= first_valid || !(t_s[k] - t_s[k - 1] <= params.max_gap_s) || !usable(k) || (!means && !usable(k - 1)))
            .collect();
        GyroStage {
            t_s,
            gyro_rad_s,
            accel_m_s2,
            bias,
            means,
            tau_s: params.smooth_gyro_tau_s,
            accel_range: params.accel_range_m_s2(),
            gravity_m_s2: params.gravity_m_s2,
            mean_step_s,
            restart,
        }
    }

    /// The attitudes `R_k` in time order.
    fn attitudes(&self) -> impl Iterator<Item = UnitQuaternion<f64>> + '_ {
        let mut q = UnitQuaternion::identity();
        (0..self.t_s.len()).map(move |k| {
            if self.restart[k] {
                q = UnitQuaternion::identity();
            } else {
                let z = Vector3::from(self.gyro_rad_s[k]);
                let w = if self.means { z } else { 0.5 * (z + Vector3::from(self.gyro_rad_s[k - 1])) } - self.bias;
                q *= UnitQuaternion::from_scaled_axis(w * (self.t_s[k] - self.t_s[k - 1]));
            }
            q
        })
    }

    /// The accelerometer in the stage's frame, low-passed forward and backward, with its weight
    /// (32 bytes per sample). A sample with a missing component, a norm below 10⁻³ g (the
    /// filter's invalid sample) or a component beyond twice the sensor's range (not a reading of
    /// such a sensor) has weight 0. Components beyond the range are taken at the range, as a
    /// clipping sensor reports them: leaving such samples out would bias the mean by the part of
    /// the peak within the range.
    fn filtered_accel(&self) -> Vec<[f64; 4]> {
        let (range, tiny) = (self.accel_range, 1e-3 * self.gravity_m_s2);
        let mut s: Vec<[f64; 4]> = self
            .attitudes()
            .zip(self.accel_m_s2)
            .map(|(q, a)| {
                let a = Vector3::from(*a);
                if a.iter().all(|x| x.is_finite() && x.abs() <= 2.0 * range) && a.norm() >= tiny {
                    let f = q * a.map(|x| x.clamp(-range, range));
                    [f.x, f.y, f.z, 1.0]
                } else {
                    [0.0; 4]
                }
            })
            .collect();
        for _ in 0..2 {
            self.low_pass(&mut s, false);
            self.low_pass(&mut s, true);
        }
        s
    }

    /// First-order low-pass of `s` in place, forward or backward in time, over each stretch of
    /// [`GyroStage::attitudes`] alone: outside its stretch a sample counts as zero, so that after
    /// all passes the weight channel is the part of the (symmetric) averaging kernel that fell on
    /// usable samples of the stretch: near 1 inside, about ½ at a stretch's ends.
    fn low_pass(&self, s: &mut [[f64; 4]], backward: bool) {
        let n = s.len();
        let mut y = [0.0; 4];
        // The step's weight, recomputed only when the step changes.
        let (mut last_dt, mut a) = (f64::NAN, 0.0);
        for j in 0..n {
            // `later` is the sample at the end of the step that joins k to the sample before it
            // in the sweep's order.
            let (k, later) = if backward { (n - 1 - j, n - j) } else { (j, j) };
            // A stretch's first sample in the sweep enters with the weight of a mean step.
            let dt = if j == 0 || self.restart[later] {
                y = [0.0; 4];
                self.mean_step_s
            } else {
                self.t_s[later] - self.t_s[later - 1]
            };
            if dt != last_dt {
                (last_dt, a) = (dt, 1.0 - (-dt / self.tau_s).exp());
            }
            for c in 0..4 {
                y[c] += a * (s[k][c] - y[c]);
            }
            s[k] = y;
        }
    }

    /// Average a usable output's `up` (and its angles) with the stage's, the stage's weight
    /// falling from 1 to 0 as the part of its averaging kernel on usable samples, w, falls from
    /// 1 to ½ (near the ends of a stretch its average is one-sided, and linear accelerations do
    /// not cancel in it).
    fn blend(&self, o: &mut Output, q: &UnitQuaternion<f64>, filtered: &[f64; 4]) {
        let [x, y, z, w] = *filtered;
        let f = Vector3::new(x, y, z);
        let norm = f.norm();
        let weight = (2.0 * w - 1.0).min(1.0);
        if !(weight > 0.0 && norm.is_finite() && norm > 0.0 && o.up.iter().all(|v| v.is_finite())) {
            return;
        }
        let u = Vector3::from(o.up) + q.inverse_transform_vector(&(f / norm)) * weight;
        let norm = u.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return;
        }
        let u = u / norm;
        let (roll, pitch) = euler::angles_from_up(o.seq, &u);
        o.up = [u.x, u.y, u.z];
        o.roll_deg = roll.to_degrees();
        o.pitch_deg = pitch.to_degrees();
    }
}

/// The samples of the time-reversed recording (`map` negates the gyro). With `angle_integration
/// = "latest"` each sample is the mean over the sample period that ends at its time stamp, so the
/// reversed step from `t_{i+1}` back to `t_i` is covered by sample `i + 1`, not `i`: the reversed
/// sequence is shifted by one sample (the last one repeated) so that the backward filter, which
/// takes each sample as the mean over the step that ends at it, gets the sample that covers it.
fn reversed(x: &[[f64; 3]], rule: AngleIntegration, map: impl Fn(&[f64; 3]) -> [f64; 3]) -> Vec<[f64; 3]> {
    match rule {
        AngleIntegration::Latest => {
            let n = x.len();
            (0..n).map(|j| map(&x[if j == 0 { n - 1 } else { n - j }])).collect()
        }
        AngleIntegration::Midpoint | AngleIntegration::Paper => x.iter().rev().map(map).collect(),
    }
}

/// How far apart (in σ of the difference) the forward and backward `up` may be to be combined.
const CONSISTENCY_SIGMA: f64 = 3.0;

fn combine(f: &Output, b: &Backward, scale_f: f64, scale_b: f64) -> Output {
    let sf = f.sigma_deg.to_radians();
    let weight = |s: f64, scale: f64| if s.is_finite() && s > 0.0 { scale / (s * s) } else { 0.0 };
    let (wf, wb) = (weight(sf, scale_f), weight(b.sigma_rad, scale_b));
    // Both filters still converging (a short recording in motion): the forward one alone.
    let (wf, wb) = if wf + wb > 0.0 { (wf, wb) } else { (1.0, 0.0) };
    // The two disagree by more than their uncertainties allow (a filter that has not converged
    // yet, or converged wrongly, after starting in motion): the forward one alone, so that the
    // smoother is never much worse than the causal filter.
    let apart = crate::inclination_error_deg(&f.up, &b.up).to_radians();
    let (wf, wb) = if sf.is_finite() && b.sigma_rad.is_finite() && apart > CONSISTENCY_SIGMA * (sf * sf + b.sigma_rad * b.sigma_rad).sqrt() {
        (1.0, 0.0)
    } else {
        (wf, wb)
    };
    let mut o = *f;
    o.flags = Flags(f.flags.0 | b.flags | Flags::SMOOTHED);
    let u = nalgebra::Vector3::from(f.up) * wf + nalgebra::Vector3::from(b.up) * wb;
    let norm = u.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return o;
    }
    let u = u / norm;
    let (roll, pitch) = euler::angles_from_up(f.seq, &u);
    o.up = [u.x, u.y, u.z];
    o.roll_deg = roll.to_degrees();
    o.pitch_deg = pitch.to_degrees();
    // The σ of the weighted mean of the two, each at its own σ.
    let term = |w: f64, s: f64| if w > 0.0 { (w / (wf + wb) * s).powi(2) } else { 0.0 };
    o.sigma_deg = (term(wf, sf) + term(wb, b.sigma_rad)).sqrt().to_degrees();
    o
}
