//! The paper's knee estimator (§2.2): per sample, the closed-form hinge angle from the two
//! inclinations, unwrapped over time.

use serde::{Deserialize, Serialize};

use crate::calib::Calibration;
use crate::error::{Error, Result};
use crate::hinge::{Mat3, Vec3, solve_hinge};

/// Per-sample flags of a knee estimate, a bit set (written as an integer in the knee CSV).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct KneeFlags(pub u32);

impl KneeFlags {
    /// No flag.
    pub const NONE: KneeFlags = KneeFlags(0);
    /// The observability amplitude A is below the limit (gravity near the hinge axis): the
    /// inclination-based angle is not to be trusted.
    pub const LOW_OBSERVABILITY: KneeFlags = KneeFlags(1);
    /// An input of this sample was NaN, infinite or zero; the previous angle was held.
    pub const INVALID_INPUT: KneeFlags = KneeFlags(2);
    /// Fusion: the inclination angle was not used; the angle is the gyro prediction alone.
    pub const BRIDGED: KneeFlags = KneeFlags(4);
    /// Fusion: the inclination angle disagreed with the prediction beyond the gate and was
    /// down-weighted.
    pub const DOWNWEIGHTED: KneeFlags = KneeFlags(8);

    /// Whether every bit of `other` is set.
    pub fn contains(self, other: KneeFlags) -> bool {
        self.0 & other.0 == other.0 && other.0 != 0
    }
    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: KneeFlags) {
        self.0 |= other.0;
    }
}

impl std::ops::BitOr for KneeFlags {
    type Output = KneeFlags;
    fn bitor(self, rhs: KneeFlags) -> KneeFlags {
        KneeFlags(self.0 | rhs.0)
    }
}

/// One knee estimate (a row of the knee CSV `t,knee_deg,sigma_deg,observability,flags`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KneeSample {
    /// Knee flexion, degrees, positive in flexion, `knee0` at the calibration pose.
    pub knee_deg: f64,
    /// 1-σ uncertainty of `knee_deg`, degrees.
    pub sigma_deg: f64,
    /// The observability amplitude `A ∈ [0, 1]` of DESIGN §3.
    pub observability: f64,
    /// Flags.
    pub flags: KneeFlags,
}

/// Settings of the paper estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PaperParams {
    /// Samples with observability A below this are flagged
    /// [`KneeFlags::LOW_OBSERVABILITY`]. A = 0.1 is gravity within about 18° of the hinge
    /// axis in both frames, where 1° of inclination error becomes several degrees of knee.
    pub min_observability: f64,
    /// Inclination 1-σ used for `sigma_deg` when the caller gives none, degrees.
    pub inclination_sigma_deg: f64,
    /// Ceiling of the reported `sigma_deg` (reached when A → 0), degrees.
    pub max_sigma_deg: f64,
}

impl Default for PaperParams {
    fn default() -> Self {
        PaperParams { min_observability: 0.1, inclination_sigma_deg: 1.0, max_sigma_deg: 180.0 }
    }
}

impl PaperParams {
    /// Checks every setting's range; the error names the first one out of range.
    pub fn validate(&self) -> Result<()> {
        let checks = [
            ("min_observability", self.min_observability, (0.0..1.0).contains(&self.min_observability), "0 ≤ A_min < 1"),
            ("inclination_sigma_deg", self.inclination_sigma_deg, self.inclination_sigma_deg > 0.0 && self.inclination_sigma_deg.is_finite(), "a positive angle"),
            ("max_sigma_deg", self.max_sigma_deg, self.max_sigma_deg > 0.0 && self.max_sigma_deg.is_finite(), "a positive angle"),
        ];
        crate::error::check_ranges(&checks)
    }
}

/// The inclination-based angle of one sample, before unwrapping.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RawAngle {
    /// `knee0 − α`, radians, in `knee0 + (−π, π]`.
    pub knee_rad: f64,
    /// 1-σ of `knee_rad`, radians.
    pub sigma_rad: f64,
    /// Observability A.
    pub amplitude: f64,
    /// The error angle ε of eq. 13 left at the optimum, radians: how far the two inclinations
    /// disagree with the hinge model, `|acos(h2·w) − acos(h2·u)|`.
    pub residual_rad: f64,
}

/// The geometry shared by the paper estimator and the fusion filter.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HingeModel {
    pub h2: Vec3,
    pub h1: Vec3,
    pub m12: Mat3,
    pub knee0_rad: f64,
}

impl HingeModel {
    pub fn new(calib: &Calibration) -> Result<Self> {
        let m12 = calib.m12()?;
        let h2 = calib.h2()?;
        Ok(HingeModel { h2, h1: m12.transpose() * h2, m12, knee0_rad: calib.knee0_deg.to_radians() })
    }

