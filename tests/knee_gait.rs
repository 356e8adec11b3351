//! The gait cycles on the simulated protocol against the simulator's truth: the initial
//! contacts found in the shank's gyro against the true heel strikes, and each stride's knee
//! parameters against the true knee cut at the true heel strikes. `cargo run --release
//! --example gait_table` prints the full table (docs/knee.md, "Gait cycles").

mod knee_support;

use kneel::knee::{ContactRule, GaitParams};
use knee_support::gait::{SpeedGait, gait_seed, mean_rms};

const SEGMENT_S: f64 = 30.0;
const SEEDS: [u64; 3] = [1, 2, 3];

fn results() -> &'static [Vec<SpeedGait>] {
    static RESULTS: std::sync::OnceLock<Vec<Vec<SpeedGait>>> = std::sync::OnceLock::new();
    RESULTS.get_or_init(|| SEEDS.iter().map(|&s| gait_seed(s, SEGMENT_S, &GaitParams::default()).unwrap_or_else(|e| panic!("seed {s}: {e}"))).collect())
}

/// The same with the contacts timed by the landing's impact.
fn impact_results() -> &'static [Vec<SpeedGait>] {
    static RESULTS: std::sync::OnceLock<Vec<Vec<SpeedGait>>> = std::sync::OnceLock::new();
    let p = GaitParams { contact: ContactRule::Impact, ..GaitParams::default() };
    RESULTS.get_or_init(|| SEEDS.iter().map(|&s| gait_seed(s, SEGMENT_S, &p).unwrap_or_else(|e| panic!("seed {s}: {e}"))).collect())
}

/// Every true heel strike at a steady speed has a detected contact near it, none is found
/// where there was none, and the offset from the truth is steady: on the simulator the rate
/// crosses zero 20 ms after the heel strike at 1 mph and 53 ms before it at 5 mph, with an SD
/// of 1–2 ms.
#[test]
fn contacts_are_found_at_every_heel_strike() {
    let mut failures = Vec::new();
    for (seed, r) in SEEDS.iter().zip(results()) {
        for g in r {
            let v = g.speed_mph;
            let n = g.contact_errors_s.len() as f64;
            let mean = g.contact_errors_s.iter().sum::<f64>() / n;
            let sd = (g.contact_errors_s.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            if g.matched != g.true_contacts || g.true_contacts < 15 {
                failures.push(format!("seed {seed}, {v} mph: {} of {} heel strikes found", g.matched, g.true_contacts));
            }
            if let Some(w) = &g.implausible {
                failures.push(format!("seed {seed}, {v} mph: {w}"));
            }
            if g.false_contacts > 0 {
                failures.push(format!("seed {seed}, {v} mph: {} contacts where there was no heel strike", g.false_contacts));
            }
            if mean.abs() > 0.06 || sd > 0.005 {
                failures.push(format!("seed {seed}, {v} mph: contact offset {:.1} ± {:.1} ms", mean * 1e3, sd * 1e3));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The strides are kept, their durations are right to a few milliseconds, and the knee's
/// peaks and range — which do not depend on where in the cycle the contact falls — are within
/// a degree of the truth's.
#[test]
fn stride_parameters_match_the_truth() {
    let mut failures = Vec::new();
    for (k, v) in results()[0].iter().map(|g| g.speed_mph).enumerate() {
        let rows: Vec<[f64; 8]> = results().iter().flat_map(|r| r[k].errors.clone()).collect();
        let kept: usize = results().iter().map(|r| r[k].strides).sum();
        let total: usize = results().iter().map(|r| r[k].true_strides).sum();
        if (kept as f64) < 0.95 * total as f64 {
            failures.push(format!("{v} mph: {kept} of {total} strides kept"));
        }
        let checks = [(0, "duration s", 0.005), (2, "stance peak °", 1.0), (3, "stance minimum °", 1.0), (4, "swing peak °", 1.0), (5, "ROM °", 1.0)];
        for (col, what, limit) in checks {
            let (mean, rms) = mean_rms(&rows, col);
            if rms > limit {
                failures.push(format!("{v} mph: {what} error {mean:+.3} mean, {rms:.3} RMS (limit {limit})"));
            }
        }
        // Cut at the true heel strikes, the estimated knee's whole cycle is within a degree.
        let exact: Vec<[f64; 8]> = results().iter().flat_map(|r| r[k].errors_true_events.clone()).collect();
        let (_, cycle_rms) = mean_rms(&exact, 7);
        if cycle_rms > 1.0 {
            failures.push(format!("{v} mph: cycle RMS {cycle_rms:.2}° at the true heel strikes"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// With `contact = "impact"` the contacts are the simulated landings' impacts, which start at
/// the heel strike by construction: found within two samples of it at every speed, with no
/// offset that depends on the speed, and the cycles' phase with them.
#[test]
fn impact_contacts_are_at_the_heel_strikes_at_every_speed() {
    let mut failures = Vec::new();
    for (seed, r) in SEEDS.iter().zip(impact_results()) {
        for g in r {
            let v = g.speed_mph;
            let n = g.contact_errors_s.len() as f64;
            let mean = g.contact_errors_s.iter().sum::<f64>() / n;
            let worst = g.contact_errors_s.iter().fold(0.0f64, |w, e| w.max(e.abs()));
            if g.matched != g.true_contacts || g.false_contacts > 0 {
                failures.push(format!("seed {seed}, {v} mph: {} of {} found, {} false", g.matched, g.true_contacts, g.false_contacts));
            }
            if mean.abs() > 0.008 || worst > 0.021 {
                failures.push(format!("seed {seed}, {v} mph: contact offset {:.1} ms mean, {:.1} ms worst", mean * 1e3, worst * 1e3));
            }
        }
    }
    for (k, v) in impact_results()[0].iter().map(|g| g.speed_mph).enumerate() {
        let rows: Vec<[f64; 8]> = impact_results().iter().flat_map(|r| r[k].errors.clone()).collect();
        let (_, cycle_rms) = mean_rms(&rows, 7);
        if cycle_rms > 2.5 {
            failures.push(format!("{v} mph: cycle RMS {cycle_rms:.2}° with the impact's contacts"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
