"""Knee accuracy against the best open 6D filter through the same knee estimator: on the
simulated paper protocol (simulator truth, sensors that average over their sample period as real
MEMS IMUs do), the paper's hinge estimator on kneel's causal inclinations is at least as accurate
as on VQF's (Laidig & Seel 2023, `pip install vqf`) at every speed, averaged over four seeds
(one seed's knee error is mostly the constant tilt its accelerometer biases give, which both
filters share). The offline figures are printed: offline VQF + the hinge estimator is the better
of the two offline (docs/benchmarks.md). The test command installs vqf."""

from __future__ import annotations

from typing import Callable, Dict, List

import numpy as np
import vqf  # type: ignore[import-untyped]  # the `test` extra and the test command install it

import kneel


def up_from_quat(q: np.ndarray) -> np.ndarray:
    """Earth z (up) in the sensor frame for unit quaternions (w, x, y, z), sensor to earth."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


def vqf_up(imu: kneel.ImuData, offline: bool) -> np.ndarray:
    ts = float(np.median(np.diff(imu.t_s)))
    g = np.ascontiguousarray(imu.gyro_rad_s, dtype=np.float64)
    a = np.ascontiguousarray(imu.accel_m_s2, dtype=np.float64)
    out = vqf.offlineVQF(g, a, None, ts) if offline else vqf.VQF(ts).updateBatch(g, a)
    return up_from_quat(out["quat6D"])


def test_kneel_inclinations_give_a_knee_angle_at_least_as_good_as_vqfs() -> None:
    ups: Dict[str, Callable[[kneel.ImuData], np.ndarray]] = {
        "kneel causal": lambda imu: imu.incline().up,
        "kneel smoothed": lambda imu: imu.incline(smooth=True).up,
        "VQF": lambda imu: vqf_up(imu, False),
        "VQF offline": lambda imu: vqf_up(imu, True),
    }
    speeds = (1.0, 2.0, 3.0, 4.0, 5.0)
    rms: Dict[str, Dict[float, List[float]]] = {name: {v: [] for v in speeds} for name in ups}
    for seed in (1, 2, 3, 4):
        s = kneel.simulate(seed=seed, segment_s=30.0)
        truth = np.asarray(s.truth.knee_deg)
        speed = np.asarray(s.truth.speed_mph)
        for name, f in ups.items():
            knee = kneel.hinge_angle(f(s.thigh), f(s.shank), s.calibration).knee_deg
            for v in speeds:
                m = speed == v
                rms[name][v].append(float(np.sqrt(np.mean((knee[m] - truth[m]) ** 2))))
    failures = []
    for v in speeds:
        mean = {name: float(np.mean(r[v])) for name, r in rms.items()}
        print(f"{v:g} mph: " + ", ".join(f"{n} {r:.2f}°" for n, r in mean.items()))
        if mean["kneel causal"] > mean["VQF"]:
            failures.append(f"{v:g} mph: kneel causal {mean['kneel causal']:.2f}° > VQF {mean['VQF']:.2f}°")
    assert not failures, "\n".join(failures)