    /// `knee0 − α` with `α = atan2(w·(h2×u), w·u − (w·h2)(h2·u))`, `u = M12_0·up1`, `w = up2`
    /// (DESIGN §3), and its 1-σ from the inclination uncertainties: an error δ normal to the
    /// hinge turns the projected vector by δ/|v⊥|, so `σ² = σ1²/|u⊥|² + σ2²/|w⊥|²`.
    /// `None` for a zero or non-finite input.
    pub fn raw(&self, up_thigh: [f64; 3], up_shank: [f64; 3], sigma1_rad: f64, sigma2_rad: f64, max_sigma_rad: f64) -> Option<RawAngle> {
        let u = finite_unit(up_thigh)?;
        let w = finite_unit(up_shank)?;
        let sol = solve_hinge(&self.h2, &(self.m12 * u), &w);
        let var = (sigma1_rad / sol.u_perp.max(1e-9)).powi(2) + (sigma2_rad / sol.w_perp.max(1e-9)).powi(2);
        let sigma_rad = if var.is_finite() { var.sqrt().min(max_sigma_rad) } else { max_sigma_rad };
        let cone = |v: &Vec3| self.h2.dot(v).clamp(-1.0, 1.0).acos();
        let residual_rad = (cone(&w) - cone(&(self.m12 * u))).abs();
        Some(RawAngle { knee_rad: self.knee0_rad - sol.alpha_rad, sigma_rad, amplitude: sol.amplitude, residual_rad })
    }
}

fn finite_unit(v: [f64; 3]) -> Option<Vec3> {
    let v = Vec3::from(v);
    let n = v.norm();
    (n.is_finite() && n > 1e-9).then(|| v / n)
}

/// Brings `angle` to within ±π of `reference` by whole turns.
pub(crate) fn unwrap_near(angle: f64, reference: f64) -> f64 {
    reference + crate::hinge::wrap_pi(angle - reference)
}

/// The paper's estimator, streaming: one [`KneeSample`] per pair of inclinations.
///
/// Each sample: `knee = knee0 − α` (DESIGN §3, the minimiser of ε of paper eq. 13), unwrapped
/// against the previous sample so that the output passes ±180° continuously.
#[derive(Debug, Clone)]
pub struct KneeEstimator {
    model: HingeModel,
    params: PaperParams,
    previous_rad: Option<f64>,
}

impl KneeEstimator {
    /// An estimator for `calib` (validated here).
    pub fn new(calib: &Calibration, params: PaperParams) -> Result<Self> {
        params.validate()?;
        Ok(KneeEstimator { model: HingeModel::new(calib)?, params, previous_rad: None })
    }

    /// One sample from the thigh and shank `up` vectors (the inclination filter's output, in
    /// either Euler sequence), with the default inclination σ.
    pub fn step(&mut self, up_thigh: [f64; 3], up_shank: [f64; 3]) -> KneeSample {
        let s = self.params.inclination_sigma_deg;
        self.step_with_sigma(up_thigh, up_shank, s, s)
    }

    /// One sample with the inclination filters' 1-σ of each `up`, degrees (NaN: the default).
    pub fn step_with_sigma(&mut self, up_thigh: [f64; 3], up_shank: [f64; 3], sigma_thigh_deg: f64, sigma_shank_deg: f64) -> KneeSample {
        let pick = |s: f64| if s.is_finite() && s > 0.0 { s } else { self.params.inclination_sigma_deg };
        let (s1, s2) = (pick(sigma_thigh_deg).to_radians(), pick(sigma_shank_deg).to_radians());
        let max_sigma = self.params.max_sigma_deg.to_radians();
        match self.model.raw(up_thigh, up_shank, s1, s2, max_sigma) {
            Some(raw) => {
                let knee = match self.previous_rad {
                    Some(prev) => unwrap_near(raw.knee_rad, prev),
                    None => raw.knee_rad,
                };
                self.previous_rad = Some(knee);
                let mut flags = KneeFlags::NONE;
                if raw.amplitude < self.params.min_observability {
                    flags.insert(KneeFlags::LOW_OBSERVABILITY);
                }
                KneeSample { knee_deg: knee.to_degrees(), sigma_deg: raw.sigma_rad.to_degrees(), observability: raw.amplitude, flags }
            }
            None => KneeSample {
                knee_deg: self.previous_rad.unwrap_or(self.model.knee0_rad).to_degrees(),
                sigma_deg: self.params.max_sigma_deg,
                observability: 0.0,
                flags: KneeFlags::INVALID_INPUT | KneeFlags::LOW_OBSERVABILITY,
            },
        }
    }
}

/// Batch form of [`KneeEstimator`] with the default settings: one sample per pair of `up`
/// vectors. The slices must have equal lengths.
pub fn knee_paper(up_thigh: &[[f64; 3]], up_shank: &[[f64; 3]], calib: &Calibration) -> Result<Vec<KneeSample>> {
    knee_paper_with(up_thigh, up_shank, None, calib, PaperParams::default())
}

