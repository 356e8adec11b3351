//! End to end through the binary: simulate → decode → incline → calibrate → angle → eval →
//! plot, with accuracy asserted against the simulator's truth; demo, batch, bench, config.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use std::io::Read;
use std::process::Stdio;

use common::{angle_deg, json, ok, rms, run, simulate};

#[test]
fn csv_pipeline_is_accurate_against_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "csv", 3);
    let s = |n: &str| sim.join(n).to_str().unwrap().to_string();

    // Inclination of each IMU against the true up vectors.
    ok(
        &["incline", &s("thigh.csv"), "-o", "thigh_inc.csv", "-q"],
        d,
    );
    ok(
        &["incline", &s("shank.csv"), "-o", "shank_inc.csv", "-q"],
        d,
    );
    for (file, seg) in [("thigh_inc.csv", "thigh"), ("shank_inc.csv", "shank")] {
        ok(
            &[
                "eval",
                "--estimate",
                file,
                "--reference",
                &s("truth.csv"),
                "--segment",
                seg,
                "--json",
                &format!("{seg}_eval.json"),
                "-q",
            ],
            d,
        );
        let score = json(&d.join(format!("{seg}_eval.json")));
        assert_eq!(score["quantity"], "inclination_deg");
        let r = rms(&score, "all");
        assert!(r > 0.0 && r < 1.5, "{seg} inclination RMS {r}°");
    }
    let header = std::fs::read_to_string(d.join("thigh_inc.csv")).unwrap();
    assert!(header.starts_with("t,roll_deg,pitch_deg,seq,up_x,up_y,up_z,sigma_deg,flags\n"));
    // The inclination plotted against the truth: roll, pitch, the reference, the error.
    ok(
        &[
            "plot", "thigh_inc.csv", "--reference", &s("truth.csv"), "--segment", "thigh",
            "-o", "thigh_inc.svg", "--window", "12:16", "-q",
        ],
        d,
    );
    let svg = std::fs::read_to_string(d.join("thigh_inc.svg")).unwrap();
    for text in ["inclination: thigh_inc.csv", "angle (deg)", "inclination error (deg)", "\nroll\n", "\npitch\n"] {
        assert!(svg.contains(text), "{text} missing from the inclination plot");
    }
    assert_eq!(svg.matches("\nreference\n").count(), 1, "one legend entry for both reference curves");

    // IMU-only calibration close to the true one.
    ok(
        &[
            "calibrate",
            "--thigh",
            &s("thigh.csv"),
            "--shank",
            &s("shank.csv"),
            "--static",
            "1:9.5",
            "-o",
            "calib.json",
            "-q",
        ],
        d,
    );
    let est = json(&d.join("calib.json"));
    let truth = json(&sim.join("calibration.json"));
    for key in ["hinge_thigh", "hinge_shank"] {
        let e = angle_deg(&est[key], &truth[key]);
        assert!(e < 2.0, "{key} off by {e}°");
    }

    // Knee angle from that calibration, scored per speed.
    ok(
        &[
            "angle",
            "--thigh",
            &s("thigh.csv"),
            "--shank",
            &s("shank.csv"),
            "--calib",
            "calib.json",
            "-o",
            "knee.csv",
            "-q",
        ],
        d,
    );
    let table = ok(
        &[
            "eval",
            "--estimate",
            "knee.csv",
            "--reference",
            &s("truth.csv"),
            "--by",
            "speed_mph",
            "--json",
            "knee_eval.json",
            "--csv",
            "knee_eval.csv",
        ],
        d,
    );
    assert!(
        table.contains("speed_mph") && table.contains("rms_deg"),
        "{table}"
    );
    let score = json(&d.join("knee_eval.json"));
    assert_eq!(score["by"], "speed_mph");
    let all = rms(&score, "all");
    assert!(all > 0.0 && all < 1.5, "knee RMS {all}°");
    for speed in ["1", "4"] {
        let r = rms(&score, speed);
        assert!(r < 2.0, "knee RMS at {speed} mph {r}°");
    }
    // `--json -` prints the JSON alone on stdout.
    let stdout = ok(
        &[
            "eval",
            "--estimate",
            "knee.csv",
            "--reference",
            &s("truth.csv"),
            "--json",
            "-",
        ],
        d,
    );
    let printed: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(rms(&printed, "all"), all);
    let csv = std::fs::read_to_string(d.join("knee_eval.csv")).unwrap();
    assert!(
        csv.starts_with("speed_mph,samples,rms_deg,mean_deg,max_abs_deg\nall,"),
        "{csv}"
    );

    // The paper estimator, calibrating on the fly, is as good here.
    ok(
        &[
            "angle",
            "--thigh",
            &s("thigh.csv"),
            "--shank",
            &s("shank.csv"),
            "--static",
            "1:9.5",
            "--method",
            "paper",
            "-o",
            "knee_paper.csv",
            "--save-calib",
            "c2.json",
            "-q",
        ],
        d,
    );
    ok(
        &[
            "eval",
            "--estimate",
            "knee_paper.csv",
            "--reference",
            &s("truth.csv"),
            "--json",
            "paper_eval.json",
        ],
        d,
    );
    let r = rms(&json(&d.join("paper_eval.json")), "all");
    assert!(r < 2.0, "paper knee RMS {r}°");
    assert_eq!(
        json(&d.join("c2.json")),
        est,
        "the saved calibration is the one `calibrate` finds"
    );

    // Plots in both formats.
    ok(
        &[
            "plot",
            "knee.csv",
            "--reference",
            &s("truth.csv"),
            "-o",
            "knee.svg",
            "--window",
            "12:16",
            "--window",
            "25:29",
            "-q",
        ],
        d,
    );
    let svg = std::fs::read_to_string(d.join("knee.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("knee (deg)") && svg.contains("error (deg)"));
    ok(
        &[
            "plot", "knee.csv", "-o", "knee.png", "--size", "800x400", "-q",
        ],
        d,
    );
    let png = std::fs::read(d.join("knee.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn raw_logs_decode_align_and_give_the_knee_angle() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "imul", 4);
    let s = |n: &str| sim.join(n).to_str().unwrap().to_string();
    ok(
        &[
            "decode",
            &s("thigh.imul"),
            &s("shank.imul"),
            "--out",
            "dec",
            "-q",
        ],
        d,
    );
    let report = json(&d.join("dec/report.json"));
    let units = report["units"].as_array().unwrap();
    assert_eq!(units.len(), 2);
    for u in units {
        for key in [
            "file",
            "label",
            "format",
            "records",
            "crc_failures",
            "duplicates",
            "conflicts",
            "gaps",
            "truncated",
            "saturation",
            "effective_rate_hz",
            "sync",
            "clock_map",
        ] {
            assert!(u.get(key).is_some(), "report lacks {key}");
        }
        assert_eq!(u["format"], "imul");
    }
    // The shank unit's clock runs 27 ppm apart from the thigh's (−12 vs +15 ppm).
    let drift = units[1]["clock_map"]["drift_ppm"].as_f64().unwrap();
    assert!((drift - 27.0).abs() < 3.0, "drift {drift} ppm");
    assert!(d.join("dec/THIGH.csv").is_file() && d.join("dec/SHANK.csv").is_file());

    // Decoded CSVs and the raw logs given straight to `angle` agree, and both are accurate.
    ok(
        &[
            "angle",
            "--thigh",
            "dec/THIGH.csv",
            "--shank",
            "dec/SHANK.csv",
            "--static",
            "1:9.5",
            "-o",
            "knee_csv.csv",
            "-q",
        ],
        d,
    );
    ok(
        &[
            "angle",
            "--thigh",
            &s("thigh.imul"),
            "--shank",
            &s("shank.imul"),
            "--static",
            "1:9.5",
            "-o",
            "knee_raw.csv",
            "-q",
        ],
        d,
    );
    let a = std::fs::read_to_string(d.join("knee_csv.csv")).unwrap();
    let b = std::fs::read_to_string(d.join("knee_raw.csv")).unwrap();
    assert_eq!(a.lines().count(), b.lines().count());
    ok(
        &[
            "eval",
            "--estimate",
            "knee_raw.csv",
            "--reference",
            &s("truth.csv"),
            "--by",
            "speed_mph",
            "--json",
            "e.json",
        ],
        d,
    );
    let e = json(&d.join("e.json"));
    let r = rms(&e, "all");
    assert!(r < 1.5, "knee RMS from raw logs {r}°");
}

#[test]
fn demo_prints_the_table_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stdout = ok(&["demo", "--out", "demo", "--segment-s", "6", "-q"], d);
    for row in [
        "standing", "1 mph", "2 mph", "3 mph", "4 mph", "5 mph", "all",
    ] {
        assert!(stdout.contains(row), "no row {row}:\n{stdout}");
    }
    for f in [
        "thigh.imul",
        "shank.imul",
        "thigh.csv",
        "shank.csv",
        "decode_report.json",
        "calib.json",
        "knee_fused.csv",
        "knee_paper.csv",
        "truth.csv",
        "report.json",
        "report.md",
        "table.csv",
        "knee.png",
        "knee_full.png",
        "heel_strikes.csv",
        "strides.csv",
        "cycles.csv",
    ] {
        assert!(d.join("demo").join(f).is_file(), "demo did not write {f}");
    }
    // The gait cycles per speed against the simulator's strides.
    assert!(stdout.contains("Gait cycles (kneel gait)"), "{stdout}");
    let report = json(&d.join("demo/report.json"));
    let rows = report["rows"].as_array().unwrap();
    let all = rows.iter().find(|r| r["speed"] == "all").unwrap();
    let fused = all["knee_fused_rms_deg"].as_f64().unwrap();
    assert!(fused > 0.0 && fused < 2.0, "demo fused knee RMS {fused}°");
    assert!(report["hinge_axis_error_deg"][0].as_f64().unwrap() < 3.0);
    let gait = report["gait"].as_array().unwrap();
    assert_eq!(gait.len(), 5, "{gait:?}");
    for g in gait {
        let (n, truth) = (g["strides"].as_u64().unwrap(), g["true_strides"].as_u64().unwrap());
        assert!(n >= 1 && n + 1 >= truth, "{g}");
        assert!(g["contact_offset_ms"].as_f64().unwrap().abs() < 60.0, "{g}");
        let swing = &g["swing_peak_deg"];
        assert!((swing[0].as_f64().unwrap() - swing[1].as_f64().unwrap()).abs() < 2.0, "{g}");
    }
    // A second run into the same folder needs --force.
    let (code, _, stderr) = run(&["demo", "--out", "demo", "--segment-s", "6", "-q"], d);
    assert_eq!(code, 1);
    assert!(stderr.contains("--force"), "{stderr}");
}

#[test]
fn batch_processes_every_recording_and_reports_failures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("in/subject2")).unwrap();
    simulate(&d.join("in"), "subject1", "imul", 5);
    let s2 = simulate(&d.join("in"), "subject2/walk", "csv", 6);
    // A broken recording: the shank file is not an IMU CSV.
    std::fs::create_dir_all(d.join("in/broken")).unwrap();
    std::fs::copy(s2.join("thigh.csv"), d.join("in/broken/thigh.csv")).unwrap();
    std::fs::write(d.join("in/broken/shank.csv"), "t,gx,gy\n0,1,2\n").unwrap();
    // A manifest naming the pair and its own static window.
    std::fs::create_dir_all(d.join("in/manifest")).unwrap();
    std::fs::copy(s2.join("thigh.csv"), d.join("in/manifest/a.csv")).unwrap();
    std::fs::copy(s2.join("shank.csv"), d.join("in/manifest/b.csv")).unwrap();
    std::fs::write(d.join("in/manifest/kneel.toml"), "thigh = \"a.csv\"\nshank = \"b.csv\"\nstatic = [1.0, 9.0]\nmethod = \"paper\"\ntruth = \"../subject2/walk/truth.csv\"\n").unwrap();

    let (code, _, stderr) = run(
        &[
            "batch", "in", "--out", "out", "--static", "1:9.5", "-j", "2",
        ],
        d,
    );
    assert_eq!(code, 1, "one recording fails: {stderr}");
    assert!(
        stderr.contains("broken") && stderr.contains("missing column"),
        "{stderr}"
    );
    let summary = std::fs::read_to_string(d.join("out/summary.csv")).unwrap();
    let mut rdr = csv::Reader::from_reader(summary.as_bytes());
    let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 4, "{summary}");
    let find = |name: &str| {
        rows.iter()
            .find(|r| &r[0] == name)
            .unwrap_or_else(|| panic!("no {name} in {summary}"))
            .clone()
    };
    assert_eq!(&find("broken")[1], "error");
    for name in ["subject1", "subject2/walk", "manifest"] {
        let r = find(name);
        assert_eq!(&r[1], "ok", "{summary}");
        let knee_rms: f64 = r[5].parse().unwrap();
        assert!(knee_rms < 2.0, "{name}: knee RMS {knee_rms}");
        assert!(d.join("out").join(name).join("knee.csv").is_file());
    }
    assert_eq!(&find("manifest")[4], "paper");
    assert!(
        d.join("out/subject1/report.json").is_file(),
        "decode report of the raw logs"
    );
    // A recording through `kneel batch` and through `kneel angle`: the same knee angle, byte
    // for byte.
    let (code, _, stderr) = run(
        &[
            "angle",
            "--thigh",
            "in/subject2/walk/thigh.csv",
            "--shank",
            "in/subject2/walk/shank.csv",
            "--static",
            "1:9.5",
            "-o",
            "alone.csv",
            "-q",
        ],
        d,
    );
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        std::fs::read(d.join("alone.csv")).unwrap(),
        std::fs::read(d.join("out/subject2/walk/knee.csv")).unwrap(),
        "kneel batch and kneel angle disagree"
    );
    // The batch's gait cycles are those of `kneel gait` on its outputs (the knee CSV rounds the
    // angle to 4 decimals, so the strides' angles agree to that).
    for f in ["strides.csv", "cycles.csv", "gait.json"] {
        assert!(d.join("out/subject2/walk").join(f).is_file(), "batch wrote no {f}");
    }
    ok(&["gait", "--knee", "alone.csv", "--shank", "in/subject2/walk/shank.csv", "--calib", "out/subject2/walk/calib.json", "-o", "strides_alone.csv", "-q"], d);
    let rows = |p: &str| -> Vec<Vec<f64>> {
        std::fs::read_to_string(d.join(p)).unwrap().lines().skip(1).map(|l| l.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect()).collect()
    };
    let (batch, alone) = (rows("out/subject2/walk/strides.csv"), rows("strides_alone.csv"));
    assert!(!batch.is_empty() && batch.len() == alone.len(), "{} vs {} strides", batch.len(), alone.len());
    for (b, a) in batch.iter().zip(&alone) {
        assert_eq!(b[..5], a[..5], "the same contacts");
        assert!(b.iter().zip(a).all(|(x, y)| (x - y).abs() < 2e-3 || (x.is_nan() && y.is_nan())), "{b:?} vs {a:?}");
    }
}

