//! Bad inputs on the command line: what was written and what was not, files that are no log,
//! logs without samples, empty lines and non-finite values in CSVs, warnings that name their
//! file, bad option values.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use std::path::{Path, PathBuf};

use common::{ok, run};

/// `kneel simulate --format imul --segment-s 10`: 60 s per unit (6000 samples at 100 Hz).
fn sim_imul(d: &Path) -> PathBuf {
    ok(
        &[
            "simulate",
            "--out",
            "sim",
            "--format",
            "imul",
            "--segment-s",
            "10",
            "-q",
        ],
        d,
    );
    d.join("sim")
}

/// Data rows of a CSV (lines after the header).
fn rows(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count() - 1
}

/// The stderr line that starts with `prefix`.
fn line_starting<'a>(stderr: &'a str, prefix: &str) -> &'a str {
    stderr
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no line starting with {prefix}: {stderr}"))
}

#[test]
fn decode_says_how_many_rows_it_wrote_and_which_samples_it_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = sim_imul(d);
    // The shank's log cut to its first 15 s (`head -c`).
    let shank = std::fs::read(sim.join("shank.imul")).unwrap();
    std::fs::write(d.join("shank_short.imul"), &shank[..512 + 32 * 1500]).unwrap();
    let (code, _, stderr) = run(
        &["decode", "sim/thigh.imul", "shank_short.imul", "--out", "d"],
        d,
    );
    assert_eq!(code, 3, "{stderr}");
    let written = rows(&d.join("d/THIGH.csv"));
    assert!((1400..1600).contains(&written), "{written}");
    assert_eq!(written, rows(&d.join("d/SHANK.csv")));
    let thigh = line_starting(&stderr, "THIGH:");
    assert!(
        thigh.contains(&format!("{written} rows written")) && thigh.contains("THIGH.csv"),
        "{thigh}"
    );
    let shank_line = line_starting(&stderr, "SHANK:");
    assert!(
        shank_line.contains(&format!("{written} rows written")),
        "{shank_line}"
    );
    // The thigh samples outside the common span: how many, of which file, and the span.
    let report = common::json(&d.join("d/report.json"));
    let outside = report["units"][0]["resampled"]["outside_span_samples"]
        .as_u64()
        .unwrap();
    assert!(
        outside as usize + written >= 6000 - 2,
        "{outside} + {written}"
    );
    let warning = line_starting(&stderr, "warning: sim/thigh.imul:");
    assert!(
        warning.contains(&format!("{outside} of 6000 samples"))
            && warning.contains("outside the common time span [")
            && warning.contains("not written"),
        "{warning}"
    );
    let unit_warnings = report["units"][0]["warnings"].as_array().unwrap();
    assert!(
        unit_warnings
            .iter()
            .any(|w| w.as_str().unwrap().contains("outside the common time span")),
        "{unit_warnings:?}"
    );
    // A complete pair loses at most an edge sample: no warning.
    let (code, _, stderr) = run(
        &["decode", "sim/thigh.imul", "sim/shank.imul", "--out", "f"],
        d,
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    assert!(
        line_starting(&stderr, "THIGH:").contains("6000 rows written"),
        "{stderr}"
    );
}

#[test]
fn files_that_are_no_log_are_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = sim_imul(d);
    let mut imux = std::fs::read(sim.join("thigh.imul")).unwrap();
    imux[3] = b'X';
    std::fs::write(d.join("imux.imul"), &imux).unwrap();
    std::fs::write(d.join("empty.imul"), b"").unwrap();
    // The start of a gzip file.
    std::fs::write(
        d.join("log.gz"),
        [
            0x1f, 0x8b, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x03, 0x01, 0x02,
        ],
    )
    .unwrap();
    let cases: [(&str, &[&str]); 3] = [
        ("empty.imul", &["empty.imul", "empty"]),
        (
            "imux.imul",
            &["imux.imul", "not an IMUL, CWA or CSV file", "IMUX", "magic"],
        ),
        (
            "log.gz",
            &["log.gz", "not an IMUL, CWA or CSV file", "1f 8b", "gzip"],
        ),
    ];
    for (file, words) in cases {
        for args in [
            vec!["decode", file, "--out", "o"],
            vec!["decode", "sim/thigh.imul", file, "--out", "o"],
            vec!["incline", file, "-o", "i.csv"],
        ] {
            let (code, _, stderr) = run(&args, d);
            assert_eq!(code, 1, "{args:?}: {stderr}");
            for w in words {
                assert!(stderr.contains(w), "{args:?}: lacks {w}: {stderr}");
            }
            for w in ["missing column", "utf-8", "CSV parse error"] {
                assert!(!stderr.contains(w), "{args:?}: says {w}: {stderr}");
            }
            assert!(!d.join("o").exists() && !d.join("i.csv").exists());
        }
    }
}

#[test]
fn a_log_without_samples_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = sim_imul(d);
    let thigh = std::fs::read(sim.join("thigh.imul")).unwrap();
    std::fs::write(d.join("header_only.imul"), &thigh[..512]).unwrap();
    std::fs::write(d.join("header_only.csv"), "t,gx,gy,gz,ax,ay,az\n").unwrap();
    for args in [
        &["decode", "header_only.imul", "--out", "o"][..],
        &["decode", "sim/thigh.imul", "header_only.imul", "--out", "o"],
        &["decode", "header_only.csv", "--out", "o"],
        &["incline", "header_only.imul", "-o", "i.csv"],
    ] {
        let (code, _, stderr) = run(args, d);
        assert_eq!(code, 1, "{args:?}: {stderr}");
        let file = args.iter().find(|a| a.starts_with("header_only")).unwrap();
        assert!(
            stderr.contains(file) && stderr.contains("no samples"),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("NaN Hz"), "{stderr}");
        assert!(!d.join("o").exists() && !d.join("i.csv").exists());
    }
}

