//! The glue between the libraries that several subcommands share: inclination of a stream,
//! IMU-only calibration, knee angle. No estimation here: each step calls one library function.

use std::io::Write;
use std::ops::Range;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use kneel_ekf::Output;
use kneel_knee::{Calibration, CalibrationQuality, FusionInput, ImuRecording, KneeSample};
use kneel_sdlog::ImuStream;

use crate::cli::{Method, StaticWindow, TimeRange};
use crate::config::Config;

/// What is kept of a filter's outputs, sample by sample: every field ([`Output`], for the
/// inclination CSVs), or only what the knee needs ([`Ups`], 32 bytes a sample instead of 120).
pub trait Collect: Send {
    /// Room for `n` samples.
    fn with_capacity(n: usize) -> Self;
    /// One sample's output.
    fn push(&mut self, o: Output);
    /// How many samples so far.
    fn len(&self) -> usize;
}

impl Collect for Vec<Output> {
    fn with_capacity(n: usize) -> Self {
        Vec::with_capacity(n)
    }
    fn push(&mut self, o: Output) {
        Vec::push(self, o);
    }
    fn len(&self) -> usize {
        Vec::len(self)
    }
}

/// The `up` vectors and their 1-σ of a filter run: all the knee estimators and the
/// calibration take from it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ups {
    /// `up`, per sample.
    pub up: Vec<[f64; 3]>,
    /// Its 1-σ, degrees.
    pub sigma_deg: Vec<f64>,
}

impl Collect for Ups {
    fn with_capacity(n: usize) -> Self {
        Ups { up: Vec::with_capacity(n), sigma_deg: Vec::with_capacity(n) }
    }
    fn push(&mut self, o: Output) {
        self.up.push(o.up);
        self.sigma_deg.push(o.sigma_deg);
    }
    fn len(&self) -> usize {
        self.up.len()
    }
}

impl From<&[Output]> for Ups {
    fn from(out: &[Output]) -> Ups {
        let mut u = Ups::with_capacity(out.len());
        for o in out {
            u.push(*o);
        }
        u
    }
}

/// Run the inclination filter over a stream (DESIGN §2), ticking `bar` as it goes. `smooth`:
/// the offline smoother (forward and time-reversed filters combined, then the gyro stage) instead of the
/// causal filter.
pub fn incline(
    stream: &ImuStream,
    cfg: &Config,
    smooth: bool,
    bar: &ProgressBar,
) -> Result<Vec<Output>> {
    incline_on(stream, cfg, smooth, 1, bar)
}

/// The threads a smoother may use when `share` callers run smoothers side by side
/// ([`kneel_ekf::smoother_threads`] of the rayon pool: `RAYON_NUM_THREADS`, else the machine's
/// cores).
pub fn smoother_threads(share: usize) -> usize {
    kneel_ekf::smoother_threads(rayon::current_num_threads(), share)
}

/// [`incline`] with `threads` (1 or 2) for the smoother, keeping what `C` keeps of the
/// outputs; the same outputs either way.
pub fn incline_on<C: Collect>(
    stream: &ImuStream,
    cfg: &Config,
    smooth: bool,
    threads: usize,
    bar: &ProgressBar,
) -> Result<C> {
    let mut out = C::with_capacity(stream.len());
    const TICK: usize = 4096;
    let sink = |o| {
        out.push(o);
        if out.len() % TICK == 0 {
            bar.inc(TICK as u64);
        }
    };
    let (t, g, a) = (&stream.t_s, &stream.gyro_rad_s, &stream.accel_m_s2);
    let r = match (smooth, threads) {
        (true, 2..) => kneel_ekf::smooth_into_two_threads(t, g, a, &cfg.ekf, sink),
        (true, _) => kneel_ekf::smooth_into(t, g, a, &cfg.ekf, sink),
        (false, _) => kneel_ekf::incline_into(t, g, a, &cfg.ekf, sink),
    };
    r.with_context(|| {
        format!(
            "inclination {} on `{}`",
            if smooth { "smoother" } else { "filter" },
            stream.label
        )
    })?;
    bar.inc((out.len() % TICK) as u64);
    Ok(out)
}

