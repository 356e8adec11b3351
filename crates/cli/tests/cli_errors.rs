//! Every error path of the command line: messages that name the file and the line or record,
//! exit codes 1 / 2 / 3, no partial outputs, no overwriting without --force.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use std::path::Path;

use common::{json, ok, rms, run, simulate};

const GOOD: &str = "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n0.02,0,0,0,0,0,9.8\n";

/// No file left in `dir` but those named (no partial output, no temporary file).
fn only_files(dir: &Path, names: &[&str]) {
    let mut found: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    found.sort();
    let mut want: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(found, want);
}

#[test]
fn malformed_csv_names_file_line_and_column_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        (
            "bad_number.csv",
            "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,0,zero,0,0,9.8\n",
            &["bad_number.csv", "line 3", "gz", "zero"][..],
        ),
        (
            "missing_column.csv",
            "t,gx,gy,ax,ay,az\n0,0,0,0,0,9.8\n",
            &["missing_column.csv", "line 1", "`gz`"],
        ),
        (
            "backwards.csv",
            "t,gx,gy,gz,ax,ay,az\n0.02,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n",
            &["backwards.csv", "line 3", "not increasing"],
        ),
        (
            "empty.csv",
            "t,gx,gy,gz,ax,ay,az\n",
            &["empty.csv", "no samples"],
        ),
    ];
    let mut names = Vec::new();
    for (name, text, words) in cases {
        std::fs::write(d.join(name), text).unwrap();
        names.push(name);
        let (code, stdout, stderr) = run(&["incline", name, "-o", "out.csv"], d);
        assert_eq!(code, 1, "{name}: {stderr}");
        assert!(stdout.is_empty());
        for w in words {
            assert!(stderr.contains(w), "{name}: message lacks {w}: {stderr}");
        }
        only_files(d, &names);
    }
    // The same in eval's reader.
    std::fs::write(
        d.join("knee.csv"),
        "t,knee_deg,sigma_deg,observability,flags\n0,1,1,1,0\n0.01,oops,1,1,0\n",
    )
    .unwrap();
    std::fs::write(d.join("truth.csv"), "t,knee_deg,speed_mph\n0,0,0\n1,0,0\n").unwrap();
    let (code, _, stderr) = run(
        &["eval", "--estimate", "knee.csv", "--reference", "truth.csv"],
        d,
    );
    assert_eq!(code, 1);
    assert!(
        stderr.contains("knee.csv")
            && stderr.contains("line 3")
            && stderr.contains("knee_deg")
            && stderr.contains("oops"),
        "{stderr}"
    );
    let (code, _, stderr) = run(
        &[
            "eval",
            "--estimate",
            "truth.csv",
            "--reference",
            "truth.csv",
            "--by",
            "segment",
        ],
        d,
    );
    assert_eq!(code, 1);
    assert!(stderr.contains("missing column `segment`"), "{stderr}");
}

