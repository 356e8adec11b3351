"""Real recordings from the shared data folder (skipped with a message when it is absent)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import kneel

from conftest import data_dir


def test_cwa_decodes_to_the_reference_values() -> None:
    d = data_dir("cwa")
    if d is None:
        return
    imu = kneel.read_log(d / "ax6_sample.cwa")
    with open(d / "ax6_reference.csv", newline="", encoding="utf-8") as f:
        r = csv.DictReader(f)
        rows = list(r)
    ref_acc = np.array([[float(x["ax_g"]), float(x["ay_g"]), float(x["az_g"])] for x in rows]) * 9.80665
    ref_gyr = np.radians(np.array([[float(x["gx_dps"]), float(x["gy_dps"]), float(x["gz_dps"])] for x in rows]))
    assert len(imu) == len(rows) == 10_360
    # The reference is printed with 6 decimals in g and 7 significant digits in °/s.
    np.testing.assert_allclose(imu.accel_m_s2, ref_acc, rtol=0, atol=5e-6)
    np.testing.assert_allclose(imu.gyro_rad_s, ref_gyr, rtol=1e-6, atol=1e-8)
    assert imu.report is not None and imu.report["format"] == "cwa"
    assert abs(imu.rate_hz - 98.39) < 0.5
    inc = imu.incline(gyro_range_dps=2000.0, accel_range_g=16.0)
    assert np.all(np.isfinite(inc.up))


def test_broad_inclination_accuracy() -> None:
    d = data_dir("broad")
    if d is None:
        return
    f = d / "01_undisturbed_slow_rotation_A.csv"
    imu = kneel.read_log(f)
    cols = np.genfromtxt(f, delimiter=",", names=True)
    up_true = np.column_stack([cols["up_x"], cols["up_y"], cols["up_z"]])
    movement = cols["movement"] == 1
    inc = imu.incline()
    ok = movement & np.all(np.isfinite(up_true), axis=1)
    c = np.linalg.norm(np.cross(inc.up[ok], up_true[ok]), axis=1)
    err = np.degrees(np.arctan2(c, np.sum(inc.up[ok] * up_true[ok], axis=1)))
    rms = float(np.sqrt(np.mean(err**2)))
    print(f"BROAD {f.stem}: inclination RMS {rms:.2f}° over {ok.sum()} samples")
    assert rms < 2.0


def test_accelerometer_only_log() -> None:
    d = data_dir("cwa")
    if d is None:
        return
    imu = kneel.read_log(d / "ax3_sample.cwa")
    assert len(imu) == 58_800 and np.isnan(imu.gyro_rad_s).all()
    inc = imu.incline(accel_range_g=16.0)
    # No gyro: every sample says so, and the accelerometer alone still gives finite inclinations.
    assert np.all(inc.flags & kneel.EkfFlags.GYRO_MISSING)
    assert np.all(np.isfinite(inc.up))
    # Two logs that never overlapped in time cannot be aligned: a DecodeError that says so.
    with pytest.raises(kneel.DecodeError, match="share no time"):
        kneel.read_logs([d / "ax6_sample.cwa", d / "ax3_sample.cwa"], align_by_start_time=True)
