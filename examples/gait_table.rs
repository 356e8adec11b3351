//! The gait cycles on the simulator: initial contacts from the shank's gyro against the true
//! heel strikes, and the strides' knee parameters against the true knee cut at the true heel
//! strikes, per treadmill speed over seeds (default and random mountings, and turning).
//!
//! ```sh
//! cargo run --release --example gait_table -- [SEEDS] [SECONDS_PER_SPEED] [gyro|impact]   # default 6 60 gyro
//! ```

#[path = "../tests/knee_support/mod.rs"]
mod knee_support;

use kneel::knee::{ContactRule, GaitParams};
use knee_support::gait::{SpeedGait, gait_seed, mean_rms};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seeds: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(6);
    let segment_s: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(60.0);
    let contact = match args.next().as_deref() {
        None | Some("gyro") => ContactRule::Gyro,
        Some("impact") => ContactRule::Impact,
        Some(other) => return Err(format!("the contact rule is `gyro` or `impact`, not `{other}`").into()),
    };
    let p = GaitParams { contact, ..GaitParams::default() };
    let mut all: Vec<Vec<SpeedGait>> = Vec::new();
    for seed in 1..=seeds {
        all.push(gait_seed(seed, segment_s, &p)?);
        eprintln!("seed {seed} done");
    }
    println!("Initial contacts (detected − true heel strike), contact = {contact:?}, {seeds} seeds × {segment_s} s per speed:\n");
    println!("| speed | true contacts | found | false | bias ms | SD ms | worst ms |");
    println!("|---|---|---|---|---|---|---|");
    for k in 0..all[0].len() {
        let v = all[0][k].speed_mph;
        let tc: usize = all.iter().map(|s| s[k].true_contacts).sum();
        let m: usize = all.iter().map(|s| s[k].matched).sum();
        let f: usize = all.iter().map(|s| s[k].false_contacts).sum();
        let e: Vec<f64> = all.iter().flat_map(|s| s[k].contact_errors_s.iter().map(|x| x * 1e3)).collect();
        let mean = e.iter().sum::<f64>() / e.len().max(1) as f64;
        let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (e.len().max(2) - 1) as f64).sqrt();
        let worst = e.iter().fold(0.0f64, |w, x| w.max(x.abs()));
        println!("| {v} mph | {tc} | {m} | {f} | {mean:+.1} | {sd:.1} | {worst:.1} |");
    }
    let names = ["duration s", "knee at contact °", "stance peak °", "stance min °", "swing peak °", "ROM °", "swing peak timing %", "cycle RMS °"];
    for (title, pick) in [("detected contacts", 0usize), ("true heel strikes", 1)] {
        println!("\nStride parameters, estimated − true, mean / RMS, strides cut at the {title}:\n");
        println!("| speed | strides kept / true | {} |", names.join(" | "));
        println!("|---|---|{}", "---|".repeat(names.len()));
        for k in 0..all[0].len() {
            let v = all[0][k].speed_mph;
            let rows: Vec<[f64; 8]> = all.iter().flat_map(|s| if pick == 0 { s[k].errors.clone() } else { s[k].errors_true_events.clone() }).collect();
            let kept: usize = all.iter().map(|s| if pick == 0 { s[k].strides } else { s[k].errors_true_events.len() }).sum();
            let tot: usize = all.iter().map(|s| s[k].true_strides).sum();
            let cells: Vec<String> = (0..names.len())
                .map(|c| {
                    let (m, r) = mean_rms(&rows, c);
                    if c == 0 { format!("{:+.1} / {:.1} ms", m * 1e3, r * 1e3) } else if c == 7 { format!("{r:.2}") } else { format!("{m:+.2} / {r:.2}") }
                })
                .collect();
            println!("| {v} mph | {kept} / {tot} | {} |", cells.join(" | "));
        }
    }
    Ok(())
}