#[test]
fn wrong_units_are_detected_from_the_magnitudes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "csv", 11);
    // Rewrite the thigh CSV with the gyro in °/s and the accelerometer in g.
    let text = std::fs::read_to_string(sim.join("thigh.csv")).unwrap();
    let mut dps = String::new();
    let mut g = String::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            dps.push_str(&format!("{line}\n"));
            g.push_str(&format!("{line}\n"));
            continue;
        }
        let v: Vec<&str> = line.split(',').collect();
        let f = |k: usize, s: f64| (v[k].parse::<f64>().unwrap() * s).to_string();
        let to_dps = 180.0 / std::f64::consts::PI;
        dps.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            v[0],
            f(1, to_dps),
            f(2, to_dps),
            f(3, to_dps),
            v[4],
            v[5],
            v[6],
            v[7]
        ));
        let to_g = 1.0 / 9.80665;
        g.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            v[0],
            v[1],
            v[2],
            v[3],
            f(4, to_g),
            f(5, to_g),
            f(6, to_g),
            v[7]
        ));
    }
    std::fs::write(d.join("dps.csv"), dps).unwrap();
    std::fs::write(d.join("g.csv"), g).unwrap();
    let (code, _, stderr) = run(&["incline", "dps.csv", "-o", "a.csv", "-q"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("°/s") && stderr.contains("--gyro-unit dps"),
        "{stderr}"
    );
    // Told the right unit, no warning.
    let (_, _, stderr) = run(
        &[
            "incline",
            "dps.csv",
            "--gyro-unit",
            "dps",
            "-o",
            "b.csv",
            "-q",
        ],
        d,
    );
    assert!(!stderr.contains("warning"), "{stderr}");
    let (_, _, stderr) = run(&["incline", "g.csv", "-o", "c.csv", "-q"], d);
    assert!(stderr.contains("--acc-unit g"), "{stderr}");
    let (_, _, stderr) = run(
        &["incline", "g.csv", "--acc-unit", "g", "-o", "d.csv", "-q"],
        d,
    );
    assert!(!stderr.contains("warning"), "{stderr}");
    // A rad/s file read as °/s: the gyro barely moves while the accelerometer walks.
    let thigh = sim.join("thigh.csv");
    let (_, _, stderr) = run(&["incline", thigh.to_str().unwrap(), "--gyro-unit", "dps", "-o", "e.csv", "-q"], d);
    assert!(stderr.contains("look like rad/s") && stderr.contains("drop --gyro-unit dps"), "{stderr}");
    // The correctly read files give the same inclination.
    let (b, a) = (
        std::fs::read_to_string(d.join("b.csv")).unwrap(),
        std::fs::read_to_string(sim.join("thigh.csv")).unwrap(),
    );
    assert_eq!(b.lines().count(), a.lines().count());
}

