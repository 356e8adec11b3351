//! Several recordings stepped together in SIMD lanes (`incline_many`) against the filter run on
//! each alone (`incline`): every output value must be the same, bit for bit, through the lanes'
//! own paths (rest, gating, mixed Euler sequences) and the samples they hand to the scalar
//! filter (first samples, missing and saturated readings, gaps, sequence switches, covariance
//! checks), with recordings of different lengths and rates refilling the lanes.
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use common::synth;
use kneel_ekf::{incline, incline_many, smooth, smooth_many, Error, Flags, Output, Params, Recording};
use nalgebra::{Matrix3, Rotation3, Vector3};

fn bits(o: &Output) -> Vec<u64> {
    let mut v = vec![o.roll_deg.to_bits(), o.pitch_deg.to_bits(), o.sigma_deg.to_bits(), o.yaw_deg.to_bits()];
    v.extend(o.up.iter().chain(o.gyro_bias_rad_s.iter()).chain(o.rate_rad_s.iter()).map(|x| x.to_bits()));
    v.push(o.flags.0 as u64);
    v.push(o.seq.code() as u64);
    v
}

fn tumbling(seconds: f64, fs: f64, seed: u64, r0: Matrix3<f64>) -> synth::Synth {
    let rate = move |t: f64| synth::tumbling_rate(t, seed as f64);
    synth::make_sampled(r0, seconds, fs, rate, synth::tumbling_acc, 0.003, 0.05, [0.01, -0.02, 0.015], seed, true)
}

fn pausing(seconds: f64, fs: f64, seed: u64) -> synth::Synth {
    let rate = |t: f64| if (t % 20.0) < 8.0 { Vector3::zeros() } else { Vector3::new(0.0, 1.5 * (2.0 * t).sin(), 0.4 * (0.7 * t).cos()) };
    synth::make_sampled(Matrix3::identity(), seconds, fs, rate, |_| Vector3::zeros(), 0.002, 0.02, [0.0, 0.01, -0.01], seed, true)
}

/// Recordings that exercise every path, of different lengths.
fn recordings() -> Vec<synth::Synth> {
    let mut v = Vec::new();
    // Tumbling through both singularities, with bad samples and a gap.
    let mut a = tumbling(240.0, 100.0, 5, Matrix3::identity());
    a.accel_m_s2[3000] = [f64::NAN; 3];
    a.gyro_rad_s[4000][1] = f64::NAN;
    a.gyro_rad_s[5000] = [100.0, 0.0, 0.0];
    a.accel_m_s2[6000] = [400.0, 0.0, 0.0];
    a.accel_m_s2[6500] = [0.0; 3];
    for i in (1000..20000).step_by(997) {
        a.accel_m_s2[i][1] += 30.0;
    }
    for t in &mut a.t_s[7000..] {
        *t += 0.05;
    }
    for t in &mut a.t_s[9000..] {
        *t += 3.0; // longer than max_step_s: sub-steps
    }
    for t in &mut a.t_s[15000..] {
        *t += 6.0; // longer than max_gap_s: the filter starts again
    }
    v.push(a);
    // Still pauses (rest), at another rate.
    v.push(pausing(150.0, 200.0, 9));
    // Standing on its end (Euler 312 from the start), moving from the first sample.
    let on_end = *Rotation3::from_axis_angle(&Vector3::y_axis(), 1.45).matrix();
    let mut b = tumbling(90.0, 100.0, 11, on_end);
    b.t_s.iter_mut().enumerate().for_each(|(i, t)| *t += 1e-4 * ((i * 7919) % 13) as f64);
    v.push(b.split_off(250));
    // Short ones.
    let c = pausing(30.0, 100.0, 3);
    v.push(c.prefix(1));
    v.push(c.prefix(7));
    v.push(tumbling(45.0, 100.0, 21, Matrix3::identity()));
    v.push(c.prefix(0));
    v.push(pausing(60.0, 100.0, 4));
    v
}

trait Cut {
    fn prefix(&self, n: usize) -> synth::Synth;
    fn split_off(self, from: usize) -> synth::Synth;
}

impl Cut for synth::Synth {
    fn prefix(&self, n: usize) -> synth::Synth {
        synth::Synth {
            t_s: self.t_s[..n].to_vec(),
            gyro_rad_s: self.gyro_rad_s[..n].to_vec(),
            accel_m_s2: self.accel_m_s2[..n].to_vec(),
            up_true: self.up_true[..n].to_vec(),
        }
    }
    fn split_off(self, from: usize) -> synth::Synth {
        synth::Synth {
            t_s: self.t_s[from..].to_vec(),
            gyro_rad_s: self.gyro_rad_s[from..].to_vec(),
            accel_m_s2: self.accel_m_s2[from..].to_vec(),
            up_true: self.up_true[from..].to_vec(),
        }
    }
}

