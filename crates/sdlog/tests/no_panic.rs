//! Property tests: no input bytes panic the decoders or the format-detecting entry point.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel_sdlog::imul::logger::{self, Fault, LoggerConfig};
use kneel_sdlog::imul::{self, Header, Mode};
use kneel_sdlog::{DecodeOptions, LogInput, cwa, decode_logs, read_unit};
use proptest::prelude::*;

fn small_log() -> Vec<u8> {
    let s = logger::smooth_motion("P", 100.0, 4.0, 0.0);
    let cfg = LoggerConfig {
        sync: vec![
            logger::SyncTrain::standard(0.5),
            logger::SyncTrain::standard(2.5),
        ],
        ..LoggerConfig::default()
    };
    logger::log_unit(&s, &cfg)
        .map(|u| u.bytes)
        .unwrap_or_default()
}

fn all_modes(bytes: &[u8]) {
    for mode in [Mode::Strict, Mode::Lossy] {
        let _ = imul::decode(bytes, mode);
        let _ = cwa::decode(bytes, mode == Mode::Strict);
        let opts = DecodeOptions {
            mode,
            ..DecodeOptions::default()
        };
        let _ = read_unit("fuzz.bin", bytes, &opts);
        let _ = decode_logs(
            &[LogInput { file: "a", bytes }, LogInput { file: "b", bytes }],
            &DecodeOptions {
                align_by_start_time: true,
                ..opts
            },
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        all_modes(&bytes);
    }

    #[test]
    fn arbitrary_records_after_a_valid_header_never_panic(body in proptest::collection::vec(any::<u8>(), 0..4096), flags in any::<u16>(), tick_hz in any::<u32>()) {
        let h = Header { header_flags: flags, tick_hz, ..Header::default() };
        let mut bytes = h.to_bytes().to_vec();
        bytes.extend_from_slice(&body);
        all_modes(&bytes);
    }

    #[test]
    fn mutated_valid_logs_never_panic_and_lossy_still_reads(edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..40), cut in any::<usize>()) {
        let mut bytes = small_log();
        prop_assume!(bytes.len() > 1024);
        for (at, v) in edits {
            let i = 512 + at % (bytes.len() - 512);
            bytes[i] = v;
        }
        let keep = 512 + cut % (bytes.len() - 511);
        bytes.truncate(keep);
        all_modes(&bytes);
        prop_assert!(imul::decode(&bytes, Mode::Lossy).is_ok());
    }

    #[test]
    fn the_logger_never_panics_on_arbitrary_faults(sector in 0usize..40, record in 0usize..700, byte in 0u8..32, bit in 0u8..8, cut in 0usize..2000, at in 0usize..400, count in 0usize..50) {
        let s = logger::smooth_motion("P", 100.0, 4.0, 0.0);
        let faults = vec![
            Fault::DropSector { sector }, Fault::DuplicateSector { sector: sector + 1 }, Fault::EraseSector { sector: sector + 3 },
            Fault::BitFlip { record, byte, bit }, Fault::TornTail { cut_bytes: cut }, Fault::Overrun { at, count },
            Fault::ConflictingDuplicate { after: at + 1 },
        ];
        let u = logger::log_unit(&s, &LoggerConfig { faults, sync: vec![logger::SyncTrain::standard(1.0)], ..LoggerConfig::default() }).unwrap();
        let log = imul::decode(&u.bytes, Mode::Lossy).unwrap();
        let got: Vec<u64> = log.samples.iter().map(|s| s.seq).collect();
        prop_assert_eq!(got, u.truth.seqs_in_file.clone());
        prop_assert_eq!(log.stats.duplicates, u.truth.duplicates);
        prop_assert_eq!(log.stats.conflicts.iter().map(|c| c.seq).collect::<Vec<_>>(), u.truth.conflicts.clone());
        let mut bad: Vec<u64> = log.stats.crc_failures.iter().chain(&log.stats.bad_magic).copied().collect();
        bad.sort_unstable();
        prop_assert_eq!(bad, u.truth.corrupted_offsets.clone());
        prop_assert!(log.stats.truncated);
    }
}