#[test]
fn config_bench_help_version_and_broken_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let toml = ok(&["config"], d);
    assert!(toml.contains("[ekf]") && toml.contains("gravity_m_s2"));
    std::fs::write(d.join("p.toml"), &toml).unwrap();
    let again = ok(
        &[
            "config",
            "--config",
            "p.toml",
            "--set",
            "ekf.gravity_m_s2=9.81",
        ],
        d,
    );
    assert!(again.contains("gravity_m_s2 = 9.81"), "{again}");

    let bench = ok(
        &[
            "bench",
            "--json",
            "--seconds",
            "5",
            "--min-time-s",
            "0",
            "-q",
        ],
        d,
    );
    let b: serde_json::Value = serde_json::from_str(&bench).unwrap();
    let stages = b["stages"].as_array().unwrap();
    assert!(stages.len() >= 5);
    assert!(
        stages
            .iter()
            .all(|s| s["samples_per_s"].as_f64().unwrap() > 0.0)
    );

    let version = ok(&["--version"], d);
    assert!(version.starts_with("kneel "), "{version}");
    for (sub, words) in [
        ("incline", &["rad/s", "m/s²", "roll_deg"][..]),
        ("decode", &["report.json", "IMUL"]),
        ("angle", &["--calib", "--static", "knee_deg"]),
        ("calibrate", &["hinge_thigh", "--static"]),
        ("eval", &["--by", "RMS"]),
        ("plot", &[".png", ".svg"]),
        ("simulate", &["truth.csv", "--format"]),
        ("batch", &["summary.csv", "kneel.toml"]),
        ("bench", &["samples/s"]),
        ("demo", &["Table-2"]),
        ("config", &["TOML"]),
    ] {
        let help = ok(&[sub, "--help"], d);
        for w in words {
            assert!(
                help.contains(w),
                "`kneel {sub} --help` does not mention {w}:\n{help}"
            );
        }
    }

    // `kneel incline x.csv -o - | head`: the reader goes away; kneel ends quietly with 0.
    let sim = simulate(d, "sim", "csv", 7);
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_kneel"))
        .args([
            "incline",
            sim.join("thigh.csv").to_str().unwrap(),
            "-o",
            "-",
            "-q",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn kneel");
    let mut head = [0u8; 64];
    child.stdout.take().unwrap().read_exact(&mut head).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(head.starts_with(b"t,roll_deg"));
    assert_eq!(
        out.status.code(),
        Some(0),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn outputs_do_not_depend_on_the_number_of_threads() {
    // One to four threads: the units' files, decoders and filters side by side, a smoother's
    // two filters at once. The same bytes out.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let csv = simulate(d, "csv", "csv", 31);
    let imul = simulate(d, "imul", "imul", 32);
    let (th, sh) = (csv.join("thigh.csv"), csv.join("shank.csv"));
    let (ti, si) = (imul.join("thigh.imul"), imul.join("shank.imul"));
    let p = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let jobs: Vec<(&str, Vec<String>)> = vec![
        ("incline.csv", vec!["incline".into(), p(&th), "--smooth".into(), "-o".into()]),
        ("knee.csv", vec!["angle".into(), "--thigh".into(), p(&th), "--shank".into(), p(&sh), "--static".into(), "1:9.5".into(), "-o".into()]),
        ("knee_raw.csv", vec!["angle".into(), "--thigh".into(), p(&ti), "--shank".into(), p(&si), "--static".into(), "1:9.5".into(), "-o".into()]),
    ];
    let mut first: Vec<Vec<u8>> = Vec::new();
    for threads in ["1", "2", "4"] {
        let mut these = Vec::new();
        for (name, args) in &jobs {
            let out = d.join(format!("{threads}_{name}"));
            let mut all = args.clone();
            all.extend([p(&out), "-q".into()]);
            let o = common::kneel().env("RAYON_NUM_THREADS", threads).args(&all).current_dir(d).output().unwrap();
            assert!(o.status.success(), "{all:?}: {}", String::from_utf8_lossy(&o.stderr));
            these.push(std::fs::read(&out).unwrap());
        }
        let dec = d.join(format!("dec{threads}"));
        let o = common::kneel()
            .env("RAYON_NUM_THREADS", threads)
            .args(["decode", &p(&ti), &p(&si), "--out", &p(&dec), "-q"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for f in ["THIGH.csv", "SHANK.csv", "report.json"] {
            these.push(std::fs::read(dec.join(f)).unwrap());
        }
        if first.is_empty() {
            first = these;
        } else {
            assert!(first == these, "{threads} threads: outputs differ from one thread's");
        }
    }
}

#[test]
fn csvs_with_their_own_column_names_read_with_columns() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "csv", 5);
    // The simulated CSVs as a device's export: other names, the time column last.
    let map = "t=Time,gx=Gyr_X,gy=Gyr_Y,gz=Gyr_Z,ax=Acc_X,ay=Acc_Y,az=Acc_Z,flags=Status";
    for unit in ["thigh", "shank"] {
        let text = std::fs::read_to_string(sim.join(format!("{unit}.csv"))).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,gx,gy,gz,ax,ay,az,flags"));
        let mut out = String::from("Gyr_X,Gyr_Y,Gyr_Z,Acc_X,Acc_Y,Acc_Z,Status,Time\n");
        for l in lines {
            let (t, rest) = l.split_once(',').unwrap();
            out.push_str(&format!("{rest},{t}\n"));
        }
        std::fs::write(d.join(format!("{unit}_export.csv")), out).unwrap();
    }
    let s = |n: &str| sim.join(n).to_str().unwrap().to_string();
    let angle = |thigh: &str, shank: &str, out: &str, extra: &[&str]| {
        let mut args = vec!["angle", "--thigh", thigh, "--shank", shank, "--static", "1:9.5", "-o", out, "-q"];
        args.extend_from_slice(extra);
        ok(&args, d);
        std::fs::read(d.join(out)).unwrap()
    };
    let standard = angle(&s("thigh.csv"), &s("shank.csv"), "a.csv", &[]);
    let mapped = angle("thigh_export.csv", "shank_export.csv", "b.csv", &["--columns", map]);
    assert_eq!(standard, mapped, "the export read through --columns gives the same knee angle");
    // Without the map, the error says which column is missing and how to name it.
    let (code, _, stderr) = run(&["incline", "thigh_export.csv", "-o", "i.csv"], d);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("thigh_export.csv") && stderr.contains("missing column `t`") && stderr.contains("column map"), "{stderr}");
    // A map that cannot be meant is a usage error naming the option.
    let (code, _, stderr) = run(&["incline", "thigh_export.csv", "-o", "i.csv", "--columns", "gx=Gyr_X,gq=Gyr_Y"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--columns") && stderr.contains("unknown column `gq`"), "{stderr}");
    assert!(!d.join("i.csv").exists());
}

#[test]
fn static_auto_finds_the_standing_window_and_refuses_a_pose_that_is_not_standing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "csv", 7);
    let s = |n: &str| sim.join(n).to_str().unwrap().to_string();
    let (code, _, stderr) = run(&["calibrate", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "auto", "-o", "auto.json", "--quality", "auto_quality.json"], d);
    assert_eq!(code, 0, "{stderr}");
    let q = json(&d.join("auto_quality.json"));
    assert_eq!(q["static_asked"], "auto");
    assert!(q["not_standing"].is_null(), "{q}");
    assert!(q["thigh_tilt_deg"].as_f64().unwrap() < 30.0 && q["knee_p1_deg"].as_f64().unwrap().abs() < 5.0, "{q}");
    // The protocol stands for its first 10 s.
    let found = stderr.lines().find_map(|l| l.strip_prefix("standing window found: ")).unwrap_or_else(|| panic!("{stderr}"));
    let (a, b) = found.split_once(" s").unwrap().0.split_once("..").unwrap();
    let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
    assert!(a >= 0.0 && b <= 10.0 && b - a >= 8.0, "{found}");
    let w = &q["static_window_s"];
    assert!((w[0].as_f64().unwrap() - a).abs() < 0.006 && (w[1].as_f64().unwrap() - b).abs() < 0.006, "{q} vs {found}");
    assert!(!stderr.contains("warning"), "{stderr}");
    ok(&["calibrate", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "1:9.5", "-o", "manual.json", "-q"], d);
    let (auto, manual) = (json(&d.join("auto.json")), json(&d.join("manual.json")));
    for axis in ["hinge_thigh", "hinge_shank"] {
        let e = common::angle_deg(&auto[axis], &manual[axis]);
        assert!(e < 0.5, "{axis}: {e}°");
    }
    // The knee angle with it, against the truth; and the same through a manifest's "auto".
    ok(&["angle", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "auto", "-o", "knee.csv", "-q"], d);
    ok(&["eval", "--estimate", "knee.csv", "--reference", &s("truth.csv"), "--json", "eval.json", "-q"], d);
    let r = rms(&json(&d.join("eval.json")), "all");
    assert!(r < 1.0, "knee RMS {r}°");
    std::fs::create_dir_all(d.join("in/rec")).unwrap();
    std::fs::create_dir_all(d.join("in/bad")).unwrap();
    for dir in ["rec", "bad"] {
        for unit in ["thigh", "shank"] {
            std::fs::copy(sim.join(format!("{unit}.csv")), d.join(format!("in/{dir}/{unit}.csv"))).unwrap();
        }
    }
    std::fs::write(d.join("in/rec/kneel.toml"), "thigh = \"thigh.csv\"\nshank = \"shank.csv\"\nstatic = \"auto\"\n").unwrap();
    std::fs::write(d.join("in/bad/kneel.toml"), "thigh = \"thigh.csv\"\nshank = \"shank.csv\"\nstatic = \"sometimes\"\n").unwrap();
    let (code, _, stderr) = run(&["batch", "in", "--out", "out", "-q"], d);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("bad") && stderr.contains("static = \"sometimes\"") && stderr.contains("\"auto\""), "{stderr}");
    assert_eq!(std::fs::read(d.join("knee.csv")).unwrap(), std::fs::read(d.join("out/rec/knee.csv")).unwrap());
    // The batch's quality report says which window it found; a re-run on a calibration file
    // leaves none behind.
    let q = json(&d.join("out/rec/calib_quality.json"));
    assert_eq!(q["static_asked"], "auto");
    assert!(q["not_standing"].is_null() && q["static_window_s"][1].as_f64().unwrap() <= 10.0, "{q}");
    let auto_calib = d.join("auto.json");
    std::fs::write(d.join("in/rec/kneel.toml"), format!("thigh = \"thigh.csv\"\nshank = \"shank.csv\"\ncalib = {:?}\n", auto_calib.to_str().unwrap())).unwrap();
    std::fs::remove_dir_all(d.join("in/bad")).unwrap();
    let (code, _, stderr) = run(&["batch", "in", "--out", "out", "-q", "--force"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(d.join("out/rec/knee.csv").is_file() && !d.join("out/rec/calib_quality.json").exists());

    // The same recording seated for its first 10 s: the thigh turned 90° about the hinge
    // (horizontal), the shank as it was. By hand it calibrates, with a warning; `auto` finds no
    // standing window and says why.
    let calib = json(&sim.join("calibration.json"));
    common::turn_rows(&sim.join("thigh.csv"), &d.join("seated_thigh.csv"), common::vec3(&calib["hinge_thigh"]), 90.0, |t| t < 10.0);
    let (code, _, stderr) = run(&["angle", "--thigh", "seated_thigh.csv", "--shank", &s("shank.csv"), "--static", "1:9.5", "-o", "seated_knee.csv", "--quality", "seated_quality.json"], d);
    assert_eq!(code, 0, "{stderr}");
    let q = json(&d.join("seated_quality.json"));
    assert_eq!(q["static_asked"], "1:9.5");
    assert!(q["not_standing"].as_str().unwrap().contains("the thigh is"), "{q}");
    assert!(q["thigh_tilt_deg"].as_f64().unwrap() > 60.0, "{q}");
    let (code, _, stderr) = run(&["calibrate", "--thigh", "seated_thigh.csv", "--shank", &s("shank.csv"), "--static", "1:9.5", "-o", "seated.json"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("warning") && stderr.contains("may not be standing") && stderr.contains("the thigh is"), "{stderr}");
    let (code, _, stderr) = run(&["calibrate", "--thigh", "seated_thigh.csv", "--shank", &s("shank.csv"), "--static", "auto", "-o", "seated_auto.json"], d);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("no standing window found") && stderr.contains("not standing"), "{stderr}");
    assert!(!d.join("seated_auto.json").exists());
    // Two outputs in one file, and a quality report with a calibration file, are usage errors.
    let (code, _, stderr) = run(&["calibrate", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "auto", "-o", "same.json", "--quality", "same.json"], d);
    assert!(code == 2 && stderr.contains("-o and --quality both name same.json"), "{stderr}");
    let (code, _, stderr) = run(&["angle", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "auto", "-o", "k2.csv", "--save-calib", "k2.csv"], d);
    assert!(code == 2 && stderr.contains("-o and --save-calib both name k2.csv"), "{stderr}");
    let (code, _, stderr) = run(&["angle", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--calib", "auto.json", "-o", "k3.csv", "--quality", "q3.json"], d);
    assert!(code == 2 && stderr.contains("--quality"), "{stderr}");
    assert!(!d.join("same.json").exists() && !d.join("k2.csv").exists() && !d.join("k3.csv").exists() && !d.join("q3.json").exists());
    // A window that is neither a range nor `auto` is a usage error that names both.
    let (code, _, stderr) = run(&["calibrate", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "standing", "-o", "x.json"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--static") && stderr.contains("auto"), "{stderr}");
}

/// `kneel check` (and `kneel angle`, which runs the same check) finds a unit turned on its
/// segment part-way through, and is quiet on the recording as it was.
#[test]
fn check_finds_a_unit_that_turned_on_its_segment() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["simulate", "--out", "sim", "--speeds", "1,2", "--segment-s", "30", "--seed", "4", "--random-mountings", "-q"], d);
    let window = ["--set", "calibrate.mounting_window_s=15"];
    let check = |shank: &str, out: &str| {
        // Calibrated on the movement before the turn (the default, all the movement after the
        // standing window, would take in both poses).
        let mut args = vec!["check", "--thigh", "sim/thigh.csv", "--shank", shank, "--static", "1:9.5", "--functional", "10:40", "-o", out];
        args.extend(window);
        run(&args, d)
    };
    let (code, stdout, stderr) = check("sim/shank.csv", "as_recorded.json");
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    assert!(stderr.contains("mounting: hinge axes within"), "{stderr}");
    // A table row per window: 70 s in 15-s windows.
    assert!(stdout.starts_with("window_s") && stdout.contains("\n60.0..70.0 "), "{stdout}");
    let r = json(&d.join("as_recorded.json"));
    assert_eq!(r["windows"].as_array().unwrap().len(), 5, "{r}");
    assert_eq!(r["warnings"].as_array().unwrap().len(), 0, "{r}");

    // The shank unit turned by 10° about a line across its hinge axis from 40 s on.
    let h = common::vec3(&json(&d.join("sim/calibration.json"))["hinge_shank"]);
    let a = if h[0].abs() < 0.6 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let k = [h[1] * a[2] - h[2] * a[1], h[2] * a[0] - h[0] * a[2], h[0] * a[1] - h[1] * a[0]];
    let n = k.iter().map(|x| x * x).sum::<f64>().sqrt();
    // The unit's frame turned by R reads Rᵀ·v: −10° about the line.
    common::turn_rows(&d.join("sim/shank.csv"), &d.join("turned_shank.csv"), k.map(|x| x / n), -10.0, |t| t >= 40.0);
    let (code, _, stderr) = check("turned_shank.csv", "turned.json");
    assert_eq!(code, 0, "{stderr}");
    let warnings: Vec<&str> = stderr.lines().filter(|l| l.starts_with("warning")).collect();
    assert_eq!(warnings.len(), 1, "{stderr}");
    assert!(warnings[0].contains("the shank unit may have moved on its segment"), "{stderr}");
    let r = json(&d.join("turned.json"));
    assert_eq!(r["warnings"].as_array().unwrap().len(), 1, "{r}");
    let windows = r["windows"].as_array().unwrap();
    // The first window stands for 10 of its 15 s: too little movement to fit.
    assert!(windows[0]["axis_change_deg"].is_null() && windows[0]["skipped"].as_str().unwrap().contains("the knee moves in"), "{r}");
    for w in &windows[1..] {
        let (start, change) = (w["window_s"][0].as_f64().unwrap(), w["axis_change_deg"][1].as_f64().unwrap());
        if start >= 45.0 {
            assert!((change - 10.0).abs() < 1.5, "{w}");
        } else if start < 30.0 {
            assert!(change < 1.5, "{w}");
        }
    }
    // `kneel angle` checks as it goes: the same warning, the knee CSV written all the same.
    let mut args = vec!["angle", "--thigh", "sim/thigh.csv", "--shank", "turned_shank.csv", "--static", "1:9.5", "--functional", "10:40", "-o", "knee.csv"];
    args.extend(window);
    let (code, _, stderr) = run(&args, d);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.lines().any(|l| l.starts_with("warning") && l.contains("the shank unit may have moved")), "{stderr}");
    assert!(d.join("knee.csv").is_file());
    // The report alone on stdout with `-o -`.
    let mut args = vec!["check", "--thigh", "sim/thigh.csv", "--shank", "turned_shank.csv", "--calib", "sim/calibration.json", "-o", "-", "-q"];
    args.extend(window);
    let (code, stdout, stderr) = run(&args, d);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    assert_eq!(v["warnings"].as_array().unwrap().len(), 1, "{v}");
    // `kneel batch` writes the report per recording, says so, and puts the warning in the
    // summary's message.
    for (rec, shank) in [("fine", "sim/shank.csv"), ("turned", "turned_shank.csv")] {
        std::fs::create_dir_all(d.join("in").join(rec)).unwrap();
        std::fs::copy(d.join("sim/thigh.csv"), d.join("in").join(rec).join("thigh.csv")).unwrap();
        std::fs::copy(d.join(shank), d.join("in").join(rec).join("shank.csv")).unwrap();
        std::fs::write(d.join("in").join(rec).join("kneel.toml"), "thigh = \"thigh.csv\"\nshank = \"shank.csv\"\nstatic = [1.0, 9.5]\nfunctional = [10.0, 40.0]\n").unwrap();
    }
    let mut args = vec!["batch", "in", "--out", "out"];
    args.extend(window);
    let (code, _, stderr) = run(&args, d);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("warning: turned: the shank unit may have moved") && !stderr.contains("fine: "), "{stderr}");
    for rec in ["fine", "turned"] {
        assert_eq!(json(&d.join("out").join(rec).join("mounting.json"))["warnings"].as_array().unwrap().len(), usize::from(rec == "turned"));
    }
    let summary = std::fs::read_to_string(d.join("out/summary.csv")).unwrap();
    let line = |rec: &str| summary.lines().find(|l| l.starts_with(rec)).unwrap_or_else(|| panic!("{summary}")).to_string();
    assert!(line("turned,ok,").contains("the shank unit may have moved"), "{summary}");
    assert!(line("fine,ok,").ends_with(','), "{summary}");
}

/// `kneel simulate --slip` makes a recording whose unit turns on its segment; `kneel check`
/// finds it; bad slips are usage errors that say what was expected.
#[test]
fn simulate_slip_makes_what_check_finds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["simulate", "--out", "sim", "--speeds", "1,2", "--segment-s", "30", "--seed", "3", "--slip", "thigh:45:12:x", "-q"], d);
    let cfg = json(&d.join("sim/config.json"));
    assert_eq!(cfg["thigh"]["slip"]["angle_deg"], 12.0, "{cfg}");
    assert!(cfg["shank"]["slip"].is_null(), "{cfg}");
    let (code, _, stderr) = run(&["check", "--thigh", "sim/thigh.csv", "--shank", "sim/shank.csv", "--static", "1:9.5", "--functional", "10:40", "--set", "calibrate.mounting_window_s=15", "-o", "check.json"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("warning: the thigh unit may have moved on its segment") && !stderr.contains("the shank unit"), "{stderr}");
    // The report drawn: each window's axis change against the limit.
    ok(&["plot", "check.json", "-o", "check.svg", "-q"], d);
    let svg = std::fs::read_to_string(d.join("check.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("thigh") && svg.contains("limit"), "{}", &svg[..svg.len().min(300)]);
    let (code, _, stderr) = run(&["plot", "check.json", "--reference", "sim/truth.csv", "-o", "x.png"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("drawn alone"), "{stderr}");
    std::fs::write(d.join("other.json"), "{\"rows\": []}").unwrap();
    let (code, _, stderr) = run(&["plot", "other.json", "-o", "x.png"], d);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("other.json") && stderr.contains("not a mounting report"), "{stderr}");
    assert!(!d.join("x.png").exists());
    for (bad, says) in [
        ("knee:10:5", "`thigh` or `shank`"),
        ("shank:ten:5", "a time in seconds"),
        ("shank:10:5:w", "x, y or z"),
        ("shank:10", "UNIT:AT:DEG"),
    ] {
        let (code, _, stderr) = run(&["simulate", "--out", "bad", "--slip", bad], d);
        assert_eq!(code, 2, "{bad}: {stderr}");
        assert!(stderr.contains(says), "{bad}: {stderr}");
    }
    let (code, _, stderr) = run(&["simulate", "--out", "bad", "--slip", "shank:10:5", "--slip", "shank:20:5"], d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("one slip per unit"), "{stderr}");
    let (code, _, stderr) = run(&["simulate", "--out", "bad", "--slip", "shank:10:500"], d);
    assert_ne!(code, 0, "{stderr}");
    assert!(stderr.contains("shank.slip.angle_deg"), "{stderr}");
    assert!(!d.join("bad").exists());
}

/// `kneel angle` with several `--static` windows calibrates again part-way through: after a
/// unit was turned while the subject stood, each part's angle is as good as a recording without
/// the turn, and the check is quiet on each part.
#[test]
fn angle_calibrates_again_at_each_static_window() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Standing 10 s, 2 mph to 40 s, standing to 70 s (the shank unit twisted by 10° at 42 s),
    // 3 mph to 100 s.
    ok(&["simulate", "--out", "sim", "--speeds", "2,0,3", "--segment-s", "30", "--seed", "2", "--random-mountings", "--slip", "shank:42:10", "-q"], d);
    let base = ["angle", "--thigh", "sim/thigh.csv", "--shank", "sim/shank.csv"];
    let with = |extra: &[&str]| -> Vec<String> { base.iter().chain(extra).map(|s| s.to_string()).collect() };
    let args = with(&["--static", "1:9.5", "-o", "one.csv"]);
    let (code, _, stderr) = run(&args.iter().map(String::as_str).collect::<Vec<_>>(), d);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("warning: the shank unit may have moved"), "{stderr}");
    // The check offers the standing pose after the twist; calibrated there too, it is quiet.
    let hint = stderr.lines().find(|l| l.contains("to calibrate again there")).unwrap_or_else(|| panic!("{stderr}"));
    let offered = hint.split("--static A:B --static ").nth(1).and_then(|r| r.split(')').next()).unwrap();
    let (a, b) = offered.split_once(':').unwrap();
    let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
    assert!((42.5..45.0).contains(&a) && (68.0..70.0).contains(&b), "{hint}");
    let args = with(&["--static", "1:9.5", "--static", offered, "-o", "offered.csv"]);
    let (code, _, stderr) = run(&args.iter().map(String::as_str).collect::<Vec<_>>(), d);
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("warning"), "{offered}: {stderr}");
    // `kneel check` checks each part on its own calibration, a report each.
    let check = ["check", "--thigh", "sim/thigh.csv", "--shank", "sim/shank.csv", "--static", "1:9.5", "--static", offered];
    let (code, stdout, stderr) = run(&[&check[..], &["-o", "parts.json"]].concat(), d);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("calibration 1 of 2: 0.00..") && stdout.contains("calibration 2 of 2: "), "{stdout}");
    for f in ["parts.json", "parts_2.json"] {
        let r = json(&d.join(f));
        assert!(r["warnings"].as_array().unwrap().is_empty() && r["recalibrate_s"].is_null(), "{f}: {r}");
    }
    assert!(json(&d.join("parts_2.json"))["standing"][0]["window_s"][0].as_f64().unwrap() >= a, "the second part's poses are its own");
    let (code, _, stderr) = run(&[&check[..], &["-o", "-"]].concat(), d);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("each part has its own report"), "{stderr}");
    let args = with(&["--static", "1:9.5", "--static", "43:69", "-o", "two.csv"]);
    let (code, _, stderr) = run(&args.iter().map(String::as_str).collect::<Vec<_>>(), d);
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    assert!(stderr.contains("calibration 2 of 2: samples 4300..10000") && stderr.contains("mounting (calibration 2 of 2)"), "{stderr}");
    for (name, worst) in [("one", 0.3), ("two", 0.3)] {
        ok(&["eval", "--estimate", &format!("{name}.csv"), "--reference", "sim/truth.csv", "--by", "speed_mph", "--json", &format!("{name}.json"), "-q"], d);
        let e = json(&d.join(format!("{name}.json")));
        let (r2, r3) = (rms(&e, "2"), rms(&e, "3"));
        if name == "two" {
            assert!(r2 < worst && r3 < worst, "{name}: {r2:.3}° / {r3:.3}°");
        } else {
            // One calibration over both poses fits neither.
            assert!(r2 > worst && r3 > worst, "{name}: {r2:.3}° / {r3:.3}°");
        }
    }
    let lines = |f: &str| std::fs::read_to_string(d.join(f)).unwrap().lines().count();
    assert_eq!(lines("two.csv"), lines("one.csv"));
    // What does not go with several windows.
    for (extra, says) in [
        (&["--static", "1:9.5", "--static", "5:20"][..], "follow one another"),
        (&["--static", "auto", "--static", "43:69"], "one standing window"),
        (&["--static", "1:9.5", "--static", "43:69", "--save-calib", "c.json"], "write one calibration"),
        (&["--static", "1:9.5", "--static", "43:69", "--functional", "10:40"], "one movement window per standing window"),
        (&["--static", "1:9.5", "--functional", "10:40", "--functional", "50:60"], "one movement window per standing window"),
    ] {
        let mut args = with(extra);
        args.extend(["-o".into(), "x.csv".into()]);
        let (code, _, stderr) = run(&args.iter().map(String::as_str).collect::<Vec<_>>(), d);
        assert_eq!(code, 2, "{extra:?}: {stderr}");
        assert!(stderr.contains(says), "{extra:?}: {stderr}");
    }
    assert!(!d.join("x.csv").exists());
    // A batch takes several windows from a recording's manifest: the same knee angle as
    // `kneel angle`, a calibration, its quality and its check per window.
    std::fs::create_dir_all(d.join("in/r")).unwrap();
    for unit in ["thigh", "shank"] {
        std::fs::copy(d.join(format!("sim/{unit}.csv")), d.join(format!("in/r/{unit}.csv"))).unwrap();
    }
    let manifest = |statics: &str| format!("thigh = \"thigh.csv\"\nshank = \"shank.csv\"\nstatic = {statics}\n");
    std::fs::write(d.join("in/r/kneel.toml"), manifest("[[1.0, 9.5], [43.0, 69.0]]")).unwrap();
    let (code, _, stderr) = run(&["batch", "in", "--out", "out"], d);
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    let read = |f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(read("out/r/knee.csv"), read("two.csv"));
    let per_part = ["calib.json", "calib_2.json", "calib_quality.json", "calib_quality_2.json", "mounting.json", "mounting_2.json"];
    for f in per_part {
        assert!(d.join("out/r").join(f).is_file(), "{f}");
    }
    // Each part's calibration is `kneel calibrate`'s on its windows.
    ok(&["calibrate", "--thigh", "sim/thigh.csv", "--shank", "sim/shank.csv", "--static", "43:69", "--functional", "69:100", "-o", "c2.json", "-q"], d);
    assert_eq!(read("out/r/calib_2.json"), read("c2.json"));
    assert_ne!(read("out/r/calib.json"), read("c2.json"));
    assert_eq!(json(&d.join("out/r/calib_quality_2.json"))["static_asked"], "43:69");
    let second = json(&d.join("out/r/mounting_2.json"));
    assert!(second["windows"].as_array().unwrap().iter().all(|w| w["window_s"][0].as_f64().unwrap() >= 43.0), "{second}");
    // One window again (with --force): the second calibration's files go.
    std::fs::write(d.join("in/r/kneel.toml"), manifest("[1.0, 9.5]")).unwrap();
    let (code, _, stderr) = run(&["batch", "in", "--out", "out", "--force"], d);
    assert_eq!(code, 0, "{stderr}");
    // (One calibration over the twist: the check warns.)
    assert!(stderr.contains("warning: r: the shank unit may have moved"), "{stderr}");
    // And offers the standing pose that `kneel angle` offered, on stderr.
    let (oa, ob) = offered.split_once(':').unwrap();
    assert!(stderr.contains(&format!("warning: r: the subject stands still at {oa}..{ob} s after it")), "{stderr}");
    for f in per_part {
        assert_eq!(d.join("out/r").join(f).is_file(), !f.contains("_2"), "{f}");
    }
    // Windows out of order, or movement windows in another count, fail before any work.
    for (i, (statics, functional, says)) in [
        ("[[43.0, 69.0], [1.0, 9.5]]", "", "follow one another"),
        ("[[1.0, 9.5], [43.0, 69.0]]", "functional = [10.0, 40.0]\n", "one movement window per standing window"),
        ("[1.0, 9.5]", "functional = [[10.0, 40.0], [70.0, 90.0]]\n", "several movement windows go with as many standing windows"),
    ]
    .into_iter()
    .enumerate()
    {
        let bad = format!("bad{i}");
        std::fs::write(d.join("in/r/kneel.toml"), manifest(statics) + functional).unwrap();
        let (code, _, stderr) = run(&["batch", "in", "--out", &bad], d);
        assert_eq!(code, 1, "{statics}: {stderr}");
        assert!(stderr.contains("kneel.toml") && stderr.contains(says), "{statics}: {stderr}");
        assert!(!d.join(&bad).join("r").exists(), "{statics}");
    }
}