/// [`incline`] on the thigh and the shank, both on this thread: with `smooth`, their four
/// filters (each unit's forward and backward) step side by side in the vector lanes
/// (`kneel_ekf::smooth_many`), for less work than one after the other; the two causal filters
/// run one after the other (`kneel_ekf::incline_many` does so for two recordings, which would
/// leave half the lanes empty). The same outputs, bit for bit. For a thread whose neighbours are
/// busy with other recordings; on idle cores a thread per unit is faster.
pub fn incline_pair_in_lanes<C: Collect>(
    thigh: &ImuStream,
    shank: &ImuStream,
    cfg: &Config,
    smooth: bool,
    bar: &ProgressBar,
) -> Result<(C, C)> {
    let streams = [thigh, shank];
    let recs = streams.map(|s| kneel_ekf::Recording {
        t_s: &s.t_s,
        gyro_rad_s: &s.gyro_rad_s,
        accel_m_s2: &s.accel_m_s2,
    });
    let mut out = streams.map(|s| C::with_capacity(s.len()));
    const TICK: usize = 4096;
    let mut n = 0usize;
    let sink = |k: usize, o| {
        out[k].push(o);
        n += 1;
        if n % TICK == 0 {
            bar.inc(TICK as u64);
        }
    };
    let r = if smooth {
        kneel_ekf::smooth_many_into(&recs, &cfg.ekf, sink)
    } else {
        kneel_ekf::incline_many_into(&recs, &cfg.ekf, sink)
    };
    let what = if smooth { "smoother" } else { "filter" };
    match r {
        Ok(()) => {}
        Err(kneel_ekf::Error::InRecording { index, source }) => {
            return Err(anyhow::Error::new(*source)
                .context(format!("inclination {what} on `{}`", streams[index].label)));
        }
        Err(e) => return Err(anyhow::Error::new(e).context(format!("inclination {what}"))),
    }
    bar.inc((n % TICK) as u64);
    let [t, s] = out;
    Ok((t, s))
}

/// Write the inclination CSV of DESIGN §4: `t,roll_deg,pitch_deg,seq,up_x,up_y,up_z,sigma_deg,flags`.
pub fn write_inclination_csv(
    w: &mut dyn Write,
    t_s: &[f64],
    out: &[Output],
) -> std::io::Result<()> {
    writeln!(w, "t,roll_deg,pitch_deg,seq,up_x,up_y,up_z,sigma_deg,flags")?;
    // Rows are formatted into a block of our own and handed on 64 KiB at a time: each formatted
    // piece would otherwise be a call through `w`.
    let f = kneel_knee::Fixed;
    let mut block = Vec::with_capacity((1 << 16) + 256);
    for (t, o) in t_s.iter().zip(out) {
        writeln!(
            block,
            "{},{},{},{},{},{},{},{},{}",
            f(*t, 6),
            f(o.roll_deg, 5),
            f(o.pitch_deg, 5),
            o.seq,
            f(o.up[0], 8),
            f(o.up[1], 8),
            f(o.up[2], 8),
            f(o.sigma_deg, 5),
            o.flags.0
        )?;
        if block.len() >= 1 << 16 {
            w.write_all(&block)?;
            block.clear();
        }
    }
    w.write_all(&block)
}

/// A thigh and a shank stream with their inclinations, sample-aligned.
#[derive(Debug)]
pub struct Pair<'a> {
    /// Thigh IMU samples.
    pub thigh: &'a ImuStream,
    /// Shank IMU samples.
    pub shank: &'a ImuStream,
    /// Thigh `up`.
    pub up_thigh: Vec<[f64; 3]>,
    /// Shank `up`.
    pub up_shank: Vec<[f64; 3]>,
    /// Thigh inclination 1-σ, degrees.
    pub sigma_thigh_deg: Vec<f64>,
    /// Shank inclination 1-σ, degrees.
    pub sigma_shank_deg: Vec<f64>,
}

