//! Property tests: whatever finite input arrives, the covariance stays symmetric and positive
//! definite and the output stays finite.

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
}
