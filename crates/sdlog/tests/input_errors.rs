//! Bad inputs get an error naming the file and the place, or a documented repair that the
//! report lists: empty and binary files, logs without samples, empty lines and non-finite
//! values in CSVs, samples outside the common span, alignment failures.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use std::path::Path;

use kneel_sdlog::imul::logger::{self, LoggerConfig};
use kneel_sdlog::imul::{Header, Writer};
use kneel_sdlog::{CsvUnits, DecodeOptions, ImuStream, LogInput, decode_logs, read_unit};

fn log(label: &str, duration_s: f64, sync: bool) -> Vec<u8> {
    let s = logger::smooth_motion(label, 100.0, duration_s, 0.0);
    let cfg = LoggerConfig {
        header: Header {
            unit_label: label.into(),
            ..Header::default()
        },
        sync: if sync {
            logger::start_and_end_trains(0.0, duration_s)
        } else {
            Vec::new()
        },
        ..LoggerConfig::default()
    };
    logger::log_unit(&s, &cfg).unwrap().bytes
}

fn unit_err(file: &str, bytes: &[u8]) -> String {
    read_unit(file, bytes, &DecodeOptions::default())
        .unwrap_err()
        .to_string()
}

fn csv_err(text: &str) -> String {
    ImuStream::read_csv_from(
        text.as_bytes(),
        Path::new("in.csv"),
        "in",
        CsvUnits::default(),
    )
    .unwrap_err()
    .to_string()
}

fn csv_ok(text: &str) -> ImuStream {
    ImuStream::read_csv_from(
        text.as_bytes(),
        Path::new("in.csv"),
        "in",
        CsvUnits::default(),
    )
    .unwrap()
}

const HEADER: &str = "t,gx,gy,gz,ax,ay,az,flags\n";

#[test]
fn samples_outside_the_common_span_are_counted_and_warned_about() {
    let full = log("THIGH", 60.0, true);
    // The shank's log holds its first 15 s only (its start train, no end record).
    let shank_full = log("SHANK", 60.0, true);
    let shank = &shank_full[..512 + 32 * 1500];
    let al = decode_logs(
        &[
            LogInput {
                file: "thigh.imul",
                bytes: &full,
            },
            LogInput {
                file: "shank.imul",
                bytes: shank,
            },
        ],
        &DecodeOptions::default(),
    )
    .unwrap();
    let grid = al.report.grid.as_ref().unwrap().samples;
    assert_eq!(al.streams[0].len() as u64, grid);
    let thigh = &al.report.units[0];
    let outside = thigh.resampled.as_ref().unwrap().outside_span_samples;
    // 6000 decoded, about 1500 on the grid: the rest is outside the span.
    assert!(
        (4400..=4600).contains(&outside),
        "{outside} outside, grid {grid}"
    );
    let w = thigh
        .warnings
        .iter()
        .find(|w| w.contains("outside the common time span"))
        .unwrap_or_else(|| panic!("{:?}", thigh.warnings));
    assert!(
        w.contains(&format!("{outside} of {}", thigh.samples)) && w.contains("not written"),
        "{w}"
    );
    // The shank lost at most its edge samples: counted, not warned about.
    let sh = &al.report.units[1];
    assert!(sh.resampled.as_ref().unwrap().outside_span_samples <= 2);
    assert!(
        !sh.warnings.iter().any(|w| w.contains("outside")),
        "{:?}",
        sh.warnings
    );
}

