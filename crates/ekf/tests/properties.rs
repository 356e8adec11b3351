//! Property tests: whatever finite input arrives, the covariance stays symmetric and positive
//! definite and the output stays finite; the smoother's output is finite and of unit length
//! wherever the causal filter's is, whatever gaps and missing components the input has.
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel_ekf::{Ekf, Params};
use proptest::prelude::*;

fn sample() -> impl Strategy<Value = (f64, [f64; 3], [f64; 3])> {
    (
        prop_oneof![Just(0.01), 1e-4f64..0.2, Just(0.0), Just(3.0)],
        prop::array::uniform3(-30.0f64..30.0),
        prop::array::uniform3(-60.0f64..60.0),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
    #[test]
    fn covariance_stays_symmetric_positive_and_output_finite(samples in prop::collection::vec(sample(), 1..300)) {
        let mut ekf = Ekf::new(Params::default()).unwrap();
        for (i, (dt, g, a)) in samples.iter().enumerate() {
            let o = ekf.step(*dt, *g, *a);
            if ekf.is_initialized() {
                prop_assert!(o.up.iter().all(|v| v.is_finite()), "sample {}: {:?}", i, o);
                prop_assert!(o.sigma_deg.is_finite() && o.sigma_deg >= 0.0);
                let p = ekf.covariance();
                prop_assert_eq!(*p, p.transpose());
                prop_assert!(p.cholesky().is_some(), "sample {}: covariance not positive definite", i);
                let n: f64 = o.up.iter().map(|v| v * v).sum();
                prop_assert!((n - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn smoother_output_is_finite_wherever_the_filter_has_an_estimate(
        samples in prop::collection::vec(smoother_sample(), 2..1500),
    ) {
        let mut t = Vec::with_capacity(samples.len());
        let (mut gyro, mut accel) = (Vec::new(), Vec::new());
        let mut now = 0.0;
        for (dt, g, a) in &samples {
            now += dt;
            t.push(now);
            gyro.push(*g);
            accel.push(*a);
        }
        let causal = kneel_ekf::incline(&t, &gyro, &accel, &Params::default()).unwrap();
        let smoothed = kneel_ekf::smooth(&t, &gyro, &accel, &Params::default()).unwrap();
        prop_assert_eq!(causal.len(), smoothed.len());
        for (i, (c, s)) in causal.iter().zip(&smoothed).enumerate() {
            if c.up.iter().all(|v| v.is_finite()) {
                prop_assert!(s.up.iter().all(|v| v.is_finite()), "sample {}: {:?}", i, s);
                let n: f64 = s.up.iter().map(|v| v * v).sum();
                prop_assert!((n - 1.0).abs() < 1e-9, "sample {}: |up|² = {}", i, n);
                prop_assert!(s.roll_deg.is_finite() && s.pitch_deg.is_finite());
            }
        }
    }
}

/// A sample for the smoother: positive steps (a few of them gaps), readings with missing
/// components, saturated and absurd values now and then, so that the gyro stage has stretches
/// long enough to act on and ends of stretches everywhere.
fn smoother_sample() -> impl Strategy<Value = (f64, [f64; 3], [f64; 3])> {
    let reading = |range: f64| {
        prop_oneof![
            300 => prop::array::uniform3(-range..range),
            1 => Just([f64::NAN, 0.0, 0.0]),
            1 => Just([0.0; 3]),
            1 => Just([1e12, -1e12, 1e12]),
        ]
    };
    (prop_oneof![300 => Just(0.01), 3 => 1e-4f64..0.2, 1 => Just(6.0)], reading(5.0), reading(80.0))
}
