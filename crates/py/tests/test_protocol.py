"""The simulated paper protocol end to end through the Python API, with its accuracy:
simulate → incline → IMU-only calibration → knee angle, scored per speed as in the paper's
Table 2 (RMS of the knee error over the samples at each nominal speed)."""

from __future__ import annotations

from typing import Dict

import numpy as np
import pytest

import kneel

from conftest import sim

# The paper's Table 2 (knee RMS error, degrees, at 1–5 mph).
PAPER_TABLE2_DEG = {1.0: 0.7, 2.0: 0.8, 3.0: 1.0, 4.0: 2.3, 5.0: 3.4}


def rms_per_speed(knee: kneel.Knee, s: kneel.Simulation) -> Dict[float, float]:
    t = s.truth
    err = knee.knee_deg - (t.knee_deg - s.calibration.knee0_deg)
    out = {}
    for v in PAPER_TABLE2_DEG:
        k = (t.segment >= 1) & (t.speed_mph == v) & (np.abs(t.belt_speed_mph - v) < 0.01)
        assert k.sum() > 500, v
        out[v] = float(np.sqrt(np.mean(err[k] ** 2)))
    return out


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.linalg.norm(np.cross(a, b), axis=1)
    return np.degrees(np.arctan2(c, np.sum(a * b, axis=1)))


@pytest.mark.parametrize("seed,random_mountings", [(1, False), (2, True)])
def test_paper_protocol_end_to_end(seed: int, random_mountings: bool) -> None:
    s = sim(seed=seed, segment_s=20.0, random_mountings=random_mountings)
    w0, w1 = s.standing_window_s
    static = (w0 + 1.0, w1 - 0.5)

    # Inclination of each IMU against the simulator's truth.
    for imu, up_true in ((s.thigh, s.truth.up_thigh), (s.shank, s.truth.up_shank)):
        inc = imu.incline()
        rms = float(np.sqrt(np.mean(angle_deg(inc.up, up_true) ** 2)))
        assert rms < 2.0, f"{imu.label}: inclination RMS {rms:.2f}°"

    # IMU-only calibration close to the true one.
    cal = kneel.calibrate(s.thigh, s.shank, static_s=static)
    for est, true in ((cal.hinge_thigh, s.calibration.hinge_thigh), (cal.hinge_shank, s.calibration.hinge_shank)):
        err = float(np.degrees(np.arccos(np.clip(np.dot(est, true), -1.0, 1.0))))
        assert err < 2.0, f"hinge axis {err:.2f}° from the truth"
    assert cal.quality is not None and cal.quality["fit_samples"] > 100

    paper_true = rms_per_speed(kneel.knee_angle(s.thigh, s.shank, s.calibration, method="paper"), s)
    paper_imu = rms_per_speed(kneel.knee_angle(s.thigh, s.shank, cal, method="paper"), s)
    fused_imu = rms_per_speed(kneel.knee_angle(s.thigh, s.shank, static_s=static), s)
    report = "\n".join(
        f"{v} mph: paper+true {paper_true[v]:.2f}  paper+imu {paper_imu[v]:.2f}  fused+imu {fused_imu[v]:.2f}  (paper's Table 2: {PAPER_TABLE2_DEG[v]})"
        for v in PAPER_TABLE2_DEG
    )
    print(report)
    for v, table in PAPER_TABLE2_DEG.items():
        # The default pipeline (IMU-only calibration, fusion) and the paper's estimator on
        # the IMU-only calibration both beat the paper's Table 2 at every speed.
        assert fused_imu[v] <= table, report
        assert paper_imu[v] <= table, report
        # The true calibration does not know the sensors' axis misalignment, which the
        # IMU-only calibration absorbs: it may be a little worse.
        assert paper_true[v] <= table + 0.3, report
    # The gyro-aided fusion is what makes running usable: well below the paper at 4–5 mph.
    assert fused_imu[5.0] < 0.5 * PAPER_TABLE2_DEG[5.0], report
