//! The inclination filter against synthetic motions whose truth is exact (orientation
//! integrated from the body rate with the exponential map, independent of the filter's Euler
//! code).
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use common::synth::{self, G};
use kneel_ekf::{inclination_error_deg, Ekf, Flags, Params, Sequence};
use nalgebra::{Matrix3, Rotation3, Vector3};

fn attitude(roll_deg: f64, pitch_deg: f64) -> Matrix3<f64> {
    // Any rotation with the given 321 roll and pitch (yaw arbitrary): body→inertial.
    *(Rotation3::from_euler_angles(roll_deg.to_radians(), pitch_deg.to_radians(), 0.3)).matrix()
}

#[test]
fn static_tilts_converge_to_the_true_inclination() {
    let mut cases = vec![(0.0, 89.9), (0.0, -89.9), (90.0, 0.0), (-90.0, 0.0), (179.0, 10.0), (45.0, 89.0)];
    for r in [-150.0, -60.0, 0.0, 30.0, 120.0] {
        for p in [-75.0, -30.0, 0.0, 45.0, 80.0] {
            cases.push((r, p));
        }
    }
    for (k, (r, p)) in cases.into_iter().enumerate() {
        let s = synth::make(attitude(r, p), 20.0, 100.0, |_| Vector3::zeros(), |_| Vector3::zeros(), 0.002, 0.02, [0.0; 3], k as u64);
        let out = kneel_ekf::incline(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &Params::default()).unwrap();
        let n = out.len();
        let mean_err: f64 = (n - 100..n).map(|i| inclination_error_deg(&s.up_true[i], &out[i].up)).sum::<f64>() / 100.0;
        assert!(mean_err < 0.05, "roll {r} pitch {p}: error {mean_err:.4} deg");
        // Near pitch ±90° in 321 the filter must have chosen 312.
        if p.abs() > 80.0 {
            assert_eq!(out[n - 1].seq, Sequence::E312, "roll {r} pitch {p}");
        }
    }
}

#[test]
fn gyro_bias_is_estimated_during_a_still_start() {
    let bias = [2f64.to_radians(), -2f64.to_radians(), 2f64.to_radians()];
    let s = synth::make(attitude(20.0, -15.0), 60.0, 100.0, |_| Vector3::zeros(), |_| Vector3::zeros(), 0.003, 0.03, bias, 7);
    // Batch: initialised from the still start.
    let out = kneel_ekf::incline(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &Params::default()).unwrap();
    let last = out.last().unwrap();
    for (k, b) in bias.iter().enumerate() {
        assert!((last.gyro_bias_rad_s[k] - b).abs().to_degrees() < 0.1, "batch axis {k}: {:?}", last.gyro_bias_rad_s);
    }
    // Streaming from zero bias: the filter must find it itself.
    let mut ekf = Ekf::new(Params::default()).unwrap();
    let mut o = ekf.step(0.0, s.gyro_rad_s[0], s.accel_m_s2[0]);
    for i in 1..s.t_s.len() {
        o = ekf.step(s.t_s[i] - s.t_s[i - 1], s.gyro_rad_s[i], s.accel_m_s2[i]);
    }
    for (k, b) in bias.iter().enumerate() {
        assert!((o.gyro_bias_rad_s[k] - b).abs().to_degrees() < 0.1, "streaming axis {k}: {:?}", o.gyro_bias_rad_s);
    }
    assert!(inclination_error_deg(s.up_true.last().unwrap(), &o.up) < 0.1);
}

