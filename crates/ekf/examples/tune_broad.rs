//! Coordinate search of the EKF parameters on the BROAD trials (multiplicative steps).
//! `cargo run --release -p kneel-ekf --example tune_broad [start.toml]`
#[path = "../tests/common/mod.rs"]
mod common;
use kneel_ekf::Params;

fn score(trials: &[common::Trial], p: &Params) -> f64 {
    let mut s = 0.0;
    for tr in trials {
        match kneel_ekf::incline(&tr.t_s, &tr.gyro_rad_s, &tr.accel_m_s2, p) {
            Ok(out) => {
                let up: Vec<[f64; 3]> = out.iter().map(|o| o.up).collect();
                s += common::broad_rms_deg(tr, &up);
            }
            Err(_) => return f64::INFINITY,
        }
    }
    s / trials.len() as f64
}

fn main() {
    let mut p = match std::env::args().nth(1) {
        Some(f) => Params::from_toml_str(&std::fs::read_to_string(f).unwrap()).unwrap(),
        None => Params::default(),
    };
    let trials: Vec<common::Trial> = common::broad_trials().unwrap().iter().map(|x| common::read_trial(x)).collect();
    let mut best = score(&trials, &p);
    println!("start {best:.4}");
    type Acc = fn(&mut Params) -> &mut f64;
    let knobs: Vec<(&str, Acc)> = vec![
        ("accel_std_m_s2", |p| &mut p.accel_std_m_s2),
        ("accel_corr_rate_1_s", |p| &mut p.accel_corr_rate_1_s),
        ("velocity_damping_1_s2", |p| &mut p.velocity_damping_1_s2),
        ("accel_meas_std_m_s2", |p| &mut p.accel_meas_std_m_s2),
        ("accel_noise_adapt_s", |p| &mut p.accel_noise_adapt_s),
        ("rate_std_rad_s", |p| &mut p.rate_std_rad_s),
        ("rate_corr_rate_1_s", |p| &mut p.rate_corr_rate_1_s),
        ("bias_std_rad_s", |p| &mut p.bias_std_rad_s),
        ("gyro_meas_std_rad_s", |p| &mut p.gyro_meas_std_rad_s),
        ("outlier_gate_sigma", |p| &mut p.outlier_gate_sigma),
    ];
    let rounds: usize = std::env::var("ROUNDS").ok().and_then(|s| s.parse().ok()).unwrap_or(3);
    let mut factor = 2.0;
    for round in 0..rounds {
        for (name, acc) in &knobs {
            for f in [factor, 1.0 / factor] {
                let mut q = p.clone();
                *acc(&mut q) *= f;
                if q.outlier_reject_sigma < q.outlier_gate_sigma { q.outlier_reject_sigma = q.outlier_gate_sigma * 6.0; }
                if q.validate().is_err() { continue; }
                let s = score(&trials, &q);
                if s < best {
                    best = s;
                    p = q;
                    println!("round {round} {name} x{f:.3} -> {best:.4}");
                    break;
                }
            }
        }
        factor = factor.sqrt();
    }
    println!("best {best:.4}\n{}", p.to_toml_string());
}
