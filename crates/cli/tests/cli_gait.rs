//! `kneel gait` end to end: the strides found in the shank's gyro against those cut at the
//! simulator's true heel strikes from its true knee, the outputs' formats, and the errors.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use std::path::Path;

use common::{json, ok, run, simulate};

/// A CSV's header and rows of numbers.
fn table(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap_or(f64::NAN)).collect()).collect();
    (header, rows)
}

fn col(h: &[String], name: &str) -> usize {
    h.iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name} in {h:?}"))
}

#[test]
fn strides_from_the_shank_gyro_match_those_at_the_true_heel_strikes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "csv", 2);
    let s = |n: &str| sim.join(n).to_str().unwrap().to_string();
    ok(&["angle", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "1:9.5", "--save-calib", "calib.json", "-o", "knee.csv", "-q"], d);
    let stdout = ok(&["gait", "--knee", "knee.csv", "--shank", &s("shank.csv"), "--calib", "calib.json", "-o", "strides.csv", "--cycles", "cycles.csv", "--json", "gait.json"], d);
    assert!(stdout.contains("strides") && stdout.contains("peak flexion in swing"), "{stdout}");
    // The truth: the simulator's knee cut at its heel strikes.
    ok(&["gait", "--knee", &s("truth.csv"), "--contacts", &s("heel_strikes.csv"), "-o", "true.csv", "-q"], d);
    let (h, est) = table(&d.join("strides.csv"));
    let (ht, truth) = table(&d.join("true.csv"));
    assert_eq!(h, ht);
    assert_eq!(h.join(","), "stride,start_s,end_s,duration_s,cadence_spm,knee_contact_deg,stance_peak_deg,stance_peak_pct,stance_min_deg,stance_min_pct,swing_peak_deg,swing_peak_pct,rom_deg,swing_rate_rad_s");
    // 12 s at 1 mph and 12 s at 4 mph: about 7 and 13 strides, less the gait onset's and the
    // speed change's.
    assert!(truth.len() >= 15, "{} true strides", truth.len());
    let (start, dur, swing, rom) = (col(&h, "start_s"), col(&h, "duration_s"), col(&h, "swing_peak_deg"), col(&h, "rom_deg"));
    let mut matched = 0;
    for t in &truth {
        let Some(e) = est.iter().find(|e| (e[start] - t[start]).abs() < 0.06) else { continue };
        matched += 1;
        // The contact's offset from the heel strike depends on the speed (docs/knee.md): 10 ms
        // at a steady speed, more across the change from 1 to 4 mph at 22 s.
        let steady = t[start] + t[dur] < 21.0 || t[start] > 25.0;
        let tol = if steady { 0.01 } else { 0.04 };
        assert!((e[dur] - t[dur]).abs() < tol, "stride at {}: {} s vs {} s", t[start], e[dur], t[dur]);
        assert!((e[swing] - t[swing]).abs() < 1.5, "stride at {}: swing peak {}° vs {}°", t[start], e[swing], t[swing]);
        assert!((e[rom] - t[rom]).abs() < 1.5, "stride at {}: ROM {}° vs {}°", t[start], e[rom], t[rom]);
    }
    assert!(matched + 2 >= truth.len(), "{matched} of {} true strides found", truth.len());
    assert!(est.iter().all(|e| e[col(&h, "swing_rate_rad_s")] > 1.0));
    assert!(truth.iter().all(|t| t[col(&h, "swing_rate_rad_s")].is_nan()), "given contacts have no swing rate");
    // One row per stride, the knee at 0, 1, …, 100 % of it.
    let (hc, cycles) = table(&d.join("cycles.csv"));
    assert_eq!(cycles.len(), est.len());
    assert_eq!(&hc[..4], ["stride", "start_s", "duration_s", "p0"]);
    assert_eq!(hc.len(), 3 + 101);
    assert_eq!(hc.last().unwrap(), "p100");
    for (c, e) in cycles.iter().zip(&est) {
        assert!((c[3] - e[col(&h, "knee_contact_deg")]).abs() < 1e-3);
        let peak = c[3..].iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v));
        assert!(peak <= e[swing] + 1e-3 && peak > e[swing] - 2.0, "cycle peak {peak} vs {}", e[swing]);
    }
    let report = json(&d.join("gait.json"));
    assert_eq!(report["summary"]["strides"].as_u64().unwrap() as usize, est.len());
    assert_eq!(report["strides"].as_array().unwrap().len(), est.len());
    assert_eq!(report["summary"]["cycle_mean_deg"].as_array().unwrap().len(), 101);
    assert!(report["params"]["min_swing_rate_rad_s"].as_f64().unwrap() > 0.0);
    // The cycles drawn: every stride, the mean ± SD, and the truth's cut at its heel strikes.
    ok(&["gait", "--knee", &s("truth.csv"), "--contacts", &s("heel_strikes.csv"), "-o", "true2.csv", "--cycles", "true_cycles.csv", "-q"], d);
    ok(&["plot", "cycles.csv", "--reference", "true_cycles.csv", "-o", "cycles.svg", "-q"], d);
    let svg = std::fs::read_to_string(d.join("cycles.svg")).unwrap();
    assert!(svg.contains(&format!("strides ({})", est.len())) && svg.contains("reference mean ± SD") && svg.contains("gait cycle"), "{}", &svg[..svg.len().min(400)]);
    let (code, _, err) = run(&["plot", "cycles.csv", "--window", "0:10", "-o", "bad.svg"], d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--window") && !d.join("bad.svg").exists(), "{err}");
    // Only the 4-mph part.
    ok(&["gait", "--knee", "knee.csv", "--shank", &s("shank.csv"), "--calib", "calib.json", "--window", "24:", "-o", "fast.csv", "-q"], d);
    let (_, fast) = table(&d.join("fast.csv"));
    assert!(!fast.is_empty() && fast.len() < est.len());
    assert!(fast.iter().all(|e| e[start] >= 24.0 && e[dur] < 1.0), "{fast:?}");
    // A summary per window, then over all.
    let out = ok(&["gait", "--knee", "knee.csv", "--shank", &s("shank.csv"), "--calib", "calib.json", "--window", "11:21", "--window", "24:", "-o", "two.csv", "--json", "two.json"], d);
    assert!(out.contains("window 11:21: ") && out.contains("window 24:: ") && out.contains("all windows: "), "{out}");
    let two = json(&d.join("two.json"));
    let windows = two["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 2);
    let counts: Vec<u64> = windows.iter().map(|w| w["summary"]["strides"].as_u64().unwrap()).collect();
    assert_eq!(counts.iter().sum::<u64>(), two["summary"]["strides"].as_u64().unwrap(), "{counts:?}");
    assert_eq!(counts[1] as usize, fast.len());
    assert!(windows[0]["summary"]["duration_s"]["mean"].as_f64().unwrap() > 1.3, "1 mph strides");
    // The contacts timed by the landing's impact (the simulator's starts at the heel strike).
    ok(&["--set", "gait.contact=impact", "gait", "--knee", "knee.csv", "--shank", &s("shank.csv"), "--calib", "calib.json", "-o", "impact.csv", "--json", "impact.json", "-q"], d);
    let (_, by_impact) = table(&d.join("impact.csv"));
    let report = json(&d.join("impact.json"));
    let flags = report["events"]["contact_by_impact"].as_array().unwrap();
    assert!(flags.iter().filter(|f| f.as_bool() == Some(true)).count() + 2 >= flags.len(), "{flags:?}");
    let mut matched = 0;
    for t in &truth {
        if let Some(e) = by_impact.iter().find(|e| (e[start] - t[start]).abs() < 0.06) {
            assert!((e[start] - t[start]).abs() < 0.021, "impact contact {} vs heel strike {}", e[start], t[start]);
            matched += 1;
        }
    }
    assert!(matched + 2 >= truth.len(), "{matched} of {}", truth.len());
    // Parameters from the file: a stricter swing threshold leaves only the running strides.
    ok(&["--set", "gait.min_swing_rate_rad_s=6.5", "gait", "--knee", "knee.csv", "--shank", &s("shank.csv"), "--calib", "calib.json", "-o", "strict.csv", "-q"], d);
    let (_, strict) = table(&d.join("strict.csv"));
    assert!(!strict.is_empty() && strict.iter().all(|e| e[dur] < 1.0), "{strict:?}");
}

#[test]
fn gait_errors_name_what_is_wrong_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = simulate(d, "sim", "csv", 1);
    let s = |n: &str| sim.join(n).to_str().unwrap().to_string();
    ok(&["angle", "--thigh", &s("thigh.csv"), "--shank", &s("shank.csv"), "--static", "1:9.5", "--save-calib", "calib.json", "-o", "knee.csv", "-q"], d);
    let gait = |extra: &[&str]| {
        let mut args = vec!["gait", "--knee", "knee.csv", "-o", "out.csv"];
        args.extend_from_slice(extra);
        let r = run(&args, d);
        assert!(!d.join("out.csv").exists(), "{args:?} left out.csv: {r:?}");
        r
    };
    let shank = s("shank.csv");
    // Usage: where the contacts come from.
    let (code, _, err) = gait(&[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--shank") && err.contains("--contacts"), "{err}");
    let (code, _, err) = gait(&["--shank", &shank]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--calib"), "{err}");
    // Standing only: no swing.
    let (code, _, err) = gait(&["--shank", &shank, "--calib", "calib.json", "--window", "0:9"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("no strides found in 0:9") && err.contains("min_swing_rate_rad_s"), "{err}");
    // The hinge axis reversed: the stance's rate is taken for the swing, and the strides fail.
    let cal: serde_json::Value = json(&d.join("calib.json"));
    let mut flipped = cal.clone();
    flipped["hinge_shank"] = serde_json::json!(cal["hinge_shank"].as_array().unwrap().iter().map(|v| -v.as_f64().unwrap()).collect::<Vec<_>>());
    std::fs::write(d.join("flipped.json"), flipped.to_string()).unwrap();
    let (code, _, err) = run(&["gait", "--knee", "knee.csv", "--shank", &shank, "--calib", "flipped.json", "-o", "flipped.csv"], d);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning: the knee's largest flexion comes within 50–90 % of the cycle in") && err.contains("hinge axis"), "{err}");
    let (code, _, err) = run(&["gait", "--knee", "knee.csv", "--shank", &shank, "--calib", "calib.json", "-o", "good.csv"], d);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("largest flexion comes within"), "{err}");
    // Contacts out of order, named by file and line.
    std::fs::write(d.join("contacts.csv"), "t\n11.0\n12.1\n12.0\n").unwrap();
    let (code, _, err) = gait(&["--contacts", "contacts.csv"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("contacts.csv") && err.contains("line 4"), "{err}");
    // A knee CSV without knee_deg.
    std::fs::write(d.join("noknee.csv"), "t,angle\n0,1\n0.01,2\n").unwrap();
    let r = run(&["gait", "--knee", "noknee.csv", "--contacts", "contacts.csv", "-o", "out.csv"], d);
    assert_eq!(r.0, 1, "{r:?}");
    assert!(r.2.contains("noknee.csv") && r.2.contains("knee_deg"), "{}", r.2);
    // A shank CSV on another clock.
    let text = std::fs::read_to_string(&shank).unwrap();
    let moved: String = text
        .lines()
        .enumerate()
        .map(|(k, l)| {
            if k == 0 {
                return format!("{l}\n");
            }
            let (t, rest) = l.split_once(',').unwrap();
            format!("{},{rest}\n", t.parse::<f64>().unwrap() + 1000.0)
        })
        .collect();
    std::fs::write(d.join("moved.csv"), moved).unwrap();
    let (code, _, err) = gait(&["--shank", "moved.csv", "--calib", "calib.json"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("not on one time base") && err.contains("moved.csv"), "{err}");
    // A raw log alone is on its own clock.
    let imul = simulate(d, "imul", "imul", 1);
    let (code, _, err) = gait(&["--shank", imul.join("shank.imul").to_str().unwrap(), "--calib", "calib.json"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("shank.imul") && err.contains("own clock") && err.contains("kneel decode"), "{err}");
    // Parameters out of range or unknown.
    let r = run(&["--set", "gait.swing_fraction=2", "gait", "--knee", "knee.csv", "--shank", &shank, "--calib", "calib.json", "-o", "out.csv"], d);
    assert_eq!(r.0, 2, "{r:?}");
    assert!(r.2.contains("[gait]") && r.2.contains("swing_fraction"), "{}", r.2);
    let r = run(&["--set", "gait.swing_fractoin=0.4", "gait", "--knee", "knee.csv", "--shank", &shank, "--calib", "calib.json", "-o", "out.csv"], d);
    assert_eq!(r.0, 2, "{r:?}");
    assert!(r.2.contains("swing_fractoin"), "{}", r.2);
    assert!(!d.join("out.csv").exists());
}