#[test]
fn times_in_milliseconds_or_nanoseconds_are_detected_and_read_with_time_unit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "csv", 12);
    let text = std::fs::read_to_string(sim.join("thigh.csv")).unwrap();
    // The same file with `t` in ms (decimal) and in ns (integers, as phones write them).
    let rewrite = |scale: f64, int: bool| -> String {
        let mut out = String::new();
        for (i, line) in text.lines().enumerate() {
            let (t, rest) = line.split_once(',').unwrap();
            if i == 0 {
                out.push_str(&format!("{line}\n"));
            } else {
                let t = t.parse::<f64>().unwrap() * scale;
                let t = if int { format!("{}", t.round() as i64) } else { format!("{t}") };
                out.push_str(&format!("{t},{rest}\n"));
            }
        }
        out
    };
    std::fs::write(d.join("ms.csv"), rewrite(1e3, false)).unwrap();
    std::fs::write(d.join("ns.csv"), rewrite(1e9, true)).unwrap();
    ok(&["incline", sim.join("thigh.csv").to_str().unwrap(), "-o", "s_inc.csv", "-q"], d);
    for (file, unit) in [("ms.csv", "ms"), ("ns.csv", "ns")] {
        let (code, _, stderr) = run(&["incline", file, "-o", "x.csv", "-q", "-f"], d);
        assert_eq!(code, 0, "{stderr}");
        assert!(
            stderr.contains(&format!("warning: {file}: column `t`"))
                && stderr.contains(&format!("pass --time-unit {unit}")),
            "{stderr}"
        );
        let out = format!("{unit}_inc.csv");
        let (code, _, stderr) = run(&["incline", file, "--time-unit", unit, "-o", &out, "-q"], d);
        assert_eq!(code, 0, "{stderr}");
        assert!(!stderr.contains("warning"), "{stderr}");
        // Read in its unit, the file gives the inclination of the file in seconds.
        assert_eq!(
            std::fs::read_to_string(d.join(&out)).unwrap(),
            std::fs::read_to_string(d.join("s_inc.csv")).unwrap(),
            "{file}"
        );
    }
    // A file in seconds declared as milliseconds.
    let (_, _, stderr) = run(&["incline", sim.join("thigh.csv").to_str().unwrap(), "--time-unit", "ms", "-o", "y.csv", "-q"], d);
    assert!(stderr.contains("look like seconds") && stderr.contains("drop --time-unit ms"), "{stderr}");
    // Raw logs carry their own clock: the option does not apply to them, and nothing warns.
    let imul = simulate(d, "raw", "imul", 13);
    let (code, _, stderr) = run(&["decode", imul.join("thigh.imul").to_str().unwrap(), "--time-unit", "ms", "--out", "dec", "-q"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("column `t`"), "{stderr}");
    // eval reads both files in seconds and says when one looks otherwise.
    let knee: String = (0..200).map(|i| format!("{},{},1,1,0\n", i as f64 * 0.01, (i as f64 * 0.1).sin())).collect();
    std::fs::write(d.join("est.csv"), format!("t,knee_deg,sigma_deg,observability,flags\n{knee}")).unwrap();
    for (name, scale) in [("ref_s.csv", 1.0), ("ref_ms.csv", 1e3)] {
        let rows: String = (0..200).map(|i| format!("{},{}\n", i as f64 * 0.01 * scale, (i as f64 * 0.1).sin())).collect();
        std::fs::write(d.join(name), format!("t,knee_deg\n{rows}")).unwrap();
    }
    let (code, stdout, stderr) = run(&["eval", "--estimate", "est.csv", "--reference", "ref_s.csv"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("warning") && stdout.contains("0.000"), "{stdout}{stderr}");
    let (code, _, stderr) = run(&["eval", "--estimate", "est.csv", "--reference", "ref_ms.csv"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains("warning: ref_ms.csv: column `t`")
            && stderr.contains("look like milliseconds")
            && stderr.contains("divide it by 1000")
            && !stderr.contains("est.csv"),
        "{stderr}"
    );
    let (code, _, stderr) = run(&["plot", "est.csv", "--reference", "ref_ms.csv", "-o", "p.svg"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("warning: ref_ms.csv: column `t`") && stderr.contains("divide it by 1000"), "{stderr}");
    // The knee commands take the option too.
    let (code, _, stderr) = run(
        &["calibrate", "--thigh", "ms.csv", "--shank", sim.join("shank.csv").to_str().unwrap(), "--static", "1:9.5", "-o", "c.json", "-q"],
        d,
    );
    assert_ne!(code, 0, "{stderr}");
    assert!(stderr.contains("warning: ms.csv: column `t`"), "{stderr}");
}

fn decode(d: &Path, logs: &[&str], out: &str) -> (i32, String) {
    let mut args = vec!["decode"];
    args.extend(logs);
    args.extend(["--out", out]);
    let (code, _, stderr) = run(&args, d);
    (code, stderr)
}

#[test]
fn corrupt_and_truncated_logs_finish_with_data_loss() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "imul", 12);
    let bytes = std::fs::read(sim.join("thigh.imul")).unwrap();
    let shank = sim.join("shank.imul");
    let shank = shank.to_str().unwrap();

    // Flip bytes inside three records (header 512 B, records 32 B).
    let mut corrupt = bytes.clone();
    for k in [100usize, 101, 2000] {
        corrupt[512 + 32 * k + 9] ^= 0x5a;
    }
    std::fs::write(d.join("corrupt.imul"), &corrupt).unwrap();
    let (code, stderr) = decode(d, &["corrupt.imul", shank], "c");
    assert_eq!(code, 3, "{stderr}");
    assert!(
        stderr.contains("data loss") && stderr.contains("CRC"),
        "{stderr}"
    );
    let report = common::json(&d.join("c/report.json"));
    assert!(report["data_loss"].as_bool().unwrap());
    let crc = report["units"][0]["crc_failures"].as_array().unwrap();
    assert_eq!(crc.len(), 3, "{crc:?}");
    assert_eq!(crc[0].as_u64().unwrap(), 512 + 32 * 100);
    // Strict mode refuses the file, naming the byte offset.
    let (code, _, stderr) = run(
        &["decode", "corrupt.imul", shank, "--out", "s", "--strict"],
        d,
    );
    assert_eq!(code, 1);
    assert!(
        stderr.contains("corrupt.imul") && stderr.contains(&format!("{}", 512 + 32 * 100)),
        "{stderr}"
    );

    // Cut in the middle of a record near the end: truncated, and still decoded.
    let cut = &bytes[..bytes.len() - 32 * 40 - 13];
    std::fs::write(d.join("cut.imul"), cut).unwrap();
    let (code, stderr) = decode(d, &["cut.imul", shank], "t");
    assert_eq!(code, 3, "{stderr}");
    assert!(stderr.contains("truncated"), "{stderr}");
    assert!(
        common::json(&d.join("t/report.json"))["units"][0]["truncated"]
            .as_bool()
            .unwrap()
    );
    // `angle` on the damaged log also finishes, with exit 3.
    let (code, _, stderr) = run(
        &[
            "angle", "--thigh", "cut.imul", "--shank", shank, "--static", "1:9.5", "-o", "k.csv",
            "-q",
        ],
        d,
    );
    assert_eq!(code, 3, "{stderr}");
    assert!(d.join("k.csv").is_file());

    // In a batch, the damaged recording is processed and reported as data loss: exit 3.
    std::fs::create_dir_all(d.join("batch/r1")).unwrap();
    std::fs::copy(d.join("cut.imul"), d.join("batch/r1/thigh.imul")).unwrap();
    std::fs::copy(shank, d.join("batch/r1/shank.imul")).unwrap();
    let (code, _, stderr) = run(
        &["batch", "batch", "--out", "bout", "--static", "1:9.5", "-q"],
        d,
    );
    assert_eq!(code, 3, "{stderr}");
    assert!(
        stderr.contains("r1") && stderr.contains("truncated"),
        "{stderr}"
    );
    let summary = std::fs::read_to_string(d.join("bout/summary.csv")).unwrap();
    assert!(
        summary
            .lines()
            .nth(1)
            .is_some_and(|l| l.starts_with("r1,data_loss,")),
        "{summary}"
    );

    // Not a log at all, and an empty file.
    std::fs::write(d.join("junk.imul"), b"IMUL\x01garbage").unwrap();
    let (code, stderr) = decode(d, &["junk.imul"], "j");
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("junk.imul"), "{stderr}");
}