#[test]
fn slow_rotation_through_and_past_90_degrees_pitch_stays_continuous() {
    // Still 3 s, then about the body y axis at 20°/s for 9 s (pitch 0 → through 90° → 180°),
    // then about the body x axis for 12 s (drives the 312 roll through its singularity too).
    let rate = |t: f64| {
        if t < 3.0 {
            Vector3::zeros()
        } else if t < 12.0 {
            Vector3::new(0.0, 20f64.to_radians(), 0.0)
        } else if t < 24.0 {
            Vector3::new(20f64.to_radians(), 0.0, 0.0)
        } else {
            Vector3::zeros()
        }
    };
    let s = synth::make(Matrix3::identity(), 30.0, 100.0, rate, |_| Vector3::zeros(), 0.002, 0.02, [0.0; 3], 3);
    let mut ekf = Ekf::new(Params::default()).unwrap();
    let mut prev: Option<[f64; 3]> = None;
    let mut switches = 0;
    let mut max_err: f64 = 0.0;
    for i in 0..s.t_s.len() {
        let dt = if i == 0 { 0.0 } else { s.t_s[i] - s.t_s[i - 1] };
        let o = ekf.step(dt, s.gyro_rad_s[i], s.accel_m_s2[i]);
        if o.flags.contains(Flags::SEQ_SWITCH) {
            switches += 1;
        }
        if let Some(p) = prev {
            let jump = inclination_error_deg(&p, &o.up);
            let true_step = inclination_error_deg(&s.up_true[i - 1], &s.up_true[i]);
            assert!(jump < 0.5 + true_step, "sample {i}: up jumped {jump:.3} deg (true step {true_step:.3})");
        }
        assert!(ekf.covariance().cholesky().is_some(), "sample {i}: covariance not positive definite");
        assert_eq!(*ekf.covariance(), ekf.covariance().transpose());
        max_err = max_err.max(inclination_error_deg(&s.up_true[i], &o.up));
        prev = Some(o.up);
    }
    assert!(switches >= 2, "expected sequence switches, saw {switches}");
    assert!(max_err < 1.0, "max inclination error {max_err:.3} deg");
}

#[test]
fn thirty_minutes_of_swinging_with_noise_stay_bounded() {
    // A pendulum-like swing about a slowly wandering horizontal axis with horizontal
    // accelerations and a drifting bias: 30 min at 100 Hz.
    let rate = |t: f64| {
        let a = 0.2 * (0.01 * t).sin();
        Vector3::new(a.cos(), a.sin(), 0.1) * (2.5 * (2.0 * std::f64::consts::PI * 0.9 * t).cos())
    };
    let lin = |t: f64| Vector3::new(2.0 * (2.0 * std::f64::consts::PI * 0.9 * t).sin(), 1.0 * (2.0 * std::f64::consts::PI * 1.8 * t).cos(), 1.5 * (2.0 * std::f64::consts::PI * 1.8 * t).sin());
    let s = synth::make(attitude(0.0, 80.0), 1800.0, 100.0, rate, lin, 0.005, 0.05, [0.01, -0.02, 0.015], 11);
    let mut ekf = Ekf::new(Params::default()).unwrap();
    let mut sum2 = 0.0;
    let mut worst: f64 = 0.0;
    for i in 0..s.t_s.len() {
        let dt = if i == 0 { 0.0 } else { s.t_s[i] - s.t_s[i - 1] };
        let o = ekf.step(dt, s.gyro_rad_s[i], s.accel_m_s2[i]);
        assert!(o.up.iter().chain(o.gyro_bias_rad_s.iter()).all(|v| v.is_finite()) && o.sigma_deg.is_finite(), "NaN at sample {i}");
        if i % 50 == 0 {
            assert!(ekf.covariance().cholesky().is_some(), "sample {i}: covariance not positive definite");
        }
        let e = inclination_error_deg(&s.up_true[i], &o.up);
        if s.t_s[i] > 10.0 {
            worst = worst.max(e);
            sum2 += e * e;
        }
    }
    let rms = (sum2 / s.t_s.len() as f64).sqrt();
    eprintln!("30-min swing: rms {rms:.3} deg, worst {worst:.3} deg");
    assert!(worst < 2.0, "inclination error reached {worst:.3} deg");

    // The offline smoother on the same recording: finite, and no worse than the causal filter.
    let sm = kneel_ekf::smooth(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &Params::default()).unwrap();
    let causal = kneel_ekf::incline(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &Params::default()).unwrap();
    let rms_of = |o: &[kneel_ekf::Output]| {
        let v: f64 = o.iter().zip(&s.up_true).skip(1000).map(|(o, u)| inclination_error_deg(u, &o.up).powi(2)).sum();
        (v / (o.len() - 1000) as f64).sqrt()
    };
    let (rc, rs) = (rms_of(&causal), rms_of(&sm));
    eprintln!("30-min swing, batch: causal rms {rc:.3} deg, smoothed {rs:.3} deg");
    assert!(sm.iter().all(|o| o.up.iter().all(|v| v.is_finite())));
    assert!(rs < rc, "smoothed {rs:.3} not better than causal {rc:.3}");
}

