"""Gait cycles (`kneel.gait_cycles`, `kneel gait`): the initial contacts found in the shank's
gyro against the simulator's true heel strikes, the strides against those cut at the true
contacts out of the true knee, parity with the command line, errors."""

from __future__ import annotations

import importlib.util
import json
import types
from pathlib import Path
from typing import Any, Dict, List, Tuple

import numpy as np
import pytest

import kneel

from conftest import sim
from test_cli_parity import assert_same_to_printed_precision, cli_binary, read_text_columns, run

# The strides CSV of `kneel gait` (STRIDES_HEADER of crates/cli/src/commands/gait.rs).
STRIDES_HEADER = (
    "stride,start_s,end_s,duration_s,cadence_spm,knee_contact_deg,stance_peak_deg,stance_peak_pct,"
    "stance_min_deg,stance_min_pct,swing_peak_deg,swing_peak_pct,rom_deg,swing_rate_rad_s"
).split(",")


@pytest.fixture(scope="module")
def walk() -> Tuple[kneel.Simulation, kneel.Knee]:
    """Standing 10 s, then 1–5 mph for 20 s each; the knee with the IMU-only calibration."""
    s = sim(seed=1, segment_s=20.0)
    return s, kneel.knee_angle(s.thigh, s.shank, static_s=(1.0, 9.5))


def matched(a: kneel.GaitCycles, b: kneel.GaitCycles, tol_s: float = 0.1) -> List[Tuple[int, int]]:
    """Pairs (i, j) of strides of `a` and `b` whose start and end agree within `tol_s`."""
    out = []
    for i, (start, end) in enumerate(zip(a.strides["start_s"], a.strides["end_s"])):
        j = int(np.argmin(np.abs(b.strides["start_s"] - start)))
        if abs(b.strides["start_s"][j] - start) < tol_s and abs(b.strides["end_s"][j] - end) < tol_s:
            out.append((i, j))
    return out


def test_the_contacts_are_the_true_heel_strikes(walk: Tuple[kneel.Simulation, kneel.Knee]) -> None:
    s, knee = walk
    g = kneel.gait_cycles(knee, s.shank)
    strikes = s.heel_strikes_s
    assert strikes.ndim == 1 and len(strikes) > 80 and np.all(np.diff(strikes) > 0)
    assert strikes[0] > s.standing_window_s[1]
    contacts = g.events["contact_s"][np.isfinite(g.events["contact_s"])]
    assert len(contacts) > 80
    # Every true heel strike of steady walking or running (the belt at the segment's speed) has
    # a contact near it: the detector's bias on the simulator is −53…+20 ms by speed.
    nominal = np.interp(strikes, s.truth.t_s, s.truth.speed_mph)
    belt = np.interp(strikes, s.truth.t_s, s.truth.belt_speed_mph)
    steady = (nominal > 0) & (np.abs(belt - nominal) < 0.01)
    assert steady.sum() > 0.8 * len(strikes)
    for h in strikes[steady]:
        assert np.min(np.abs(contacts - h)) < 0.06, f"no contact within 60 ms of the heel strike at {h:.3f} s"
    # ... and no contact is far from a true one, but one the recording's end may cut short.
    end = s.truth.t_s[-1]
    for c in contacts[contacts < end - 0.15]:
        assert np.min(np.abs(strikes - c)) < 0.15, f"the contact at {c:.3f} s is no heel strike"
    assert abs(len(g) - (len(strikes) - 1)) <= 2, (len(g), len(strikes), g.rejected)
    assert len(g.rejected) <= 2, g.rejected
    assert len(g.events["mid_swing_s"]) == len(g.events["swing_rate_rad_s"]) == len(g.events["contact_s"])
    assert np.all(g.events["swing_rate_rad_s"] >= 1.0)


