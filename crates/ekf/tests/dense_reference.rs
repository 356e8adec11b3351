//! The fast covariance kernels (block-structured `F P Fᵀ`, deferred rank-one updates folded in
//! one pass, polynomial sines) against the plain dense EKF: `F` formed as a matrix and
//! `F P Fᵀ` multiplied out, each scalar update a dense Joseph step
//! `(I − K h) P (I − K h)ᵀ + K r Kᵀ`. Same model, same decisions; the two must agree to
//! float rounding over long runs that cross sequence switches and reject samples.
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use common::synth;
use kneel_ekf::{Ekf, Flags, Params};
use nalgebra::{Matrix3, Vector3};

fn compare(s: &synth::Synth, params: &Params, what: &str) -> (usize, usize) {
    let mut fast = Ekf::new(params.clone()).unwrap();
    let mut dense = Ekf::new(params.clone()).unwrap();
    dense.use_dense_reference(true);
    let (mut switches, mut rejected) = (0, 0);
    let mut worst: f64 = 0.0;
    for i in 0..s.t_s.len() {
        let dt = if i == 0 { 0.0 } else { s.t_s[i] - s.t_s[i - 1] };
        let a = fast.step(dt, s.gyro_rad_s[i], s.accel_m_s2[i]);
        let b = dense.step(dt, s.gyro_rad_s[i], s.accel_m_s2[i]);
        assert_eq!(a.flags, b.flags, "{what}: sample {i}: flags differ");
        assert_eq!(a.seq, b.seq, "{what}: sample {i}: sequence differs");
        if a.flags.contains(Flags::SEQ_SWITCH) {
            switches += 1;
        }
        if a.flags.any(Flags::OUTLIER_REJECTED | Flags::OUTLIER_DOWNWEIGHTED) {
            rejected += 1;
        }
        let (xa, xb) = (fast.state(), dense.state());
        for k in 0..xa.len() {
            let d = (xa[k] - xb[k]).abs();
            worst = worst.max(d / xb[k].abs().max(1.0));
        }
        let (pa, pb) = (fast.covariance(), dense.covariance());
        let scale = pb.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        let dp = (pa - pb).iter().fold(0.0f64, |m, v| m.max(v.abs())) / scale;
        assert!(dp < 1e-9, "{what}: sample {i}: covariance differs by {dp:e} (relative to its largest entry)");
        for k in 0..3 {
            assert!((a.up[k] - b.up[k]).abs() < 1e-9, "{what}: sample {i}: up differs: {:?} vs {:?}", a.up, b.up);
        }
        assert!((a.sigma_deg - b.sigma_deg).abs() < 1e-9, "{what}: sample {i}: sigma differs");
    }
    eprintln!("{what}: largest relative state difference {worst:e}");
    assert!(worst < 1e-9, "{what}: state differs by {worst:e}");
    (switches, rejected)
}

#[test]
fn fast_kernels_equal_the_dense_ekf_over_a_long_tumbling_run() {
    // Still, then 20 minutes of tumbling through both Euler singularities with linear
    // acceleration, impacts, missing and saturated samples and a gap.
    let mut s = synth::make(Matrix3::identity(), 1200.0, 100.0, |t| synth::tumbling_rate(t, 0.0), synth::tumbling_acc, 0.003, 0.05, [0.01, -0.02, 0.015], 5);
    s.accel_m_s2[3000] = [f64::NAN; 3];
    s.gyro_rad_s[4000][1] = f64::NAN;
    s.gyro_rad_s[5000] = [100.0, 0.0, 0.0];
    s.accel_m_s2[6000] = [400.0, 0.0, 0.0];
    for t in &mut s.t_s[7000..] {
        *t += 0.05;
    }
    let (switches, rejected) = compare(&s, &Params::default(), "tumbling");
    assert!(switches >= 20, "the run should cross many sequence switches, saw {switches}");
    assert!(rejected >= 20, "the run should gate samples, saw {rejected}");
    let latest = Params { angle_integration: kneel_ekf::AngleIntegration::Latest, ..Params::default() };
    let (switches, _) = compare(&s, &latest, "tumbling, latest-sample rule");
    assert!(switches >= 20, "latest-sample rule: saw {switches} switches");
}

#[test]
fn fast_kernels_equal_the_dense_ekf_in_paper_mode_and_at_rest() {
    // The paper's rectangle rule and no adaptation; a still start and still pauses (rest
    // pseudo-measurements).
    let rate = |t: f64| if (t % 20.0) < 8.0 { Vector3::zeros() } else { Vector3::new(0.0, 1.5 * (2.0 * t).sin(), 0.4 * (0.7 * t).cos()) };
    let s = synth::make(Matrix3::identity(), 300.0, 200.0, rate, |_| Vector3::zeros(), 0.002, 0.02, [0.0, 0.01, -0.01], 9);
    let paper = Params { angle_integration: kneel_ekf::AngleIntegration::Paper, accel_noise_adapt_s: 0.0, ..Params::default() };
    compare(&s, &paper, "paper mode");
    let mut ekf = Ekf::new(Params::default()).unwrap();
    let rests = (0..s.t_s.len())
        .filter(|&i| {
            let dt = if i == 0 { 0.0 } else { s.t_s[i] - s.t_s[i - 1] };
            ekf.step(dt, s.gyro_rad_s[i], s.accel_m_s2[i]).flags.contains(Flags::REST)
        })
        .count();
    assert!(rests > 1000, "the run should have rest samples, saw {rests}");
    compare(&s, &Params::default(), "rest");
}
