//! Cost of writing the knee CSV (`t,knee_deg,sigma_deg,observability,flags`), in rows per
//! second: `kneel_knee::write_knee_csv` on 100 k samples at 100 Hz, and the same rows printed
//! with the standard library's `{:.N}` formatting, which its `Fixed` formatting replaces (the
//! same text; sample times at multiples of 10 ms send `{:.6}` to its slow exact path).
//!
//! `cargo bench --bench csv_write`

use std::hint::black_box;
use std::io::Write;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use kneel::knee::{write_knee_csv, KneeFlags, KneeSample};

fn rows(n: usize) -> (Vec<f64>, Vec<KneeSample>) {
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let s = t
        .iter()
        .map(|&t| KneeSample {
            knee_deg: 30.0 + 30.0 * (2.0 * std::f64::consts::PI * 0.9 * t).sin(),
            sigma_deg: 0.4 + 0.1 * (0.3 * t).cos(),
            observability: 0.95 + 0.04 * (1.7 * t).sin(),
            flags: KneeFlags(0),
        })
        .collect();
    (t, s)
}

fn bench_write(c: &mut Criterion) {
    let (t, s) = rows(100_000);
    let mut group = c.benchmark_group("write");
    group.throughput(Throughput::Elements(t.len() as u64));
    group.sample_size(20);
    group.bench_function("knee_csv_100k", |b| {
        let mut out = Vec::with_capacity(40 * t.len());
        b.iter(|| {
            out.clear();
            write_knee_csv(&mut out, &t, &s).expect("write");
            black_box(out.len())
        });
    });
    group.bench_function("knee_csv_100k_std_format", |b| {
        let mut out = Vec::with_capacity(40 * t.len());
        b.iter(|| {
            out.clear();
            writeln!(out, "t,knee_deg,sigma_deg,observability,flags").expect("write");
            for (t, k) in t.iter().zip(&s) {
                writeln!(out, "{t:.6},{:.4},{:.4},{:.4},{}", k.knee_deg, k.sigma_deg, k.observability, k.flags.0).expect("write");
            }
            black_box(out.len())
        });
    });
    group.finish();
    // The two must write the same text.
    let mut a = Vec::new();
    write_knee_csv(&mut a, &t, &s).expect("write");
    let mut b = Vec::new();
    writeln!(b, "t,knee_deg,sigma_deg,observability,flags").expect("write");
    for (t, k) in t.iter().zip(&s) {
        writeln!(b, "{t:.6},{:.4},{:.4},{:.4},{}", k.knee_deg, k.sigma_deg, k.observability, k.flags.0).expect("write");
    }
    assert!(a == b, "Fixed and {{:.N}} differ");
}

criterion_group!(benches, bench_write);
criterion_main!(benches);