def test_strides_agree_with_the_truths(walk: Tuple[kneel.Simulation, kneel.Knee]) -> None:
    s, knee = walk
    g = kneel.gait_cycles(knee, s.shank)
    # The true knee cut at the true heel strikes (any object with t_s and knee_deg will do).
    truth = kneel.gait_cycles(s.truth, contacts_s=s.heel_strikes_s)
    assert len(truth) >= len(s.heel_strikes_s) - 3, truth.rejected
    assert np.all(np.isnan(truth.strides["swing_rate_rad_s"]))
    np.testing.assert_array_equal(truth.events["contact_s"], s.heel_strikes_s)
    assert len(truth.events["mid_swing_s"]) == 0
    pairs = matched(g, truth)
    assert len(pairs) >= 0.9 * len(truth)
    for col in ("swing_peak_deg", "rom_deg"):
        diff = np.array([g.strides[col][i] - truth.strides[col][j] for i, j in pairs])
        assert np.mean(np.abs(diff)) < 1.5, f"{col}: mean difference {np.mean(np.abs(diff)):.2f}°"
    # Gait: the swing's peak flexion comes at 60–80 % of the cycle.
    assert g.summary is not None and 60.0 < g.summary["swing_peak_pct"]["mean"] < 80.0
    assert np.all(np.isfinite(g.strides["swing_rate_rad_s"]))