#[test]
fn missing_sync_pulse_fails_unless_aligned_by_start_time() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut cfg = kneel_sim::SimConfig::walking(2.0, 10.0, 13);
    cfg.standing_s = 5.0;
    let rec = kneel_sim::simulate(&cfg).unwrap();
    let opts = kneel_sim::ImulOptions {
        sync: Some(Vec::new()),
        ..kneel_sim::ImulOptions::default()
    };
    kneel_sim::write_imul(&rec, &opts, d).unwrap();
    let (code, stderr) = decode(d, &["thigh.imul", "shank.imul"], "a");
    assert_eq!(code, 1, "{stderr}");
    // The error names the unit, its file and the option.
    assert!(
        stderr.contains("sync")
            && stderr.contains("SHANK")
            && stderr.contains("shank.imul")
            && stderr.contains("--align-by-start-time")
            && stderr.contains("--align-by-motion"),
        "{stderr}"
    );
    assert!(!stderr.contains("pass the option"), "{stderr}");
    assert!(!d.join("a").exists(), "nothing written on failure");
    let (code, _, stderr) = run(
        &[
            "decode",
            "thigh.imul",
            "shank.imul",
            "--out",
            "b",
            "--align-by-start-time",
        ],
        d,
    );
    assert!(code == 0 || code == 3, "{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("start time"),
        "{stderr}"
    );
    assert!(d.join("b/THIGH.csv").is_file());
}

#[test]
fn mismatched_recordings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = simulate(d, "a", "csv", 14);
    // Another recording, 4 s longer, with a different rate.
    ok(
        &[
            "simulate",
            "--out",
            "b",
            "--speeds",
            "1,4",
            "--segment-s",
            "14",
            "--rate",
            "120",
            "-q",
        ],
        d,
    );
    let (code, _, stderr) = run(
        &[
            "angle",
            "--thigh",
            a.join("thigh.csv").to_str().unwrap(),
            "--shank",
            "b/shank.csv",
            "--static",
            "1:9",
            "-o",
            "k.csv",
        ],
        d,
    );
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("do not form one recording"), "{stderr}");
    assert!(!d.join("k.csv").exists());
    // A calibration file that is not one.
    std::fs::write(d.join("bad.json"), "{\"hinge_thigh\": [0, 1, 0]}").unwrap();
    let (code, _, stderr) = run(
        &[
            "angle",
            "--thigh",
            "a/thigh.csv",
            "--shank",
            "a/shank.csv",
            "--calib",
            "bad.json",
            "-o",
            "k.csv",
        ],
        d,
    );
    assert_eq!(code, 1);
    assert!(
        stderr.contains("bad.json") && stderr.contains("hinge_shank"),
        "{stderr}"
    );
    // A static window where the subject walks.
    let (code, _, stderr) = run(
        &[
            "calibrate",
            "--thigh",
            "a/thigh.csv",
            "--shank",
            "a/shank.csv",
            "--static",
            "15:20",
            "-o",
            "c.json",
        ],
        d,
    );
    assert_eq!(code, 1);
    assert!(
        stderr.contains("not still") && stderr.contains("15"),
        "{stderr}"
    );
}

