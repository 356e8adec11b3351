"""Errors: the right exception class, a message that names what was wrong, never a crash."""

from __future__ import annotations

import dataclasses
import warnings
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
        kneel.incline(g, a, t=np.arange(99.0) * 0.01)
    t = np.arange(100.0) * 0.01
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


def test_a_filter_refusal_names_its_unit(short_sim: kneel.Simulation) -> None:
    # The thigh's and the shank's filters run on a thread each: the error still names the
    # unit, and with both refused it is the thigh's, as when they ran one after the other.
    s = short_sim
    dead = kneel.ImuData.from_arrays(s.shank.gyro_rad_s, np.zeros_like(s.shank.accel_m_s2), t=s.shank.t_s)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", kneel.UnitWarning)
        for smooth in (True, False):
            with pytest.raises(kneel.FilterError, match="^shank: no sample with a finite, non-zero accelerometer"):
                kneel.knee_angle(s.thigh, dead, s.calibration, smooth=smooth)
            with pytest.raises(kneel.FilterError, match="^thigh: no sample"):
                kneel.knee_angle(dead, dead, s.calibration, smooth=smooth)
        with pytest.raises(kneel.FilterError, match="^shank: no sample"):
            kneel.calibrate(s.thigh, dead, static_s=(1.0, 9.0))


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


def test_read_logs_wants_a_list_of_paths(tmp_path: Path) -> None:
    # A single path is not iterated character by character ("s: No such file or directory").
    for single in ("sim/thigh.imul", tmp_path / "thigh.imul"):
        with pytest.raises(TypeError, match=r"paths: expected a list of paths.*read_log"):
            kneel.read_logs(single)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="paths: expected a list of paths, found None"):
        kneel.read_logs(None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"paths\[1\]: expected a path"):
        kneel.read_logs([tmp_path / "a.imul", None])  # type: ignore[list-item]
    with pytest.raises(TypeError, match="path: expected a path"):
        kneel.read_log(None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="rate_hz: expected a sample rate"):
        kneel.read_log(tmp_path / "a.csv", rate_hz="100")  # type: ignore[arg-type]


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    empty = tmp_path / "empty.json"
    empty.write_text("", encoding="utf-8")
    with pytest.raises(kneel.CalibrationError, match=r"empty\.json: the file is empty"):
        kneel.Calibration.read(empty)
    partial = tmp_path / "partial.json"
    partial.write_text('{"hinge_thigh": [0, 1, 0]}', encoding="utf-8")
    with pytest.raises(kneel.CalibrationError, match=r"partial\.json: .*hinge_shank"):
        kneel.Calibration.read(partial)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00{")
    with pytest.raises(kneel.CalibrationError, match=r"binary\.json: .*not UTF-8"):
        kneel.Calibration.read(binary)
    with pytest.raises(FileNotFoundError, match=r"missing\.json"):
        kneel.Calibration.read(tmp_path / "missing.json")
    bad = tmp_path / "bad.toml"
    bad.write_text("acel_std_m_s2 = 1.0\n", encoding="utf-8")
    with pytest.raises(kneel.ParameterError, match=r"(?s)bad\.toml: .*acel"):
        kneel.Params.read(bad)
    with pytest.raises(kneel.ParameterError, match=r"(?s)bad\.toml: .*acel"):
        kneel.Config.read(bad)
    (tmp_path / "blank.toml").write_text("\n", encoding="utf-8")
    with pytest.raises(kneel.ParameterError, match=r"blank\.toml: the file is empty"):
        kneel.Config.read(tmp_path / "blank.toml")
    # The parsers of text say that they want text, not a path.
    with pytest.raises(TypeError, match=r"text: expected the calibration JSON as a str; read a file with Calibration\.read"):
        kneel.Calibration.from_json(partial)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="text: expected TOML text"):
        kneel.Params.from_toml(None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"text: .*Config\.read"):
        kneel.Config.from_toml(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kw,exc,found",
    [
        ({"static_s": (1.0,)}, ValueError, r"static_s: expected a \(start_s, end_s\) pair.*found 1 value"),
        ({"static_s": (1.0, 5.0, 9.0)}, ValueError, r"static_s: expected a \(start_s, end_s\) pair.*found 3 values"),
        ({"static_s": "1:9.5"}, TypeError, r"static_s: expected a \(start_s, end_s\) pair.*found str '1:9.5'"),
        ({"static_s": 1.0}, TypeError, r"static_s: expected a \(start_s, end_s\) pair.*found float"),
        ({"static_s": ("1", "9")}, TypeError, r"static_s: expected a \(start_s, end_s\) pair.*numbers.*str '1'"),
        ({"static_s": np.zeros((2, 2))}, ValueError, r"static_s: .*shape \(2, 2\)"),
        ({"static_s": (1.0, 9.0), "functional_s": (12.0,)}, ValueError, r"functional_s: expected a \(start_s, end_s\) pair"),
        ({"static_s": (1.0, 9.0), "functional_s": "12:20"}, TypeError, r"functional_s: expected a \(start_s, end_s\) pair"),
    ],
)
def test_window_arguments_are_checked(short_sim: kneel.Simulation, kw: dict, exc: type, found: str) -> None:
    s = short_sim
    with pytest.raises(exc, match=found):
        kneel.knee_angle(s.thigh, s.shank, **kw)
    with pytest.raises(exc, match=found):
        kneel.calibrate(s.thigh, s.shank, **kw)


