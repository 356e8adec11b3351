//! Causal vs smoothed inclination on simulated gait, per speed (shank and thigh).
//! `cargo run --release --example smooth_check [seed]`
use kneel::ekf::{incline, inclination_error_deg, smooth, Params};
use kneel::sim::{simulate, SimConfig};

fn main() {
    let seed: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(7);
    let rec = simulate(&SimConfig::paper_protocol(seed)).expect("simulate");
    let p = Params::default();
    for (name, imu, up) in [("thigh", &rec.thigh, &rec.truth.up_thigh), ("shank", &rec.shank, &rec.truth.up_shank)] {
        let c = incline(&imu.t_s, &imu.gyro_rad_s, &imu.accel_m_s2, &p).expect("incline");
        let s = smooth(&imu.t_s, &imu.gyro_rad_s, &imu.accel_m_s2, &p).expect("smooth");
        let t_rev: Vec<f64> = imu.t_s.iter().rev().map(|t| -t).collect();
        let g_rev: Vec<[f64; 3]> = imu.gyro_rad_s.iter().rev().map(|g| [-g[0], -g[1], -g[2]]).collect();
        let a_rev: Vec<[f64; 3]> = imu.accel_m_s2.iter().rev().copied().collect();
        let mut b = incline(&t_rev, &g_rev, &a_rev, &p).expect("backward");
        b.reverse();
        if std::env::var("TRACE").is_ok() {
            let n = b.len();
            for i in (n - 6000..n).step_by(250) {
                println!("{name} t {:.1} backward err {:.2}", imu.t_s[i], inclination_error_deg(&up[i], &b[i].up));
            }
        }
        for seg in 0..=5u32 {
            let (mut ec, mut es, mut eb, mut n) = (0.0, 0.0, 0.0, 0usize);
            let (mut sc, mut sb) = (0.0, 0.0);
            for i in 0..c.len() {
                if rec.truth.segment[i] == seg {
                    ec += inclination_error_deg(&up[i], &c[i].up).powi(2);
                    es += inclination_error_deg(&up[i], &s[i].up).powi(2);
                    eb += inclination_error_deg(&up[i], &b[i].up).powi(2);
                    sc += c[i].sigma_deg;
                    sb += b[i].sigma_deg;
                    n += 1;
                }
            }
            let f = |x: f64| (x / n as f64).sqrt();
            println!("{name} seg {seg}: causal {:.2} backward {:.2} smoothed {:.2}  (mean sigma fwd {:.2} bwd {:.2})", f(ec), f(eb), f(es), sc / n as f64, sb / n as f64);
        }
    }
}