impl<'a> Pair<'a> {
    /// Pair two streams with their filter outputs, checking they share one time base.
    pub fn new(
        thigh: &'a ImuStream,
        shank: &'a ImuStream,
        inc_thigh: &[Output],
        inc_shank: &[Output],
    ) -> Result<Pair<'a>> {
        Pair::from_ups(thigh, shank, inc_thigh.into(), inc_shank.into())
    }

    /// [`Pair::new`] from what the knee takes of the outputs.
    pub fn from_ups(thigh: &'a ImuStream, shank: &'a ImuStream, inc_thigh: Ups, inc_shank: Ups) -> Result<Pair<'a>> {
        let Ups { up: up_thigh, sigma_deg: sigma_thigh_deg } = inc_thigh;
        let Ups { up: up_shank, sigma_deg: sigma_shank_deg } = inc_shank;
        let p = Pair {
            thigh,
            shank,
            up_thigh,
            up_shank,
            sigma_thigh_deg,
            sigma_shank_deg,
        };
        kneel_knee::check_pair(&p.recording_thigh(), &p.recording_shank()).with_context(|| {
            format!(
                "thigh `{}` ({} samples) and shank `{}` ({} samples) do not form one recording (decode raw logs together with `kneel decode`)",
                thigh.label,
                thigh.len(),
                shank.label,
                shank.len()
            )
        })?;
        Ok(p)
    }

    /// The first and last sample time of the samples `r`, s (NaN where there is none).
    pub fn span_s(&self, r: &Range<usize>) -> [f64; 2] {
        let at = |i: usize| self.thigh.t_s.get(i).copied().unwrap_or(f64::NAN);
        [at(r.start), at(r.end.saturating_sub(1).max(r.start))]
    }

    fn recording_thigh(&self) -> ImuRecording<'_> {
        ImuRecording {
            t_s: &self.thigh.t_s,
            gyro_rad_s: &self.thigh.gyro_rad_s,
            accel_m_s2: &self.thigh.accel_m_s2,
            up: &self.up_thigh,
        }
    }

    fn recording_shank(&self) -> ImuRecording<'_> {
        ImuRecording {
            t_s: &self.shank.t_s,
            gyro_rad_s: &self.shank.gyro_rad_s,
            accel_m_s2: &self.shank.accel_m_s2,
            up: &self.up_shank,
        }
    }

    /// IMU-only calibration (hinge axes from the movement, `M12_0` from the standing window,
    /// given or found: `quality.static_window_s` says which samples it took).
    pub fn calibrate(
        &self,
        static_s: StaticWindow,
        functional: Option<TimeRange>,
        cfg: &Config,
    ) -> Result<(Calibration, CalibrationQuality)> {
        let fw = functional.map(|r| [r.start_s, r.end_s]);
        static_s
            .to_knee()
            .calibrate(&self.recording_thigh(), &self.recording_shank(), fw, &cfg.calibrate)
            .with_context(|| {
                format!(
                    "IMU-only calibration (static window {static_s}{})",
                    functional
                        .map(|f| format!(", functional window {f}"))
                        .unwrap_or_default()
                )
            })
    }

    /// The whole recording on one calibration: `calib`, or one made on `static_s` (and the
    /// movement window `functional`, by default the movement after it).
    pub fn calibrate_whole(&self, calib: Option<Calibration>, static_s: Option<StaticWindow>, functional: Option<TimeRange>, cfg: &Config) -> Result<CalibratedPart> {
        let range = 0..self.thigh.len();
        match (calib, static_s) {
            (Some(calib), _) => Ok(CalibratedPart { range, calib, reference: None, made: None }),
            (None, Some(w)) => {
                let (calib, q) = self.calibrate(w, functional, cfg)?;
                Ok(CalibratedPart { range, calib, reference: Some(reference_window(w, &q)), made: Some((w, q)) })
            }
            (None, None) => anyhow::bail!("no calibration: give a calibration file or a standing window"),
        }
    }

    /// A calibration per standing window (`kneel_knee::calibration_parts`): each part serves
    /// from its window's start (the first from the recording's) to the next window's start;
    /// its movement window is `functional[k]`, or the movement after its standing window up to
    /// the next. `each(k, n, plan, None)` is told of a part before it is calibrated, and
    /// `each(k, n, plan, Some(part))` after.
    pub fn calibrate_parts(
        &self,
        windows: &[[f64; 2]],
        functional: Option<&[[f64; 2]]>,
        cfg: &Config,
        mut each: impl FnMut(usize, usize, &kneel_knee::CalibrationPart, Option<&CalibratedPart>),
    ) -> Result<Vec<CalibratedPart>> {
        let plan = kneel_knee::calibration_parts(&self.thigh.t_s, windows, functional)?;
        let n = plan.len();
        let range = |[start_s, end_s]: [f64; 2]| TimeRange { start_s, end_s };
        let mut parts = Vec::with_capacity(n);
        for (k, p) in plan.into_iter().enumerate() {
            each(k, n, &p, None);
            let w = StaticWindow::Range(range(p.static_s));
            let (calib, q) = self
                .calibrate(w, Some(range(p.functional_s)), cfg)
                .with_context(|| kneel_knee::part_label(k, n))?;
            let part = CalibratedPart { range: p.range.clone(), calib, reference: Some(reference_window(w, &q)), made: Some((w, q)) };
            each(k, n, &p, Some(&part));
            parts.push(part);
        }
        Ok(parts)
    }

    /// The knee angle over every part, each on its own calibration (the estimator starts
    /// afresh at each part).
    pub fn knee_parts(&self, parts: &[CalibratedPart], method: Method, cfg: &Config, smooth: bool) -> Result<Vec<KneeSample>> {
        let mut knee = Vec::with_capacity(self.thigh.len());
        for p in parts {
            knee.extend(self.knee_in(p.range.clone(), method, &p.calib, cfg, smooth, p.reference)?);
        }
        Ok(knee)
    }

    /// The mounting check's report of every part on its own calibration; with several parts
    /// each report's warnings begin with its part's name (`kneel_knee::part_label`).
    pub fn check_parts(&self, parts: &[CalibratedPart], cfg: &Config) -> Result<Vec<kneel_knee::MountingReport>> {
        let n = parts.len();
        parts
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let report = self.check_mounting_in(p.range.clone(), &p.calib, cfg)?.report(&cfg.calibrate);
                Ok(if n > 1 { report.with_label(&kneel_knee::part_label(k, n)) } else { report })
            })
            .collect()
    }

    /// The mounting check of `calib` over the recording (`kneel_knee::check_mounting`).
    pub fn check_mounting(&self, calib: &Calibration, cfg: &Config) -> Result<kneel_knee::MountingCheck> {
        self.check_mounting_in(0..self.thigh.len(), calib, cfg)
    }

    /// [`Pair::check_mounting`] over the samples `range` only.
    pub fn check_mounting_in(&self, range: Range<usize>, calib: &Calibration, cfg: &Config) -> Result<kneel_knee::MountingCheck> {
        let (t, s) = (self.recording_thigh(), self.recording_shank());
        kneel_knee::check_mounting(&t.range(range.clone()), &s.range(range), calib, &cfg.calibrate)
            .context("mounting check")
    }

    /// The knee angle by the chosen estimator; `smooth`: the fusion's RTS smoother (offline)
    /// instead of its causal filter (the paper estimator has no state to smooth).
    /// `reference`: a still standing window in the calibration pose (knee = knee0 there), from
    /// which the fusion learns the inclinations' slow offset.
    pub fn knee(
        &self,
        method: Method,
        calib: &Calibration,
        cfg: &Config,
        smooth: bool,
        reference: Option<TimeRange>,
    ) -> Result<Vec<KneeSample>> {
        self.knee_in(0..self.thigh.len(), method, calib, cfg, smooth, reference)
    }

    /// [`Pair::knee`] over the samples `range` only (the estimator starts afresh there).
    pub fn knee_in(
        &self,
        r: Range<usize>,
        method: Method,
        calib: &Calibration,
        cfg: &Config,
        smooth: bool,
        reference: Option<TimeRange>,
    ) -> Result<Vec<KneeSample>> {
        let input = FusionInput {
            t_s: &self.thigh.t_s,
            gyro_thigh_rad_s: &self.thigh.gyro_rad_s,
            gyro_shank_rad_s: &self.shank.gyro_rad_s,
            up_thigh: &self.up_thigh,
            up_shank: &self.up_shank,
            sigma_thigh_deg: Some(&self.sigma_thigh_deg),
            sigma_shank_deg: Some(&self.sigma_shank_deg),
        };
        let estimator = method.estimator(cfg, smooth);
        estimator
            .run(&input.range(r), calib, reference.map(|w| [w.start_s, w.end_s]))
            .with_context(|| format!("knee angle ({} estimator)", estimator.name()))
    }
}

