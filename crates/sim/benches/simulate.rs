//! Simulator throughput, in truth samples per second (each sample: both units' kinematics,
//! sensor errors, truth).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kneel_sim::{LegModel, SimConfig, simulate};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim");
    let cfg = SimConfig::walking(5.0, 60.0, 1);
    let samples = (cfg.duration_s() * cfg.rate_hz) as u64;
    group.throughput(Throughput::Elements(samples));
    group.sample_size(20);
    group.bench_function("simulate_70s_100hz", |b| {
        b.iter(|| simulate(black_box(&cfg)))
    });
    let model = match LegModel::new(&cfg) {
        Ok(m) => m,
        Err(e) => panic!("default config must be valid: {e}"),
    };
    group.throughput(Throughput::Elements(1));
    group.bench_function("leg_state", |b| {
        let mut t = 10.0;
        b.iter(|| {
            t = if t > 60.0 { 10.0 } else { t + 0.01 };
            model.state(black_box(t))
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
