//! The inclination filter on real recordings: the BROAD benchmark trials in
//! `../shared/data/broad` (optical motion capture truth). Skipped when the data is absent.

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
    for path in &trials {
        let tr = common::read_trial(path);
        let out = kneel_ekf::incline(&tr.t_s, &tr.gyro_rad_s, &tr.accel_m_s2, &params).unwrap();
        let up: Vec<[f64; 3]> = out.iter().map(|o| o.up).collect();
        let rms = common::broad_rms_deg(&tr, &up);
        eprintln!("{:40} {rms:.3} deg", tr.name);
        sum += rms;
    }
    let mean = sum / trials.len() as f64;
    eprintln!("mean RMS inclination error over {} BROAD trials: {mean:.3} deg (VQF: 0.56)", trials.len());
    assert!(mean < 1.5, "mean BROAD RMS inclination error {mean:.3} deg");
}
