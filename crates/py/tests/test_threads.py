"""The GIL is released during computation, and threads give the serial results. (How much two
threads gain on two cores is a benchmark figure, `docs/benchmarks.md`, not a test.)"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

import kneel

from conftest import sim


def long_input(n: int) -> tuple[np.ndarray, np.ndarray]:
    s = sim(seed=3, speeds_mph=(3.0, 5.0), segment_s=20.0).shank
    reps = -(-n // len(s))
    return np.tile(s.gyro_rad_s, (reps, 1))[:n].copy(), np.tile(s.accel_m_s2, (reps, 1))[:n].copy()


def test_python_runs_while_a_computation_is_in_progress() -> None:
    # Independent of the machine's load: while incline runs in one thread, Python code in
    # this thread keeps running (it could not if the call held the GIL throughout).
    g, a = long_input(150_000)
    done = threading.Event()
    ticks = 0

    def work() -> None:
        kneel.incline(g, a, fs=100.0)
        done.set()

    t = threading.Thread(target=work)
    t0 = time.perf_counter()
    t.start()
    time.sleep(0.01)  # let the call start
    while not done.is_set():
        ticks += 1
    t.join()
    elapsed = time.perf_counter() - t0
    # A held GIL would stop this loop for the whole call (the switch interval is 5 ms).
    assert ticks > 1000, f"{ticks} loop iterations in {elapsed:.3f} s while incline ran"


def test_thread_pool_over_recordings_gives_the_serial_results() -> None:
    from concurrent.futures import ThreadPoolExecutor

    recs = [sim(seed=s, speeds_mph=(3.0,), segment_s=10.0) for s in (21, 22, 23, 24)]
    serial = [kneel.knee_angle(r.thigh, r.shank, static_s=(1.0, 9.5)).knee_deg for r in recs]
    with ThreadPoolExecutor(max_workers=2) as pool:
        parallel = list(pool.map(lambda r: kneel.knee_angle(r.thigh, r.shank, static_s=(1.0, 9.5)).knee_deg, recs))
    for a, b in zip(serial, parallel):
        np.testing.assert_array_equal(a, b)


def test_one_thread_gives_the_results_of_several(tmp_path: Path) -> None:
    # The thigh and shank filters (and each smoother's backward and forward filters) run on
    # threads of their own when the budget allows; with RAYON_NUM_THREADS=1 the causal filters
    # run one after the other and the two smoothers side by side in one thread's vector lanes,
    # in a fresh process (the budget is read once per process). The same numbers.
    code = (
        "import sys, numpy as np, kneel\n"
        "s = kneel.simulate(seed=4, segment_s=8.0, speeds_mph=(2.0, 5.0))\n"
        "k = kneel.knee_angle(s.thigh, s.shank, static_s=(1.0, 9.0))\n"
        "c = kneel.knee_angle(s.thigh, s.shank, static_s=(1.0, 9.0), smooth=False)\n"
        "i = kneel.incline(s.shank.gyro_rad_s, s.shank.accel_m_s2, t=s.shank.t_s, smooth=True)\n"
        "u = (s.thigh.t_s, s.thigh.gyro_rad_s, s.thigh.accel_m_s2, s.shank.t_s, s.shank.gyro_rad_s, s.shank.accel_m_s2)\n"
        "w = kneel._core.knee_chunk(*u, None, None, (1.0, 9.0), whole=True, smooth=True)\n"
        "np.savez(sys.argv[1], k=k.knee_deg, c=c.knee_deg, i=i.up, w=w['knee']['knee_deg'], wt=w['thigh']['up'], ws=w['shank']['up'])\n"
    )
    out = {}
    for threads in ("1", "2", "4"):
        path = tmp_path / f"r{threads}.npz"
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        subprocess.run([sys.executable, "-c", code, str(path)], env=env, check=True)
        out[threads] = np.load(path)
    for key in ("k", "c", "i", "w", "wt", "ws"):
        assert np.array_equal(out["1"][key], out["2"][key]), key
        assert np.array_equal(out["1"][key], out["4"][key]), key


def test_one_thread_refuses_as_several(tmp_path: Path) -> None:
    # On one thread the two smoothers run side by side in the vector lanes: a refusal still
    # names its unit, and with both refused it is the thigh's, as on several threads.
    code = (
        "import sys, json, warnings, numpy as np, kneel\n"
        "warnings.simplefilter('ignore', kneel.UnitWarning)\n"
        "s = kneel.simulate(seed=4, segment_s=4.0, speeds_mph=(2.0,))\n"
        "dead = kneel.ImuData.from_arrays(s.shank.gyro_rad_s, np.zeros_like(s.shank.accel_m_s2), t=s.shank.t_s)\n"
        "u = lambda a, b: (a.t_s, a.gyro_rad_s, a.accel_m_s2, b.t_s, b.gyro_rad_s, b.accel_m_s2)\n"
        "calls = [lambda: kneel.knee_angle(s.thigh, dead, s.calibration),\n"
        "         lambda: kneel.knee_angle(dead, dead, s.calibration),\n"
        "         lambda: kneel._core.knee_chunk(*u(s.thigh, dead), None, None, (1.0, 9.0), whole=True, smooth=True),\n"
        "         lambda: kneel._core.knee_chunk(*u(dead, dead), None, None, (1.0, 9.0), whole=True, smooth=True)]\n"
        "out = []\n"
        "for f in calls:\n"
        "    try:\n"
        "        f(); out.append('no error')\n"
        "    except kneel.KneelError as e:\n"
        "        out.append(f'{type(e).__name__}: {e}')\n"
        "open(sys.argv[1], 'w').write(json.dumps(out))\n"
    )
    out = {}
    for threads in ("1", "2"):
        path = tmp_path / f"e{threads}.json"
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        subprocess.run([sys.executable, "-c", code, str(path)], env=env, check=True)
        out[threads] = json.loads(path.read_text())
    assert out["1"] == out["2"]
    shank_dead, both_dead, chunk_shank_dead, chunk_both_dead = out["1"]
    assert shank_dead.startswith("FilterError: shank: no sample"), shank_dead
    assert both_dead.startswith("FilterError: thigh: no sample"), both_dead
    assert chunk_shank_dead.startswith("FilterError: shank: no sample"), chunk_shank_dead
    assert chunk_both_dead.startswith("FilterError: thigh: no sample"), chunk_both_dead
