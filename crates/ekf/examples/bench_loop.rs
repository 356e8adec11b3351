//! A plain loop over the filter for profilers: `cargo run --release -p kneel-ekf --example bench_loop [n]`.
fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(2_000_000);
    let g = 9.80665;
    let mut ekf = kneel_ekf::Ekf::new(kneel_ekf::Params::default()).expect("params");
    let mut acc = 0.0;
    let t0 = std::time::Instant::now();
    for k in 0..n {
        let tk = k as f64 * 0.01;
        let w = 2.0 * std::f64::consts::PI * 0.9;
        let swing = 0.6 * (w * tk).sin();
        let (s, c) = swing.sin_cos();
        let o = ekf.step(0.01, [0.02 * (3.1 * tk).sin(), 0.01, 0.6 * w * (w * tk).cos()], [g * c + 1.5 * (2.0 * w * tk).cos(), -g * s + 2.0 * (w * tk).sin(), 0.3 * (5.0 * tk).sin()]);
        acc += o.up[0];
    }
    let el = t0.elapsed().as_secs_f64();
    println!("{n} samples in {el:.3} s: {:.2} M samples/s (checksum {acc:.6})", n as f64 / el / 1e6);
}