def test_window_arguments_are_checked_by_calibrate(short_sim: kneel.Simulation) -> None:
    s = short_sim
    with pytest.raises(TypeError, match=r"static_s: expected a \(start_s, end_s\) pair.*found None"):
        kneel.calibrate(s.thigh, s.shank, None)  # type: ignore[arg-type]
    # Arrays and lists of two numbers are windows.
    assert kneel.calibrate(s.thigh, s.shank, np.array([1.0, 9.0]), [12.0, 30.0]).quality is not None  # type: ignore[arg-type]


def test_calibration_arguments_are_checked(short_sim: kneel.Simulation) -> None:
    s = short_sim
    up = s.truth.up_thigh
    with pytest.raises(TypeError, match="calib: expected a Calibration, found None"):
        kneel.hinge_angle(up, up, None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"calib: expected a Calibration or None, found str 'cal\.json'.*Calibration\.read"):
        kneel.knee_angle(s.thigh, s.shank, "cal.json")  # type: ignore[arg-type]
    with pytest.raises(kneel.CalibrationError, match="missing field `hinge_shank`"):
        kneel.hinge_angle(up, up, {"hinge_thigh": [0, 1, 0]})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="d: expected a mapping"):
        kneel.Calibration.from_dict(None)  # type: ignore[arg-type]
    # The calibration JSON's layout as a mapping is a calibration, as knee_angle took it before.
    k = kneel.hinge_angle(up, s.truth.up_shank, s.calibration.to_dict())  # type: ignore[arg-type]
    assert isinstance(k.calibration, kneel.Calibration) and len(k) == len(up)


def test_simulate_config_must_be_a_mapping(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match=r"config: expected a mapping of simulator config fields.*found str 'nope\.toml'"):
        kneel.simulate(segment_s=3.0, config="nope.toml")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="config: expected a mapping.*PosixPath|config: expected a mapping.*Path"):
        kneel.simulate(segment_s=3.0, config=tmp_path / "sim.json")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="config: expected a mapping.*found list"):
        kneel.simulate(segment_s=3.0, config=[("seed", 1)])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="speeds_mph: expected a sequence"):
        kneel.simulate(segment_s=3.0, speeds_mph=3.0)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"speeds_mph\[1\]: expected a speed in mph"):
        kneel.simulate(segment_s=3.0, speeds_mph=(1.0, "2"))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="seed: expected an integer, found None"):
        kneel.simulate(segment_s=3.0, seed=None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="segment_s: expected a duration"):
        kneel.simulate(segment_s="3")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="out_dir: expected a path"):
        kneel.simulate(segment_s=3.0, out_dir=3)  # type: ignore[arg-type]


