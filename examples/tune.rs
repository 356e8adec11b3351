//! Tuning of the EKF parameters: a coordinate search with multiplicative steps that minimises
//! the mean RMS inclination error over simulated treadmill gait (the paper's protocol, several
//! seeds and mountings, both segments, every speed) plus the BROAD trials when present, each
//! scored for the causal filter and for the offline smoother.
//!
//! `cargo run --release --example tune [start.toml] > tuned.toml`
//! (`SIM_SAMPLING=average` simulates sensors whose samples are means over their sample period,
//! `instant` instantaneous values, the simulator's default;
//! `OBJECTIVE=causal` scores the causal filter only, `OBJECTIVE=smoothed` the smoother only;
//! `GAIT=knee` scores the simulated gait by the knee angle that the paper's hinge estimator
//! (true calibration) makes of the two inclinations, instead of by the inclinations;
//! `BROAD_CAUSAL_MAX=0.555` penalises a causal BROAD mean above that steeply;
//! `ROUNDS=0` only scores the start.)
//! Progress goes to stderr; the tuned parameters, as TOML, to stdout.
use kneel::ekf::{incline, inclination_error_deg, smooth, Params};
use rayon::prelude::*;
use kneel::sim::{simulate, Mounting, SimConfig};
use std::path::PathBuf;

/// A simulated recording scored by its knee angle: its two units (indices into the gait
/// cases), the true calibration and knee.
struct KneeCase {
    thigh: usize,
    shank: usize,
    calib: kneel::knee::Calibration,
    /// The true knee angle less the calibration pose's, degrees.
    knee_deg: Vec<f64>,
}

fn score_knee(c: &KneeCase, sim: &[Case], p: &Params, smoothed: bool) -> Vec<f64> {
    let (thigh, shank) = (&sim[c.thigh], &sim[c.shank]);
    let run = |u: &Case| if smoothed { smooth(&u.t_s, &u.gyro, &u.accel, p) } else { incline(&u.t_s, &u.gyro, &u.accel, p) };
    let (Ok(o1), Ok(o2)) = (run(thigh), run(shank)) else { return vec![f64::INFINITY; thigh.groups] };
    let up = |o: &[kneel::ekf::Output]| o.iter().map(|o| o.up).collect::<Vec<_>>();
    let Ok(k) = kneel::knee::knee_paper(&up(&o1), &up(&o2), &c.calib) else { return vec![f64::INFINITY; thigh.groups] };
    let mut s = vec![0.0; thigh.groups];
    let mut n = vec![0usize; thigh.groups];
    for (i, ki) in k.iter().enumerate() {
        if let Some(g) = thigh.group[i] {
            s[g] += (ki.knee_deg - c.knee_deg[i]).powi(2);
            n[g] += 1;
        }
    }
    s.iter().zip(&n).map(|(s, &n)| if n > 0 { (s / n as f64).sqrt() } else { 0.0 }).collect()
}

struct Case {
    t_s: Vec<f64>,
    gyro: Vec<[f64; 3]>,
    accel: Vec<[f64; 3]>,
    up: Vec<Option<[f64; 3]>>,
    /// Score groups: each sample's group (None = not scored); RMS is taken per group.
    group: Vec<Option<usize>>,
    groups: usize,
}

fn score_case(c: &Case, p: &Params, smoothed: bool) -> Vec<f64> {
    let out = if smoothed { smooth(&c.t_s, &c.gyro, &c.accel, p) } else { incline(&c.t_s, &c.gyro, &c.accel, p) };
    let Ok(out) = out else { return vec![f64::INFINITY; c.groups] };
    let mut s = vec![0.0; c.groups];
    let mut n = vec![0usize; c.groups];
    for (i, o) in out.iter().enumerate() {
        if let (Some(g), Some(u)) = (c.group[i], c.up[i]) {
            let e = inclination_error_deg(&u, &o.up);
            s[g] += e * e;
            n[g] += 1;
        }
    }
    s.iter().zip(&n).map(|(s, &n)| if n > 0 { (s / n as f64).sqrt() } else { 0.0 }).collect()
}