def test_the_result_object(walk: Tuple[kneel.Simulation, kneel.Knee]) -> None:
    s, knee = walk
    g = kneel.gait_cycles(knee, s.shank)
    n = len(g)
    assert n > 80 and repr(g) == f"GaitCycles(strides={n}, rejected={len(g.rejected)})"
    table = g.to_dict()
    assert list(table) == STRIDES_HEADER
    np.testing.assert_array_equal(table["stride"], np.arange(1, n + 1))
    assert all(v.shape == (n,) and v.dtype == np.float64 for k, v in g.strides.items())
    np.testing.assert_allclose(g.strides["cadence_spm"], 120.0 / g.strides["duration_s"], rtol=1e-15)
    np.testing.assert_allclose(g.strides["duration_s"], g.strides["end_s"] - g.strides["start_s"], rtol=1e-12)
    assert np.all(np.diff(g.strides["start_s"]) > 0)
    assert g.cycles.shape == (n, 101)
    np.testing.assert_allclose(g.percent, np.linspace(0.0, 100.0, 101), atol=1e-12)
    np.testing.assert_allclose(g.cycles[:, 0], g.strides["knee_contact_deg"], atol=1e-9)
    assert np.all(g.cycles.max(axis=1) <= g.strides["swing_peak_deg"] + 1e-9)
    # The summary: mean ± SD of the strides' parameters and their mean cycle.
    summary = g.summary
    assert summary is not None and summary["strides"] == n
    for key in ("duration_s", "cadence_spm", "knee_contact_deg", "stance_peak_deg", "stance_min_deg", "swing_peak_deg", "swing_peak_pct", "rom_deg"):
        assert summary[key]["mean"] == pytest.approx(np.mean(g.strides[key]), rel=1e-12), key
        assert summary[key]["sd"] == pytest.approx(np.std(g.strides[key], ddof=1), rel=1e-9), key
    np.testing.assert_allclose(summary["cycle_mean_deg"], g.cycles.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(summary["cycle_sd_deg"], g.cycles.std(axis=0, ddof=1), rtol=1e-9, atol=1e-12)
    # The knee's own calibration by default; the same given by hand, or as a mapping.
    same = kneel.gait_cycles(knee, s.shank, knee.calibration)
    np.testing.assert_array_equal(same.strides["start_s"], g.strides["start_s"])
    by_dict = kneel.gait_cycles(knee, s.shank, knee.calibration.to_dict())  # type: ignore[arg-type]
    np.testing.assert_array_equal(by_dict.cycles, g.cycles)
    if importlib.util.find_spec("pandas") is not None:
        frame = g.to_pandas()
        assert list(frame.columns) == STRIDES_HEADER and len(frame) == n
        np.testing.assert_array_equal(frame["rom_deg"].to_numpy(), g.strides["rom_deg"])


def test_settings_by_name_or_from_a_config(walk: Tuple[kneel.Simulation, kneel.Knee]) -> None:
    s, knee = walk
    a = kneel.gait_cycles(knee, s.shank, params={"cycle_points": 51})
    assert a.cycles.shape == (len(a), 51)
    np.testing.assert_allclose(a.percent, np.arange(51) * 2.0, atol=1e-12)
    b = kneel.gait_cycles(knee, s.shank, params=kneel.Config(gait={"cycle_points": 51}))
    np.testing.assert_array_equal(a.cycles, b.cycles)
    assert kneel.Config().gait == kneel._core.default_gait_params()
    # A threshold above every swing: no strides.
    none = kneel.gait_cycles(knee, s.shank, params={"min_swing_rate_rad_s": 1000.0})
    assert len(none) == 0 and none.summary is None and len(none.events["mid_swing_s"]) == 0


def test_a_stride_over_a_held_knee_sample_is_left_out(walk: Tuple[kneel.Simulation, kneel.Knee]) -> None:
    s, knee = walk
    g = kneel.gait_cycles(knee, s.shank)
    k = len(g) // 2
    mid = 0.5 * (g.strides["start_s"][k] + g.strides["end_s"][k])
    flags = knee.flags.copy()
    flags[np.searchsorted(knee.t_s, mid)] |= kneel.KneeFlags.INVALID_INPUT
    held = types.SimpleNamespace(t_s=knee.t_s, knee_deg=knee.knee_deg, flags=flags)
    h = kneel.gait_cycles(held, s.shank, knee.calibration)
    assert len(h) == len(g) - 1
    assert any(abs(r["start_s"] - g.strides["start_s"][k]) < 1e-9 and "invalid input" in r["reason"] for r in h.rejected), h.rejected
    # Other flags do not leave strides out.
    flagged = types.SimpleNamespace(t_s=knee.t_s, knee_deg=knee.knee_deg, flags=knee.flags | kneel.KneeFlags.BRIDGED)
    assert len(kneel.gait_cycles(flagged, s.shank, knee.calibration)) == len(g)


def test_standing_only_gives_no_strides() -> None:
    s = sim(seed=2, speeds_mph=(), standing_s=15.0)
    assert len(s.heel_strikes_s) == 0
    knee = kneel.knee_angle(s.thigh, s.shank, s.calibration)
    g = kneel.gait_cycles(knee, s.shank)
    assert len(g) == 0 and g.summary is None and g.rejected == []
    assert g.cycles.shape == (0, 101)
    assert all(len(v) == 0 for v in g.events.values())
    assert list(g.to_dict()) == STRIDES_HEADER and all(len(v) == 0 for v in g.to_dict().values())
    # Fewer than two contacts make no stride either.
    one = kneel.gait_cycles(knee, contacts_s=[3.0])
    assert len(one) == 0 and one.summary is None
    np.testing.assert_array_equal(one.events["contact_s"], [3.0])


def test_errors_name_the_problem(walk: Tuple[kneel.Simulation, kneel.Knee]) -> None:
    s, knee = walk
    n = len(knee)
    short = types.SimpleNamespace(t_s=knee.t_s, knee_deg=knee.knee_deg[:-1])
    with pytest.raises(ValueError, match=rf"knee\.knee_deg: expected {n} samples \(the length of knee\.t_s\), found {n - 1}"):
        kneel.gait_cycles(short, s.shank, knee.calibration)
    bad_flags = types.SimpleNamespace(t_s=knee.t_s, knee_deg=knee.knee_deg, flags=knee.flags[:10])
    with pytest.raises(ValueError, match=r"knee\.flags: expected .* found 10"):
        kneel.gait_cycles(bad_flags, contacts_s=s.heel_strikes_s)
    gyro = types.SimpleNamespace(t_s=s.shank.t_s, gyro_rad_s=s.shank.gyro_rad_s[:-5])
    with pytest.raises(ValueError, match=rf"shank\.gyro_rad_s: expected {len(s.shank)} samples .* found {len(s.shank) - 5}"):
        kneel.gait_cycles(knee, gyro)  # type: ignore[arg-type]
    with pytest.raises(kneel.ParameterError, match="unknown field `min_swing_rate`"):
        kneel.gait_cycles(knee, s.shank, params={"min_swing_rate": 2.0})
    with pytest.raises(kneel.ParameterError, match="cycle_points"):
        kneel.gait_cycles(knee, s.shank, params={"cycle_points": 1})
    with pytest.raises(kneel.ParameterError, match="max_stride_s"):
        kneel.gait_cycles(knee, contacts_s=s.heel_strikes_s, params={"min_stride_s": 2.0, "max_stride_s": 1.0})
    with pytest.raises(kneel.ParameterError, match="min_stride"):
        kneel.Config(gait={"min_stride": 1.0})
    with pytest.raises(TypeError, match="params: .*a Params is the inclination filter's"):
        kneel.gait_cycles(knee, s.shank, params=kneel.Params())  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="not both"):
        kneel.gait_cycles(knee, s.shank, contacts_s=s.heel_strikes_s)
    with pytest.raises(TypeError, match="give shank .* or contacts_s"):
        kneel.gait_cycles(knee)
    with pytest.raises(TypeError, match="calib: only with shank"):
        kneel.gait_cycles(knee, calib=knee.calibration, contacts_s=s.heel_strikes_s)
    c = s.heel_strikes_s.copy()
    c[5] = c[4]
    with pytest.raises(ValueError, match=r"contacts_s: expected strictly increasing contact times, found .* at index 5"):
        kneel.gait_cycles(knee, contacts_s=c)
    c[5] = np.nan
    with pytest.raises(ValueError, match=r"contacts_s: expected finite"):
        kneel.gait_cycles(knee, contacts_s=c)
    with pytest.raises(ValueError, match=r"contacts_s: expected shape \(N,\)"):
        kneel.gait_cycles(knee, contacts_s=np.zeros((3, 2)))
    with pytest.raises(TypeError, match="contacts_s"):
        kneel.gait_cycles(knee, contacts_s="1.0, 2.0")  # type: ignore[arg-type]
    t = knee.t_s.copy()
    t[100] = t[99]
    with pytest.raises(ValueError, match=r"knee\.t_s: expected strictly increasing sample times, .* at index 100"):
        kneel.gait_cycles(types.SimpleNamespace(t_s=t, knee_deg=knee.knee_deg), contacts_s=s.heel_strikes_s)
    with pytest.raises(TypeError, match="knee: expected a Knee"):
        kneel.gait_cycles(s.shank, s.shank)
    with pytest.raises(TypeError, match="calib: expected a Calibration"):
        kneel.gait_cycles(s.truth, s.shank)
    with pytest.raises(TypeError, match="shank: expected an ImuData"):
        kneel.gait_cycles(knee, knee)  # type: ignore[arg-type]
    # A knee on another time base than the shank's (a raw log on its own clock).
    later = types.SimpleNamespace(t_s=knee.t_s + 1000.0, knee_deg=knee.knee_deg)
    with pytest.raises(ValueError, match="not on one time base"):
        kneel.gait_cycles(later, s.shank, knee.calibration)


