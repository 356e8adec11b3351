"""The GIL is released during computation: two threads on two cores take clearly less than
twice the time of one."""

from __future__ import annotations

import os
import threading
import time
from typing import List

import numpy as np

import kneel

from conftest import sim


def long_input(n: int) -> tuple[np.ndarray, np.ndarray]:
    s = sim(seed=3, speeds_mph=(3.0, 5.0), segment_s=20.0).shank
    reps = -(-n // len(s))
    return np.tile(s.gyro_rad_s, (reps, 1))[:n].copy(), np.tile(s.accel_m_s2, (reps, 1))[:n].copy()


def wall(threads: int, g: np.ndarray, a: np.ndarray) -> float:
    barrier = threading.Barrier(threads + 1)
    errors: List[BaseException] = []

    def work() -> None:
        barrier.wait()
        try:
            kneel.incline(g, a, fs=100.0)
        except BaseException as e:  # reported below
            errors.append(e)

    ts = [threading.Thread(target=work) for _ in range(threads)]
    for t in ts:
        t.start()
    barrier.wait()
    t0 = time.perf_counter()
    for t in ts:
        t.join()
    dt = time.perf_counter() - t0
    assert not errors, errors
    return dt


def test_two_threads_run_in_parallel() -> None:
    assert (os.cpu_count() or 1) >= 2, "this check needs two cores"
    g, a = long_input(1)
    # Size the input for about half a second on one core, whatever the build profile.
    t0 = time.perf_counter()
    kneel.incline(*long_input(20_000), fs=100.0)
    rate = 20_000 / (time.perf_counter() - t0)
    g, a = long_input(int(min(max(rate * 0.5, 50_000), 2_000_000)))
    wall(1, g, a)  # warm up
    # Other load on the machine only ever adds time, so the fastest runs are the closest to
    # the truth: compare the fastest two-thread run with the fastest one-thread run. With the
    # GIL held two threads can never beat twice one; a few rounds ride out bursts of load.
    ones: List[float] = []
    twos: List[float] = []
    for _ in range(5):
        ones.append(wall(1, g, a))
        twos.append(wall(2, g, a))
        print(f"one thread {ones[-1]:.3f} s, two threads {twos[-1]:.3f} s for {len(g)} samples each")
        if len(ones) >= 2 and min(twos) < 1.6 * min(ones):
            break
    one, two = min(ones), min(twos)
    assert two < 1.6 * one, f"two threads took {two:.3f} s, one took {one:.3f} s ({two / one:.2f}x): the GIL is not released (or the machine is busy)"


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
