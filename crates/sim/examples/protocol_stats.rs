//! Per-speed knee range and peak sensor magnitudes for the paper's protocol.
//!
//! `cargo run --release -p kneel-sim --example protocol_stats [-- SEED] [--ideal]`

use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ideal = args.iter().any(|a| a == "--ideal");
    let seed = match args.iter().find(|a| !a.starts_with("--")) {
        Some(s) => s.parse::<u64>().map_err(|e| format!("seed `{s}`: {e}"))?,
        None => 1,
    };
    let mut cfg = kneel_sim::SimConfig::paper_protocol(seed);
    if ideal {
        cfg = cfg.with_ideal_sensors();
    }
    let start = Instant::now();
    let rec = kneel_sim::simulate(&cfg)?;
    let elapsed = start.elapsed();
    println!(
        "paper protocol, seed {seed}, {} sensors: {} samples per unit in {:.3} s",
        if ideal { "ideal" } else { "default" },
        rec.thigh.len(),
        elapsed.as_secs_f64()
    );
    println!(
        "| speed mph | knee min-max deg | thigh peak gyro deg/s | shank peak gyro deg/s | thigh peak accel g | shank peak accel g | saturated samples |"
    );
    println!("|---|---|---|---|---|---|---|");
    for s in kneel_sim::stats::segment_stats(&rec) {
        println!(
            "| {:.0} | {:.1} - {:.1} | {:.0} | {:.0} | {:.2} | {:.2} | {} |",
            s.speed_mph,
            s.knee_min_deg,
            s.knee_max_deg,
            s.thigh_gyro_peak_dps,
            s.shank_gyro_peak_dps,
            s.thigh_accel_peak_g,
            s.shank_accel_peak_g,
            s.saturated_samples
        );
    }
    Ok(())
}