def test_other_arguments_name_themselves(short_sim: kneel.Simulation) -> None:
    s = short_sim
    g, a = still()
    for call in (
        lambda: kneel.incline(g, a, fs=100.0, params="params.toml"),  # type: ignore[arg-type]
        lambda: kneel.knee_angle(s.thigh, s.shank, s.calibration, params="params.toml"),  # type: ignore[arg-type]
        lambda: kneel.calibrate(s.thigh, s.shank, (1.0, 9.0), params="params.toml"),  # type: ignore[arg-type]
    ):
        with pytest.raises(TypeError, match=r"params: expected a Params, a Config or a mapping.*Config\.read"):
            call()
    with pytest.raises(TypeError, match='method: expected "fused" or "paper", found None'):
        kneel.knee_angle(s.thigh, s.shank, s.calibration, method=None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="smooth: expected True or False"):
        kneel.knee_angle(s.thigh, s.shank, s.calibration, smooth="no")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="fs: expected a sample rate in Hz"):
        kneel.incline(g, a, fs="100")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="values: expected a mapping"):
        kneel.Params.from_dict(None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="ekf: expected a Params or a mapping"):
        kneel.Config(ekf=None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="fusion: expected a mapping"):
        kneel.Config(fusion=None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"t_s: expected shape \(N,\), found shape \(\)"):
        kneel.ImuData("x", None, np.zeros((1, 3)), np.zeros((1, 3)))  # type: ignore[arg-type]


def _rewritten(tmp_path: Path, s: kneel.Simulation, name: str, gyro_scale: float, acc_scale: float) -> Path:
    """The thigh stream as an IMU CSV with its columns scaled (°/s: 180/π; g: 1/9.80665)."""
    p = tmp_path / name
    kneel.ImuData("thigh", s.thigh.t_s, s.thigh.gyro_rad_s * gyro_scale, s.thigh.accel_m_s2 * acc_scale).to_csv(p)
    return p


def test_wrong_units_warn(tmp_path: Path, short_sim: kneel.Simulation) -> None:
    import warnings

    s = short_sim
    dps = _rewritten(tmp_path, s, "dps.csv", 180.0 / np.pi, 1.0)
    g = _rewritten(tmp_path, s, "g.csv", 1.0, 1.0 / G)
    assert issubclass(kneel.UnitWarning, UserWarning)
    # Read as rad/s (the default), the file in °/s warns, naming the file and the evidence.
    with pytest.warns(kneel.UnitWarning, match=r"dps\.csv: gyro norms reach \d+ rad/s \(99th percentile\).*°/s.*gyro_unit=\"dps\""):
        thigh = kneel.read_log(dps)
    # ... and so does the knee angle on it, naming the stream.
    with pytest.warns(kneel.UnitWarning, match=r"thigh: gyro norms reach \d+ rad/s.*looks like °/s"):
        kneel.knee_angle(thigh, s.shank, s.calibration)
    with pytest.warns(kneel.UnitWarning, match=r"g\.csv: the median accelerometer norm is 1\.00 m/s².*looks like g.*acc_unit=\"g\""):
        thigh_g = kneel.read_log(g)
    with pytest.warns(kneel.UnitWarning, match=r"thigh: the median accelerometer norm is 1\.00 m/s².*looks like g"):
        kneel.knee_angle(thigh_g, s.shank, s.calibration)
    shank_dps = kneel.ImuData("shank", s.shank.t_s, np.rad2deg(s.shank.gyro_rad_s), s.shank.accel_m_s2)
    # The warning comes before the computation, so that it explains the failure it causes.
    with pytest.warns(kneel.UnitWarning, match=r"shank: gyro norms"), pytest.raises(kneel.CalibrationError, match="not still"):
        kneel.calibrate(s.thigh, shank_dps, (1.0, 9.0), (12.0, 30.0))
    with pytest.warns(kneel.UnitWarning, match=r"gyr/acc: gyro norms"):
        kneel.incline(shank_dps.gyro_rad_s, shank_dps.accel_m_s2, t=shank_dps.t_s)
    # Told the right unit, or given data in the right unit: no warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert kneel.read_log(dps, gyro_unit="dps").gyro_rad_s == pytest.approx(s.thigh.gyro_rad_s, abs=1e-6)
        kneel.read_log(g, acc_unit="g")
        kneel.knee_angle(s.thigh, s.shank, s.calibration)
    # Told g for a file in m/s², it says so.
    with pytest.warns(kneel.UnitWarning, match=r"looks like m/s².*drop acc_unit=\"g\""):
        kneel.read_log(_rewritten(tmp_path, s, "ms2.csv", 1.0, 1.0), acc_unit="g")
    # Told °/s for a file in rad/s, too (the CLI's check: a gyro that barely moves while the
    # accelerometer does).
    with pytest.warns(kneel.UnitWarning, match=r"rad\.csv: with gyro_unit=\"dps\" the gyro norms stay below .*looks like rad/s already; drop gyro_unit=\"dps\""):
        kneel.read_log(_rewritten(tmp_path, s, "rad.csv", 1.0, 1.0), gyro_unit="dps")