#[test]
fn empty_and_binary_files_are_named_as_not_a_log() {
    let msg = unit_err("e.imul", b"");
    assert!(msg.contains("e.imul") && msg.contains("empty"), "{msg}");
    assert!(!msg.contains("missing column"), "{msg}");

    let mut imux = log("U", 5.0, false);
    imux[3] = b'X';
    let msg = unit_err("x.imul", &imux);
    assert!(
        msg.contains("x.imul")
            && msg.contains("not an IMUL, CWA or CSV file")
            && msg.contains("IMUX")
            && msg.contains("magic"),
        "{msg}"
    );

    let gz = [
        0x1f, 0x8b, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x03, 0xff,
    ];
    let msg = unit_err("a.gz", &gz);
    assert!(
        msg.contains("a.gz")
            && msg.contains("not an IMUL, CWA or CSV file")
            && msg.contains("1f 8b")
            && msg.contains("gzip"),
        "{msg}"
    );
    assert!(!msg.contains("utf-8"), "{msg}");

    let junk = [0x00, 0x10, 0xfe, 0xff, 0x42, 0x00];
    let msg = unit_err("j.bin", &junk);
    assert!(
        msg.contains("j.bin")
            && msg.contains("not an IMUL, CWA or CSV file")
            && msg.contains("00 10 fe ff"),
        "{msg}"
    );
    // The CSV reader itself says the same.
    let msg = ImuStream::read_csv_from(&gz[..], Path::new("b.csv"), "b", CsvUnits::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("b.csv") && msg.contains("gzip"), "{msg}");
    // Text in other scripts is still text.
    let s = csv_ok("t,gx,gy,gz,ax,ay,az,note\n0,0,0,0,0,0,9.8,größe\n");
    assert_eq!(s.len(), 1);
}

#[test]
fn with_several_bad_logs_the_error_is_the_first_ones() {
    // The logs are decoded side by side; the error reported is still the first in input order.
    let good = log("G", 5.0, true);
    let (empty, gz): (&[u8], &[u8]) = (b"", &[0x1f, 0x8b, 0x08, 0x00]);
    for (list, first) in [
        (vec![("a.imul", empty), ("b.gz", gz)], "a.imul"),
        (vec![("b.gz", gz), ("a.imul", empty)], "b.gz"),
        (vec![("g.imul", &good[..]), ("b.gz", gz), ("a.imul", empty)], "b.gz"),
    ] {
        let inputs: Vec<LogInput<'_>> = list.iter().map(|&(file, bytes)| LogInput { file, bytes }).collect();
        let msg = decode_logs(&inputs, &DecodeOptions::default()).unwrap_err().to_string();
        assert!(msg.contains(first), "{msg}");
        for (f, _) in list.iter().filter(|(f, _)| *f != first && *f != "g.imul") {
            assert!(!msg.contains(f), "{msg}");
        }
    }
}

#[test]
fn a_log_without_samples_is_an_error_in_every_format() {
    let h = Header {
        unit_label: "EMPTY".into(),
        ..Header::default()
    };
    let imul = Writer::new(Vec::new(), &h).unwrap().finish().unwrap();
    let msg = unit_err("h.imul", &imul);
    assert!(
        msg.contains("h.imul") && msg.contains("no samples"),
        "{msg}"
    );

    let msg = unit_err("h.csv", b"t,gx,gy,gz,ax,ay,az\n");
    assert!(
        msg.contains("h.csv") && msg.contains("no samples after the header"),
        "{msg}"
    );

    // A CWA header (1024 bytes) and no data block.
    let mut cwa = vec![0u8; 1024];
    cwa[0..2].copy_from_slice(b"MD");
    cwa[2..4].copy_from_slice(&1020u16.to_le_bytes());
    cwa[4] = 0x17;
    cwa[36] = 0x0a;
    let msg = unit_err("h.cwa", &cwa);
    assert!(msg.contains("h.cwa") && msg.contains("no samples"), "{msg}");
}

