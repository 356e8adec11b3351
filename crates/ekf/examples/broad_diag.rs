//! Error of the filter on one BROAD trial against the truth shifted by a few samples, and binned
//! by angular rate (a time offset between IMU and truth shows as error growing with rate): `cargo run --release -p kneel-ekf --example broad_diag -- 06_`
#[path = "../tests/common/mod.rs"]
mod common;
fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "06_".into());
    let params = kneel_ekf::Params::default();
    let Some(trials) = common::broad_trials() else { return };
    let Some(path) = trials.iter().find(|p| p.to_string_lossy().contains(&name)) else { return };
    let tr = common::read_trial(path);
    let out = kneel_ekf::incline(&tr.t_s, &tr.gyro_rad_s, &tr.accel_m_s2, &params).expect("incline");
    let mut bins = [(0.0f64, 0usize); 8];
    for (i, o) in out.iter().enumerate() {
        if let (true, Some(u)) = (tr.movement[i], tr.up_true[i]) {
            let g = tr.gyro_rad_s[i];
            let w = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            let b = ((w / 2.0) as usize).min(7);
            let e = kneel_ekf::inclination_error_deg(&u, &o.up);
            bins[b].0 += e * e;
            bins[b].1 += 1;
        }
    }
    for shift in -3i64..=3 {
        let (mut s2, mut n) = (0.0, 0usize);
        for (i, o) in out.iter().enumerate().take(out.len() - 3).skip(3) {
            let j = (i as i64 + shift) as usize;
            if let (true, Some(u)) = (tr.movement[j], tr.up_true[j]) {
                let e = kneel_ekf::inclination_error_deg(&u, &o.up);
                s2 += e * e;
                n += 1;
            }
        }
        println!("estimate[i] vs truth[i{shift:+}]: rms {:.3} deg", (s2 / n as f64).sqrt());
    }
    for (k, (s, n)) in bins.iter().enumerate() {
        if *n > 0 {
            println!("|w| {:2}-{:2} rad/s: n {:6} rms {:.3} deg", 2 * k, 2 * k + 2, n, (s / *n as f64).sqrt());
        }
    }
}
