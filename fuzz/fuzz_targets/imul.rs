//! IMUL decoder, both modes: no input may panic.
#![no_main]

use kneel_sdlog::imul::{Mode, decode};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = decode(data, Mode::Strict);
    if let Ok(log) = decode(data, Mode::Lossy) {
        let _ = log.to_stream();
    }
});
