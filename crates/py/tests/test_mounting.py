"""The mounting check from Python: kneel.check_mounting, the MountingWarning of knee_angle, the
report as `kneel check -o` writes it, and the check carried along a chain of chunks."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import warnings
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np
import pytest

import kneel
from kneel import _core
from test_cli_parity import cli_binary

WINDOW = {"mounting_window_s": 15.0}
TURN_S = 40.0


def recording() -> kneel.Simulation:
    return kneel.simulate(seed=4, speeds_mph=(1.0, 2.0), segment_s=30.0, random_mountings=True)


def across(h: np.ndarray) -> np.ndarray:
    """A unit vector normal to `h`."""
    a = np.array([1.0, 0.0, 0.0]) if abs(h[0]) < 0.6 else np.array([0.0, 1.0, 0.0])
    c = np.cross(h, a)
    return c / np.linalg.norm(c)


def turned(imu: kneel.ImuData, axis: np.ndarray, angle_deg: float, from_s: float) -> kneel.ImuData:
    """The unit turned on its segment by `angle_deg` about `axis` from `from_s` on: its frame
    turned by R reads Rᵀ·v for every vector v it read before."""
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    a = np.radians(angle_deg)
    r = np.eye(3) + np.sin(a) * kx + (1.0 - np.cos(a)) * kx @ kx
    later = imu.t_s >= from_s
    g, acc = imu.gyro_rad_s.copy(), imu.accel_m_s2.copy()
    g[later] = g[later] @ r
    acc[later] = acc[later] @ r
    return kneel.ImuData.from_arrays(g, acc, t=imu.t_s, label=imu.label)


def test_quiet_as_recorded_and_the_report_as_the_cli_writes_it(tmp_path: Path) -> None:
    sim = recording()
    check = kneel.check_mounting(sim.thigh, sim.shank, sim.calibration, calib_params=WINDOW)
    assert check.warnings == [], check.warnings
    # 70 s in 15-s windows; the first stands for 10 of its 15 s, too little movement to fit.
    assert len(check.windows) == 5 and all(w["skipped"] is None for w in check.windows[1:]), check.windows
    assert check.windows[0]["axis_change_deg"] is None and "the knee moves in" in check.windows[0]["skipped"], check.windows[0]
    worst = check.max_axis_change_deg
    assert worst is not None and max(worst) < 1.5, worst
    assert len(check.standing) == 1 and abs(check.standing[0]["change_deg"]) < 0.5, check.standing
    assert check.summary.startswith("hinge axes within")
    if importlib.util.find_spec("pandas") is not None:
        frame = check.to_pandas()
        assert list(frame.columns) == ["start_s", "end_s", "thigh_axis_deg", "shank_axis_deg", "residual_rms_rad_s", "skipped"]
        assert len(frame) == 5 and frame["shank_axis_deg"].max() == worst[1] and np.isnan(frame["shank_axis_deg"][0])
    check.write(tmp_path / "check.json")
    assert json.loads((tmp_path / "check.json").read_text(encoding="utf-8")) == check.to_dict()
    cli = cli_binary()
    if cli is None:
        pytest.skip("the kneel CLI is not built (cargo build -p kneel-cli, or set KNEEL_CLI)")
    sim_dir = tmp_path / "sim"
    sim_dir.mkdir()
    for imu, name in ((sim.thigh, "thigh.csv"), (sim.shank, "shank.csv")):
        imu.to_csv(sim_dir / name)
    sim.calibration.write(sim_dir / "calib.json")
    p = subprocess.run([str(cli), "-q", "check", "--thigh", str(sim_dir / "thigh.csv"), "--shank", str(sim_dir / "shank.csv"),
                        "--calib", str(sim_dir / "calib.json"), "--set", "calibrate.mounting_window_s=15", "-o", "-"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == check.to_dict()


def test_a_unit_turned_on_its_segment_warns() -> None:
    sim = recording()
    shank = turned(sim.shank, across(sim.calibration.hinge_shank), 10.0, TURN_S)
    check = kneel.check_mounting(sim.thigh, shank, sim.calibration, calib_params=WINDOW)
    assert len(check.warnings) == 1 and "the shank unit may have moved on its segment" in check.warnings[0], check.warnings
    assert check.windows[0]["axis_change_deg"] is None  # mostly standing
    for w in check.windows[1:]:
        change = w["axis_change_deg"]
        if w["window_s"][0] >= 45.0:
            assert abs(change[1] - 10.0) < 1.5, w
        elif w["window_s"][1] < TURN_S:
            assert change[1] < 1.5, w
    # knee_angle checks its calibration as it goes: the same warning, the angle all the same.
    with pytest.warns(kneel.MountingWarning, match="the shank unit may have moved"):
        knee = kneel.knee_angle(sim.thigh, shank, static_s=(1.0, 9.5), functional_s=(10.0, TURN_S), calib_params=WINDOW)
    assert knee.mounting is not None and len(knee.mounting.warnings) == 1
    assert len(knee) == len(sim.thigh)
    # Unturned, knee_angle warns of nothing.
    with warnings.catch_warnings():
        warnings.simplefilter("error", kneel.MountingWarning)
        knee = kneel.knee_angle(sim.thigh, sim.shank, static_s=(1.0, 9.5), calib_params=WINDOW)
    assert knee.mounting is not None and knee.mounting.warnings == []


def test_a_chain_of_chunks_carries_the_check_to_the_whole_recordings_result() -> None:
    sim = recording()
    shank = turned(sim.shank, across(sim.calibration.hinge_shank), 10.0, TURN_S)
    args: Dict[str, Any] = {"calib_params": WINDOW}
    th, sh = sim.thigh, shank
    whole = _core.knee_chunk(th.t_s, th.gyro_rad_s, th.accel_m_s2, sh.t_s, sh.gyro_rad_s, sh.accel_m_s2,
                             None, sim.calibration.to_dict(), whole=True, **args)
    assert whole["mounting"] is not None and len(whole["mounting"]["warnings"]) == 1
    block = _core.mounting_block(th.t_s)
    for n in (997, 3000):
        state: Optional[str] = None
        for a in range(0, len(th), n):
            s = slice(a, a + n)
            r = _core.knee_chunk(th.t_s[s], th.gyro_rad_s[s], th.accel_m_s2[s], sh.t_s[s], sh.gyro_rad_s[s], sh.accel_m_s2[s],
                                 state, sim.calibration.to_dict() if a == 0 else None,
                                 mounting_block=block if a == 0 else None, **args)
            assert r["mounting"] is None
            state = r["state"]
        assert state is not None
        assert _core.mounting_report(state) == whole["mounting"], n
    # Without a block the chain carries no check; a later chunk may not start one.
    r = _core.knee_chunk(th.t_s[:500], th.gyro_rad_s[:500], th.accel_m_s2[:500], sh.t_s[:500], sh.gyro_rad_s[:500],
                         sh.accel_m_s2[:500], None, sim.calibration.to_dict(), **args)
    assert _core.mounting_report(r["state"]) is None
    with pytest.raises(TypeError, match="mounting_block"):
        _core.knee_chunk(th.t_s[500:900], th.gyro_rad_s[500:900], th.accel_m_s2[500:900], sh.t_s[500:900],
                         sh.gyro_rad_s[500:900], sh.accel_m_s2[500:900], r["state"], mounting_block=block, **args)
    # Every chunk must judge by the same settings.
    with pytest.raises(kneel.ParameterError, match="calib_params"):
        first = _core.knee_chunk(th.t_s[:500], th.gyro_rad_s[:500], th.accel_m_s2[:500], sh.t_s[:500], sh.gyro_rad_s[:500],
                                 sh.accel_m_s2[:500], None, sim.calibration.to_dict(), mounting_block=block, **args)
        _core.knee_chunk(th.t_s[500:900], th.gyro_rad_s[500:900], th.accel_m_s2[500:900], sh.t_s[500:900],
                         sh.gyro_rad_s[500:900], sh.accel_m_s2[500:900], first["state"], calib_params={"mounting_window_s": 20.0})


def test_bad_arguments_are_named() -> None:
    sim = recording()
    with pytest.raises(TypeError, match="calib"):
        kneel.check_mounting(sim.thigh, sim.shank, "calib.json")  # type: ignore[arg-type]
    with pytest.raises(kneel.ParameterError, match="mounting_window_s"):
        kneel.check_mounting(sim.thigh, sim.shank, sim.calibration, calib_params={"mounting_window_s": -1.0})
    short: List[kneel.ImuData] = [sim.thigh.window(0.0, 20.0), sim.shank.window(0.0, 30.0)]
    with pytest.raises(ValueError, match="sample counts"):
        kneel.check_mounting(short[0], short[1], sim.calibration)


def test_a_simulated_slip_is_found() -> None:
    """The simulator's own slip (config: shank.slip), found by check_mounting and warned of by
    knee_angle."""
    config = {"shank": {"slip": {"at_s": 45.0, "angle_deg": 10.0, "axis": [1.0, 0.0, 0.0]}}}
    sim = kneel.simulate(seed=6, speeds_mph=(1.0, 2.0), segment_s=30.0, config=config)
    assert sim.config["shank"]["slip"]["duration_s"] == 0.5
    with pytest.warns(kneel.MountingWarning, match="the shank unit may have moved"):
        knee = kneel.knee_angle(sim.thigh, sim.shank, static_s=(1.0, 9.5), functional_s=(10.0, 45.0), calib_params=WINDOW)
    assert knee.mounting is not None
    after = [w for w in knee.mounting.windows if w["window_s"][0] > 46.0]
    assert after and all(abs(w["axis_change_deg"][1] - 10.0) < 1.5 for w in after), after
    # No standing after the slip to calibrate again on.
    assert knee.mounting.recalibrate_s is None


def test_several_standing_windows_calibrate_again_part_way_through() -> None:
    """knee_angle with a list of standing windows, as `kneel angle --static A:B --static C:D`:
    after the shank unit was twisted while the subject stood, the second calibration mends the
    angle after it, and each part's check is quiet."""
    config = {"shank": {"slip": {"at_s": 42.0, "angle_deg": 10.0}}}
    sim = kneel.simulate(seed=2, speeds_mph=(2.0, 0.0, 3.0), segment_s=30.0, random_mountings=True, config=config)
    with pytest.warns(kneel.MountingWarning, match=r"the shank unit may have moved.*to calibrate again there, give that window too, static_s=\[\(A, B\), \(4\d\.\d, 6\d\.\d\)\]"):
        one = kneel.knee_angle(sim.thigh, sim.shank, static_s=(1.0, 9.5))
    with warnings.catch_warnings():
        warnings.simplefilter("error", kneel.MountingWarning)
        two = kneel.knee_angle(sim.thigh, sim.shank, static_s=[(1.0, 9.5), (43.0, 69.0)])
    assert len(one.parts) == 1 and one.parts[0].calibration is one.calibration
    # The check offers the standing pose after the twist, and calibrated there too the angle
    # is as with the window given by hand.
    assert one.mounting is not None and one.mounting.recalibrate_s is not None
    a, b = one.mounting.recalibrate_s
    assert 42.0 < a < 45.0 and 68.0 < b <= 70.0, (a, b)
    assert one.mounting.to_dict()["recalibrate_s"] == [a, b]
    assert kneel.MountingCheck.from_dict(one.mounting.to_dict()).recalibrate_s == (a, b)
    with warnings.catch_warnings():
        warnings.simplefilter("error", kneel.MountingWarning)
        offered = kneel.knee_angle(sim.thigh, sim.shank, static_s=[(1.0, 9.5), (a, b)])
    assert all(p.mounting is not None and p.mounting.recalibrate_s is None for p in offered.parts)
    assert len(two.parts) == 2 and two.calibration is two.parts[0].calibration
    assert two.parts[1].start_s == 43.0 and two.parts[0].end_s < 43.0 and two.parts[1].end_s == float(sim.thigh.t_s[-1])
    after = sim.truth.t_s > 72.0
    rms = lambda k: float(np.sqrt(np.mean((k.knee_deg[after] - sim.truth.knee_deg[after]) ** 2)))
    assert rms(two) < 0.3 < rms(one), (rms(two), rms(one))
    assert rms(offered) < 0.3, rms(offered)
    # A list of one window is that window; functional windows go one per standing window.
    with pytest.warns(kneel.MountingWarning):
        single = kneel.knee_angle(sim.thigh, sim.shank, static_s=[(1.0, 9.5)])
    np.testing.assert_array_equal(single.knee_deg, one.knee_deg)
    given = kneel.knee_angle(sim.thigh, sim.shank, static_s=[(1.0, 9.5), (43.0, 69.0)], functional_s=[(10.0, 40.0), (70.0, 100.0)])
    assert given.parts[1].calibration.quality is not None
    assert given.parts[1].calibration.quality["functional_window_s"][0] >= 70.0
    with pytest.raises(ValueError, match="one movement window per standing window"):
        kneel.knee_angle(sim.thigh, sim.shank, static_s=[(1.0, 9.5), (43.0, 69.0)], functional_s=[(10.0, 40.0)])
    with pytest.raises(ValueError, match="follow one another"):
        kneel.knee_angle(sim.thigh, sim.shank, static_s=[(43.0, 69.0), (1.0, 9.5)])
    with pytest.raises(TypeError, match="functional_s"):
        kneel.knee_angle(sim.thigh, sim.shank, static_s=[(1.0, 9.5), (43.0, 69.0)], functional_s=(10.0, 40.0))


