#!/usr/bin/env python3
"""The knee as a user gets it, against VQF + the paper's hinge estimator, on the simulated
protocol (simulator truth; seeds 1–4, 30 s per speed; sensors that average over their sample
period). Both sides use the same IMU-only calibration (standing 1–9.5 s plus the walking after
it); kneel's side is `kneel.knee_angle` (gyro-aided fusion with the standing window as
reference pose), causal and offline (its default); VQF's is `kneel.hinge_angle` on VQF's and
offline VQF's inclinations. Prints mean knee RMS error per speed.

Run with the peers' venv: `benches/peers/run` first, then
`benches/peers/.venv/bin/python benches/peers/knee_pipeline.py`.
"""
from __future__ import annotations

import numpy as np

import kneel
from compare import run_vqf


def vqf_up(imu: kneel.ImuData, offline: bool) -> np.ndarray:
    return run_vqf(np.asarray(imu.t_s), np.asarray(imu.gyro_rad_s), np.asarray(imu.accel_m_s2), offline=offline)[0]


def main() -> None:
    static = (1.0, 9.5)
    speeds = (1.0, 2.0, 3.0, 4.0, 5.0)
    names = ("kneel causal (fused)", "VQF + hinge", "kneel offline (default)", "offline VQF + hinge")
    rms: dict = {(n, v): [] for n in names for v in speeds}
    for seed in (1, 2, 3, 4):
        s = kneel.simulate(seed=seed, segment_s=30.0)
        truth = np.asarray(s.truth.knee_deg)
        speed = np.asarray(s.truth.speed_mph)
        cal = kneel.calibrate(s.thigh, s.shank, static)
        knee = {
            names[0]: kneel.knee_angle(s.thigh, s.shank, static_s=static, smooth=False).knee_deg,
            names[1]: kneel.hinge_angle(vqf_up(s.thigh, False), vqf_up(s.shank, False), cal).knee_deg,
            names[2]: kneel.knee_angle(s.thigh, s.shank, static_s=static).knee_deg,
            names[3]: kneel.hinge_angle(vqf_up(s.thigh, True), vqf_up(s.shank, True), cal).knee_deg,
        }
        for n, k in knee.items():
            for v in speeds:
                m = speed == v
                rms[(n, v)].append(float(np.sqrt(np.mean((k[m] - truth[m]) ** 2))))
    print("| speed | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for v in speeds:
        print(f"| {v:g} mph | " + " | ".join(f"{np.mean(rms[(n, v)]):.2f}°" for n in names) + " |")


if __name__ == "__main__":
    main()
