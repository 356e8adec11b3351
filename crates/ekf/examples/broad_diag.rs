#[path = "../tests/common/mod.rs"]
mod common;
fn main() {
    let name = std::env::args().nth(1).unwrap();
    let params = kneel_ekf::Params::default();
    let trials = common::broad_trials().unwrap();
    let path = trials.iter().find(|p| p.to_string_lossy().contains(&name)).unwrap();
    let tr = common::read_trial(path);
    let out = kneel_ekf::incline(&tr.t_s, &tr.gyro_rad_s, &tr.accel_m_s2, &params).unwrap();
    let mut counts = [0usize; 16];
    for o in &out { for b in 0..16 { if o.flags.0 & (1<<b) != 0 { counts[b]+=1; } } }
    println!("flag counts {:?}", counts);
    let step = out.len() / 60;
    for i in (0..out.len()).step_by(step) {
        let e = tr.up_true[i].map(|u| kneel_ekf::inclination_error_deg(&u, &out[i].up)).unwrap_or(f64::NAN);
        let g = tr.gyro_rad_s[i]; let gn = (g[0]*g[0]+g[1]*g[1]+g[2]*g[2]).sqrt();
        let a = tr.accel_m_s2[i]; let an = (a[0]*a[0]+a[1]*a[1]+a[2]*a[2]).sqrt();
        println!("t={:7.2} mv={} err={:7.2} sig={:6.2} seq={} |w|={:5.2} |a|={:5.2} bias={:?} flags={:x}", tr.t_s[i], tr.movement[i] as u8, e, out[i].sigma_deg, out[i].seq, gn, an, out[i].gyro_bias_rad_s.map(|v| (v*1000.0).round()/1000.0), out[i].flags.0);
    }
}