/// Batch form with per-sample inclination 1-σ (`(sigma_thigh_deg, sigma_shank_deg)`, as the
/// inclination filter reports them) and explicit settings.
pub fn knee_paper_with(
    up_thigh: &[[f64; 3]],
    up_shank: &[[f64; 3]],
    sigma_deg: Option<(&[f64], &[f64])>,
    calib: &Calibration,
    params: PaperParams,
) -> Result<Vec<KneeSample>> {
    let n = up_thigh.len();
    check_len("up_shank", n, up_shank.len())?;
    if let Some((s1, s2)) = sigma_deg {
        check_len("sigma_thigh_deg", n, s1.len())?;
        check_len("sigma_shank_deg", n, s2.len())?;
    }
    let mut est = KneeEstimator::new(calib, params)?;
    Ok((0..n)
        .map(|i| match sigma_deg {
            Some((s1, s2)) => est.step_with_sigma(up_thigh[i], up_shank[i], s1[i], s2[i]),
            None => est.step(up_thigh[i], up_shank[i]),
        })
        .collect())
}

pub(crate) fn check_len(what: &str, expected: usize, found: usize) -> Result<()> {
    if expected != found {
        return Err(Error::LengthMismatch { what: what.into(), expected, found });
    }
    Ok(())
}

/// Writes the knee CSV of DESIGN §4, `t,knee_deg,sigma_deg,observability,flags`.
pub fn write_knee_csv<W: std::io::Write>(mut out: W, t_s: &[f64], samples: &[KneeSample]) -> Result<()> {
    writeln!(out, "{KNEE_CSV_HEADER}").map_err(|source| Error::Io { path: "knee CSV".into(), source })?;
    write_knee_rows(out, t_s, samples)
}

/// The knee CSV's header line (without its newline).
pub const KNEE_CSV_HEADER: &str = "t,knee_deg,sigma_deg,observability,flags";

/// Bytes of formatted rows handed to the writer at a time.
const ROW_BLOCK_BYTES: usize = 1 << 16;

/// The rows of [`write_knee_csv`] without the header: a continuation of a file written in
/// chunks.
pub fn write_knee_rows<W: std::io::Write>(mut out: W, t_s: &[f64], samples: &[KneeSample]) -> Result<()> {
    check_len("knee samples", t_s.len(), samples.len())?;
    let io = |source| Error::Io { path: "knee CSV".into(), source };
    // Rows are formatted into a buffer of our own and handed on in blocks: each formatted piece
    // would otherwise be a call on `out`.
    use std::io::Write as _;
    let f = crate::Fixed;
    let mut block = Vec::with_capacity(ROW_BLOCK_BYTES + 256);
    for (t, s) in t_s.iter().zip(samples) {
        writeln!(block, "{},{},{},{},{}", f(*t, 6), f(s.knee_deg, 4), f(s.sigma_deg, 4), f(s.observability, 4), s.flags.0).map_err(io)?;
        if block.len() >= ROW_BLOCK_BYTES {
            out.write_all(&block).map_err(io)?;
            block.clear();
        }
    }
    out.write_all(&block).map_err(io)
}

impl KneeEstimator {
    /// What this estimator carries to the next sample, as plain data (see [`crate::snapshot`]).
    pub fn snapshot(&self) -> crate::KneeEstimatorState {
        crate::KneeEstimatorState { previous_rad: self.previous_rad }
    }