fn broad_cases() -> Vec<Case> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/broad");
    let Ok(rd) = std::fs::read_dir(&dir) else {
        eprintln!("BROAD data not found at ../shared/data/broad: tuning on simulated gait only");
        return vec![];
    };
    let mut paths: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "csv")).collect();
    paths.sort();
    paths
        .iter()
        .map(|p| {
            let mut rdr = csv::Reader::from_path(p).expect("BROAD csv");
            let mut c = Case { t_s: vec![], gyro: vec![], accel: vec![], up: vec![], group: vec![], groups: 1 };
            for rec in rdr.records() {
                let rec = rec.expect("record");
                let f = |i: usize| rec.get(i).and_then(|s| s.parse::<f64>().ok());
                c.t_s.push(f(0).unwrap_or(f64::NAN));
                c.gyro.push([f(1), f(2), f(3)].map(|v| v.unwrap_or(f64::NAN)));
                c.accel.push([f(4), f(5), f(6)].map(|v| v.unwrap_or(f64::NAN)));
                c.up.push(match (f(7), f(8), f(9)) {
                    (Some(x), Some(y), Some(z)) => Some([x, y, z]),
                    _ => None,
                });
                c.group.push((f(10) == Some(1.0)).then_some(0));
            }
            c
        })
        .collect()
}

fn sim_cases(seeds: &[u64]) -> (Vec<Case>, Vec<KneeCase>) {
    let mut v = vec![];
    let mut knees = vec![];
    for &seed in seeds {
        let mut cfg = SimConfig::paper_protocol(seed);
        if let Ok(s) = std::env::var("SIM_SAMPLING") {
            let average = s == "average";
            cfg.thigh.errors.interval_average = average;
            cfg.shank.errors.interval_average = average;
        }
        if seed % 2 == 0 {
            for u in [&mut cfg.thigh, &mut cfg.shank] {
                u.mounting = Mounting::Random;
            }
        }
        let rec = simulate(&cfg).expect("simulate");
        // Groups: the five speeds (segments 1..=5); standing is not scored.
        let group: Vec<Option<usize>> = rec.truth.segment.iter().map(|&s| (s >= 1).then(|| (s - 1) as usize)).collect();
        let case = |imu: &kneel::sdlog::ImuStream, up: &[[f64; 3]]| Case { t_s: imu.t_s.clone(), gyro: imu.gyro_rad_s.clone(), accel: imu.accel_m_s2.clone(), up: up.iter().map(|u| Some(*u)).collect(), group: group.clone(), groups: 5 };
        let c = &rec.calibration;
        if rec.thigh.t_s == rec.truth.t_s && rec.shank.t_s == rec.truth.t_s {
            let calib = kneel::knee::Calibration { hinge_thigh: c.hinge_thigh, hinge_shank: c.hinge_shank, m12_0: c.m12_0, knee0_deg: c.knee0_deg };
            let knee_deg = rec.truth.knee_deg.iter().map(|k| k - c.knee0_deg).collect();
            knees.push(KneeCase { thigh: v.len(), shank: v.len() + 1, calib, knee_deg });
        }
        v.push(case(&rec.thigh, &rec.truth.up_thigh));
        v.push(case(&rec.shank, &rec.truth.up_shank));
    }
    (v, knees)
}