#[test]
fn units_without_a_common_sync_pulse_align_by_the_knees_motion() {
    // Two IMUL logs that saw no common pulse: the shank unit switched on 4.2 s before the
    // thigh unit, its clock 27 ppm off, and neither knows its start time. The same recording
    // with pulses gives the reference alignment.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (name, extra) in [("bare", Some("--no-sync")), ("pulsed", None)] {
        let mut args = vec!["simulate", "--out", name, "--format", "imul", "--seed", "5", "--speeds", "1,3,5", "--segment-s", "60", "-q"];
        args.extend(extra);
        ok(&args, d);
    }
    ok(&["decode", "pulsed/thigh.imul", "pulsed/shank.imul", "--out", "dp", "-q"], d);
    let (code, _, err) = run(&["decode", "bare/thigh.imul", "bare/shank.imul", "--out", "dm", "--align-by-motion"], d);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("bare/shank.imul: aligned to bare/thigh.imul by the knee's motion"), "{err}");
    let map = |p: &str| json(&d.join(p).join("report.json"))["units"][1]["clock_map"].clone();
    let (m, p) = (map("dm"), map("dp"));
    assert_eq!(m["method"], "motion");
    assert_eq!(p["method"], "edges_lsq");
    // t_ref = a·t + b: within 10 ms over the recording's 190 s.
    for t in [0.0, 190.0] {
        let at = |x: &serde_json::Value| x["a"].as_f64().unwrap() * t + x["b"].as_f64().unwrap();
        assert!((at(&m) - at(&p)).abs() < 0.010, "at {t} s: {m} against {p}");
    }
    // The knee against the truth: by the start times the units are 4.2 s apart and the angle
    // meaningless; by the motion it is within about a degree.
    let score = |knee: &str, flag: &str| {
        let (code, _, err) = run(&["angle", "--thigh", "bare/thigh.imul", "--shank", "bare/shank.imul", "--static", "1:9.5", flag, "-o", knee, "-q"], d);
        assert_eq!(code, 0, "{err}");
        ok(&["eval", "--estimate", knee, "--reference", "bare/truth.csv", "--json", &format!("{knee}.json"), "-q"], d);
        rms(&json(&d.join(format!("{knee}.json"))), "all")
    };
    let by_start = score("start.csv", "--align-by-start-time");
    let by_motion = score("motion.csv", "--align-by-motion");
    assert!(by_start > 10.0, "by start time {by_start}°");
    // Aligned by the start times, the warning says what else there is.
    let (code, _, err) = run(&["decode", "bare/thigh.imul", "bare/shank.imul", "--out", "ds", "--align-by-start-time"], d);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("start time") && err.contains("--align-by-motion aligns the shank to the thigh"), "{err}");
    assert!(by_motion < 1.2, "by motion {by_motion}°");
    // Units whose pulses match keep the pulses' alignment, and say so.
    let (code, _, err) = run(&["angle", "--thigh", "pulsed/thigh.imul", "--shank", "pulsed/shank.imul", "--static", "1:9.5", "--align-by-motion", "-o", "p1.csv"], d);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("its sync pulses match"), "{err}");
    ok(&["angle", "--thigh", "pulsed/thigh.imul", "--shank", "pulsed/shank.imul", "--static", "1:9.5", "-o", "p0.csv", "-q"], d);
    assert_eq!(std::fs::read(d.join("p1.csv")).unwrap(), std::fs::read(d.join("p0.csv")).unwrap());
    // Refusals that name what is wrong.
    let (code, _, err) = run(&["decode", "bare/thigh.imul", "--out", "one", "--align-by-motion"], d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--align-by-motion aligns two units") && err.contains("1 input given"), "{err}");
    let (code, _, err) = run(&["simulate", "--out", "c", "--no-sync"], d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--no-sync is for IMUL logs"), "{err}");
    let (code, _, err) = run(&["decode", "bare/thigh.imul", "bare/shank.imul", "--out", "x", "--align-by-motion", "--max-lag", "0"], d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--max-lag"), "{err}");
    // A lag beyond the search: the error names the unit and the option.
    let (code, _, err) = run(&["decode", "bare/thigh.imul", "bare/shank.imul", "--out", "y", "--align-by-motion", "--max-lag", "2"], d);
    assert_ne!(code, 0);
    assert!(err.contains("SHANK") && err.contains("bare/shank.imul") && err.contains("aligned by their motion"), "{err}");
    assert!(!d.join("y").join("report.json").exists());
}