fn refs(recs: &[synth::Synth]) -> Vec<Recording<'_>> {
    recs.iter().map(|s| Recording { t_s: &s.t_s, gyro_rad_s: &s.gyro_rad_s, accel_m_s2: &s.accel_m_s2 }).collect()
}

fn check_equal(recs: &[synth::Synth], params: &Params) -> Vec<Flags> {
    let many = incline_many(&refs(recs), params).unwrap();
    assert_eq!(many.len(), recs.len());
    let mut seen = Vec::new();
    for (k, s) in recs.iter().enumerate() {
        let one = incline(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, params).unwrap();
        assert_eq!(many[k].len(), one.len(), "recording {k}: output count");
        for (i, (a, b)) in many[k].iter().zip(&one).enumerate() {
            assert_eq!(bits(a), bits(b), "recording {k}, sample {i}: lanes {a:?}\nalone {b:?}");
        }
        let mut all = Flags::default();
        for o in &one {
            all.0 |= o.flags.0;
        }
        seen.push(all);
    }
    seen
}

#[test]
fn lanes_equal_each_recording_alone_bit_for_bit() {
    let recs = recordings();
    let seen = check_equal(&recs, &Params::default());
    // The runs must have gone through the paths they are meant to cover.
    let any = |mask: u16| seen.iter().any(|f| f.any(mask));
    for (mask, what) in [
        (Flags::SEQ_SWITCH, "sequence switches"),
        (Flags::OUTLIER_DOWNWEIGHTED, "down-weighted samples"),
        (Flags::REST, "rest"),
        (Flags::GAP, "gaps"),
        (Flags::ACCEL_MISSING, "missing accelerometer readings"),
        (Flags::GYRO_SATURATED, "saturated gyro readings"),
        (Flags::ACCEL_INVALID, "invalid accelerometer readings"),
    ] {
        assert!(any(mask), "the recordings should include {what}");
    }
    let a = &recs[0];
    let out = incline(&a.t_s, &a.gyro_rad_s, &a.accel_m_s2, &Params::default()).unwrap();
    assert!(out[1..].iter().any(|o| o.flags.contains(Flags::INIT | Flags::GAP)), "the gap past max_gap_s should re-initialise the filter");
}

#[test]
fn lanes_equal_each_recording_alone_for_any_count_and_other_parameters() {
    let recs = recordings();
    for n in [1, 2, 3, 5] {
        check_equal(&recs[..n], &Params::default());
    }
    // No noise adaptation (so that the spikes are rejected, not absorbed), no rest detection.
    let p = Params { accel_noise_adapt_s: 0.0, rest_min_s: 0.0, outlier_gate_sigma: 1.5, outlier_reject_sigma: 3.0, ..Params::default() };
    let seen = check_equal(&recs[..6], &p);
    assert!(seen.iter().any(|f| f.any(Flags::OUTLIER_REJECTED)), "the recordings should include rejected samples");
    // The other angle rules run one recording after the other, with the same results.
    let p = Params { angle_integration: kneel_ekf::AngleIntegration::Midpoint, ..Params::default() };
    check_equal(&recs[3..7], &p);
}

#[test]
fn a_bad_recording_is_named() {
    let mut recs = recordings();
    recs.truncate(4);
    recs[2].t_s[10] = recs[2].t_s[9];
    match incline_many(&refs(&recs), &Params::default()) {
        Err(Error::InRecording { index: 2, source }) => {
            assert!(matches!(*source, Error::BadTime { index: 10, .. }), "{source}");
        }
        other => panic!("expected an error naming recording 2, got {other:?}"),
    }
    let e = incline_many(&refs(&recs), &Params::default()).unwrap_err().to_string();
    assert!(e.starts_with("recording 2: sample 10:"), "{e}");
    // Bad parameters are reported as such, before any recording.
    let bad = Params { accel_meas_std_m_s2: -1.0, ..Params::default() };
    assert!(matches!(incline_many(&refs(&recs), &bad), Err(Error::InvalidParameter { name: "accel_meas_std_m_s2", .. })));
}

