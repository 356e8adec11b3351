"""Parity with the Rust libraries: the same input through the Python package and through the
`py_reference` example (plain Rust, no Python) gives identical numbers. The inputs are IMU
CSVs, written with every digit, that both sides read."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Callable, Dict

import numpy as np
import pytest

import kneel

from conftest import data_dir, sim

Reference = Callable[..., None]


def read_columns(path: Path) -> Dict[str, np.ndarray]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    return {h: np.array([float(r[k]) if r[k] != "" else np.nan for r in body]) for k, h in enumerate(head)}


def assert_inclination_identical(inc: kneel.Inclination, ref: Dict[str, np.ndarray]) -> None:
    np.testing.assert_array_equal(inc.t_s, ref["t"])
    np.testing.assert_array_equal(inc.roll_deg, ref["roll_deg"])
    np.testing.assert_array_equal(inc.pitch_deg, ref["pitch_deg"])
    np.testing.assert_array_equal(inc.seq, ref["seq"])
    np.testing.assert_array_equal(inc.up, np.column_stack([ref["up_x"], ref["up_y"], ref["up_z"]]))
    np.testing.assert_array_equal(inc.sigma_deg, ref["sigma_deg"])
    np.testing.assert_array_equal(inc.flags, ref["flags"])
    np.testing.assert_array_equal(inc.gyro_bias_rad_s, np.column_stack([ref["bias_x"], ref["bias_y"], ref["bias_z"]]))


def test_incline_matches_rust_on_a_simulated_recording(reference: Reference, tmp_path: Path) -> None:
    s = sim(seed=11, speeds_mph=(2.0, 5.0), segment_s=15.0)
    imu = tmp_path / "shank.csv"
    s.shank.to_csv(imu)
    out = tmp_path / "incline.csv"
    reference("incline", imu, out)
    data = kneel.read_log(imu)
    assert_inclination_identical(data.incline(), read_columns(out))


def test_smoother_matches_rust(reference: Reference, tmp_path: Path) -> None:
    s = sim(seed=11, speeds_mph=(2.0, 5.0), segment_s=15.0)
    imu = tmp_path / "thigh.csv"
    s.thigh.to_csv(imu)
    out = tmp_path / "smooth.csv"
    reference("smooth", imu, out)
    assert_inclination_identical(kneel.read_log(imu).incline(smooth=True), read_columns(out))


def test_incline_matches_rust_with_a_parameter_file(reference: Reference, tmp_path: Path) -> None:
    s = sim(seed=11, speeds_mph=(2.0, 5.0), segment_s=15.0)
    imu = tmp_path / "thigh.csv"
    s.thigh.to_csv(imu)
    p = kneel.Params(accel_meas_std_m_s2=2.0, angle_integration="paper", rest_min_s=0.0)
    cfg = tmp_path / "params.toml"
    cfg.write_text(p.to_toml(), encoding="utf-8")
    out = tmp_path / "incline.csv"
    reference("incline", imu, out, cfg)
    data = kneel.read_log(imu)
    assert_inclination_identical(data.incline(p), read_columns(out))
    # ... and the parameters did change the result.
    assert not np.array_equal(data.incline().up, data.incline(p).up)


def test_incline_matches_rust_on_real_recordings(reference: Reference, tmp_path: Path) -> None:
    d = data_dir("broad")
    if d is None:
        return
    for f in sorted(d.glob("*.csv"))[:2]:
        out = tmp_path / (f.stem + ".incline.csv")
        reference("incline", f, out)
        data = kneel.read_log(f)
        assert_inclination_identical(data.incline(), read_columns(out))


@pytest.mark.parametrize("method", ["paper", "fused"])
def test_knee_matches_rust(reference: Reference, tmp_path: Path, method: str) -> None:
    s = sim(seed=11, speeds_mph=(2.0, 5.0), segment_s=15.0)
    th, sh = tmp_path / "thigh.csv", tmp_path / "shank.csv"
    s.thigh.to_csv(th)
    s.shank.to_csv(sh)
    out, cal = tmp_path / "knee.csv", tmp_path / "calib.json"
    reference("knee", th, sh, 1.0, 9.5, method, out, cal)
    knee = kneel.knee_angle(kneel.read_log(th), kneel.read_log(sh), static_s=(1.0, 9.5), method=method)  # type: ignore[arg-type]
    ref = read_columns(out)
    np.testing.assert_array_equal(knee.t_s, ref["t"])
    np.testing.assert_array_equal(knee.knee_deg, ref["knee_deg"])
    np.testing.assert_array_equal(knee.sigma_deg, ref["sigma_deg"])
    np.testing.assert_array_equal(knee.observability, ref["observability"])
    np.testing.assert_array_equal(knee.flags, ref["flags"])
    c = json.loads(cal.read_text(encoding="utf-8"))
    np.testing.assert_array_equal(knee.calibration.m12_0, np.array(c["m12_0"]))
    np.testing.assert_array_equal(knee.calibration.hinge_shank, np.array(c["hinge_shank"]))
    # calibrate() gives the same calibration as knee_angle(static_s=...).
    c2 = kneel.calibrate(kneel.read_log(th), kneel.read_log(sh), static_s=(1.0, 9.5))
    np.testing.assert_array_equal(c2.m12_0, knee.calibration.m12_0)


def test_simulate_matches_rust(reference: Reference, tmp_path: Path) -> None:
    reference("simulate", 5, 4.0, tmp_path)
    s = kneel.simulate(seed=5, segment_s=4.0)
    for imu, name in ((s.thigh, "thigh"), (s.shank, "shank")):
        ref = kneel.read_log(tmp_path / f"{name}.csv")
        np.testing.assert_array_equal(imu.t_s, ref.t_s)
        np.testing.assert_array_equal(imu.gyro_rad_s, ref.gyro_rad_s)
        np.testing.assert_array_equal(imu.accel_m_s2, ref.accel_m_s2)
        np.testing.assert_array_equal(imu.flags, ref.flags)


def test_streaming_ekf_matches_batch_incline() -> None:
    # Start mid-walk: the batch filter then starts from the first sample's accelerometer with
    # zero bias and the wider initial angle uncertainty of a start in motion, which the
    # streaming filter can be told to do.
    s = sim(seed=11, speeds_mph=(2.0, 5.0), segment_s=15.0).shank.window(14.0, 40.0)
    batch = s.incline()
    assert batch.flags[0] & kneel.EkfFlags.INIT
    e = kneel.Ekf()
    e.initialize(s.accel_m_s2[0], moving=True)
    first = e.step(0.0, tuple(s.gyro_rad_s[0]), tuple(s.accel_m_s2[0]))
    assert first.up == tuple(batch.up[0])
    head = e.run(s.gyro_rad_s[1:1000], s.accel_m_s2[1:1000], np.diff(s.t_s[:1000]))
    tail = e.run(s.gyro_rad_s[1000:], s.accel_m_s2[1000:], np.diff(s.t_s[999:]))
    up = np.vstack([np.array([first.up]), head["up"], tail["up"]])
    np.testing.assert_array_equal(up, batch.up)
    np.testing.assert_array_equal(np.concatenate([head["sigma_deg"], tail["sigma_deg"]]), batch.sigma_deg[1:])
    np.testing.assert_array_equal(np.concatenate([head["flags"], tail["flags"]]), batch.flags[1:])
    # Sample by sample gives the same as run().
    e2 = kneel.Ekf()
    e2.initialize(s.accel_m_s2[0], moving=True)
    e2.step(0.0, tuple(s.gyro_rad_s[0]), tuple(s.accel_m_s2[0]))
    for i in range(1, 300):
        o = e2.step(float(s.t_s[i] - s.t_s[i - 1]), tuple(s.gyro_rad_s[i]), tuple(s.accel_m_s2[i]))
        assert o.up == tuple(batch.up[i]) and o.flags == batch.flags[i]