#[test]
fn bad_samples_never_panic_or_produce_nan() {
    let s = synth::make(attitude(10.0, 70.0), 10.0, 100.0, |t| Vector3::new(0.5, 0.2, -0.3) * (3.0 * t).sin(), |_| Vector3::zeros(), 0.003, 0.03, [0.0; 3], 5);
    let mut gyro = s.gyro_rad_s.clone();
    let mut accel = s.accel_m_s2.clone();
    let nan = f64::NAN;
    gyro[100] = [nan; 3];
    accel[100] = [nan; 3];
    accel[200] = [nan, 1.0, 9.0];
    gyro[300] = [40.0, 0.1, 0.1]; // beyond ±1200 °/s
    accel[400] = [60.0, 0.0, 9.8]; // beyond ±5 g
    accel[500] = [0.0; 3];
    accel[600] = [1e12, -1e12, 1e12];
    gyro[700] = [f64::INFINITY, 0.0, 0.0];
    let out = kneel_ekf::incline(&s.t_s, &gyro, &accel, &Params::default()).unwrap();
    for (i, o) in out.iter().enumerate() {
        assert!(o.up.iter().all(|v| v.is_finite()) && o.sigma_deg.is_finite(), "sample {i}: {o:?}");
    }
    assert!(out[100].flags.contains(Flags::GYRO_MISSING | Flags::ACCEL_MISSING));
    assert!(out[200].flags.contains(Flags::ACCEL_MISSING));
    assert!(out[300].flags.contains(Flags::GYRO_SATURATED));
    assert!(out[400].flags.contains(Flags::ACCEL_SATURATED));
    assert!(out[500].flags.contains(Flags::ACCEL_INVALID));
    assert!(out[600].flags.contains(Flags::ACCEL_SATURATED));
    assert!(out[700].flags.contains(Flags::GYRO_SATURATED));
    let e = inclination_error_deg(s.up_true.last().unwrap(), &out.last().unwrap().up);
    assert!(e < 1.0, "did not recover: {e}");

    // Streaming: odd time steps.
    let mut ekf = Ekf::new(Params::default()).unwrap();
    ekf.step(0.0, [0.0; 3], [0.0, 0.0, G]);
    for dt in [0.0, -0.01, f64::NAN, f64::INFINITY, 1e-9, 0.3, 100.0, 1e300] {
        let o = ekf.step(dt, [0.01, 0.0, 0.0], [0.0, 0.1, G]);
        assert!(o.up.iter().all(|v| v.is_finite()), "dt {dt}: {o:?}");
        if dt.is_nan() || (dt.is_finite() && dt <= 0.0) {
            assert!(o.flags.contains(Flags::BAD_DT), "dt {dt}: {:?}", o.flags);
        }
        if dt > 0.05 && dt.is_finite() {
            assert!(o.flags.contains(Flags::GAP), "dt {dt}");
        }
    }
    // A first sample with no usable accelerometer leaves the streaming filter waiting.
    let mut ekf = Ekf::new(Params::default()).unwrap();
    let o = ekf.step(0.0, [0.0; 3], [0.0; 3]);
    assert!(!ekf.is_initialized() && o.flags.contains(Flags::ACCEL_INVALID));
    let o = ekf.step(0.01, [0.0; 3], [0.0, 0.0, G]);
    assert!(ekf.is_initialized() && o.flags.contains(Flags::INIT));
}

