//! Score the inclination filter on the BROAD trials in `../shared/data/broad`.
//!
//! `cargo run --release -p kneel-ekf --example broad [params.toml]`
#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let params = match std::env::args().nth(1) {
        Some(p) => kneel_ekf::Params::from_toml_str(&std::fs::read_to_string(p).expect("read params")).expect("params"),
        None => kneel_ekf::Params::default(),
    };
    let Some(trials) = common::broad_trials() else {
        eprintln!("BROAD data not found next to the repository (../shared/data/broad): nothing to score");
        return;
    };
    let mut sum = 0.0;
    let mut sum_s = 0.0;
    for path in &trials {
        let tr = common::read_trial(path);
        let t0 = std::time::Instant::now();
        let out = kneel_ekf::incline(&tr.t_s, &tr.gyro_rad_s, &tr.accel_m_s2, &params).expect("incline");
        let el = t0.elapsed().as_secs_f64();
        let up: Vec<[f64; 3]> = out.iter().map(|o| o.up).collect();
        let rms = common::broad_rms_deg(&tr, &up);
        let t1 = std::time::Instant::now();
        let sm = kneel_ekf::smooth(&tr.t_s, &tr.gyro_rad_s, &tr.accel_m_s2, &params).expect("smooth");
        let el_s = t1.elapsed().as_secs_f64();
        let ups: Vec<[f64; 3]> = sm.iter().map(|o| o.up).collect();
        let rms_s = common::broad_rms_deg(&tr, &ups);
        sum += rms;
        sum_s += rms_s;
        let n = tr.t_s.len() as f64;
        println!("{:40} causal {:6.3} deg  smoothed {:6.3} deg  ({:.2} M samples/s causal, {:.2} M smoothed)", tr.name, rms, rms_s, n / el / 1e6, n / el_s / 1e6);
    }
    println!("{:40} causal {:6.4} deg  smoothed {:6.4} deg", "mean", sum / trials.len() as f64, sum_s / trials.len() as f64);
}
