"""Errors: the right exception class, a message that names what was wrong, never a crash."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import kneel

G = 9.80665


def still(n: int = 100) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((n, 3)), np.tile([0.0, 0.0, G], (n, 1))


def test_hierarchy() -> None:
    for e in (kneel.DecodeError, kneel.CalibrationError, kneel.FilterError, kneel.ParameterError, kneel.SimulationError):
        assert issubclass(e, kneel.KneelError)
    assert issubclass(kneel.KneelError, Exception)
    assert kneel.KneelError.__module__ == "kneel"


@pytest.mark.parametrize(
    "gyr_shape,acc_shape,arg,found",
    [((10, 2), (10, 3), "gyr", "(10, 2)"), ((10, 3), (10,), "acc", "(10,)"), ((10, 3, 1), (10, 3), "gyr", "(10, 3, 1)"), ((3,), (3,), "gyr", "(3,)")],
)
def test_wrong_shapes_name_the_argument(gyr_shape: tuple, acc_shape: tuple, arg: str, found: str) -> None:
    with pytest.raises(ValueError) as e:
        kneel.incline(np.zeros(gyr_shape), np.ones(acc_shape), fs=100.0)
    assert arg in str(e.value) and found in str(e.value) and "(N, 3)" in str(e.value)


def test_length_mismatch_and_time_axis() -> None:
    g, a = still()
    with pytest.raises(ValueError, match="acc: expected 100 samples"):
        kneel.incline(g, a[:99], fs=100.0)
    with pytest.raises(ValueError, match="t: expected 100 samples"):
        kneel.incline(g, a, t=np.arange(99.0))
    t = np.arange(100.0)
    t[50] = t[49]
    with pytest.raises(ValueError, match="sample 50"):
        kneel.incline(g, a, t=t)
    with pytest.raises(ValueError, match="fs"):
        kneel.incline(g, a, fs=0.0)
    with pytest.raises(TypeError, match="fs"):
        kneel.incline(g, a)
    with pytest.raises(TypeError, match="not both"):
        kneel.incline(g, a, fs=1.0, t=t)


def test_wrong_dtype() -> None:
    g, a = still()
    with pytest.raises(TypeError, match="gyr: expected dtype float32 or float64, found int64"):
        kneel.incline(g.astype(np.int64), a, fs=100.0)
    with pytest.raises(TypeError, match="acc"):
        kneel.incline(g, [["a", "b", "c"]] * 100, fs=100.0)


def test_parameters() -> None:
    g, a = still()
    with pytest.raises(kneel.ParameterError, match="unknown field `acel_std_m_s2`"):
        kneel.incline(g, a, fs=100.0, acel_std_m_s2=1.0)
    with pytest.raises(kneel.ParameterError, match="gyro_meas_std_rad_s.*-1"):
        kneel.Params(gyro_meas_std_rad_s=-1.0)
    with pytest.raises(kneel.ParameterError, match="switch_threshold_deg"):
        kneel.Ekf(switch_threshold_deg=30.0)
    with pytest.raises(kneel.ParameterError, match="angle_integration"):
        kneel.Params(angle_integration="euler")  # type: ignore[arg-type]
    with pytest.raises(kneel.ParameterError, match="finite"):
        kneel.incline(g, a, fs=100.0, accel_std_m_s2=float("nan"))
    with pytest.raises(kneel.ParameterError, match="acel"):
        kneel.Params.from_toml("acel_std_m_s2 = 1.0\n")
    with pytest.raises(TypeError, match="unexpected keyword"):
        kneel.Params(nope=1.0)  # type: ignore[call-arg]


def test_filter_errors_and_bad_samples_do_not_crash() -> None:
    z = np.zeros((50, 3))
    with pytest.raises(kneel.FilterError, match="accelerometer"):
        kneel.incline(z, z, fs=100.0)
    # NaN, inf and huge values are data problems, handled per sample: finite output.
    g, a = still(300)
    g[10:20] = np.nan
    a[30:40, 1] = np.nan
    a[50] = np.inf
    g[60] = 1e300
    a[70] = [1e300, -1e300, 0.0]
    inc = kneel.incline(g, a, fs=100.0)
    assert np.all(np.isfinite(inc.up))
    assert inc.flags[15] & kneel.EkfFlags.GYRO_MISSING and inc.flags[35] & kneel.EkfFlags.ACCEL_MISSING
    # Empty input: empty output.
    e = kneel.incline(np.zeros((0, 3)), np.zeros((0, 3)), fs=100.0)
    assert len(e) == 0 and e.up.shape == (0, 3)


def test_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="missing.imul"):
        kneel.read_log(tmp_path / "missing.imul")
    bad = tmp_path / "bad.csv"
    bad.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,zero,0,0,0,9.8\n", encoding="utf-8")
    with pytest.raises(kneel.DecodeError, match="line 3.*gy.*zero"):
        kneel.read_log(bad)
    garbage = tmp_path / "garbage.imul"
    garbage.write_bytes(b"IMUL" + bytes(range(256)) * 4)
    with pytest.raises(kneel.DecodeError):
        kneel.read_log(garbage, strict=True)
    with pytest.raises(ValueError, match="gyro_unit"):
        kneel.read_log(bad, gyro_unit="furlongs")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="at least one"):
        kneel.read_logs([])
    with pytest.raises(kneel.CalibrationError):
        kneel.Calibration.from_json('{"hinge_thigh": [0, 1, 0], "hinge_shank": [0, 1, 0], "m12_0": [[2, 0, 0], [0, 1, 0], [0, 0, 1]], "knee0_deg": 0}')
    with pytest.raises(kneel.CalibrationError, match="hinge_shank"):
        kneel.Calibration.from_json('{"hinge_thigh": [0, 1, 0]}')


def test_calibration_errors(short_sim: kneel.Simulation) -> None:
    s = short_sim
    with pytest.raises(kneel.CalibrationError, match="not still"):
        kneel.calibrate(s.thigh, s.shank, static_s=(12.0, 20.0))
    with pytest.raises(kneel.CalibrationError, match="static window"):
        kneel.calibrate(s.thigh, s.shank, static_s=(1.0, 1.02))
    with pytest.raises(ValueError, match="static_s"):
        kneel.calibrate(s.thigh, s.shank, static_s=(5.0, 1.0))
    with pytest.raises(ValueError, match="shank"):
        kneel.calibrate(s.thigh, s.shank.window(0.0, 20.0), static_s=(1.0, 9.0))
    with pytest.raises(TypeError, match=r"calib \(a Calibration\) or static_s"):
        kneel.knee_angle(s.thigh, s.shank)
    with pytest.raises(ValueError, match="method"):
        kneel.knee_angle(s.thigh, s.shank, s.calibration, method="magic")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="thigh: expected an ImuData"):
        kneel.knee_angle(42, s.shank, s.calibration)  # type: ignore[arg-type]
    with pytest.raises(kneel.ParameterError, match="gate_sigma"):
        kneel.knee_angle(s.thigh, s.shank, s.calibration, fusion_params={"gate_sigma": -1.0})


def test_imu_data_checks_its_arrays() -> None:
    t = np.arange(10) / 100.0
    with pytest.raises(ValueError, match=r"accel_m_s2: expected shape \(10, 3\).*\(9, 3\)"):
        kneel.ImuData("x", t, np.zeros((10, 3)), np.zeros((9, 3)))
    with pytest.raises(ValueError, match="flags"):
        kneel.ImuData("x", t, np.zeros((10, 3)), np.zeros((10, 3)), np.zeros(3, dtype=np.uint8))
    assert kneel.ImuData("x", t, np.zeros((10, 3)), np.zeros((10, 3))).flags.shape == (10,)


def test_simulation_errors() -> None:
    with pytest.raises(kneel.ParameterError, match="rate_hz"):
        kneel.simulate(rate_hz=-5.0, segment_s=1.0)
    with pytest.raises(kneel.ParameterError, match="speed_mph"):
        kneel.simulate(speeds_mph=(40.0,), segment_s=1.0)
    with pytest.raises(kneel.ParameterError, match="unknown field"):
        kneel.simulate(segment_s=1.0, config={"nonsense": 1})
