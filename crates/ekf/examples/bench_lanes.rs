//! Four recordings through the filter one after the other (`incline`) and together in SIMD
//! lanes (`incline_many`), for profilers and a quick look:
//! `cargo run --release -p kneel-ekf --example bench_lanes [samples per recording] [one|lanes]`
//! (with `one` or `lanes`, only that, once).
use kneel_ekf::{incline, incline_many, Params, Recording};

fn signal(n: usize, phase: f64) -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let g = 9.80665;
    let w = 2.0 * std::f64::consts::PI * (0.9 + 0.05 * phase);
    let mut out = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let tk = k as f64 * 0.01;
        let swing = 0.6 * (w * tk + phase).sin();
        let (s, c) = swing.sin_cos();
        out.0.push(tk);
        out.1.push([0.02 * (3.1 * tk).sin(), 0.01, 0.6 * w * (w * tk + phase).cos()]);
        out.2.push([g * c + 1.5 * (2.0 * w * tk).cos(), -g * s + 2.0 * (w * tk).sin(), 0.3 * (5.0 * tk).sin()]);
    }
    out
}

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(500_000);
    let p = Params::default();
    let sigs: Vec<_> = (0..kneel_ekf::lanes::LANES).map(|k| signal(n, k as f64)).collect();
    let recs: Vec<Recording> = sigs.iter().map(|s| Recording { t_s: &s.0, gyro_rad_s: &s.1, accel_m_s2: &s.2 }).collect();
    match std::env::args().nth(2).as_deref() {
        Some("one") => {
            for s in &sigs {
                incline(&s.0, &s.1, &s.2, &p).expect("incline");
            }
            return;
        }
        Some("lanes") => {
            incline_many(&recs, &p).expect("incline_many");
            return;
        }
        _ => {}
    }
    for _ in 0..2 {
        let t0 = std::time::Instant::now();
        let mut check = 0.0;
        for s in &sigs {
            check += incline(&s.0, &s.1, &s.2, &p).expect("incline").last().expect("output").up[0];
        }
        let one = t0.elapsed().as_secs_f64();
        let t0 = std::time::Instant::now();
        let many = incline_many(&recs, &p).expect("incline_many");
        let lanes = t0.elapsed().as_secs_f64();
        let check2: f64 = many.iter().map(|o| o.last().expect("output").up[0]).sum();
        let total = (sigs.len() * n) as f64;
        println!(
            "one by one: {:.2} M samples/s; in lanes: {:.2} M samples/s ({:.2}×; checksums {check:.9} {check2:.9})",
            total / one / 1e6,
            total / lanes / 1e6,
            one / lanes
        );
    }
}
