//! The command line on real recordings from `../shared/data` (skipped when it is absent):
//! an Axivity AX6 log decoded against an established reader's values, and a BROAD trial's
//! inclination scored against its optical truth.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

mod common;

use std::path::PathBuf;

use common::{json, ok, rms};

fn data_dir() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    d.is_dir().then_some(d)
}

#[test]
fn ax6_log_decodes_to_the_reference_values() {
    let Some(data) = data_dir() else {
        eprintln!("SKIPPED: shared data not found at ../shared/data next to the repository");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let log = data.join("cwa/ax6_sample.cwa");
    ok(&["decode", log.to_str().unwrap(), "--out", "dec", "-q"], d);
    let csvs: Vec<PathBuf> = std::fs::read_dir(d.join("dec"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    assert_eq!(csvs.len(), 1, "{csvs:?}");
    let ours = std::fs::read_to_string(&csvs[0]).unwrap();
    let reference = std::fs::read_to_string(data.join("cwa/ax6_reference.csv")).unwrap();
    let ours: Vec<Vec<f64>> = ours
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let reference: Vec<Vec<f64>> = reference
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(ours.len(), reference.len());
    let (g, dps) = (9.80665, std::f64::consts::PI / 180.0);
    for (o, r) in ours.iter().zip(&reference) {
        // ours: t,gx,gy,gz,ax,ay,az,flags (SI); reference: time,ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps,temp
        for k in 0..3 {
            assert!(
                (o[4 + k] - r[1 + k] * g).abs() < 1e-4,
                "accel {o:?} vs {r:?}"
            );
            assert!(
                (o[1 + k] - r[4 + k] * dps).abs() < 1e-4,
                "gyro {o:?} vs {r:?}"
            );
        }
    }
}

#[test]
fn broad_trial_inclination_against_optical_truth() {
    let Some(data) = data_dir() else {
        eprintln!("SKIPPED: shared data not found at ../shared/data next to the repository");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let trial = data.join("broad/15_undisturbed_fast_translation_A.csv");
    let t = trial.to_str().unwrap();
    for (out, extra) in [("causal", None), ("smoothed", Some("--smooth"))] {
        let file = format!("{out}.csv");
        let mut args = vec!["incline", t, "-o", &file, "-q"];
        args.extend(extra);
        ok(&args, d);
        let e = format!("{out}.json");
        ok(
            &[
                "eval",
                "--estimate",
                &file,
                "--reference",
                t,
                "--by",
                "movement",
                "--json",
                &e,
                "-q",
            ],
            d,
        );
        let score = json(&d.join(&e));
        let r = rms(&score, "1");
        eprintln!(
            "BROAD fast translation, {out}: RMS inclination error {r:.3}° over the movement samples"
        );
        assert!(r > 0.0 && r < 3.0, "{out}: {r}°");
    }
}
