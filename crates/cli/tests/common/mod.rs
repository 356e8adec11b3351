//! Helpers for the end-to-end tests: run the built `kneel` binary, simulate short recordings.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use assert_cmd::Command;

/// The `kneel` binary of this package.
pub fn kneel() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_kneel"));
    c.env_remove("RUST_BACKTRACE");
    c
}

/// Run and return (exit code, stdout, stderr).
pub fn run(args: &[&str], cwd: &Path) -> (i32, String, String) {
    let out = kneel()
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run kneel");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Run, expect exit 0, return stdout.
pub fn ok(args: &[&str], cwd: &Path) -> String {
    let (code, stdout, stderr) = run(args, cwd);
    assert_eq!(
        code, 0,
        "kneel {args:?} exited {code}\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
    stdout
}

/// A short simulated protocol: standing 10 s, then 1 and 4 mph for 12 s each (3400 samples
/// per unit at 100 Hz), written by `kneel simulate` into `dir/name`.
pub fn simulate(dir: &Path, name: &str, format: &str, seed: u64) -> PathBuf {
    let out = dir.join(name);
    let seed = seed.to_string();
    ok(
        &[
            "simulate",
            "--out",
            out.to_str().unwrap(),
            "--speeds",
            "1,4",
            "--segment-s",
            "12",
            "--seed",
            &seed,
            "--format",
            format,
            "-q",
        ],
        dir,
    );
    out
}

/// Parse a JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .expect("valid JSON")
}

/// Angle between two 3-vectors, degrees.
pub fn angle_deg(a: &serde_json::Value, b: &serde_json::Value) -> f64 {
    let v =
        |x: &serde_json::Value| -> [f64; 3] { [0, 1, 2].map(|i| x[i].as_f64().expect("number")) };
    let (a, b) = (v(a), v(b));
    let dot: f64 = (0..3).map(|i| a[i] * b[i]).sum();
    let na = (0..3).map(|i| a[i] * a[i]).sum::<f64>().sqrt();
    let nb = (0..3).map(|i| b[i] * b[i]).sum::<f64>().sqrt();
    (dot / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The `rms_deg` of the row `group` in an eval JSON.
pub fn rms(score: &serde_json::Value, group: &str) -> f64 {
    score["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .find(|r| r["group"] == group)
        .unwrap_or_else(|| panic!("no row {group} in {score}"))["rms_deg"]
        .as_f64()
        .expect("rms")
}

/// Rewrite an IMU CSV (`t,gx,gy,gz,ax,ay,az,…`) into `dst` with the gyro and accelerometer of
/// the rows whose time passes `rows` turned by `angle_deg` about the unit `axis` (Rodrigues,
/// `v ↦ R·v`); every other cell as it was.
pub fn turn_rows(src: &Path, dst: &Path, axis: [f64; 3], angle_deg: f64, rows: impl Fn(f64) -> bool) {
    let (c, sn) = (angle_deg.to_radians().cos(), angle_deg.to_radians().sin());
    let h = axis;
    let turn = |v: [f64; 3]| -> [f64; 3] {
        let dot: f64 = (0..3).map(|i| h[i] * v[i]).sum();
        let cross = [h[1] * v[2] - h[2] * v[1], h[2] * v[0] - h[0] * v[2], h[0] * v[1] - h[1] * v[0]];
        [0, 1, 2].map(|i| v[i] * c + cross[i] * sn + h[i] * dot * (1.0 - c))
    };
    let text = std::fs::read_to_string(src).unwrap_or_else(|e| panic!("{}: {e}", src.display()));
    let mut out = String::new();
    for (k, line) in text.lines().enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        if k == 0 || !rows(cells[0].parse::<f64>().expect("a time")) {
            out += line;
        } else {
            let v: Vec<f64> = cells[1..7].iter().map(|x| x.parse().expect("a number")).collect();
            let (g, a) = (turn([v[0], v[1], v[2]]), turn([v[3], v[4], v[5]]));
            let row: Vec<String> = std::iter::once(cells[0].to_string())
                .chain(g.iter().chain(&a).map(|x| x.to_string()))
                .chain(cells[7..].iter().map(|x| x.to_string()))
                .collect();
            out += &row.join(",");
        }
        out.push('\n');
    }
    std::fs::write(dst, out).unwrap_or_else(|e| panic!("{}: {e}", dst.display()));
}

/// A 3-vector of a JSON array.
pub fn vec3(x: &serde_json::Value) -> [f64; 3] {
    [0, 1, 2].map(|i| x[i].as_f64().expect("number"))
}