/// The objective: mean over gait cases and speeds (or their knee angles), plus the BROAD mean
/// when present; `modes` lists which to score, the causal filter (false) and the smoother
/// (true), averaged. With `broad_causal_max` a causal BROAD mean above it is penalised steeply
/// (a constraint).
fn objective(sim: &[Case], knees: Option<&[KneeCase]>, broad: &[Case], p: &Params, modes: &[bool], broad_causal_max: Option<f64>) -> (f64, f64, f64) {
    let mean = |v: Vec<f64>| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
    let gait = mean(match knees {
        Some(knees) => modes.par_iter().flat_map(|&m| knees.par_iter().flat_map_iter(move |c| score_knee(c, sim, p, m))).collect(),
        None => modes.par_iter().flat_map(|&m| sim.par_iter().flat_map_iter(move |c| score_case(c, p, m))).collect(),
    });
    // BROAD per mode (one score per trial), so that the constraint reuses the causal one.
    let broad_mode = |m: bool| mean(broad.par_iter().map(|c| score_case(c, p, m)[0]).collect());
    let by_mode: Vec<(bool, f64)> = modes.iter().map(|&m| (m, broad_mode(m))).collect();
    let b = mean(by_mode.iter().map(|&(_, s)| s).collect());
    let penalty = match broad_causal_max {
        Some(max) if !broad.is_empty() => {
            let causal = by_mode.iter().find(|&&(m, _)| !m).map_or_else(|| broad_mode(false), |&(_, s)| s);
            10.0 * (causal - max).max(0.0)
        }
        _ => 0.0,
    };
    (gait + b + penalty, gait, b)
}

fn main() {
    let mut p = match std::env::args().nth(1) {
        Some(f) => Params::from_toml_str(&std::fs::read_to_string(f).expect("read")).expect("params"),
        None => Params::default(),
    };
    let (sim, knees) = sim_cases(&[101, 102, 103]);
    let knees = (std::env::var("GAIT").as_deref() == Ok("knee")).then_some(&knees[..]);
    let broad = broad_cases();
    let modes: &[bool] = match std::env::var("OBJECTIVE").as_deref() {
        Ok("causal") => &[false],
        Ok("smoothed") => &[true],
        _ => &[false, true],
    };
    let broad_causal_max = std::env::var("BROAD_CAUSAL_MAX").ok().and_then(|s| s.parse::<f64>().ok());
    let objective = |p: &Params| objective(&sim, knees, &broad, p, modes, broad_causal_max);
    let (mut best, g, b) = objective(&p);
    eprintln!("start: objective {best:.4} (gait {g:.4}, BROAD {b:.4})");
    type Knob = fn(&mut Params) -> &mut f64;
    let knobs: Vec<(&str, Knob)> = vec![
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
        ("smooth_converge_s", |p| &mut p.smooth_converge_s),
        ("smooth_gyro_tau_s", |p| &mut p.smooth_gyro_tau_s),
        ("init_bias_std_rad_s", |p| &mut p.init_bias_std_rad_s),
        ("rest_rate_std_rad_s", |p| &mut p.rest_rate_std_rad_s),
    ];
    let rounds: usize = std::env::var("ROUNDS").ok().and_then(|s| s.parse().ok()).unwrap_or(4);
    let mut factor: f64 = std::env::var("FACTOR").ok().and_then(|s| s.parse().ok()).unwrap_or(2.0);
    for round in 0..rounds {
        for (name, knob) in &knobs {
            for f in [factor, 1.0 / factor] {
                let mut q = p.clone();
                *knob(&mut q) *= f;
                if q.outlier_reject_sigma < q.outlier_gate_sigma {
                    q.outlier_reject_sigma = 10.0 * q.outlier_gate_sigma;
                }
                if q.validate().is_err() {
                    continue;
                }
                let (s, g, b) = objective(&q);
                if s < best {
                    best = s;
                    p = q;
                    eprintln!("round {round}: {name} ×{f:.3} → {best:.4} (gait {g:.4}, BROAD {b:.4})");
                    break;
                }
            }
        }
        factor = factor.sqrt();
    }
    let (s, g, b) = objective(&p);
    eprintln!("final: objective {s:.4} (gait {g:.4}, BROAD {b:.4})");
    print!("{}", p.to_toml_string());
}
