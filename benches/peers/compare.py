#!/usr/bin/env python3
"""Side-by-side inclination filters on the same inputs: kneel vs VQF, Fusion (imufusion), ahrs.

Run through `benches/peers/run`, which installs the peers and the kneel package from the
working tree into `benches/peers/.venv`. For every input (the BROAD trials in ../shared/data
and a simulated treadmill recording) and every filter it reports samples per second (wall time
of one batch call, one thread) and the RMS inclination error against the reference `up`.
Writes a Markdown table to stdout and to the file given by --out.
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
G = 9.80665
# One thread for kneel too, as for every peer: its smoother would otherwise run its backward
# and forward filters on two threads at once (read when kneel is imported, in main).
os.environ["RAYON_NUM_THREADS"] = "1"


def up_from_quat_z_up(q: np.ndarray) -> np.ndarray:
    """Third row of R(q) for unit quaternions (w, x, y, z) sensor→earth with earth z up."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


def rms_deg(up_est: np.ndarray, up_ref: np.ndarray, mask: np.ndarray) -> float:
    a = up_est / np.linalg.norm(up_est, axis=1, keepdims=True)
    b = up_ref
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    dot = np.sum(a * b, axis=1)
    e = np.degrees(np.arctan2(cross, dot))
    m = mask & np.isfinite(e)
    return float(np.sqrt(np.mean(e[m] ** 2)))


def broad_inputs(data: Path):
    d = data / "broad"
    if not d.is_dir():
        print(f"BROAD data not found at {d}: skipped", file=sys.stderr)
        return []
    out = []
    for p in sorted(d.glob("*.csv")):
        raw = np.genfromtxt(p, delimiter=",", skip_header=1, filling_values=np.nan)
        t = raw[:, 0]
        up = raw[:, 7:10]
        mask = (raw[:, 10] == 1) & np.all(np.isfinite(up), axis=1)
        out.append((p.stem, t, raw[:, 1:4].copy(), raw[:, 4:7].copy(), up, mask))
    return out


def sim_inputs(kneel):
    """The simulated paper protocol (standing, then 1–5 mph for 60 s each), both segments."""
    rec = kneel.simulate(seed=1)
    res = []
    for seg in ("thigh", "shank"):
        s = getattr(rec, seg)
        up = np.asarray(getattr(rec.truth, f"up_{seg}"))
        mask = np.asarray(rec.truth.speed_mph) > 0
        res.append((f"simulated protocol, {seg}", np.asarray(s.t_s), np.asarray(s.gyro_rad_s), np.asarray(s.accel_m_s2), up, mask))
    return res


def run_kneel(kneel, t, gyr, acc, smooth=False, **params):
    t0 = time.perf_counter()
    r = kneel.incline(gyr, acc, t=t, smooth=smooth, **params)
    el = time.perf_counter() - t0
    return np.asarray(r.up), el


def run_vqf(t, gyr, acc, offline=False):
    import vqf

    ts = float(np.median(np.diff(t)))
    g = np.ascontiguousarray(gyr, dtype=np.float64)
    a = np.ascontiguousarray(acc, dtype=np.float64)
    t0 = time.perf_counter()
    if offline:
        out = vqf.offlineVQF(g, a, None, ts)
    else:
        out = vqf.VQF(ts).updateBatch(g, a)
    el = time.perf_counter() - t0
    return up_from_quat_z_up(out["quat6D"]), el


def run_fusion(t, gyr, acc):
    import imufusion

    ahrs = imufusion.Ahrs()
    ahrs.set_sample_period(float(np.median(np.diff(t))))
    g = np.ascontiguousarray(np.degrees(gyr))
    a = np.ascontiguousarray(acc / G)
    quats = np.empty((len(t), 4))
    t0 = time.perf_counter()
    for i in range(len(t)):
        ahrs.update_no_magnetometer(g[i], a[i])
        quats[i] = ahrs.get_quaternion()
    el = time.perf_counter() - t0
    return up_from_quat_z_up(quats), el


def run_ahrs_ekf(t, gyr, acc):
    from ahrs.filters import EKF

    fs = 1.0 / float(np.median(np.diff(t)))
    t0 = time.perf_counter()
    f = EKF(gyr=gyr, acc=acc, frequency=fs, frame="NED")
    el = time.perf_counter() - t0
    return up_from_quat_z_up(f.Q), el