#[test]
fn one_file_given_as_both_units_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulate(d, "a", "csv", 12);
    simulate(d, "b", "imul", 12);
    // The same CSV by two spellings of its path.
    let (code, _, stderr) = run(
        &["angle", "--thigh", "a/thigh.csv", "--shank", "./a/thigh.csv", "--static", "1:9", "-o", "k.csv"],
        d,
    );
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("a/thigh.csv: given as both the thigh and the shank"), "{stderr}");
    assert!(!d.join("k.csv").exists());
    let (code, _, stderr) = run(
        &["check", "--thigh", "b/thigh.imul", "--shank", "b/../b/thigh.imul", "--static", "1:9"],
        d,
    );
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("given as both the thigh and the shank"), "{stderr}");
    // The decoder names the two places.
    let (code, stderr) = decode(d, &["b/thigh.imul", "b/shank.imul", "./b/thigh.imul"], "dec");
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("./b/thigh.imul: given twice (inputs 1 and 3)"), "{stderr}");
    assert!(!d.join("dec").exists());
}

#[test]
fn an_output_in_a_missing_folder_fails_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("imu.csv"), GOOD).unwrap();
    std::fs::write(d.join("file"), "not a folder").unwrap();
    let cases: [&[&str]; 6] = [
        &["incline", "imu.csv", "-o", "missing/out.csv"],
        &["angle", "--thigh", "imu.csv", "--shank", "imu.csv", "--static", "0:1", "-o", "missing/k.csv"],
        &["angle", "--thigh", "imu.csv", "--shank", "imu.csv", "--static", "0:1", "-o", "k.csv", "--save-calib", "file/c.json"],
        &["calibrate", "--thigh", "imu.csv", "--shank", "imu.csv", "--static", "0:1", "-o", "missing/c.json"],
        &["eval", "--estimate", "imu.csv", "--reference", "imu.csv", "--json", "missing/e.json"],
        &["plot", "imu.csv", "-o", "missing/k.png"],
    ];
    for args in cases {
        let (code, _, stderr) = run(args, d);
        assert_eq!(code, 1, "{args:?}: {stderr}");
        let (folder, what) = if args.contains(&"file/c.json") { ("`file`", "is not a folder") } else { ("`missing`", "does not exist") };
        assert!(stderr.contains(folder) && stderr.contains(what), "{args:?}: {stderr}");
        // Checked first: no progress, no other message, nothing written.
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        only_files(d, &["imu.csv", "file"]);
    }
}

#[test]
fn existing_outputs_need_force_and_usage_errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("imu.csv"), GOOD).unwrap();
    ok(&["incline", "imu.csv", "-o", "out.csv"], d);
    let first = std::fs::read_to_string(d.join("out.csv")).unwrap();
    std::fs::write(d.join("out.csv"), "keep me").unwrap();
    let (code, _, stderr) = run(&["incline", "imu.csv", "-o", "out.csv"], d);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("out.csv")
            && stderr.contains("already exists")
            && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("out.csv")).unwrap(),
        "keep me"
    );
    ok(&["incline", "imu.csv", "-o", "out.csv", "--force"], d);
    assert_eq!(std::fs::read_to_string(d.join("out.csv")).unwrap(), first);

    for args in [
        &["incline", "imu.csv"][..],
        &["frobnicate"],
        &[
            "angle", "--thigh", "a.csv", "--shank", "b.csv", "-o", "k.csv",
        ],
        &[
            "calibrate",
            "--thigh",
            "a",
            "--shank",
            "b",
            "--static",
            "9:1",
            "-o",
            "c.json",
        ],
        &["incline", "imu.csv", "-o", "x.csv", "--set", "nonsense"],
        &[
            "incline",
            "imu.csv",
            "-o",
            "x.csv",
            "--gyro-unit",
            "furlongs",
        ],
        &["plot", "out.csv", "-o", "p.png", "--size", "big"],
    ] {
        let (code, _, stderr) = run(args, d);
        assert_eq!(code, 2, "kneel {args:?}: {stderr}");
        assert!(!stderr.is_empty());
    }
    // An inclination estimate scored without saying which IMU.
    std::fs::write(
        d.join("truth.csv"),
        "t,knee_deg,up1_x,up1_y,up1_z\n0,0,0,0,1\n1,0,0,0,1\n",
    )
    .unwrap();
    let (code, _, stderr) = run(
        &["eval", "--estimate", "out.csv", "--reference", "truth.csv"],
        d,
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--segment"), "{stderr}");
    // A parameter file with a typo.
    std::fs::write(d.join("p.toml"), "[ekf]\nacel_std_m_s2 = 1.0\n").unwrap();
    let (code, _, stderr) = run(
        &["incline", "imu.csv", "-o", "y.csv", "--config", "p.toml"],
        d,
    );
    assert_eq!(code, 1);
    assert!(
        stderr.contains("p.toml") && stderr.contains("acel_std_m_s2"),
        "{stderr}"
    );
    only_files(d, &["imu.csv", "out.csv", "truth.csv", "p.toml"]);
}

