//! The inclination filter on real recordings: the BROAD benchmark trials in
//! `../shared/data/broad` (optical motion capture truth). Skipped when the data is absent.
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

#[test]
fn broad_trials_mean_rms_inclination_error() {
    let Some(trials) = common::broad_trials() else {
        eprintln!("SKIPPED: BROAD data not found at ../shared/data/broad next to the repository");
        return;
    };
    assert!(!trials.is_empty(), "no BROAD trials found");
    let params = kneel_ekf::Params::default();
    let mut sum = 0.0;
    let mut sum_smoothed = 0.0;
    for path in &trials {
        let tr = common::read_trial(path);
        let out = kneel_ekf::incline(&tr.t_s, &tr.gyro_rad_s, &tr.accel_m_s2, &params).unwrap();
        let up: Vec<[f64; 3]> = out.iter().map(|o| o.up).collect();
        let rms = common::broad_rms_deg(&tr, &up);
        let sm = kneel_ekf::smooth(&tr.t_s, &tr.gyro_rad_s, &tr.accel_m_s2, &params).unwrap();
        assert!(sm.iter().all(|o| o.up.iter().all(|v| v.is_finite()) && o.flags.contains(kneel_ekf::Flags::SMOOTHED)));
        let up: Vec<[f64; 3]> = sm.iter().map(|o| o.up).collect();
        let rms_s = common::broad_rms_deg(&tr, &up);
        eprintln!("{:40} causal {rms:.3} deg, smoothed {rms_s:.3} deg", tr.name);
        sum += rms;
        sum_smoothed += rms_s;
    }
    let mean = sum / trials.len() as f64;
    let mean_s = sum_smoothed / trials.len() as f64;
    eprintln!("mean RMS inclination error over {} BROAD trials: causal {mean:.3} deg, smoothed {mean_s:.3} deg (VQF: 0.56, offline 0.49)", trials.len());
    // Issue target: at or below VQF's 0.56° causally, with the defaults.
    assert!(mean <= 0.56, "mean BROAD RMS inclination error {mean:.3} deg, above VQF's 0.56");
    assert!(mean_s < mean, "smoothing made BROAD worse: {mean_s:.3} vs {mean:.3} deg");
    // Issue target: at or below offline VQF's 0.49° with the smoother.
    assert!(mean_s <= 0.49, "mean smoothed BROAD RMS inclination error {mean_s:.4} deg, above offline VQF's 0.49");
}
