//! The knee estimator chosen at run time: the one place where the command line and the Python
//! package turn "paper or fused, causal or smoothed" into a call.

use std::ops::Range;

use crate::{Calibration, FusionInput, FusionParams, KneeSample, PaperParams, Result, knee_fused_run, knee_paper_with};

/// Which knee estimator, with its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Estimator {
    /// The paper's hinge estimator ([`knee_paper_with`]): the angle from the two inclinations
    /// alone, sample by sample (no state, nothing to smooth).
    Paper(PaperParams),
    /// The gyro-aided fusion ([`knee_fused_run`]); `smooth`: its RTS smoother (offline) instead
    /// of its causal filter.
    Fused {
        /// The fusion's settings.
        params: FusionParams,
        /// Smooth (offline) or not (causal).
        smooth: bool,
    },
}

impl Estimator {
    /// `paper` or `fused`.
    pub fn name(&self) -> &'static str {
        match self {
            Estimator::Paper(_) => "paper",
            Estimator::Fused { .. } => "fused",
        }
    }

    /// The knee angle over `input`. `reference_s`: a still standing window in the calibration
    /// pose (knee = knee0 there), from which the fusion learns the inclinations' slow offset;
    /// the paper estimator, which has no state, does not use it, nor the gyro rates. The paper
    /// estimator weighs its flags by the inclinations' σ when both units' are given.
    pub fn run(&self, input: &FusionInput<'_>, calib: &Calibration, reference_s: Option<[f64; 2]>) -> Result<Vec<KneeSample>> {
        match *self {
            Estimator::Paper(params) => knee_paper_with(input.up_thigh, input.up_shank, input.sigma_thigh_deg.zip(input.sigma_shank_deg), calib, params),
            Estimator::Fused { params, smooth } => knee_fused_run(input, reference_s, smooth, calib, params),
        }
    }
}

impl<'a> FusionInput<'a> {
    /// The samples `r` of every array (the estimators start afresh on them).
    ///
    /// Panics where `r` reaches past an array, as slicing does.
    pub fn range(&self, r: Range<usize>) -> FusionInput<'a> {
        FusionInput {
            t_s: &self.t_s[r.clone()],
            gyro_thigh_rad_s: &self.gyro_thigh_rad_s[r.clone()],
            gyro_shank_rad_s: &self.gyro_shank_rad_s[r.clone()],
            up_thigh: &self.up_thigh[r.clone()],
            up_shank: &self.up_shank[r.clone()],
            sigma_thigh_deg: self.sigma_thigh_deg.map(|s| &s[r.clone()]),
            sigma_shank_deg: self.sigma_shank_deg.map(|s| &s[r]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{SynthOptions, synth};

    #[test]
    fn each_estimator_is_the_function_it_names_and_a_range_is_the_samples_cut_out() {
        let s = synth(&SynthOptions { seed: 2, moving_s: 9.0, ..SynthOptions::default() });
        let sig1: Vec<f64> = (0..s.t_s.len()).map(|i| 0.5 + 0.001 * i as f64).collect();
        let sig2: Vec<f64> = (0..s.t_s.len()).map(|i| 0.7 - 0.0002 * i as f64).collect();
        let input = FusionInput { t_s: &s.t_s, gyro_thigh_rad_s: &s.gyro1, gyro_shank_rad_s: &s.gyro2, up_thigh: &s.up1, up_shank: &s.up2, sigma_thigh_deg: Some(&sig1), sigma_shank_deg: Some(&sig2) };
        let paper = PaperParams::default();
        let fusion = FusionParams::default();
        let reference = Some([0.5, 2.5]);
        let direct = knee_paper_with(&s.up1, &s.up2, Some((&sig1, &sig2)), &s.truth, paper).unwrap();
        assert_eq!(format!("{:?}", Estimator::Paper(paper).run(&input, &s.truth, reference).unwrap()), format!("{direct:?}"));
        for smooth in [false, true] {
            let e = Estimator::Fused { params: fusion, smooth };
            let direct = knee_fused_run(&input, reference, smooth, &s.truth, fusion).unwrap();
            assert_eq!(format!("{:?}", e.run(&input, &s.truth, reference).unwrap()), format!("{direct:?}"));
        }
        // A part of the recording: the estimator run on the arrays cut out.
        let r = 200..700;
        let cut = FusionInput {
            t_s: &s.t_s[r.clone()],
            gyro_thigh_rad_s: &s.gyro1[r.clone()],
            gyro_shank_rad_s: &s.gyro2[r.clone()],
            up_thigh: &s.up1[r.clone()],
            up_shank: &s.up2[r.clone()],
            sigma_thigh_deg: Some(&sig1[r.clone()]),
            sigma_shank_deg: Some(&sig2[r.clone()]),
        };
        let e = Estimator::Fused { params: fusion, smooth: false };
        let part = e.run(&input.range(r.clone()), &s.truth, None).unwrap();
        assert_eq!(part.len(), r.len());
        assert_eq!(format!("{part:?}"), format!("{:?}", e.run(&cut, &s.truth, None).unwrap()));
        assert_eq!((Estimator::Paper(paper).name(), e.name()), ("paper", "fused"));
    }
}
