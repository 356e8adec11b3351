//! Decode throughput in MB/s: a synthetic IMUL log of a few MB written with the logger model,
//! and the real CWA samples when the shared data is present.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kneel_sdlog::imul::logger::{self, LoggerConfig};
use kneel_sdlog::imul::{self, Mode};
use kneel_sdlog::{DecodeOptions, LogInput, cwa, decode_logs};

fn imul_log() -> Vec<u8> {
    // 20 min at 100 Hz: ~3.8 MB.
    let s = logger::smooth_motion("BENCH", 100.0, 1200.0, 0.0);
    let cfg = LoggerConfig {
        sync: logger::start_and_end_trains(0.0, 1200.0),
        ..LoggerConfig::default()
    };
    match logger::log_unit(&s, &cfg) {
        Ok(u) => u.bytes,
        Err(e) => panic!("bench input: {e}"),
    }
}

fn bench(c: &mut Criterion) {
    let bytes = imul_log();
    let mut g = c.benchmark_group("decode");
    g.sample_size(20);
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("imul_lossy", |b| {
        b.iter(|| imul::decode(black_box(&bytes), Mode::Lossy).map(|l| l.samples.len()))
    });
    g.bench_function("imul_strict", |b| {
        b.iter(|| imul::decode(black_box(&bytes), Mode::Strict).map(|l| l.samples.len()))
    });
    g.bench_function("imul_with_sync_and_report", |b| {
        b.iter(|| {
            decode_logs(
                &[LogInput {
                    file: "bench.imul",
                    bytes: black_box(&bytes),
                }],
                &DecodeOptions::default(),
            )
            .map(|a| a.streams.len())
        })
    });
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/cwa");
    for name in ["ax6_sample.cwa", "ax3_sample.cwa"] {
        match std::fs::read(dir.join(name)) {
            Ok(cwa_bytes) => {
                g.throughput(Throughput::Bytes(cwa_bytes.len() as u64));
                g.bench_function(format!("cwa_{name}"), |b| {
                    b.iter(|| cwa::decode(black_box(&cwa_bytes), false).map(|l| l.len()))
                });
            }
            Err(e) => eprintln!(
                "skipping CWA benchmark: {} not readable ({e})",
                dir.join(name).display()
            ),
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