def test_times_in_another_unit_warn_and_time_unit_reads_them(tmp_path: Path, short_sim: kneel.Simulation) -> None:
    s = short_sim
    src = tmp_path / "s.csv"
    s.thigh.to_csv(src)
    lines = src.read_text().splitlines()
    # The same file with `t` in milliseconds, and in integer nanoseconds (as phones write them).
    cases: list[tuple[str, float, kneel.TimeUnit, str, int]] = [("ms.csv", 1e3, "ms", "milliseconds", 1000), ("ns.csv", 1e9, "ns", "nanoseconds", 10**9)]
    for name, scale, unit, unit_name, per_second in cases:
        rows = [lines[0]]
        for line in lines[1:]:
            t, rest = line.split(",", 1)
            v = float(t) * scale
            rows.append(f"{round(v) if unit == 'ns' else v!r},{rest}")
        path = tmp_path / name
        path.write_text("\n".join(rows) + "\n")
        with pytest.warns(kneel.UnitWarning, match=rf"{name}: t: the median sample interval is .* look like {unit_name}; pass time_unit=\"{unit}\""):
            wrong = kneel.read_log(path)
        # A computation on such times says so too, naming the stream.
        with pytest.warns(kneel.UnitWarning, match=rf"gyr/acc: t: .*divide it by {per_second}"):
            kneel.incline(wrong.gyro_rad_s, wrong.accel_m_s2, t=wrong.t_s)
        # (It warns before the computation, whose error it explains.)
        with pytest.warns(kneel.UnitWarning, match=r"thigh: t: "), pytest.raises(ValueError, match="sample rates differ"):
            kneel.knee_angle(wrong, s.shank, s.calibration)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            right = kneel.read_log(path, time_unit=unit)
        # Read in its unit, the file has the times of the file in seconds, to the bit.
        assert np.array_equal(right.t_s, kneel.read_log(src).t_s)
    with pytest.warns(kneel.UnitWarning, match=r"s\.csv: t: with time_unit=\"ms\" .*look like seconds; drop time_unit=\"ms\""):
        kneel.read_log(src, time_unit="ms")
    with pytest.raises(ValueError, match=r"time_unit: expected \"s\", \"ms\", \"us\" or \"ns\", found \"min\""):
        kneel.read_log(src, time_unit="min")  # type: ignore[arg-type]


def test_distributed_windows_are_checked(short_sim: kneel.Simulation) -> None:
    kd = pytest.importorskip("kneel.distributed")
    s = short_sim
    with pytest.raises(TypeError, match=r"static_s: expected \[start_s, end_s\] or \"A:B\".*float 1\.0"):
        kd.knee_angle_chunked(s.thigh, s.shank, chunk_samples=500, static_s=1.0, functional_s=(12.0, 30.0))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"functional_s: expected \[start_s, end_s\] \(numbers"):
        kd.knee_angle_chunked(s.thigh, s.shank, chunk_samples=500, static_s=(1.0, 9.0), functional_s=("12", "30"))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"static_s: expected A:B \(seconds\), found '1:x'"):
        kd.knee_angle_chunked(s.thigh, s.shank, chunk_samples=500, static_s="1:x", functional_s=(12.0, 30.0))  # type: ignore[arg-type]


def test_a_gyro_spike_beyond_the_range_is_one_missing_sample(short_sim: kneel.Simulation) -> None:
    s = short_sim
    truth = s.truth.knee_deg - s.calibration.knee0_deg
    k = len(s.thigh.t_s) // 2 + 500
    for spike in (1e6, 1e200):
        gyr = s.thigh.gyro_rad_s.copy()
        gyr[k, 0] = spike
        thigh = dataclasses.replace(s.thigh, gyro_rad_s=gyr)
        for smooth in (True, False):
            knee = kneel.knee_angle(thigh, s.shank, s.calibration, smooth=smooth)
            assert np.all(np.isfinite(knee.knee_deg)), (spike, smooth)
            rms = float(np.sqrt(np.mean((knee.knee_deg - truth) ** 2)))
            assert rms < 1.5, (spike, smooth, rms)
            assert knee.flags[k] & kneel.KneeFlags.INVALID_INPUT, (spike, smooth)