#[test]
fn csv_empty_lines_and_non_finite_gyro_values_name_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = sim_imul(d);
    ok(
        &[
            "decode",
            sim.join("thigh.imul").to_str().unwrap(),
            "--out",
            "d",
            "-q",
        ],
        d,
    );
    let text = std::fs::read_to_string(d.join("d/THIGH.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let with_line = |n: usize, new: &str| -> String {
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        v[n - 1] = new.to_string();
        v.join("\n") + "\n"
    };
    // `sed '500s/.*//'`: an empty line between samples.
    std::fs::write(d.join("blank.csv"), with_line(500, "")).unwrap();
    let (code, _, stderr) = run(&["incline", "blank.csv", "-o", "i.csv"], d);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("blank.csv")
            && stderr.contains("line 500")
            && stderr.contains("empty line"),
        "{stderr}"
    );
    assert!(!d.join("i.csv").exists());
    // Empty lines at the end stay accepted.
    std::fs::write(d.join("trailing.csv"), format!("{text}\n\n")).unwrap();
    ok(&["incline", "trailing.csv", "-o", "t.csv", "-q"], d);
    assert_eq!(rows(&d.join("t.csv")), lines.len() - 1);

    // A NaN or an infinity in one gyro cell.
    let cells: Vec<&str> = lines[299].split(',').collect();
    for (k, value, col) in [(1, "NaN", "gx"), (2, "inf", "gy")] {
        let mut c = cells.clone();
        c[k] = value;
        std::fs::write(d.join("nan.csv"), with_line(300, &c.join(","))).unwrap();
        let (code, _, stderr) = run(&["incline", "nan.csv", "-o", "i.csv", "-f"], d);
        assert_eq!(code, 1, "{stderr}");
        assert!(
            stderr.contains("nan.csv")
                && stderr.contains("line 300")
                && stderr.contains(&format!("`{col}`"))
                && stderr.contains(&format!("`{value}`")),
            "{stderr}"
        );
        assert!(!stderr.contains("some axes are empty"), "{stderr}");
    }

    // Two bad CSVs, read side by side: the error is the first file's, as given.
    std::fs::write(d.join("blank2.csv"), with_line(700, "")).unwrap();
    for (first, second, line) in [("blank.csv", "blank2.csv", "line 500"), ("blank2.csv", "blank.csv", "line 700")] {
        let (code, _, stderr) = run(&["angle", "--thigh", first, "--shank", second, "--static", "1:9", "-o", "k.csv"], d);
        assert_eq!(code, 1, "{stderr}");
        assert!(stderr.contains(first) && stderr.contains(line) && !stderr.contains(second), "{stderr}");
        assert!(!d.join("k.csv").exists());
    }
}

#[test]
fn per_unit_warnings_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = sim_imul(d);
    let thigh = std::fs::read(sim.join("thigh.imul")).unwrap();
    // A header CRC mismatch, and 59 records cut out of the middle (the end record's count
    // then disagrees).
    let mut crc = thigh.clone();
    crc[508] ^= 0xff;
    std::fs::write(d.join("crc.imul"), &crc).unwrap();
    let mut cut = thigh[..512 + 32 * 3000].to_vec();
    cut.extend_from_slice(&thigh[512 + 32 * 3059..]);
    std::fs::write(d.join("cut.imul"), &cut).unwrap();
    let (code, _, stderr) = run(&["decode", "crc.imul", "sim/shank.imul", "--out", "a"], d);
    assert!(code == 0 || code == 3, "{stderr}");
    let w = line_starting(&stderr, "warning: crc.imul: header CRC mismatch");
    assert!(w.contains("as found"), "{w}");
    let (code, _, stderr) = run(&["decode", "sim/shank.imul", "cut.imul", "--out", "b"], d);
    assert_eq!(code, 3, "{stderr}");
    line_starting(&stderr, "warning: cut.imul: end record:");
}

#[test]
fn a_bad_rate_is_a_usage_error_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = sim_imul(d);
    let thigh = sim.join("thigh.imul");
    let shank = sim.join("shank.imul");
    let (thigh, shank) = (thigh.to_str().unwrap(), shank.to_str().unwrap());
    for rate in ["0", "-100", "nan", "inf"] {
        let rate = format!("--rate={rate}");
        let rate = rate.as_str();
        for args in [
            vec!["decode", thigh, rate, "--out", "o"],
            vec!["decode", thigh, shank, rate, "--out", "o"],
            vec![
                "angle", "--thigh", thigh, "--shank", shank, "--static", "1:9", rate, "-o", "k.csv",
            ],
        ] {
            let (code, _, stderr) = run(&args, d);
            assert_eq!(code, 2, "{args:?}: {stderr}");
            assert!(
                stderr.contains("--rate") && !stderr.contains("rate_hz"),
                "{args:?}: {stderr}"
            );
            assert!(!d.join("o").exists() && !d.join("k.csv").exists());
        }
    }
}