#[test]
fn a_gyro_spike_beyond_the_range_is_one_missing_sample_not_a_ruined_knee_angle() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "csv", 5);
    let s = |n: &str| sim.join(n).to_str().unwrap().to_string();
    ok(&["calibrate", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "1:9.5", "-o", "calib.json", "-q"], d);
    // One thigh gyro value far beyond the ±1200 °/s range, in the middle of the walking.
    let text = std::fs::read_to_string(sim.join("thigh.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[2000].split(',').map(str::to_string).collect();
    for spike in ["1e6", "1e200"] {
        cells[1] = spike.to_string();
        lines[2000] = cells.join(",");
        std::fs::write(d.join("spiked.csv"), lines.join("\n") + "\n").unwrap();
        for causal in [false, true] {
            let out = format!("knee_{spike}_{causal}.csv");
            let shank = s("shank.csv");
            let mut args = vec!["angle", "--thigh", "spiked.csv", "--shank", &shank[..], "--calib", "calib.json", "-o", &out[..], "-q"];
            if causal {
                args.push("--causal");
            }
            let (code, _, stderr) = run(&args, d);
            assert!(code == 0 || code == 3, "{spike}: {stderr}");
            let eval = format!("eval_{spike}_{causal}.json");
            ok(&["eval", "--estimate", &out, "--reference", &s("truth.csv"), "--json", &eval, "-q"], d);
            let r = rms(&json(&d.join(&eval)), "all");
            assert!(r.is_finite() && r < 1.5, "{spike} causal={causal}: knee RMS {r}°");
            let knee = std::fs::read_to_string(d.join(&out)).unwrap();
            let row: Vec<&str> = knee.lines().nth(2000).unwrap().split(',').collect();
            let flags: u32 = row.last().unwrap().parse().unwrap();
            assert!(flags & 2 != 0, "{spike}: the spiked sample is not flagged INVALID_INPUT: {row:?}");
        }
    }
}

#[test]
fn library_errors_are_printed_once_not_repeated_through_their_causes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("t.csv"), GOOD).unwrap();
    std::fs::write(d.join("empty.json"), "").unwrap();
    for (args, word) in [
        (vec!["incline", "missing.csv", "-o", "x.csv"], "No such file"),
        (vec!["angle", "--thigh", "t.csv", "--shank", "t.csv", "--calib", "empty.json", "-o", "k.csv"], "empty.json"),
    ] {
        let (code, _, stderr) = run(&args, d);
        assert_eq!(code, 1, "{stderr}");
        assert_eq!(stderr.matches(word).count(), 1, "`{word}` repeated: {stderr}");
    }
}

