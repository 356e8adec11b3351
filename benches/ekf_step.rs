//! Per-sample cost of the inclination EKF, in samples per second.
//!
//! `cargo bench --bench ekf_step` — the per-sample `step` (streaming), a 100 k-sample batch
//! through `incline`, and four such batches in one call of `incline_many`, on a deterministic
//! gait-like signal (a swinging segment with linear accelerations, noise-free, 100 Hz, sensor
//! axis along the segment so the 312 sequence is used).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use kneel::ekf::{incline, incline_many, Ekf, Params, Recording};

/// A deterministic signal: swing about the sensor's z axis with pitch near 90°.
fn signal(n: usize) -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
    signal_at(n, 0.0)
}

/// [`signal`] with the swing's phase shifted by `phase` rad.
fn signal_at(n: usize, phase: f64) -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let g = 9.80665;
    let mut t = Vec::with_capacity(n);
    let mut gyro = Vec::with_capacity(n);
    let mut accel = Vec::with_capacity(n);
    for k in 0..n {
        let tk = k as f64 * 0.01;
        let w = 2.0 * std::f64::consts::PI * 0.9;
        let swing = 0.6 * (w * tk + phase).sin();
        let rate = 0.6 * w * (w * tk + phase).cos();
        // Sensor x along the segment, pointing up when swing = 0.
        let (s, c) = swing.sin_cos();
        t.push(tk);
        gyro.push([0.02 * (3.1 * tk).sin(), 0.01, rate]);
        accel.push([g * c + 1.5 * (2.0 * w * tk).cos(), -g * s + 2.0 * (w * tk).sin(), 0.3 * (5.0 * tk).sin()]);
    }
    (t, gyro, accel)
}

fn bench_ekf(c: &mut Criterion) {
    let params = Params::default();
    let (t, gyro, accel) = signal(100_000);

    let mut group = c.benchmark_group("ekf");
    group.throughput(Throughput::Elements(1));
    group.bench_function("step", |b| {
        let mut ekf = Ekf::new(params.clone()).expect("params");
        ekf.step(0.0, gyro[0], accel[0]);
        let mut i = 1usize;
        b.iter(|| {
            let o = ekf.step(black_box(0.01), black_box(gyro[i]), black_box(accel[i]));
            i = if i + 1 == gyro.len() { 1 } else { i + 1 };
            black_box(o)
        });
    });
    group.throughput(Throughput::Elements(t.len() as u64));
    group.sample_size(20);
    group.bench_function("incline_100k", |b| {
        b.iter_batched(|| (), |_| black_box(incline(&t, &gyro, &accel, &params).expect("incline")), BatchSize::LargeInput)
    });
    // Four recordings of 100 k samples (the same swing at four phases) in one call, stepped
    // together in the vector lanes; throughput counts all 400 k samples.
    let sigs: Vec<_> = (0..4).map(|k| signal_at(100_000, k as f64)).collect();
    let recs: Vec<Recording> = sigs.iter().map(|(t, g, a)| Recording { t_s: t, gyro_rad_s: g, accel_m_s2: a }).collect();
    group.throughput(Throughput::Elements(4 * t.len() as u64));
    group.bench_function("incline_many_4x100k", |b| {
        b.iter_batched(|| (), |_| black_box(incline_many(&recs, &params).expect("incline_many")), BatchSize::LargeInput)
    });
    group.finish();
}

criterion_group!(benches, bench_ekf);
criterion_main!(benches);
