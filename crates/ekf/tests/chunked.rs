//! A recording run in chunks, with the filter carried between them as JSON, equals the
//! unchunked run bit for bit.
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use common::synth;
use kneel_ekf::{incline, ChunkState, ChunkedRun, Error, Flags, Params};
use nalgebra::{Matrix3, Vector3};

fn recording() -> synth::Synth {
    // Still 2 s, then tumbling through both Euler singularities with linear acceleration.
    let rate = |t: f64| {
        if t < 2.0 {
            Vector3::zeros()
        } else {
            Vector3::new(1.3 * (0.9 * t).sin(), 2.1 * (0.37 * t).cos(), 0.8 * (1.7 * t).sin())
        }
    };
    let acc = |t: f64| if t < 2.0 { Vector3::zeros() } else { Vector3::new(3.0 * (5.0 * t).sin(), 2.0 * (3.1 * t).cos(), 4.0 * (7.0 * t).sin()) };
    let mut s = synth::make(Matrix3::identity(), 120.0, 100.0, rate, acc, 0.003, 0.05, [0.01, -0.02, 0.015], 11);
    // Missing and saturated samples, a spike, and a gap, so that every branch is exercised.
    s.accel_m_s2[3000] = [f64::NAN; 3];
    s.gyro_rad_s[4000][1] = f64::NAN;
    s.gyro_rad_s[5000] = [100.0, 0.0, 0.0];
    s.accel_m_s2[6000] = [400.0, 0.0, 0.0];
    for t in &mut s.t_s[7000..] {
        *t += 0.5;
    }
    s
}

#[test]
fn chunks_carried_as_json_equal_the_whole_run() {
    let s = recording();
    let p = Params::default();
    let whole = incline(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &p).unwrap();
    assert!(whole.iter().any(|o| o.flags.contains(Flags::SEQ_SWITCH)), "the test should cross a sequence switch");
    assert!(whole.iter().any(|o| o.flags.any(Flags::OUTLIER_REJECTED | Flags::ACCEL_MISSING)), "the test should reject samples");
    let n = s.t_s.len();
    for bounds in [vec![0, 300, n], vec![0, 250, 2999, 3000, 3001, 5000, 7000, 9999, n], vec![0, 1000, 1001, 1002, n]] {
        let mut out = Vec::with_capacity(n);
        let (a, b) = (bounds[0], bounds[1]);
        let mut run = ChunkedRun::first(&s.t_s[a..b], &s.gyro_rad_s[a..b], &s.accel_m_s2[a..b], &p, |o| out.push(o)).unwrap();
        for w in bounds[1..].windows(2) {
            let json = serde_json::to_string(&run.state()).unwrap();
            let state: ChunkState = serde_json::from_str(&json).unwrap();
            assert_eq!(state, run.state());
            run = ChunkedRun::from_state(p.clone(), &state).unwrap();
            let (a, b) = (w[0], w[1]);
            run.next(&s.t_s[a..b], &s.gyro_rad_s[a..b], &s.accel_m_s2[a..b], |o| out.push(o)).unwrap();
        }
        assert_eq!(run.samples(), n as u64);
        assert_eq!(out.len(), n);
        for (i, (x, y)) in out.iter().zip(&whole).enumerate() {
            assert_eq!(x, y, "chunks {bounds:?}: sample {i} differs");
        }
    }
}

#[test]
fn a_first_chunk_inside_the_still_start_is_refused() {
    let s = recording();
    let p = Params::default();
    let r = ChunkedRun::first(&s.t_s[..50], &s.gyro_rad_s[..50], &s.accel_m_s2[..50], &p, |_| {});
    assert!(matches!(r, Err(Error::ChunkTooShort { .. })), "{r:?}");
    let msg = r.unwrap_err().to_string();
    assert!(msg.contains("init_window_s"), "{msg}");
}

#[test]
fn chunks_out_of_order_and_bad_snapshots_are_errors() {
    let s = recording();
    let p = Params::default();
    let mut run = ChunkedRun::first(&s.t_s[..500], &s.gyro_rad_s[..500], &s.accel_m_s2[..500], &p, |_| {}).unwrap();
    let r = run.next(&s.t_s[400..600], &s.gyro_rad_s[400..600], &s.accel_m_s2[400..600], |_| {});
    assert!(matches!(r, Err(Error::ChunkOrder { .. })), "{r:?}");
    let mut st = run.state();
    st.filter.p.pop();
    assert!(matches!(ChunkedRun::from_state(p.clone(), &st), Err(Error::BadSnapshot(_))));
    let mut st = run.state();
    st.filter.x[0] = f64::NAN;
    assert!(matches!(ChunkedRun::from_state(p, &st), Err(Error::BadSnapshot(_))));
}