#[test]
fn an_empty_line_between_samples_is_an_error_and_trailing_ones_are_not() {
    let row = |k: usize| format!("{},0,0,0,0,0,9.8,0\n", k as f64 * 0.01);
    let rows: Vec<String> = (0..6).map(row).collect();
    // Line 1 header, lines 2-4 samples, line 5 empty, lines 6-8 samples.
    let text = format!("{HEADER}{}\n{}", rows[..3].concat(), rows[3..].concat());
    let msg = csv_err(&text);
    assert!(
        msg.contains("in.csv") && msg.contains("line 5") && msg.contains("empty line"),
        "{msg}"
    );
    // Right after the header, and with CRLF line ends.
    let msg = csv_err(&format!("{HEADER}\n{}", rows.concat()));
    assert!(
        msg.contains("line 2") && msg.contains("empty line"),
        "{msg}"
    );
    let crlf =
        format!("{HEADER}{}\n{}", rows[..2].concat(), rows[2..].concat()).replace('\n', "\r\n");
    let msg = csv_err(&crlf);
    assert!(
        msg.contains("line 4") && msg.contains("empty line"),
        "{msg}"
    );
    // An error before the empty line is reported first.
    let bad = format!("{HEADER}0,0,oops,0,0,0,9.8,0\n\n{}", rows[1..].concat());
    let msg = csv_err(&bad);
    assert!(msg.contains("line 2") && msg.contains("oops"), "{msg}");
    // The sample right after the empty line is not read before the error.
    let late = format!("{HEADER}{}\n0.03,0,oops,0,0,0,9.8,0\n", rows[..3].concat());
    let msg = csv_err(&late);
    assert!(
        msg.contains("line 5") && msg.contains("empty line"),
        "{msg}"
    );
    // Empty lines at the end are fine.
    let s = csv_ok(&format!("{HEADER}{}\n\n\r\n", rows.concat()));
    assert_eq!(s.len(), 6);
}

#[test]
fn non_finite_gyro_values_are_errors_like_accelerometer_ones() {
    for (cell, col, found) in [
        ("NaN,0,0", "gx", "NaN"),
        ("0,nan,0", "gy", "nan"),
        ("0,0,inf", "gz", "inf"),
        ("0,-infinity,0", "gy", "-infinity"),
    ] {
        let msg = csv_err(&format!(
            "{HEADER}0,0,0,0,0,0,9.8,0\n0.01,{cell},0,0,9.8,0\n"
        ));
        assert!(
            msg.contains("in.csv")
                && msg.contains("line 3")
                && msg.contains(&format!("`{col}`"))
                && msg.contains(&format!("`{found}`")),
            "{cell}: {msg}"
        );
        assert!(!msg.contains("are empty"), "{cell}: {msg}");
    }
    // As in the accelerometer columns.
    let msg = csv_err(&format!("{HEADER}0,0,0,0,0,inf,9.8,0\n"));
    assert!(
        msg.contains("line 2") && msg.contains("`ay`") && msg.contains("inf"),
        "{msg}"
    );
    // Some gyro cells empty, some not: the message names them.
    let msg = csv_err(&format!("{HEADER}0,0.5,,0,0,0,9.8,0\n"));
    assert!(
        msg.contains("line 2") && msg.contains("`gy`") && msg.contains("`gx`"),
        "{msg}"
    );
    // All three empty: an accelerometer-only device. A gap row may hold anything.
    let s = csv_ok(&format!(
        "{HEADER}0,,,,0,0,9.8,0\n0.01,NaN,NaN,NaN,NaN,NaN,NaN,4\n"
    ));
    assert!(s.gyro_rad_s[0].iter().all(|v| v.is_nan()));
    assert!(s.flags[1].contains(kneel_sdlog::SampleFlags::GAP));
}

#[test]
fn a_bad_rate_names_the_option() {
    let a = log("THIGH", 20.0, false);
    let b = log("SHANK", 20.0, false);
    let inputs = [
        LogInput {
            file: "t.imul",
            bytes: &a,
        },
        LogInput {
            file: "s.imul",
            bytes: &b,
        },
    ];
    // A bad rate names the option, with the CLI's name.
    let msg = decode_logs(
        &inputs,
        &DecodeOptions {
            rate_hz: Some(0.0),
            ..DecodeOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(msg.contains("rate_hz") && msg.contains("--rate"), "{msg}");
}

#[test]
fn a_column_named_twice_is_an_error_not_a_silent_choice() {
    let msg = csv_err("t,gx,gy,gz,ax,ay,az,gx\n0,0,0,0,0,0,9.8,5\n0.01,0,0,0,0,0,9.8,5\n");
    assert!(
        msg.contains("in.csv")
            && msg.contains("line 1")
            && msg.contains("`gx` appears 2 times (columns 2, 8)"),
        "{msg}"
    );
}
