"""Shapes, dtypes, memory layouts, result objects and parameters."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path
from typing import Any, Dict

import numpy as np
import pytest

import kneel
from kneel import _core


def test_incline_many_equals_incline_on_each(short_sim: kneel.Simulation) -> None:
    th, sh = short_sim.thigh, short_sim.shank
    n = len(th)
    # Different lengths, input forms and a missing reading, so that the lanes refill and hand
    # samples to the scalar filter.
    acc = sh.accel_m_s2.copy()
    acc[n // 3] = np.nan
    recs: list[kneel.RecordingLike] = [th, (sh.gyro_rad_s, acc, sh.t_s), (th.gyro_rad_s[: n // 2], th.accel_m_s2[: n // 2]), sh, (sh.gyro_rad_s[:5], sh.accel_m_s2[:5])]
    many = kneel.incline_many(recs, fs=100.0)
    assert len(many) == len(recs)
    alone = [
        th.incline(),
        kneel.incline(sh.gyro_rad_s, acc, t=sh.t_s),
        kneel.incline(th.gyro_rad_s[: n // 2], th.accel_m_s2[: n // 2], fs=100.0),
        sh.incline(),
        kneel.incline(sh.gyro_rad_s[:5], sh.accel_m_s2[:5], fs=100.0),
    ]
    for k, (a, b) in enumerate(zip(many, alone)):
        for f in dataclasses.fields(kneel.Inclination):
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f"recording {k}: {f.name}")
    assert many[1].flags[n // 3] & kneel.EkfFlags.ACCEL_MISSING
    # The smoother too.
    smoothed = kneel.incline_many(recs, fs=100.0, smooth=True)
    for k, (a, r) in enumerate(zip(smoothed, recs)):
        g, acc_k, t = (r.gyro_rad_s, r.accel_m_s2, r.t_s) if isinstance(r, kneel.ImuData) else (r[0], r[1], r[2] if len(r) == 3 else None)
        b = kneel.incline(g, acc_k, t=t, smooth=True) if t is not None else kneel.incline(g, acc_k, fs=100.0, smooth=True)
        np.testing.assert_array_equal(a.up, b.up, err_msg=f"recording {k}: smoothed up")
        np.testing.assert_array_equal(a.flags, b.flags, err_msg=f"recording {k}: smoothed flags")
    # Parameters apply to all of them.
    p = kneel.incline_many([th, sh], accel_meas_std_m_s2=3.0)
    np.testing.assert_array_equal(p[1].up, sh.incline(accel_meas_std_m_s2=3.0).up)
    assert kneel.incline_many([]) == []


def test_incline_many_names_the_bad_recording(short_sim: kneel.Simulation) -> None:
    th = short_sim.thigh
    t = th.t_s.copy()
    t[7] = t[6]
    with pytest.raises(ValueError, match=r"^recording 1: sample 7: time must be finite and strictly increasing"):
        kneel.incline_many([th, (th.gyro_rad_s, th.accel_m_s2, t)])
    with pytest.raises(ValueError, match=r"^recording 0: acc: expected"):
        kneel.incline_many([(th.gyro_rad_s, th.accel_m_s2[:-1])], fs=100.0)
    with pytest.raises(TypeError, match=r"^recording 2: expected an ImuData or a tuple"):
        kneel.incline_many([th, th, "thigh.csv"])  # type: ignore[list-item]
    with pytest.raises(TypeError, match=r"^recording 0: give the sample rate fs"):
        kneel.incline_many([(th.gyro_rad_s, th.accel_m_s2)])
    with pytest.raises(kneel.FilterError, match=r"^recording 1: no sample with a finite"):
        kneel.incline_many([th, (th.gyro_rad_s, np.full_like(th.accel_m_s2, np.nan))], fs=100.0)
    with pytest.raises(kneel.ParameterError):
        kneel.incline_many([th], accel_meas_std_m_s2=-1.0)


def test_incline_shapes_and_dtypes(short_sim: kneel.Simulation) -> None:
    th = short_sim.thigh
    n = len(th)
    inc = kneel.incline(th.gyro_rad_s, th.accel_m_s2, fs=100.0)
    assert len(inc) == n
    for name in ("t_s", "roll_deg", "pitch_deg", "sigma_deg"):
        a = getattr(inc, name)
        assert a.shape == (n,) and a.dtype == np.float64, name
    for name in ("up", "gyro_bias_rad_s"):
        a = getattr(inc, name)
        assert a.shape == (n, 3) and a.dtype == np.float64 and a.flags.c_contiguous, name
    assert inc.seq.dtype == np.uint16 and set(np.unique(inc.seq)) <= {321, 312}
    assert inc.flags.dtype == np.uint16
    # up is a unit vector; the time axis is k / fs.
    np.testing.assert_allclose(np.linalg.norm(inc.up, axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(inc.t_s, np.arange(n) / 100.0)
    # The first sample initialises the filter; a thigh sensor along the leg starts in 312.
    assert inc.flags[0] & kneel.EkfFlags.INIT
    assert inc.seq[0] == 312


def test_fs_and_t_give_the_same_result(short_sim: kneel.Simulation) -> None:
    th = short_sim.thigh
    a = kneel.incline(th.gyro_rad_s, th.accel_m_s2, fs=100.0)
    b = kneel.incline(th.gyro_rad_s, th.accel_m_s2, t=np.arange(len(th)) / 100.0)
    np.testing.assert_array_equal(a.up, b.up)
    c = th.incline()
    np.testing.assert_array_equal(c.t_s, th.t_s)


def test_layouts_float32_fortran_strided_and_lists_agree(short_sim: kneel.Simulation) -> None:
    th = short_sim.thigh.window(0.0, 15.0)
    g, a = th.gyro_rad_s, th.accel_m_s2
    ref = kneel.incline(g, a, fs=100.0)
    # Fortran order and a strided view hold the same float64 values: identical output.
    for gg, aa in [(np.asfortranarray(g), np.asfortranarray(a)), (np.repeat(g, 2, axis=0)[::2], np.repeat(a, 2, axis=0)[::2]), (g.tolist(), a.tolist())]:
        out = kneel.incline(gg, aa, fs=100.0)
        np.testing.assert_array_equal(out.up, ref.up)
        np.testing.assert_array_equal(out.roll_deg, ref.roll_deg)
    # float32 is widened exactly: the same as float64 arrays of the float32 values.
    g32, a32 = g.astype(np.float32), a.astype(np.float32)
    out32 = kneel.incline(g32, a32, fs=100.0)
    out64 = kneel.incline(g32.astype(np.float64), a32.astype(np.float64), fs=100.0)
    np.testing.assert_array_equal(out32.up, out64.up)
    # ... and close to the float64 original.
    assert np.max(np.abs(out32.pitch_deg - ref.pitch_deg)) < 0.05


def test_inputs_are_not_modified(short_sim: kneel.Simulation) -> None:
    g = short_sim.thigh.gyro_rad_s.copy()
    a = short_sim.thigh.accel_m_s2.copy()
    g0, a0 = g.copy(), a.copy()
    kneel.incline(g, a, fs=100.0)
    np.testing.assert_array_equal(g, g0)
    np.testing.assert_array_equal(a, a0)


def test_results_convert_to_pandas(short_sim: kneel.Simulation) -> None:
    pd = pytest.importorskip("pandas", reason="pandas is an optional dependency; the test command installs it")
    inc = short_sim.thigh.incline()
    df = inc.to_pandas()
    assert list(df.columns)[:9] == ["t", "roll_deg", "pitch_deg", "seq", "up_x", "up_y", "up_z", "sigma_deg", "flags"]
    assert len(df) == len(inc)
    np.testing.assert_array_equal(df["up_z"].to_numpy(), inc.up[:, 2])
    knee = kneel.knee_angle(short_sim.thigh, short_sim.shank, short_sim.calibration)
    kdf = knee.to_pandas()
    assert list(kdf.columns) == ["t", "knee_deg", "sigma_deg", "observability", "flags"]
    imu = short_sim.shank.to_pandas()
    assert list(imu.columns) == ["t", "gx", "gy", "gz", "ax", "ay", "az", "flags"]
    truth = short_sim.truth.to_pandas()
    assert "knee_deg" in truth.columns and isinstance(truth, pd.DataFrame)


def test_params_have_the_libraries_fields_and_defaults() -> None:
    rust = _core.default_params()
    p = kneel.Params()
    assert p.to_dict() == rust
    assert sorted(f.name for f in dataclasses.fields(kneel.Params)) == sorted(rust)
    # Every field is documented.
    src = Path(kneel.__file__).read_text(encoding="utf-8")
    for name in rust:
        assert f'    {name}: ' in src


def test_params_toml_round_trip_and_replace(tmp: Path) -> None:
    p = kneel.Params(accel_meas_std_m_s2=2.5, angle_integration="paper")
    text = p.to_toml()
    assert "accel_meas_std_m_s2 = 2.5" in text
    assert kneel.Params.from_toml(text) == p
    f = tmp / "params.toml"
    f.write_text("gyro_range_dps = 2000.0\n", encoding="utf-8")
    q = kneel.Params.read(f)
    assert q.gyro_range_dps == 2000.0 and q.accel_std_m_s2 == kneel.Params().accel_std_m_s2
    assert p.replace(gyro_range_dps=2000.0).gyro_range_dps == 2000.0
    # The CLI's parameter file: a section per library.
    text = kneel.default_config_toml()
    for section in ("[ekf]", "[knee]", "[fusion]", "[calibrate]", "[gait]"):
        assert section in text
    assert kneel.Config.from_toml(text) == kneel.Config()
    gait = kneel.Config.from_toml("[gait]\ncycle_points = 51\nmin_stride_s = 0.6\n").gait
    assert gait["cycle_points"] == 51 and gait["min_stride_s"] == 0.6 and gait["max_stride_s"] == kneel.Config().gait["max_stride_s"]
    cfg = kneel.Config.from_toml("[ekf]\ngyro_range_dps = 2000.0\n[fusion]\ngate_sigma = 4.0\n")
    assert cfg.ekf.gyro_range_dps == 2000.0 and cfg.fusion["gate_sigma"] == 4.0
    assert cfg.knee == kneel.Config().knee
    assert kneel.Config.from_toml(cfg.to_toml()) == cfg
    f2 = tmp / "kneel.toml"
    f2.write_text(cfg.to_toml(), encoding="utf-8")
    assert kneel.Config.read(f2) == cfg
    with pytest.raises(kneel.ParameterError, match="fusoin"):
        kneel.Config.from_toml("[fusoin]\ngate_sigma = 4.0\n")
    with pytest.raises(kneel.ParameterError, match="gate_sigm"):
        kneel.Config(fusion={"gate_sigm": 1.0})


def test_config_sections_reach_the_estimators(short_sim: kneel.Simulation) -> None:
    s = short_sim
    cfg = kneel.Config(ekf=kneel.Params(accel_meas_std_m_s2=2.0), fusion={"adapt_time_s": 0.0, "angle_std_floor_deg": 5.0})
    a = kneel.knee_angle(s.thigh, s.shank, s.calibration, params=cfg)
    b = kneel.knee_angle(s.thigh, s.shank, s.calibration, params=cfg.ekf, fusion_params={"adapt_time_s": 0.0, "angle_std_floor_deg": 5.0})
    np.testing.assert_array_equal(a.knee_deg, b.knee_deg)
    c = kneel.knee_angle(s.thigh, s.shank, s.calibration, params=cfg.ekf)
    assert not np.array_equal(a.knee_deg, c.knee_deg)
    np.testing.assert_array_equal(s.thigh.incline(cfg).up, s.thigh.incline(cfg.ekf).up)


def test_smoother(short_sim: kneel.Simulation) -> None:
    s = short_sim.shank
    fwd, smo = s.incline(), s.incline(smooth=True)
    assert np.all(smo.flags & kneel.EkfFlags.SMOOTHED)
    assert not np.any(fwd.flags & kneel.EkfFlags.SMOOTHED)
    def rms(inc: kneel.Inclination) -> float:
        up = short_sim.truth.up_shank
        c = np.linalg.norm(np.cross(inc.up, up), axis=1)
        return float(np.sqrt(np.mean(np.degrees(np.arctan2(c, np.sum(inc.up * up, axis=1))) ** 2)))
    # Both follow the truth; the smoother is a different estimate.
    assert rms(fwd) < 2.0 and rms(smo) < 2.0
    assert not np.array_equal(fwd.up, smo.up)


def test_params_change_the_result(short_sim: kneel.Simulation) -> None:
    th = short_sim.thigh
    base = th.incline()
    a = th.incline(kneel.Params(accel_meas_std_m_s2=1.0))
    b = th.incline(accel_meas_std_m_s2=1.0)
    c = th.incline({"accel_meas_std_m_s2": 1.0})
    np.testing.assert_array_equal(a.up, b.up)
    np.testing.assert_array_equal(a.up, c.up)
    assert np.max(np.abs(a.pitch_deg - base.pitch_deg)) > 1e-3


def test_calibration_json_round_trip(short_sim: kneel.Simulation, tmp: Path) -> None:
    c = short_sim.calibration
    f = tmp / "calib.json"
    c.write(f)
    r = kneel.Calibration.read(f)
    np.testing.assert_array_equal(r.m12_0, c.m12_0)
    np.testing.assert_array_equal(r.hinge_shank, c.hinge_shank)
    assert r.m12_0.shape == (3, 3)
    assert set(__import__("json").loads(f.read_text())) == {"hinge_thigh", "hinge_shank", "m12_0", "knee0_deg"}


def test_imu_csv_round_trip_through_read_log(short_sim: kneel.Simulation, tmp: Path) -> None:
    th = short_sim.thigh
    f = tmp / "thigh.csv"
    th.to_csv(f)
    r = kneel.read_log(f)
    assert r.label == "thigh"
    np.testing.assert_array_equal(r.t_s, th.t_s)
    np.testing.assert_array_equal(r.gyro_rad_s, th.gyro_rad_s)
    np.testing.assert_array_equal(r.accel_m_s2, th.accel_m_s2)
    assert r.report is not None and r.report["format"] == "csv"


def test_from_arrays_and_window() -> None:
    n = 500
    g = np.zeros((n, 3))
    a = np.tile([0.0, 0.0, 9.80665], (n, 1))
    imu = kneel.ImuData.from_arrays(g, a, fs=50.0, label="x")
    assert abs(imu.rate_hz - 50.0) < 1e-9 and len(imu) == n
    w = imu.window(1.0, 2.0)
    assert len(w) == 51 and w.t_s[0] == 1.0
    inc = imu.incline()
    np.testing.assert_allclose(inc.up, np.tile([0.0, 0.0, 1.0], (n, 1)), atol=1e-9)


def test_streaming_ekf_state_and_samples() -> None:
    e = kneel.Ekf(gyro_range_dps=2000.0)
    assert not e.initialized and e.params["gyro_range_dps"] == 2000.0
    s = e.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.80665))
    assert e.initialized and s.seq == 321 and s.flags & kneel.EkfFlags.INIT
    for _ in range(200):
        s = e.step(0.01, (0.0, 0.0, 0.0), (0.0, 0.0, 9.80665))
    assert abs(s.roll_deg) < 1e-6 and abs(s.pitch_deg) < 1e-6 and abs(s.up[2] - 1.0) < 1e-12
    assert e.state.shape == (14,) and e.covariance.shape == (14, 14)
    np.testing.assert_allclose(e.covariance, e.covariance.T, atol=1e-15)
    assert isinstance(s, kneel.InclinationSample) and "roll_deg" in repr(s)
    # Lying on its side: a sensor axis along gravity switches to 312 near pitch 90°.
    e2 = kneel.Ekf()
    e2.initialize([9.80665, 0.0, 0.0])
    assert e2.sequence == 312


def test_flags_enums_match_the_library() -> None:
    # A saturated accelerometer component is flagged (range 5 g).
    e = kneel.Ekf()
    e.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.80665))
    s = e.step(0.01, (0.0, 0.0, 0.0), (0.0, 0.0, 6 * 9.80665))
    assert s.flags & kneel.EkfFlags.ACCEL_SATURATED
    s = e.step(0.01, (float("nan"), 0.0, 0.0), (0.0, 0.0, 9.80665))
    assert s.flags & kneel.EkfFlags.GYRO_MISSING
    s = e.step(10.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.80665))
    assert s.flags & kneel.EkfFlags.GAP and s.flags & kneel.EkfFlags.INIT
    s = e.step(-1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.80665))
    assert s.flags & kneel.EkfFlags.BAD_DT


def test_simulation_object(short_sim: kneel.Simulation) -> None:
    s = short_sim
    assert s.thigh.label == "THIGH" and s.shank.label == "SHANK"
    assert len(s.truth) == len(s.thigh) == len(s.shank) == 3000
    assert s.standing_window_s == (0.0, 10.0)
    assert s.config["seed"] == 7 and s.config["segments"][0]["speed_mph"] == 3.0
    assert s.truth.up_thigh.shape == (3000, 3)
    # Deterministic in the seed, different across seeds.
    again = kneel.simulate(seed=7, speeds_mph=(3.0,), segment_s=20.0)
    np.testing.assert_array_equal(again.thigh.gyro_rad_s, s.thigh.gyro_rad_s)
    other = kneel.simulate(seed=8, speeds_mph=(3.0,), segment_s=20.0)
    assert not np.array_equal(other.thigh.gyro_rad_s, s.thigh.gyro_rad_s)
    ideal = kneel.simulate(seed=7, speeds_mph=(3.0,), segment_s=20.0, ideal_sensors=True)
    np.testing.assert_allclose(ideal.thigh.gyro_rad_s, ideal.truth.gyro_thigh_rad_s, atol=1e-12)
    # Any config field by name.
    fast = kneel.simulate(seed=7, speeds_mph=(3.0,), segment_s=5.0, config={"rate_hz": 50.0})
    assert abs(fast.thigh.rate_hz - 50.0) < 1e-9


def test_version_and_all() -> None:
    assert kneel.__version__ == _core.__version__
    for name in kneel.__all__:
        assert hasattr(kneel, name), name


def test_simulated_logs_decode_align_and_give_the_knee(tmp: Path) -> None:
    s = kneel.simulate(seed=4, speeds_mph=(3.0,), segment_s=20.0, out_dir=tmp, format="imul")
    for name in ("thigh.csv", "shank.csv", "truth.csv", "calibration.json", "config.json", "thigh.imul", "shank.imul"):
        assert (tmp / name).is_file(), name
    np.testing.assert_array_equal(kneel.read_log(tmp / "thigh.csv").gyro_rad_s, s.thigh.gyro_rad_s)
    dec = kneel.read_logs([tmp / "thigh.imul", tmp / "shank.imul"])
    thigh, shank = dec
    assert len(dec) == 2 and dec["THIGH"] is thigh and len(thigh) == len(shank)
    np.testing.assert_array_equal(thigh.t_s, shank.t_s)
    assert dec.report["units"][1]["sync"]["trains"] >= 1 and not dec.data_loss
    # The shank unit's clock started 4.2 s early and runs 27 ppm off the thigh's: once
    # aligned, the knee angle from the logs follows the truth.
    knee = kneel.knee_angle(thigh, shank, static_s=(2.0, 9.5))
    truth = np.interp(knee.t_s, s.truth.t_s, s.truth.knee_deg)
    rms = float(np.sqrt(np.mean((knee.knee_deg - truth) ** 2)))
    assert rms < 1.0, rms
    with pytest.raises(ValueError, match="format"):
        kneel.simulate(segment_s=1.0, out_dir=tmp, format="mp4")  # type: ignore[arg-type]


def test_logs_without_a_common_sync_pulse_align_by_the_knees_motion(tmp: Path) -> None:
    # The same recording logged with and without sync pulses: the shank unit's clock 4.2 s and
    # 27 ppm off the thigh's, neither start time known.
    kw: Dict[str, Any] = dict(seed=5, speeds_mph=(1.0, 3.0, 5.0), segment_s=60.0, format="imul")
    s = kneel.simulate(out_dir=tmp / "bare", imul_options={"sync": []}, **kw)
    kneel.simulate(out_dir=tmp / "pulsed", **kw)
    bare = [tmp / "bare" / "thigh.imul", tmp / "bare" / "shank.imul"]
    pulsed = kneel.read_logs([tmp / "pulsed" / "thigh.imul", tmp / "pulsed" / "shank.imul"])
    moved = kneel.read_logs(bare, align_by_motion=True)
    m, p = moved.report["units"][1]["clock_map"], pulsed.report["units"][1]["clock_map"]
    assert m["method"] == "motion" and p["method"] == "edges_lsq"
    for t in (0.0, 190.0):
        assert abs((m["a"] * t + m["b"]) - (p["a"] * t + p["b"])) < 0.010, (t, m, p)

    def knee_rms(dec: kneel.Decoded) -> float:
        knee = kneel.knee_angle(dec[0], dec[1], static_s=(1.0, 9.5))
        truth = np.interp(knee.t_s, s.truth.t_s, s.truth.knee_deg)
        return float(np.sqrt(np.mean((knee.knee_deg - truth) ** 2)))

    assert knee_rms(moved) < 1.2
    # By the start times the units are 4.2 s apart: the calibration and the mounting check
    # see that something is wrong.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert knee_rms(kneel.read_logs(bare, align_by_start_time=True)) > 10.0
    assert any(issubclass(w.category, kneel.CalibrationWarning) for w in caught), caught
    with pytest.raises(ValueError, match="align_by_motion.*two units.*1 path"):
        kneel.read_logs(bare[:1], align_by_motion=True)
    with pytest.raises(ValueError, match="max_lag_s"):
        kneel.read_logs(bare, align_by_motion=True, max_lag_s=0.0)
    with pytest.raises(TypeError, match="align_by_motion"):
        kneel.read_logs(bare, align_by_motion="yes")  # type: ignore[arg-type]
    with pytest.raises(kneel.DecodeError, match="SHANK.*aligned by their motion"):
        kneel.read_logs(bare, align_by_motion=True, max_lag_s=2.0)


def test_hinge_angle_on_given_inclinations_is_the_paper_estimator(short_sim: kneel.Simulation) -> None:
    # The same estimator as knee_angle(method="paper"), fed with the inclinations it would use.
    cal = short_sim.calibration
    i1, i2 = short_sim.thigh.incline(), short_sim.shank.incline()
    via = kneel.knee_angle(short_sim.thigh, short_sim.shank, cal, method="paper", smooth=False)
    got = kneel.hinge_angle(i1.up, i2.up, cal, t=short_sim.thigh.t_s, sigma_thigh_deg=i1.sigma_deg, sigma_shank_deg=i2.sigma_deg)
    np.testing.assert_array_equal(got.knee_deg, via.knee_deg)
    np.testing.assert_array_equal(got.sigma_deg, via.sigma_deg)
    np.testing.assert_array_equal(got.flags, via.flags)
    np.testing.assert_array_equal(got.t_s, via.t_s)
    # Against the truth: the simulator's own up vectors give the true knee angle.
    exact = kneel.hinge_angle(short_sim.truth.up_thigh, short_sim.truth.up_shank, cal)
    assert np.max(np.abs(exact.knee_deg - short_sim.truth.knee_deg)) < 1e-6
    with pytest.raises(ValueError, match="up_shank|length|samples"):
        kneel.hinge_angle(i1.up, i2.up[:-1], cal)
    with pytest.raises(TypeError, match="sigma"):
        kneel.hinge_angle(i1.up, i2.up, cal, sigma_thigh_deg=i1.sigma_deg)


def test_static_auto_finds_the_standing_window(short_sim: kneel.Simulation) -> None:
    import warnings

    s = short_sim
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        auto = kneel.calibrate(s.thigh, s.shank, "auto")
        knee = kneel.knee_angle(s.thigh, s.shank, static_s="auto")
    assert auto.quality is not None
    a, b = auto.quality["static_window_s"]
    # The simulation stands for its first 10 s.
    assert 0.0 <= a and b <= 10.0 and b - a >= 8.0, (a, b)
    manual = kneel.calibrate(s.thigh, s.shank, (a, b))
    assert auto.to_dict() == manual.to_dict()
    # As `kneel angle --static auto`: the window found is the fusion's reference pose too.
    same = kneel.knee_angle(s.thigh, s.shank, static_s=(a, b))
    assert np.array_equal(knee.knee_deg, same.knee_deg)
    err = knee.knee_deg - s.truth.knee_deg
    assert float(np.sqrt(np.mean(err**2))) < 1.0
    with pytest.raises(TypeError, match=r'static_s: expected a \(start_s, end_s\) pair of times in s or "auto", found str \'standing\''):
        kneel.calibrate(s.thigh, s.shank, "standing")  # type: ignore[arg-type]


def test_a_static_window_that_is_not_standing_warns_and_auto_refuses_it(short_sim: kneel.Simulation) -> None:
    s = short_sim
    # Seated for the first 10 s: the thigh turned 90° about the hinge, the shank as it was.
    h = np.asarray(s.calibration.hinge_thigh)
    k = np.array([[0, -h[2], h[1]], [h[2], 0, -h[0]], [-h[1], h[0], 0]])
    r = np.eye(3) + k + k @ k  # Rodrigues, 90°
    still = s.thigh.t_s < 10.0
    g, acc = s.thigh.gyro_rad_s.copy(), s.thigh.accel_m_s2.copy()
    g[still], acc[still] = g[still] @ r.T, acc[still] @ r.T
    seated = kneel.ImuData("thigh", s.thigh.t_s, g, acc)
    with pytest.warns(kneel.CalibrationWarning, match=r"static window 1\.00\.\.9\.50 s may not be standing: the thigh is \d+\.\d° from its mean attitude"):
        kneel.calibrate(seated, s.shank, (1.0, 9.5))
    with pytest.warns(kneel.CalibrationWarning, match="may not be standing"):
        kneel.knee_angle(seated, s.shank, static_s=(1.0, 9.5))
    with pytest.raises(kneel.CalibrationError, match=r"no standing window found: no still stretch passes as standing: .*not standing: the thigh is"):
        kneel.calibrate(seated, s.shank, "auto")