#[test]
fn batch_input_errors_are_typed() {
    let t = [0.0, 0.01, 0.01];
    let g = [[0.0; 3]; 3];
    let a = [[0.0, 0.0, G]; 3];
    let e = kneel_ekf::incline(&t, &g, &a, &Params::default()).unwrap_err();
    assert!(matches!(e, kneel_ekf::Error::BadTime { index: 2, .. }), "{e}");
    let e = kneel_ekf::incline(&t[..2], &g, &a, &Params::default()).unwrap_err();
    assert!(matches!(e, kneel_ekf::Error::LengthMismatch { t: 2, gyro: 3, accel: 3 }), "{e}");
    let e = kneel_ekf::incline(&[0.0, 0.01], &[[0.0; 3]; 2], &[[f64::NAN; 3]; 2], &Params::default()).unwrap_err();
    assert!(matches!(e, kneel_ekf::Error::NoValidAccel), "{e}");
    assert!(kneel_ekf::incline(&[], &[], &[], &Params::default()).unwrap().is_empty());
    let bad = Params { gyro_meas_std_rad_s: 0.0, ..Params::default() };
    assert!(Ekf::new(bad).is_err());
}

#[test]
fn angle_integration_rule_matches_the_sampling_model() {
    // A fast swing (peaks 6 rad/s) at 100 Hz, sampled two ways: instantaneous values, and means
    // over each sample period. The midpoint rule is right for the first, the latest-sample rule
    // (with the mid-step accelerometer prediction) for the second; each is off by about half a
    // sample's rotation on the other. The smoother must help with either rule on its own model.
    use kneel_ekf::AngleIntegration;
    // Still for 2 s (the filter initialises from it), then the swing.
    let rate = |t: f64| Vector3::new(0.95, 0.3, 0.1) * if t < 2.0 { 0.0 } else { 6.0 * (2.0 * std::f64::consts::PI * 1.5 * (t - 2.0)).sin() };
    let lin = |t: f64| Vector3::new(0.3 * (2.0 * std::f64::consts::PI * 1.5 * t).sin(), 0.0, 0.2 * (2.0 * std::f64::consts::PI * 3.0 * t).sin());
    let rms = |s: &synth::Synth, o: &[kneel_ekf::Output]| {
        let v: f64 = o.iter().zip(&s.up_true).skip(500).map(|(o, u)| inclination_error_deg(u, &o.up).powi(2)).sum();
        (v / (o.len() - 500) as f64).sqrt()
    };
    let mut table = vec![];
    for average in [false, true] {
        let s = synth::make_sampled(attitude(10.0, 20.0), 60.0, 100.0, rate, lin, 0.003, 0.03, [0.01, -0.01, 0.005], 5, average);
        for rule in [AngleIntegration::Midpoint, AngleIntegration::Latest] {
            let p = Params { angle_integration: rule, ..Params::default() };
            let causal = rms(&s, &kneel_ekf::incline(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &p).unwrap());
            let smoothed = rms(&s, &kneel_ekf::smooth(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &p).unwrap());
            eprintln!("average {average}, {rule:?}: causal {causal:.3} deg, smoothed {smoothed:.3} deg");
            table.push((causal, smoothed));
        }
    }
    let [(mid_inst, mid_inst_s), (lat_inst, _), (mid_avg, _), (lat_avg, lat_avg_s)] = table[..] else { unreachable!() };
    assert!(mid_inst < 0.6 * lat_inst, "instantaneous samples: midpoint {mid_inst:.3} vs latest {lat_inst:.3}");
    assert!(lat_avg < 0.6 * mid_avg, "averaged samples: latest {lat_avg:.3} vs midpoint {mid_avg:.3}");
    // The latest rule on its model is no worse than the midpoint rule on its own (it is better:
    // the mean rate over the step is the gyro sample itself, not half of it a filtered state).
    assert!(lat_avg < 1.1 * mid_inst, "latest on averaged {lat_avg:.3} vs midpoint on instantaneous {mid_inst:.3}");
    assert!(mid_inst_s < mid_inst && lat_avg_s < lat_avg, "smoothing did not help: {mid_inst_s:.3}, {lat_avg_s:.3}");
}