def many_line(kneel, inputs, totals, repeat: int) -> str:
    """All inputs through `kneel.incline_many` in one call (one thread, four filters in the
    vector lanes), causal and smoothed, checked equal to `kneel.incline` on each, against the
    peers' totals."""
    recs = [(g, a, t) for _, t, g, a, _, _ in inputs]
    n = sum(len(t) for _, t, *_ in inputs)
    lines = []
    for smooth, mine, peer in ((False, "kneel (causal)", "VQF"), (True, "kneel (smoothed)", "VQF offline")):
        best = math.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            many = kneel.incline_many(recs, smooth=smooth)
            best = min(best, time.perf_counter() - t0)
        for (label, t, g, a, _, _), m in zip(inputs, many):
            one = kneel.incline(g, a, t=t, smooth=smooth)
            if not (np.array_equal(m.up, one.up) and np.array_equal(m.flags, one.flags)):
                raise SystemExit(f"{label}: incline_many(smooth={smooth}) differs from incline")
        thr = n / best
        line = (
            f"All {len(inputs)} inputs in one call of `kneel.incline_many(smooth={smooth})` (one thread; "
            f"the same outputs as {mine}, checked): **{thr / 1e6:.3f} M samples/s**"
        )
        for name in (mine, peer):
            m, el = totals[name]
            line += f"; {name} one input after the other: {m / el / 1e6:.3f} M samples/s ({thr / (m / el):.2f}×)"
        print(line, file=sys.stderr)
        lines.append(line + ".")
    return "\n\n".join(lines) + "\n"


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=None, help="also write the Markdown table here")
    ap.add_argument("--skip-ahrs", action="store_true", help="skip the pure-Python ahrs EKF (slow)")
    ap.add_argument("--repeat", type=int, default=3, help="timing repetitions of the fast filters (best is kept)")
    args = ap.parse_args()

    import kneel

    inputs = broad_inputs(args.data) + sim_inputs(kneel)
    filters = [
        ("kneel (causal)", lambda t, g, a: run_kneel(kneel, t, g, a)),
        ("kneel (smoothed)", lambda t, g, a: run_kneel(kneel, t, g, a, smooth=True)),
        # The rule for sensors whose samples are means over the period ending at them.
    ]
    filters += [
        ("VQF", lambda t, g, a: run_vqf(t, g, a)),
        ("VQF offline", lambda t, g, a: run_vqf(t, g, a, offline=True)),
        ("Fusion (imufusion)", run_fusion),
    ]
    if not args.skip_ahrs:
        filters.append(("ahrs EKF", run_ahrs_ekf))
    fast = {"kneel (causal)", "kneel (smoothed)", "VQF", "VQF offline"}

    rows = []
    totals = {name: [0.0, 0.0] for name, _ in filters}
    errs = {name: [] for name, _ in filters}
    for label, t, g, a, up_ref, mask in inputs:
        cells = [label, str(len(t))]
        for name, fn in filters:
            best = math.inf
            up = None
            for _ in range(args.repeat if name in fast else 1):
                up, el = fn(t, g, a)
                best = min(best, el)
            e = rms_deg(up, up_ref, mask)
            errs[name].append(e)
            totals[name][0] += len(t)
            totals[name][1] += best
            cells.append(f"{e:.3f}° / {len(t) / best / 1e6:.3f} M/s")
            print(f"{label:40s} {name:20s} {e:7.3f} deg  {len(t) / best:12.0f} samples/s", file=sys.stderr)
        rows.append(cells)
    head = ["input", "samples"] + [n for n, _ in filters]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    broad_n = sum(1 for r in rows if not r[0].startswith("simulated"))
    mean_cells = ["mean RMS over BROAD", ""]
    thr_cells = ["throughput, all inputs", ""]
    for name, _ in filters:
        mean_cells.append(f"{np.mean(errs[name][:broad_n]):.3f}°" if broad_n else "–")
        n, el = totals[name]
        thr_cells.append(f"{n / el / 1e6:.3f} M samples/s")
    lines += ["| " + " | ".join(mean_cells) + " |", "| " + " | ".join(thr_cells) + " |"]
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    text = (
        f"Machine: {machine()}. kneel commit {commit}. Command: `benches/peers/run`.\n"
        "Each cell: RMS inclination error / samples per second (one batch call, one thread, best of "
        f"{args.repeat} for the compiled filters).\n\n" + "\n".join(lines) + "\n"
    )
    text += "\n" + many_line(kneel, inputs, totals, args.repeat)
    text += "\n" + knee_table(kneel)
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


def knee_table(kneel):
    """Knee RMS error per speed on the simulated protocol (seed 1, true calibration): the paper's
    hinge estimator (`kneel.hinge_angle`) on each filter's inclinations, and kneel's own fused and
    offline pipelines."""
    rec = kneel.simulate(seed=1)
    cal = rec.calibration
    truth = np.asarray(rec.truth.knee_deg)
    speed = np.asarray(rec.truth.speed_mph)
    th, sh = rec.thigh, rec.shank
    cols = {}
    for name, fn in [
        ("kneel causal", lambda s: run_kneel(kneel, s.t_s, s.gyro_rad_s, s.accel_m_s2)[0]),
        ("kneel smoothed", lambda s: run_kneel(kneel, s.t_s, s.gyro_rad_s, s.accel_m_s2, smooth=True)[0]),
        ("VQF", lambda s: run_vqf(np.asarray(s.t_s), np.asarray(s.gyro_rad_s), np.asarray(s.accel_m_s2))[0]),
        ("VQF offline", lambda s: run_vqf(np.asarray(s.t_s), np.asarray(s.gyro_rad_s), np.asarray(s.accel_m_s2), offline=True)[0]),
    ]:
        cols[f"paper estimator on {name} inclinations"] = kneel.hinge_angle(fn(th), fn(sh), cal).knee_deg
    cols["kneel fused (causal)"] = kneel.knee_angle(th, sh, cal, smooth=False).knee_deg
    cols["kneel offline (smoothed, default)"] = kneel.knee_angle(th, sh, cal).knee_deg
    head = ["speed"] + list(cols)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for v in sorted(set(speed.tolist())):
        m = speed == v
        label = "standing" if v == 0 else f"{v:g} mph"
        lines.append("| " + " | ".join([label] + [f"{np.sqrt(np.mean((k[m] - truth[m]) ** 2)):.2f}°" for k in cols.values()]) + " |")
    return (
        "Knee RMS error on the simulated protocol (seed 1, true calibration), per speed: the paper's hinge "
        "estimator on each filter's inclinations, and kneel's fused and offline estimators.\n\n" + "\n".join(lines) + "\n"
    )


if __name__ == "__main__":
    sys.exit(main())
