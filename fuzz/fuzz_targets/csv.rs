//! IMU CSV reader: no input may panic, with the standard column names or a column map (the
//! first line, when it is a map's `KEY=NAME,…` text, is the map and the rest the file).
#![no_main]

use std::path::Path;

use kneel_sdlog::{CsvColumns, CsvUnits, ImuStream};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ImuStream::read_csv_from(data, Path::new("fuzz.csv"), "fuzz", CsvUnits::default());
    if let Some(nl) = data.iter().position(|&b| b == b'\n') {
        if let Ok(spec) = std::str::from_utf8(&data[..nl]) {
            if let Ok(map) = CsvColumns::parse(spec) {
                let _ = ImuStream::read_csv_with(&data[nl + 1..], Path::new("fuzz.csv"), "fuzz", CsvUnits::default(), &map);
            }
        }
    }
});