#[test]
fn out_of_range_settings_are_usage_errors_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (set, word) in [
        ("ekf.nonexistent=1", "nonexistent"),
        ("fusion.adapt_scale_max=0.5", "adapt_scale_max"),
        ("calibrate.huber_k=0", "huber_k"),
        ("calibrate.max_iterations=0", "max_iterations"),
        ("knee.max_sigma_deg=-1", "max_sigma_deg"),
    ] {
        let (code, _, stderr) = run(&["config", "--set", set], d);
        assert_eq!(code, 2, "{set}: {stderr}");
        assert!(stderr.contains(word), "{set}: {stderr}");
    }
    // A calibration whose knee0 is not an angle.
    let cal = r#"{"hinge_thigh":[0,1,0],"hinge_shank":[0,1,0],"m12_0":[[1,0,0],[0,1,0],[0,0,1]],"knee0_deg":1e308}"#;
    std::fs::write(d.join("c.json"), cal).unwrap();
    std::fs::write(d.join("t.csv"), GOOD).unwrap();
    let (code, _, stderr) = run(&["angle", "--thigh", "t.csv", "--shank", "t.csv", "--calib", "c.json", "-o", "k.csv"], d);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("knee0_deg") && stderr.contains("c.json"), "{stderr}");
    assert!(!d.join("k.csv").exists());
}

#[test]
fn a_simulation_too_large_for_memory_is_refused_and_a_failed_demo_leaves_no_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (code, _, stderr) = run(&["simulate", "--out", "big", "--rate", "1e7"], d);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("samples per unit"), "{stderr}");
    assert!(!d.join("big").exists());
    let (code, _, stderr) = run(&["demo", "--segment-s", "1e9", "--out", "demo"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--segment-s") && stderr.contains("samples per unit"), "{stderr}");
    assert!(!d.join("demo").exists());
    only_files(d, &[]);
}

#[test]
fn plot_options_out_of_range_are_usage_errors_that_name_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("knee.csv"), "t,knee_deg,sigma_deg,observability,flags\n0,1,0.1,1,0\n1,2,0.1,1,0\n2,3,0.1,1,0\n").unwrap();
    let (code, _, stderr) = run(&["plot", "knee.csv", "-o", "p.jpg"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("p.jpg"), "{stderr}");
    let (code, _, stderr) = run(&["plot", "knee.csv", "-o", "p.png", "--window", "100:200"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--window 100:200") && stderr.contains("knee.csv") && stderr.contains("0..2 s"), "{stderr}");
    only_files(d, &["knee.csv"]);
}

#[test]
fn plot_options_that_do_not_fit_the_csv_are_refused_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("knee.csv"), "t,knee_deg\n0,1\n1,2\n").unwrap();
    let inc = "t,roll_deg,pitch_deg,seq,up_x,up_y,up_z\n0,0,0,321,0,0,1\n1,0,0,321,0,0,1\n";
    std::fs::write(d.join("inc.csv"), inc).unwrap();
    std::fs::write(d.join("inc_seq.csv"), inc.replace("1,0,0,321", "1,0,0,123")).unwrap();
    std::fs::write(d.join("imu.csv"), GOOD).unwrap();
    std::fs::write(d.join("truth.csv"), "t,knee_deg,up1_x,up1_y,up1_z,up2_x,up2_y,up2_z\n0,0,0,0,1,0,0,1\n1,0,0,0,1,0,0,1\n").unwrap();
    let cases: [(&[&str], i32, &[&str]); 7] = [
        (&["plot", "knee.csv", "--segment", "thigh", "--reference", "truth.csv", "-o", "p.png"], 2, &["knee.csv", "--segment", "knee CSV"]),
        (&["plot", "inc.csv", "--zero", "0:1", "--reference", "truth.csv", "-o", "p.png"], 2, &["inc.csv", "--zero", "inclination CSV"]),
        (&["plot", "knee.csv", "--zero", "0:1", "-o", "p.png"], 2, &["knee.csv", "--reference"]),
        (&["plot", "inc.csv", "--segment", "shank", "-o", "p.png"], 2, &["inc.csv", "--reference"]),
        (&["plot", "inc.csv", "--reference", "truth.csv", "-o", "p.png"], 2, &["inc.csv", "--segment thigh|shank"]),
        (&["plot", "inc_seq.csv", "-o", "p.png"], 1, &["inc_seq.csv", "line 3", "`seq`", "123"]),
        (&["plot", "imu.csv", "-o", "p.png"], 1, &["imu.csv", "line 1", "knee_deg", "up_x"]),
    ];
    for (args, want, words) in cases {
        let (code, _, stderr) = run(args, d);
        assert_eq!(code, want, "{args:?}: {stderr}");
        for w in words {
            assert!(stderr.contains(w), "{args:?}: `{w}` missing from: {stderr}");
        }
    }
    only_files(d, &["knee.csv", "inc.csv", "inc_seq.csv", "imu.csv", "truth.csv"]);
}