def test_gait_matches_the_cli(tmp_path: Path) -> None:
    cli = cli_binary()
    if cli is None:
        pytest.skip("the kneel CLI is not built (cargo build -p kneel-cli, or set KNEEL_CLI)")
    s = kneel.simulate(seed=1, segment_s=20.0, out_dir=tmp_path)
    heel = read_text_columns(tmp_path / "heel_strikes.csv")
    assert list(heel) == ["t"]
    assert_same_to_printed_precision("heel_strikes.t", s.heel_strikes_s, heel["t"])
    calib, knee_csv = tmp_path / "calib.json", tmp_path / "knee.csv"
    run(cli, "angle", "--thigh", tmp_path / "thigh.csv", "--shank", tmp_path / "shank.csv", "--static", "1:9.5", "--save-calib", calib, "-o", knee_csv)
    strides_csv, cycles_csv, report = tmp_path / "strides.csv", tmp_path / "cycles.csv", tmp_path / "gait.json"
    run(cli, "gait", "--knee", knee_csv, "--shank", tmp_path / "shank.csv", "--calib", calib, "-o", strides_csv, "--cycles", cycles_csv, "--json", report)
    # The package on the CLI's own knee CSV, shank CSV and calibration.
    cols = read_text_columns(knee_csv)
    knee = types.SimpleNamespace(**{k: np.array([float(x) for x in cols[c]]) for k, c in (("t_s", "t"), ("knee_deg", "knee_deg"), ("flags", "flags"))})
    g = kneel.gait_cycles(knee, kneel.read_log(tmp_path / "shank.csv"), kneel.Calibration.read(calib))
    assert len(g) > 80
    printed = read_text_columns(strides_csv)
    assert list(printed) == STRIDES_HEADER
    for name, values in g.to_dict().items():
        assert_same_to_printed_precision(name, np.asarray(values), printed[name])
    cycles = read_text_columns(cycles_csv)
    assert list(cycles)[:3] == ["stride", "start_s", "duration_s"] and len(cycles) == 3 + len(g.percent)
    for q, pct in enumerate(g.percent):
        assert f"p{pct:g}" in cycles
        assert_same_to_printed_precision(f"p{pct:g}", g.cycles[:, q], cycles[f"p{pct:g}"])
    # Written by the package: the CLI's bytes.
    g.to_csv(tmp_path / "py_strides.csv")
    g.cycles_to_csv(tmp_path / "py_cycles.csv")
    assert (tmp_path / "py_strides.csv").read_bytes() == strides_csv.read_bytes()
    assert (tmp_path / "py_cycles.csv").read_bytes() == cycles_csv.read_bytes()
    # The JSON report: the same summary, events and rejected strides, number for number.
    doc: Dict[str, Any] = json.loads(report.read_text(encoding="utf-8"))
    assert doc["summary"] == g.summary
    assert doc["rejected"] == g.rejected
    assert doc["params"] == kneel.Config().gait
    for key, values in g.events.items():
        assert [np.nan if v is None else v for v in doc["events"][key]] == pytest.approx(values.tolist(), rel=0, abs=0, nan_ok=True), key


