//! IMU CSVs as other systems write them: times in ms, µs or ns, fields separated by tabs or
//! semicolons, columns under other names and in another order. Read with the right options
//! they give the samples of the plain file; read as seconds, a file in another time unit is
//! named by `time_finding`.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use std::path::Path;

use kneel_sdlog::{CsvColumns, CsvUnits, ImuStream, TimeUnit, time_finding};
use proptest::prelude::*;

/// A CSV of `n` samples at `rate_hz`, times scaled by `per_second` (1 for seconds), fields
/// separated by `sep`.
fn csv(n: usize, rate_hz: f64, per_second: f64, sep: &str, values: &[[f64; 6]]) -> String {
    let mut text = ["t", "gx", "gy", "gz", "ax", "ay", "az"].join(sep) + "\n";
    for i in 0..n {
        let t = i as f64 / rate_hz * per_second;
        let v = values[i % values.len()];
        let cells: Vec<String> = std::iter::once(t).chain(v).map(|x| format!("{x}")).collect();
        text.push_str(&cells.join(sep));
        text.push('\n');
    }
    text
}

fn read(text: &str, time: TimeUnit) -> ImuStream {
    let units = CsvUnits { time, ..CsvUnits::default() };
    ImuStream::read_csv_from(text.as_bytes(), Path::new("p.csv"), "p", units).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn variants_read_as_the_plain_file(
        n in 3usize..120,
        rate_hz in 10.0f64..2000.0,
        values in proptest::collection::vec(proptest::array::uniform6(-50.0f64..50.0), 1..8),
        unit in proptest::sample::select(vec![TimeUnit::Ms, TimeUnit::Us, TimeUnit::Ns]),
        sep in proptest::sample::select(vec![",", ";", "\t"]),
    ) {
        let plain = read(&csv(n, rate_hz, 1.0, ",", &values), TimeUnit::S);
        prop_assert_eq!(time_finding(&plain.t_s, TimeUnit::S), None);
        let text = csv(n, rate_hz, unit.per_second(), sep, &values);
        // Read in its unit: the same samples; the times to rounding (the file's decimal digits
        // of t·10³ are not those of t), the values exactly.
        let right = read(&text, unit);
        prop_assert_eq!(&right.gyro_rad_s, &plain.gyro_rad_s);
        prop_assert_eq!(&right.accel_m_s2, &plain.accel_m_s2);
        for (a, b) in right.t_s.iter().zip(&plain.t_s) {
            prop_assert!((a - b).abs() <= 4.0 * f64::EPSILON * b.abs(), "{} vs {}", a, b);
        }
        prop_assert_eq!(time_finding(&right.t_s, unit), None);
        // Read as seconds: the unit it is in is named.
        let wrong = read(&text, TimeUnit::S);
        prop_assert_eq!(time_finding(&wrong.t_s, TimeUnit::S).map(|f| f.looks_like), Some(unit));
    }

    #[test]
    fn columns_under_other_names_in_any_order_read_as_the_plain_file(
        n in 2usize..60,
        values in proptest::collection::vec(proptest::array::uniform6(-50.0f64..50.0), 1..8),
        names in proptest::collection::vec("[A-Za-z_][A-Za-z0-9_ ()/.]{0,11}", 7),
        order in Just((0..9).collect::<Vec<usize>>()).prop_shuffle(),
        spec_noise in "[ =,a-z]{0,6}",
    ) {
        let plain = read(&csv(n, 100.0, 1.0, ",", &values), TimeUnit::S);
        let keys = ["t", "gx", "gy", "gz", "ax", "ay", "az"];
        let spec: Vec<String> = keys.iter().zip(&names).map(|(k, v)| format!("{k}={v}")).collect();
        // Any text parses to a map or an error, never a panic.
        let _ = CsvColumns::parse(&spec_noise);
        let Ok(map) = CsvColumns::parse(&spec.join(",")) else {
            // Two names the same after trimming, or a name that trims to nothing, or one that
            // is another key's standard name: refused, which is right.
            let mut seen: Vec<&str> = names.iter().map(|s| s.trim()).collect();
            let empty = seen.iter().any(|s| s.is_empty());
            seen.sort_unstable();
            seen.dedup();
            prop_assert!(empty || seen.len() < 7 || names.iter().any(|s| s.trim() == "flags"));
            return Ok(());
        };
        // The file: the seven columns under their names plus two extra, in the shuffled order.
        let mut header: Vec<String> = names.iter().map(|s| s.trim().to_string()).collect();
        header.push("extra_1".into());
        header.push("extra_2".into());
        prop_assume!(!names.iter().any(|s| s.trim().starts_with("extra_")));
        let mut text = order.iter().map(|&k| header[k].as_str()).collect::<Vec<_>>().join(",") + "\n";
        for i in 0..n {
            let v = values[i % values.len()];
            let row: Vec<f64> = std::iter::once(i as f64 / 100.0).chain(v).chain([7.0, 8.0]).collect();
            text += &(order.iter().map(|&k| format!("{}", row[k])).collect::<Vec<_>>().join(",") + "\n");
        }
        let mapped = ImuStream::read_csv_with(text.as_bytes(), Path::new("p.csv"), "p", CsvUnits::default(), &map).unwrap();
        prop_assert_eq!(&mapped.t_s, &plain.t_s);
        prop_assert_eq!(&mapped.gyro_rad_s, &plain.gyro_rad_s);
        prop_assert_eq!(&mapped.accel_m_s2, &plain.accel_m_s2);
    }
}