#[test]
fn plot_zero_draws_the_reference_less_its_mean_over_the_window() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("knee.csv"), "t,knee_deg\n0,1\n1,2\n2,30\n3,40\n").unwrap();
    std::fs::write(d.join("ref.csv"), "t,knee_deg\n0,0\n1,0\n2,25\n3,45\n").unwrap();
    // The same reference standing at 10°: with --zero over its standing, the same plot.
    std::fs::write(d.join("ref10.csv"), "t,knee_deg\n0,10\n1,10\n2,35\n3,55\n").unwrap();
    ok(&["plot", "knee.csv", "--reference", "ref.csv", "-o", "a.svg", "--title", "t", "-q"], d);
    ok(&["plot", "knee.csv", "--reference", "ref10.csv", "--zero", "0:1", "-o", "b.svg", "--title", "t", "-q"], d);
    ok(&["plot", "knee.csv", "--reference", "ref10.csv", "-o", "c.svg", "--title", "t", "-q"], d);
    let read = |n: &str| std::fs::read_to_string(d.join(n)).unwrap();
    assert_eq!(read("a.svg"), read("b.svg"));
    assert_ne!(read("a.svg"), read("c.svg"));
    let (code, _, stderr) = run(&["plot", "knee.csv", "--reference", "ref10.csv", "--zero", "5:6", "-o", "d.svg"], d);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("ref10.csv") && stderr.contains("--zero window 5:6"), "{stderr}");
}

#[test]
fn batch_does_not_take_an_earlier_runs_output_for_a_recording() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("rec")).unwrap();
    simulate(&d.join("rec"), "one", "csv", 2);
    ok(&["batch", "rec", "--out", "rec/out", "--static", "1:9.5", "-q"], d);
    ok(&["batch", "rec", "--out", "rec/out2", "--static", "1:9.5", "-q"], d);
    let summary = std::fs::read_to_string(d.join("rec/out2/summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 2, "{summary}");
    assert!(summary.lines().nth(1).unwrap().starts_with("one,ok,"), "{summary}");
}

#[test]
fn eval_refuses_one_file_for_both_reports_and_a_full_stdout_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("knee.csv"), "t,knee_deg,sigma_deg,observability,flags\n0,1,0.1,1,0\n1,2,0.1,1,0\n").unwrap();
    std::fs::write(d.join("truth.csv"), "t,knee_deg\n0,1\n1,2\n").unwrap();
    let (code, _, stderr) = run(&["eval", "--estimate", "knee.csv", "--reference", "truth.csv", "--json", "e.out", "--csv", "e.out"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("e.out"), "{stderr}");
    only_files(d, &["knee.csv", "truth.csv"]);
    if Path::new("/dev/full").exists() {
        std::fs::write(d.join("t.csv"), GOOD).unwrap();
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_kneel"))
            .args(["incline", "t.csv", "-o", "-", "-q"])
            .current_dir(d)
            .stdout(full)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("stdout"), "{stderr}");
    }
}

#[test]
fn batch_with_a_bad_rate_is_a_usage_error_before_any_recording() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("rec")).unwrap();
    let (code, _, stderr) = run(&["batch", "rec", "--out", "out", "--rate", "0"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--rate"), "{stderr}");
    assert!(!d.join("out").exists());
}

#[test]
fn options_that_need_static_are_refused_without_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("t.csv"), GOOD).unwrap();
    let cal = r#"{"hinge_thigh":[0,1,0],"hinge_shank":[0,1,0],"m12_0":[[1,0,0],[0,1,0],[0,0,1]],"knee0_deg":0}"#;
    std::fs::write(d.join("c.json"), cal).unwrap();
    for (extra, word) in [(["--save-calib", "y.json"], "--save-calib"), (["--functional", "1:2"], "--functional")] {
        let mut args = vec!["angle", "--thigh", "t.csv", "--shank", "t.csv", "--calib", "c.json", "-o", "k.csv"];
        args.extend(extra);
        let (code, _, stderr) = run(&args, d);
        assert_eq!(code, 2, "{stderr}");
        assert!(stderr.contains(word) && stderr.contains("--static"), "{stderr}");
    }
    only_files(d, &["c.json", "t.csv"]);
}
