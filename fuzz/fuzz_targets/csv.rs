//! IMU CSV reader: no input may panic.
#![no_main]

use std::path::Path;

use kneel_sdlog::{CsvUnits, ImuStream};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ImuStream::read_csv_from(data, Path::new("fuzz.csv"), "fuzz", CsvUnits::default());
});
