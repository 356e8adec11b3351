//! The format-detecting entry point with sync detection and alignment: no input may panic.
#![no_main]

use kneel_sdlog::{DecodeOptions, LogInput, Mode, decode_logs};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for mode in [Mode::Strict, Mode::Lossy] {
        let opts = DecodeOptions {
            mode,
            align_by_start_time: true,
            rate_hz: Some(50.0),
            ..DecodeOptions::default()
        };
        let _ = decode_logs(
            &[LogInput {
                file: "fuzz",
                bytes: data,
            }],
            &opts,
        );
    }
});
