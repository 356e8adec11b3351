#[path = "../tests/common/synth.rs"]
mod synth;
use nalgebra::{Matrix3, Vector3};
fn main() {
    let w: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(3.0);
    let s = synth::make(Matrix3::identity(), 60.0, 100.0, |t| if t < 5.0 { Vector3::zeros() } else { Vector3::new(0.3, 1.0, 0.2).normalize() * w * (t * 1.3).sin() }, |_| Vector3::zeros(), 0.005, 0.05, [0.0; 3], 1);
    let params = match std::env::args().nth(2) { Some(p) => kneel_ekf::Params::from_toml_str(&std::fs::read_to_string(p).unwrap()).unwrap(), None => kneel_ekf::Params::default() };
    let out = kneel_ekf::incline(&s.t_s, &s.gyro_rad_s, &s.accel_m_s2, &params).unwrap();
    for i in (0..out.len()).step_by(300) {
        println!("t={:6.2} err={:7.3} sig={:6.3} seq={} bias={:?} flags={:x}", s.t_s[i], synth::err_deg(&s.up_true[i], &out[i].up), out[i].sigma_deg, out[i].seq, out[i].gyro_bias_rad_s.map(|v| (v*1e4).round()/1e4), out[i].flags.0);
    }
}
