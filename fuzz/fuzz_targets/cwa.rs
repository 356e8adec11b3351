//! CWA decoder, both modes: no input may panic.
#![no_main]

use kneel_sdlog::cwa::decode;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = decode(data, true);
    if let Ok(log) = decode(data, false) {
        let _ = log.to_stream();
    }
});