    /// Rebuild an estimator from the calibration and settings it was built with and a
    /// [`KneeEstimator::snapshot`]; it continues bit for bit as the original would have.
    pub fn from_snapshot(calib: &Calibration, params: PaperParams, state: &crate::KneeEstimatorState) -> Result<Self> {
        state.check()?;
        let mut e = KneeEstimator::new(calib, params)?;
        e.previous_rad = state.previous_rad;
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hinge::{axis_angle, mat_to_rows};

    /// Thigh IMU with a random-ish mounting; the shank frame is the thigh frame turned by
    /// `M12_0` and then flexed about h by `knee`.
    fn calib() -> (Calibration, Mat3, Vec3) {
        let m12 = axis_angle(&Vec3::new(0.3, -1.0, 0.5).normalize(), 1.1);
        let h2 = Vec3::new(0.2, 0.9, -0.3).normalize();
        let c = Calibration { hinge_thigh: (m12.transpose() * h2).into(), hinge_shank: h2.into(), m12_0: mat_to_rows(&m12), knee0_deg: 0.0 };
        (c, m12, h2)
    }

    /// `up2` for a given thigh `up1` and knee flexion (fixed vectors turn by −knee in the shank
    /// frame: DESIGN §3).
    fn up2(m12: &Mat3, h2: &Vec3, up1: &Vec3, knee_rad: f64) -> [f64; 3] {
        (axis_angle(h2, -knee_rad) * m12 * up1).into()
    }

    #[test]
    fn flexion_is_positive_and_unwraps_past_180() {
        let (c, m12, h2) = calib();
        // Thigh up roughly normal to the hinge so that A is large.
        let h1 = m12.transpose() * h2;
        let up1 = (Vec3::new(1.0, 0.0, 0.0) - h1 * h1.x).normalize();
        let truth: Vec<f64> = (0..=400).map(|i| (-30.0 + 1.5 * f64::from(i)).to_radians()).collect();
        let ups: Vec<[f64; 3]> = truth.iter().map(|&k| up2(&m12, &h2, &up1, k)).collect();
        let up1s = vec![<[f64; 3]>::from(up1); ups.len()];
        let out = knee_paper(&up1s, &ups, &c).unwrap();
        for (s, k) in out.iter().zip(&truth) {
            assert!((s.knee_deg - k.to_degrees()).abs() < 1e-9, "{} vs {}", s.knee_deg, k.to_degrees());
            assert!(s.observability > 0.99);
            assert_eq!(s.flags, KneeFlags::NONE);
        }
        assert!(out.last().unwrap().knee_deg > 500.0);
    }

    #[test]
    fn knee0_offsets_and_sigma_follows_observability() {
        let (mut c, m12, h2) = calib();
        c.knee0_deg = 5.0;
        let mut est = KneeEstimator::new(&c, PaperParams::default()).unwrap();
        let h1 = m12.transpose() * h2;
        let good = (Vec3::new(0.0, 0.0, 1.0) - h1 * h1.z).normalize();
        let s = est.step_with_sigma(good.into(), up2(&m12, &h2, &good, 0.3), 1.0, 1.0);
        assert!((s.knee_deg - (5.0 + 0.3f64.to_degrees())).abs() < 1e-9);
        assert!((s.sigma_deg - 2f64.sqrt()).abs() < 1e-6, "{}", s.sigma_deg);
        // Gravity 3° from the hinge axis: unobservable, flagged, large σ.
        let near = axis_angle(&good.cross(&h1).normalize(), 3f64.to_radians()) * h1;
        let s = est.step_with_sigma(near.into(), up2(&m12, &h2, &near, 0.3), 1.0, 1.0);
        assert!(s.observability < 0.01);
        assert!(s.flags.contains(KneeFlags::LOW_OBSERVABILITY));
        assert!(s.sigma_deg > 20.0);
    }

    #[test]
    fn invalid_input_holds_and_flags_and_lengths_are_checked() {
        let (c, m12, h2) = calib();
        let mut est = KneeEstimator::new(&c, PaperParams::default()).unwrap();
        let up1 = Vec3::new(0.0, 0.0, 1.0);
        let first = est.step(up1.into(), up2(&m12, &h2, &up1, 0.4));
        let s = est.step([f64::NAN, 0.0, 1.0], up2(&m12, &h2, &up1, 0.4));
        assert!(s.flags.contains(KneeFlags::INVALID_INPUT));
        assert_eq!(s.knee_deg, first.knee_deg);
        let s = est.step(up1.into(), [0.0; 3]);
        assert!(s.flags.contains(KneeFlags::INVALID_INPUT) && s.knee_deg.is_finite());
        let e = knee_paper(&[[0.0, 0.0, 1.0]; 3], &[[0.0, 0.0, 1.0]; 2], &c).unwrap_err();
        assert!(matches!(e, Error::LengthMismatch { expected: 3, found: 2, .. }), "{e}");
    }

    #[test]
    fn csv_has_the_design_columns() {
        let s = KneeSample { knee_deg: 12.5, sigma_deg: 0.5, observability: 0.9, flags: KneeFlags::BRIDGED };
        let mut buf = Vec::new();
        write_knee_csv(&mut buf, &[0.01], &[s]).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert_eq!(text, "t,knee_deg,sigma_deg,observability,flags\n0.010000,12.5000,0.5000,0.9000,4\n");
    }
}

#[cfg(test)]
mod synth_tests {
    use super::*;
    use crate::synth::{SynthOptions, rms, synth};

    #[test]
    fn true_calibration_on_a_moving_hinge_gives_the_true_angle() {
        let s = synth(&SynthOptions { seed: 21, up_noise_deg: 0.0, ..Default::default() });
        let out = knee_paper(&s.up1, &s.up2, &s.truth).unwrap();
        let e = rms(out.iter().zip(&s.knee_deg).map(|(a, b)| a.knee_deg - b));
        assert!(e < 1e-6, "{e}");
        assert!(out.iter().all(|k| k.observability > 0.5));
    }
}