#[test]
fn smoother_gyro_stage_lowers_the_error_and_survives_bad_samples() {
    // A swing with linear accelerations of a few m/s² (averaging sensors, gyro bias).
    let w = 2.0 * std::f64::consts::PI * 0.8;
    let rate = |t: f64| Vector3::new(0.9, 0.35, 0.2) * if t < 2.0 { 0.0 } else { 3.0 * (w * (t - 2.0)).sin() };
    let lin = |t: f64| Vector3::new(2.5 * (2.0 * w * t).sin(), 1.5 * (w * t + 0.5).cos(), 2.0 * (3.0 * w * t).sin());
    let s = synth::make_sampled(attitude(15.0, 25.0), 90.0, 100.0, rate, lin, 0.003, 0.03, [0.01, -0.008, 0.005], 13, true);
    let two_filter = Params { smooth_gyro_tau_s: 0.0, ..Params::default() };
    let rms = |up_true: &[[f64; 3]], o: &[kneel_ekf::Output], skip: &dyn Fn(usize) -> bool| {
        let e: Vec<f64> = o.iter().zip(up_true).enumerate().filter(|(i, _)| !skip(*i)).map(|(_, (o, u))| inclination_error_deg(u, &o.up)).collect();
        (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt()
    };
    let staged = kneel_ekf::smooth(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &Params::default()).unwrap();
    let plain = kneel_ekf::smooth(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &two_filter).unwrap();
    let (e_staged, e_plain) = (rms(&s.up_true, &staged, &|i| i < 300), rms(&s.up_true, &plain, &|i| i < 300));
    eprintln!("smoothed: two filters {e_plain:.3} deg, with the gyro stage {e_staged:.3} deg");
    assert!(e_staged < 0.75 * e_plain, "gyro stage {e_staged:.3} deg vs two filters {e_plain:.3} deg");
    // The stage moves `up` and the angles only.
    for (a, b) in staged.iter().zip(&plain) {
        assert_eq!((a.flags, a.sigma_deg, a.gyro_bias_rad_s, a.rate_rad_s, a.seq), (b.flags, b.sigma_deg, b.gyro_bias_rad_s, b.rate_rad_s, b.seq));
        assert!(inclination_error_deg(&a.up, &b.up) < 3.0);
    }

    // Starting in motion (no still start for the stage's bias: the backward filter's is used).
    let cut = 250;
    let moving = |p: &Params| kneel_ekf::smooth(&s.t_s[cut..], &s.gyro_rad_s[cut..], &s.accel_m_s2[cut..], p).unwrap();
    let (staged_m, plain_m) = (moving(&Params::default()), moving(&two_filter));
    let (e_staged, e_plain) = (rms(&s.up_true[cut..], &staged_m, &|i| i < 1000), rms(&s.up_true[cut..], &plain_m, &|i| i < 1000));
    eprintln!("starting in motion: two filters {e_plain:.3} deg, with the gyro stage {e_staged:.3} deg");
    assert!(e_staged < 0.75 * e_plain, "gyro stage {e_staged:.3} deg vs two filters {e_plain:.3} deg");

    // Missing and absurd samples and a gap longer than max_gap_s: the stage restarts around
    // them and still helps.
    let (mut t, mut gyro, mut accel) = (s.t_s.clone(), s.gyro_rad_s.clone(), s.accel_m_s2.clone());
    for g in &mut gyro[1000..1006] {
        *g = [f64::NAN; 3];
    }
    gyro[1500] = [40.0, 0.0, 0.0];
    accel[2000] = [f64::NAN, 1.0, 9.0];
    accel[2500] = [1e12, -1e12, 1e12];
    accel[2600] = [0.0; 3];
    for v in &mut t[4000..] {
        *v += 6.0;
    }
    let skip = |i: usize| i < 300 || (4000..4300).contains(&i);
    let staged = kneel_ekf::smooth(&t, &gyro, &accel, &Params::default()).unwrap();
    let plain = kneel_ekf::smooth(&t, &gyro, &accel, &two_filter).unwrap();
    assert!(staged.iter().all(|o| o.up.iter().all(|v| v.is_finite())));
    let (e_staged, e_plain) = (rms(&s.up_true, &staged, &skip), rms(&s.up_true, &plain, &skip));
    eprintln!("with bad samples and a gap: two filters {e_plain:.3} deg, with the gyro stage {e_staged:.3} deg");
    assert!(e_staged < 0.9 * e_plain, "gyro stage {e_staged:.3} deg vs two filters {e_plain:.3} deg");
}