#[test]
fn smoothing_in_lanes_equals_each_recording_smoothed_alone() {
    let recs = recordings();
    for p in [Params::default(), Params { smooth_gyro_tau_s: 0.0, ..Params::default() }] {
        // An odd count, so that the last recording's filters run as a pair of their own.
        let many = smooth_many(&refs(&recs[..7]), &p).unwrap();
        for (k, s) in recs[..7].iter().enumerate() {
            let one = smooth(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &p).unwrap();
            assert_eq!(many[k].len(), one.len(), "recording {k}: output count");
            for (i, (a, b)) in many[k].iter().zip(&one).enumerate() {
                assert_eq!(bits(a), bits(b), "recording {k}, sample {i}: lanes {a:?}\nalone {b:?}");
            }
            assert!(one.iter().all(|o| o.flags.contains(Flags::SMOOTHED)), "recording {k}: smoothed");
        }
    }
    let mut bad = recordings();
    bad.truncate(3);
    bad[1].t_s[5] = f64::NAN;
    let e = smooth_many(&refs(&bad), &Params::default()).unwrap_err().to_string();
    assert!(e.starts_with("recording 1: sample 5:"), "{e}");
}

#[test]
fn smoothing_on_two_threads_equals_smoothing_on_one() {
    let recs = recordings();
    for p in [Params::default(), Params { smooth_gyro_tau_s: 0.0, ..Params::default() }] {
        for (k, s) in recs.iter().enumerate() {
            let one = smooth(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &p).unwrap();
            let mut two = Vec::new();
            kneel_ekf::smooth_into_two_threads(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &p, |o| two.push(o)).unwrap();
            assert_same(&format!("recording {k} on two threads"), &[two], &[one]);
        }
    }
    // The same refusals: a bad time, and a recording whose one usable accelerometer sample is
    // its first (the backward filter's refusal under the latest-sample rule).
    let mut bad = recordings().swap_remove(1);
    bad.t_s[5] = f64::NAN;
    let nothing = |_| {};
    let e = kneel_ekf::smooth_into_two_threads(&bad.t_s, &bad.gyro_rad_s, &bad.accel_m_s2, &Params::default(), nothing).unwrap_err();
    let one = smooth(&bad.t_s, &bad.gyro_rad_s, &bad.accel_m_s2, &Params::default()).unwrap_err();
    assert_eq!(e.to_string(), one.to_string());
    let mut first_only = recordings().swap_remove(7);
    first_only.accel_m_s2[1..].iter_mut().for_each(|a| *a = [f64::NAN; 3]);
    let (g, a, t) = (&first_only.gyro_rad_s, &first_only.accel_m_s2, &first_only.t_s);
    let one = smooth(t, g, a, &Params::default()).unwrap_err();
    let e = kneel_ekf::smooth_into_two_threads(t, g, a, &Params::default(), nothing).unwrap_err();
    assert_eq!(e.to_string(), one.to_string());
}

/// Every output of `outs` against `reference`, bit for bit.
fn assert_same(what: &str, outs: &[Vec<Output>], reference: &[Vec<Output>]) {
    assert_eq!(outs.len(), reference.len(), "{what}: recording count");
    for (k, (a, b)) in outs.iter().zip(reference).enumerate() {
        assert_eq!(a.len(), b.len(), "{what}, recording {k}: output count");
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert_eq!(bits(x), bits(y), "{what}, recording {k}, sample {i}: AVX2 build {x:?}\nbaseline build {y:?}");
        }
    }
}

/// The AVX2 builds of the filter's step and of the lanes, chosen at run time, against the
/// baseline build: the same operations in the same order, so the same bits. (On a CPU without
/// AVX2 both runs take the baseline build.)
#[test]
fn the_avx2_builds_equal_the_baseline_build_bit_for_bit() {
    if !kneel_ekf::uses_avx2() {
        eprintln!("this CPU (or build) takes the baseline build only: both runs below use it");
    }
    let recs = recordings();
    let p = Params::default();
    let alone = |f: &dyn Fn(&synth::Synth) -> Vec<Output>| recs.iter().map(f).collect::<Vec<_>>();
    let incline_each = |s: &synth::Synth| incline(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &p).unwrap();
    let smooth_each = |s: &synth::Synth| smooth(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &p).unwrap();
    let fast = alone(&incline_each);
    let base = kneel_ekf::with_baseline_build(|| alone(&incline_each));
    assert_same("incline", &fast, &base);
    assert_same("incline_many", &incline_many(&refs(&recs), &p).unwrap(), &base);
    let many_base = kneel_ekf::with_baseline_build(|| incline_many(&refs(&recs), &p).unwrap());
    assert_same("incline_many on the baseline build", &many_base, &base);
    let fast = alone(&smooth_each);
    let base = kneel_ekf::with_baseline_build(|| alone(&smooth_each));
    assert_same("smooth", &fast, &base);
    let many_base = kneel_ekf::with_baseline_build(|| smooth_many(&refs(&recs[..5]), &p).unwrap());
    assert_same("smooth_many on the baseline build", &many_base, &base[..5]);
}