def test_streaming_filter_arguments_name_themselves() -> None:
    e = kneel.Ekf()
    with pytest.raises(TypeError, match="gyro_rad_s: expected 3 numbers, found None"):
        e.step(0.01, None, [0.0, 0.0, G])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="gyro_rad_s: expected 3 values, found 2"):
        e.step(0.01, [0.0, 0.0], [0.0, 0.0, G])
    with pytest.raises(TypeError, match="dt_s: expected a number"):
        e.step("x", [0.0, 0.0, 0.0], [0.0, 0.0, G])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="accel_m_s2: expected 3 numbers, found None"):
        e.initialize(None)  # type: ignore[arg-type]
    s = e.step(0.01, np.zeros(3), np.array([0.0, 0.0, G]))
    assert s.up[2] > 0.99


def test_a_csv_with_its_own_column_names_reads_with_columns(tmp_path: Path, short_sim: kneel.Simulation) -> None:
    s = short_sim
    src = tmp_path / "std.csv"
    s.thigh.to_csv(src)
    lines = src.read_text().splitlines()
    assert lines[0] == "t,gx,gy,gz,ax,ay,az,flags"
    # A device's export: other names, the time last.
    rows = ["Gyr_X,Gyr_Y,Gyr_Z,Acc_X,Acc_Y,Acc_Z,Status,Time"] + [",".join(l.split(",")[1:] + l.split(",")[:1]) for l in lines[1:]]
    export = tmp_path / "export.csv"
    export.write_text("\n".join(rows) + "\n")
    names = {"t": "Time", "gx": "Gyr_X", "gy": "Gyr_Y", "gz": "Gyr_Z", "ax": "Acc_X", "ay": "Acc_Y", "az": "Acc_Z", "flags": "Status"}
    a, b = kneel.read_log(src), kneel.read_log(export, columns=names)
    for f in ("t_s", "gyro_rad_s", "accel_m_s2", "flags"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert np.array_equal(kneel.read_logs([export], columns=names)[0].t_s, a.t_s)
    with pytest.raises(kneel.DecodeError, match=r"export\.csv: line 1: missing column `t`.*columns=\{\"t\": NAME"):
        kneel.read_log(export)
    with pytest.raises(kneel.DecodeError, match=r"missing column `Gyr_Q` \(gx\)"):
        kneel.read_log(export, columns={**names, "gx": "Gyr_Q"})
    with pytest.raises(ValueError, match=r"columns: unknown column `gq`"):
        kneel.read_log(export, columns={"gq": "Gyr_X"})
    with pytest.raises(ValueError, match=r"columns: columns `gx` and `gy` would both be read from `Gyr_X`"):
        kneel.read_log(export, columns={"gx": "Gyr_X", "gy": "Gyr_X"})
    with pytest.raises(TypeError, match=r"columns: expected a mapping"):
        kneel.read_log(export, columns="gx=Gyr_X")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"columns: expected str keys and header names"):
        kneel.read_log(export, columns={"gx": 1})  # type: ignore[dict-item]


def test_writing_into_a_missing_folder_fails_and_a_failed_write_leaves_nothing(tmp_path: Path, short_sim: kneel.Simulation) -> None:
    s = short_sim
    knee = kneel.knee_angle(s.thigh, s.shank, s.calibration)
    with pytest.raises(FileNotFoundError, match=r"the folder .*missing does not exist"):
        knee.to_csv(tmp_path / "missing" / "knee.csv")
    # A write that fails half-way (a sample count the arrays do not have) leaves no file behind.
    broken = kneel.Knee(knee.t_s, knee.knee_deg[:-1], knee.sigma_deg, knee.observability, knee.flags, knee.calibration)
    with pytest.raises(ValueError, match="knee_deg"):
        broken.to_csv(tmp_path / "knee.csv")
    assert list(tmp_path.iterdir()) == []
    knee.to_csv(tmp_path / "knee.csv")
    s.thigh.to_csv(tmp_path / "thigh.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["knee.csv", "thigh.csv"]
