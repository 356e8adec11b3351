//! Cost of writing the knee CSV (`t,knee_deg,sigma_deg,observability,flags`), in rows per
//! second: `kneel_knee::write_knee_csv` on 100 k samples at 100 Hz, and the same rows printed
//! with the standard library's `{:.N}` formatting, which its `Fixed` formatting replaces (the
//! same text; sample times at multiples of 10 ms send `{:.6}` to its slow exact path).
//! And the IMU CSV (`t,gx,gy,gz,ax,ay,az,flags`, shortest round-trip digits) that `kneel
//! decode` and `kneel simulate` write: `ImuStream::write_csv_to` on 100 k samples, against the
//! same rows printed with `{}`, whose text its `shortest` formatting reproduces.
//!
//! `cargo bench --bench csv_write`

use std::hint::black_box;
use std::io::Write;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use kneel::knee::{write_knee_csv, KneeFlags, KneeSample};
use kneel::sdlog::{ImuStream, SampleFlags};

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

/// 100 Hz samples like a walking thigh's: rates of a few rad/s, gravity plus movement.
fn imu(n: usize) -> ImuStream {
    let mut s = ImuStream::new("bench");
    for k in 0..n {
        let t = k as f64 * 0.01;
        let w = 2.0 * std::f64::consts::PI * 0.9 * t;
        s.push(
            t,
            [0.3 * w.sin(), 2.5 * (w + 0.4).cos(), 0.2 * (2.0 * w).sin()],
            [1.5 * (2.0 * w).sin(), 9.80665 + 2.0 * w.cos(), 0.7 * (w + 1.0).sin()],
            SampleFlags::default(),
        );
    }
    s
}

/// The IMU CSV as `{}` prints it.
fn imu_csv_std(s: &ImuStream, out: &mut Vec<u8>) {
    writeln!(out, "t,gx,gy,gz,ax,ay,az,flags").expect("write");
    for i in 0..s.len() {
        let (g, a) = (s.gyro_rad_s[i], s.accel_m_s2[i]);
        writeln!(out, "{},{},{},{},{},{},{},{}", s.t_s[i], g[0], g[1], g[2], a[0], a[1], a[2], s.flags[i].0).expect("write");
    }
}

fn bench_imu(c: &mut Criterion) {
    let s = imu(100_000);
    let mut group = c.benchmark_group("write");
    group.throughput(Throughput::Elements(s.len() as u64));
    group.sample_size(20);
    group.bench_function("imu_csv_100k", |b| {
        let mut out = Vec::with_capacity(130 * s.len());
        b.iter(|| {
            out.clear();
            s.write_csv_to(&mut out).expect("write");
            black_box(out.len())
        });
    });
    group.bench_function("imu_csv_100k_std_format", |b| {
        let mut out = Vec::with_capacity(130 * s.len());
        b.iter(|| {
            out.clear();
            imu_csv_std(&s, &mut out);
            black_box(out.len())
        });
    });
    group.finish();
    let mut a = Vec::new();
    s.write_csv_to(&mut a).expect("write");
    let mut b = Vec::new();
    imu_csv_std(&s, &mut b);
    assert!(a == b, "shortest and {{}} differ");
}

criterion_group!(benches, bench_write, bench_imu);
criterion_main!(benches);
