//! Shared helpers for the EKF's integration tests: BROAD trials and synthetic motions.

#![allow(dead_code)] // each test binary uses part of it
#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

pub mod synth;

use std::path::PathBuf;

/// The shared data folder (`<repo>/../shared/data`), if present.
pub fn shared_data() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    p.is_dir().then_some(p)
}

/// One BROAD trial: time, gyro, accelerometer, optical `up` truth (None where lost), movement mask.
pub struct Trial {
    pub name: String,
    pub t_s: Vec<f64>,
    pub gyro_rad_s: Vec<[f64; 3]>,
    pub accel_m_s2: Vec<[f64; 3]>,
    pub up_true: Vec<Option<[f64; 3]>>,
    pub movement: Vec<bool>,
}

pub fn read_trial(path: &std::path::Path) -> Trial {
    let mut rdr = csv::Reader::from_path(path).expect("open BROAD trial");
    let mut tr = Trial {
        name: path.file_stem().unwrap().to_string_lossy().into_owned(),
        t_s: vec![],
        gyro_rad_s: vec![],
        accel_m_s2: vec![],
        up_true: vec![],
        movement: vec![],
    };
    for rec in rdr.records() {
        let rec = rec.expect("BROAD record");
        let f = |i: usize| rec.get(i).unwrap_or("").parse::<f64>().ok();
        tr.t_s.push(f(0).unwrap());
        tr.gyro_rad_s.push([f(1).unwrap(), f(2).unwrap(), f(3).unwrap()]);
        tr.accel_m_s2.push([f(4).unwrap(), f(5).unwrap(), f(6).unwrap()]);
        tr.up_true.push(match (f(7), f(8), f(9)) {
            (Some(x), Some(y), Some(z)) => Some([x, y, z]),
            _ => None,
        });
        tr.movement.push(f(10) == Some(1.0));
    }
    tr
}

/// All BROAD trials in the shared data folder, sorted by name.
pub fn broad_trials() -> Option<Vec<PathBuf>> {
    let dir = shared_data()?.join("broad");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "csv")).collect();
    v.sort();
    Some(v)
}

/// BROAD's score: RMS inclination error (deg) over the movement samples with truth.
pub fn broad_rms_deg(tr: &Trial, up_est: &[[f64; 3]]) -> f64 {
    let mut s = 0.0;
    let mut n = 0usize;
    assert_eq!(up_est.len(), tr.t_s.len(), "one estimate per sample");
    for (i, est) in up_est.iter().enumerate() {
        if let (true, Some(u)) = (tr.movement[i], tr.up_true[i]) {
            let e = kneel_ekf::inclination_error_deg(&u, est);
            s += e * e;
            n += 1;
        }
    }
    (s / n as f64).sqrt()
}