def test_a_reversed_hinge_axis_is_warned_about(walk: Tuple[kneel.Simulation, kneel.Knee]) -> None:
    s, knee = walk
    good = kneel.gait_cycles(knee, s.shank)
    assert good.warning is None
    c = knee.calibration
    flipped = kneel.Calibration(c.hinge_thigh, -np.asarray(c.hinge_shank), c.m12_0, c.knee0_deg)
    with pytest.warns(kneel.GaitWarning, match="largest flexion comes within 50–90 % of the cycle in"):
        bad = kneel.gait_cycles(knee, s.shank, flipped)
    assert bad.warning is not None and "hinge axis" in bad.warning


def test_contacts_timed_by_the_impact(walk: Tuple[kneel.Simulation, kneel.Knee]) -> None:
    s, knee = walk
    g = kneel.gait_cycles(knee, s.shank, params={"contact": "impact"})
    by = np.asarray(g.events["contact_by_impact"], dtype=np.bool_)
    assert g.events["contact_by_impact"].dtype == np.bool_ and by.sum() >= len(by) - 2
    contacts = g.events["contact_s"][by]
    # The simulator's impact starts at the heel strike: within two samples of it.
    for c in contacts:
        assert np.min(np.abs(s.heel_strikes_s - c)) < 0.021, c
    assert not kneel.gait_cycles(knee, s.shank).events["contact_by_impact"].any()
    # Without the accelerometer the impact rule cannot run.
    bare = types.SimpleNamespace(t_s=s.shank.t_s, gyro_rad_s=s.shank.gyro_rad_s)
    with pytest.raises(kneel.ParameterError, match="contact"):
        kneel.gait_cycles(knee, bare, params={"contact": "impact"})  # type: ignore[arg-type]