/// One stretch of a recording with its calibration.
#[derive(Debug, Clone)]
pub struct CalibratedPart {
    /// Its samples.
    pub range: Range<usize>,
    /// Its calibration.
    pub calib: Calibration,
    /// The fusion's reference pose (the standing window calibrated on).
    pub reference: Option<TimeRange>,
    /// The standing window as asked and the calibration's quality, when it was made here
    /// (None for a calibration file).
    pub made: Option<(StaticWindow, CalibrationQuality)>,
}

/// Write the knee CSV of DESIGN §4 (`t,knee_deg,sigma_deg,observability,flags`).
pub fn write_knee_csv(w: &mut dyn Write, t_s: &[f64], knee: &[KneeSample]) -> Result<()> {
    kneel_knee::write_knee_csv(w, t_s, knee).map_err(anyhow::Error::new)
}

/// The fusion's reference window after a calibration on `static_s`: the range given, or the
/// window found.
pub fn reference_window(static_s: StaticWindow, q: &CalibrationQuality) -> TimeRange {
    let [start_s, end_s] = static_s.to_knee().reference(q);
    TimeRange { start_s, end_s }
}

/// A short human summary of a calibration's quality.
pub fn quality_line(q: &CalibrationQuality) -> String {
    format!(
        "hinge residual {:.3} rad/s over {} samples, conditioning {:.3}, gravity–hinge angle {:.1}°",
        q.hinge_residual_rms_rad_s, q.fit_samples, q.conditioning, q.gravity_hinge_angle_deg
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A sensor swinging about two axes at 100 Hz, still for its first two seconds.
    fn swinging(label: &str, n: usize, phase: f64) -> ImuStream {
        let mut s = ImuStream::new(label);
        for i in 0..n {
            let t = i as f64 / 100.0;
            let m = if t < 2.0 { 0.0 } else { 1.0 };
            let (a, b) = ((1.3 * t + phase).sin(), (0.7 * t).cos());
            s.t_s.push(t);
            s.gyro_rad_s.push([0.8 * m * a, 0.5 * m * b, 0.01]);
            s.accel_m_s2.push([9.81 * (0.2 * m * a).sin(), 0.3 * m * b, 9.81 * (0.2 * m * a).cos()]);
        }
        s.flags = vec![Default::default(); n];
        s
    }

    #[test]
    fn the_pair_in_lanes_equals_each_unit_on_its_own() {
        let cfg = Config::default();
        let bar = ProgressBar::hidden();
        let (t, s) = (swinging("THIGH", 3000, 0.0), swinging("SHANK", 2500, 1.0));
        for smooth in [false, true] {
            let (lt, ls): (Vec<Output>, Vec<Output>) = incline_pair_in_lanes(&t, &s, &cfg, smooth, &bar).unwrap();
            // What the knee takes of them, collected as they come: the same.
            let (ut, us): (Ups, Ups) = incline_pair_in_lanes(&t, &s, &cfg, smooth, &bar).unwrap();
            for (lanes, ups, stream) in [(&lt, &ut, &t), (&ls, &us, &s)] {
                let alone = incline(stream, &cfg, smooth, &bar).unwrap();
                assert_eq!(lanes.len(), stream.len());
                // Debug text: the same numbers to the last bit, NaN fields included.
                assert_eq!(format!("{lanes:?}"), format!("{alone:?}"), "{} smooth={smooth}", stream.label);
                assert_eq!(format!("{ups:?}"), format!("{:?}", Ups::from(&alone[..])), "{} smooth={smooth}", stream.label);
                let alone_ups: Ups = incline_on(stream, &cfg, smooth, 1, &bar).unwrap();
                assert_eq!(format!("{alone_ups:?}"), format!("{ups:?}"));
            }
        }
    }

    #[test]
    fn the_smoother_on_two_threads_equals_it_on_one() {
        let cfg = Config::default();
        let bar = ProgressBar::hidden();
        let s = swinging("THIGH", 3000, 0.0);
        let one: Vec<Output> = incline_on(&s, &cfg, true, 1, &bar).unwrap();
        let two: Vec<Output> = incline_on(&s, &cfg, true, 2, &bar).unwrap();
        assert_eq!(format!("{one:?}"), format!("{two:?}"));
        let mut bad = s.clone();
        bad.t_s[300] = bad.t_s[299];
        let e = incline_on::<Ups>(&bad, &cfg, true, 2, &bar).unwrap_err();
        assert!(format!("{e:#}").contains("`THIGH`") && format!("{e:#}").contains("sample 300"), "{e:#}");
    }

    #[test]
    fn a_refusal_in_the_lanes_names_its_unit() {
        let cfg = Config::default();
        let bar = ProgressBar::hidden();
        let t = swinging("THIGH", 500, 0.0);
        let mut s = swinging("SHANK", 500, 1.0);
        s.t_s[300] = s.t_s[299];
        for smooth in [false, true] {
            let e = incline_pair_in_lanes::<Ups>(&t, &s, &cfg, smooth, &bar).unwrap_err();
            let text = format!("{e:#}");
            assert!(text.contains("`SHANK`") && text.contains("sample 300"), "{text}");
            assert!(!text.contains("recording 1"), "{text}");
        }
    }
}