def test_several_windows_give_the_clis_bytes(tmp_path: Path) -> None:
    cli = cli_binary()
    if cli is None:
        pytest.skip("the kneel CLI is not built (cargo build -p kneel-cli, or set KNEEL_CLI)")
    config = {"shank": {"slip": {"at_s": 42.0, "angle_deg": 10.0}}}
    sim = kneel.simulate(seed=3, speeds_mph=(2.0, 0.0, 3.0), segment_s=30.0, config=config, out_dir=tmp_path / "sim")
    knee = kneel.knee_angle(sim.thigh, sim.shank, static_s=[(1.0, 9.5), (43.0, 69.0)])
    knee.to_csv(tmp_path / "py.csv")
    p = subprocess.run([str(cli), "-q", "angle", "--thigh", str(tmp_path / "sim" / "thigh.csv"), "--shank", str(tmp_path / "sim" / "shank.csv"),
                        "--static", "1:9.5", "--static", "43:69", "-o", str(tmp_path / "cli.csv")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "py.csv").read_bytes() == (tmp_path / "cli.csv").read_bytes()


def test_a_manifest_may_give_a_recording_several_windows(tmp_path: Path) -> None:
    kd = pytest.importorskip("kneel.distributed")
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps([
        {"thigh": "t.csv", "shank": "s.csv", "static": [[1.0, 9.5], [43.0, 69.0]], "functional": [[10, 40], [70, 90]]},
        {"thigh": "t.csv", "shank": "s.csv", "static": [[1.0, 9.5], [43.0, "x"]]},
    ]), encoding="utf-8")
    one, bad = kd.read_manifest(manifest, tmp_path / "out")
    assert one.problem is None and one.static_s == [(1.0, 9.5), (43.0, 69.0)] and one.functional_s == [(10.0, 40.0), (70.0, 90.0)], one
    assert bad.problem is not None and "static[1]" in bad.problem, bad
    # A CSV manifest's cell: A:B;C:D.
    table = tmp_path / "manifest.csv"
    table.write_text("thigh,shank,static\nt.csv,s.csv,1:9.5;43:69\n", encoding="utf-8")
    (rec,) = kd.read_manifest(table, tmp_path / "out")
    assert rec.problem is None and rec.static_s == [(1.0, 9.5), (43.0, 69.0)], rec
    # The run's settings hold one window for every recording, and say where several go.
    with pytest.raises(ValueError, match="one standing window for every recording here"):
        kd.process(rec, static_s=[(1.0, 9.5), (43.0, 69.0)])
    sim = kneel.simulate(seed=1, segment_s=5.0, speeds_mph=(1.0,))
    with pytest.raises(ValueError, match="a chain of chunks takes one standing window"):
        kd.knee_angle_chunked(sim.thigh, sim.shank, chunk_samples=500, static_s=[(1.0, 9.5), (12.0, 14.0)],  # type: ignore[arg-type]
                              functional_s=(10.0, 12.0))


def test_each_parts_warning_names_its_calibration() -> None:
    """With several windows, a part whose unit moved warns under its calibration's name, as
    `kneel angle` does."""
    # 2 mph, standing 40–70 s, 3 mph 70–130 s; the shank unit turns at 110 s, after the
    # second calibration's movement window.
    config = {"shank": {"slip": {"at_s": 110.0, "angle_deg": 10.0, "axis": [1.0, 0.0, 0.0]}}}
    sim = kneel.simulate(seed=2, speeds_mph=(2.0, 0.0, 3.0, 3.0), segment_s=30.0, config=config)
    with pytest.warns(kneel.MountingWarning, match="^calibration 2 of 2: the shank unit may have moved"):
        knee = kneel.knee_angle(sim.thigh, sim.shank, static_s=[(1.0, 9.5), (43.0, 69.0)],
                                functional_s=[(10.0, 40.0), (70.0, 105.0)])
    assert knee.parts[0].mounting.warnings == [] and len(knee.parts[1].mounting.warnings) == 1
