"""kneel.distributed on a real dask.distributed LocalCluster (2 worker processes): a folder of
simulated recordings, some corrupt, gives the per-recording results of running them one by
one (and of `kneel batch` when the CLI is built); failures are rows naming the file; a re-run
recomputes nothing that is complete; a long recording in chunks equals the unchunked run."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Dict, Iterator, List, Literal

import numpy as np
import pytest

import kneel

pytest.importorskip("distributed", reason="the dask extra is not installed: pip install './crates/py[dask]'")

from distributed import Client, LocalCluster  # noqa: E402

import kneel.distributed as kd  # noqa: E402

from test_cli_parity import cli_binary  # noqa: E402

STATIC = (1.0, 9.5)
FUNCTIONAL = (10.0, 30.0)


@pytest.fixture(scope="module")
def client() -> Iterator[Client]:
    # Worker processes, as on a real cluster. The scheduler's HTTP server on a free port: the
    # default 8787 may be taken by another cluster on this machine, which Dask warns about.
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def make_cohort(root: Path) -> Dict[str, str]:
    """Simulated recordings (raw IMUL logs with a truth), some damaged; what each should give."""
    expect = {}
    for i in range(4):
        d = root / "site_a" / f"s{i}"
        d.mkdir(parents=True)
        kneel.simulate(seed=10 + i, segment_s=6.0, speeds_mph=(2.0, 4.0), out_dir=d, format="imul")
        expect[f"site_a/s{i}"] = "ok"
    # Not a log at all.
    (root / "site_a" / "s1" / "thigh.imul").write_bytes(b"\x00not a log\x00" * 64)
    expect["site_a/s1"] = "error"
    # Cut short: decoded with data loss, still processed.
    p = root / "site_a" / "s2" / "shank.imul"
    b = p.read_bytes()
    p.write_bytes(b[: len(b) * 2 // 3])
    expect["site_a/s2"] = "data_loss"
    # A manifest naming a file that is not there.
    d = root / "site_b" / "m0"
    d.mkdir(parents=True)
    kneel.simulate(seed=20, segment_s=6.0, speeds_mph=(3.0,), out_dir=d, format="csv")
    (d / "kneel.toml").write_text('thigh = "thigh.csv"\nshank = "missing_shank.csv"\nstatic = [1.0, 9.5]\n', encoding="utf-8")
    expect["site_b/m0"] = "error"
    # A manifest with the paper estimator on CSV inputs.
    d = root / "site_b" / "m1"
    d.mkdir(parents=True)
    kneel.simulate(seed=21, segment_s=6.0, speeds_mph=(3.0,), out_dir=d, format="csv")
    (d / "kneel.toml").write_text('thigh = "thigh.csv"\nshank = "shank.csv"\nstatic = [1.0, 9.5]\nmethod = "paper"\n', encoding="utf-8")
    expect["site_b/m1"] = "ok"
    # A thigh log without its shank.
    d = root / "site_b" / "lonely"
    d.mkdir(parents=True)
    shutil.copy(root / "site_a" / "s0" / "thigh.imul", d / "thigh.imul")
    expect["site_b/lonely"] = "error"
    return expect


def files_of(d: Path) -> Dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def mtimes(d: Path) -> Dict[str, int]:
    return {str(p.relative_to(d)): p.stat().st_mtime_ns for p in sorted(d.rglob("*")) if p.is_file()}


def without_wall(rows: List[Dict[str, object]]) -> List[Dict[str, object]]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_cohort_on_the_cluster_equals_one_by_one_and_reruns_nothing_complete(client: Client, tmp_path: Path) -> None:
    root, out = tmp_path / "cohort", tmp_path / "out"
    expect = make_cohort(root)
    summary = kd.run(root, out, client, static_s=STATIC)

    # Nothing lost: one row per recording folder, in name order, each with its expected status.
    assert [r["recording"] for r in summary.rows] == sorted(expect)
    assert {r["recording"]: r["status"] for r in summary.rows} == expect
    assert summary["site_a/s1"]["message"].startswith("DecodeError: ") and str(root / "site_a" / "s1" / "thigh.imul") in summary["site_a/s1"]["message"]
    assert "missing_shank.csv" in summary["site_b/m0"]["message"]
    assert "no shank file" in summary["site_b/lonely"]["message"]
    assert "truncated" in summary["site_a/s2"]["message"] and "shank.imul" in summary["site_a/s2"]["message"]
    assert summary["site_b/m1"]["method"] == "paper"
    assert {r["recording"] for r in summary.failed} == {k for k, v in expect.items() if v == "error"}
    for name, status in expect.items():
        done = (out / name / "summary.json").is_file()
        assert done == (status != "error"), name
        if status != "error":
            assert {"thigh_inclination.csv", "shank_inclination.csv", "knee.csv", "calib.json", "eval.json"} <= set(os.listdir(out / name))
            assert summary[name]["samples"] > 1000 and 0.0 < summary[name]["knee_rms_deg"] < 3.0
        # A failed recording leaves nothing that looks finished (no temporary files either).
        assert not [p for p in (out / name).glob(".*.tmp")] if (out / name).exists() else True
    with open(out / "summary.csv", newline="", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == kd.COLUMNS
    assert [(r["recording"], r["status"]) for r in table] == sorted(expect.items())

    # One by one in this process: the same rows and byte-identical outputs.
    seq = tmp_path / "seq"
    rows = [kd.process(kd.Recording(r.name, r.thigh, r.shank, str(seq / r.name), r.static_s, r.functional_s, r.calib, r.method, r.truth, r.problem), static_s=STATIC)
            for r in kd.discover(root, out)]
    assert without_wall(rows) == without_wall(summary.rows)
    got, ref = files_of(out), files_of(seq)
    got.pop("summary.csv")
    outputs = [k for k in ref if not k.endswith("summary.json")]
    assert outputs and {k: got[k] for k in outputs} == {k: ref[k] for k in outputs}

    # Re-run: the complete recordings are reused, not recomputed (their files keep their
    # modification times); the failed ones are tried again and fail the same way.
    before = mtimes(out)
    again = kd.run(root, out, client, static_s=STATIC)
    assert {r["recording"]: r["reused"] for r in again.rows} == {k: v != "error" for k, v in expect.items()}
    assert without_wall([dict(r, reused=False) for r in again.rows if r["reused"]]) == without_wall([r for r in summary.rows if r["status"] != "error"])
    after = mtimes(out)
    assert {k: v for k, v in after.items() if k != "summary.csv"} == {k: v for k, v in before.items() if k != "summary.csv"}

    # An interrupted recording (no summary.json, the marker written last) is redone; an
    # input that changed makes its recording current again; the others stay untouched.
    (out / "site_a" / "s3" / "summary.json").unlink()
    truth = root / "site_a" / "s0" / "truth.csv"
    truth.write_text(truth.read_text(encoding="utf-8"), encoding="utf-8")
    os.utime(truth, ns=(before["site_a/s0/knee.csv"] + 10**9, before["site_a/s0/knee.csv"] + 10**9))
    third = kd.run(root, out, client, static_s=STATIC)
    reused = {r["recording"]: r["reused"] for r in third.rows}
    assert reused["site_a/s3"] is False and reused["site_a/s0"] is False and reused["site_b/m1"] is True and reused["site_a/s2"] is True
    now = mtimes(out)
    assert now["site_a/s3/knee.csv"] != before["site_a/s3/knee.csv"] and now["site_a/s0/knee.csv"] != before["site_a/s0/knee.csv"]
    assert now["site_b/m1/knee.csv"] == before["site_b/m1/knee.csv"]
    assert (out / "site_a" / "s3" / "knee.csv").read_bytes() == ref["site_a/s3/knee.csv"]
    # force=True recomputes everything.
    forced = kd.run(root, out, client, static_s=STATIC, force=True)
    assert not any(r["reused"] for r in forced.rows)


def test_outputs_equal_kneel_batch(client: Client, tmp_path: Path) -> None:
    cli = cli_binary()
    if cli is None:
        pytest.skip("the kneel CLI is not built (cargo build -p kneel-cli, or set KNEEL_CLI)")
    root = tmp_path / "cohort"
    expect = make_cohort(root)
    # kneel batch smooths by default (--causal: the real-time filters); so does run.
    for smooth, flags in ((True, []), (False, ["--causal"])):
        out, cli_out = tmp_path / f"out-{smooth}", tmp_path / f"cli-{smooth}"
        summary = kd.run(root, out, client, static_s=STATIC, smooth=None if smooth else False)
        cmd = [str(cli), "--quiet", "batch", str(root), "--out", str(cli_out), "--static", "1:9.5", "-j", "2", *flags]
        p = subprocess.run(cmd, capture_output=True, text=True)
        assert p.returncode == 1, p.stderr  # some recordings failed
        with open(cli_out / "summary.csv", newline="", encoding="utf-8") as f:
            cli_rows = {r["recording"]: r for r in csv.DictReader(f)}
        assert {k: r["status"] for k, r in cli_rows.items()} == expect
        for r in summary.rows:
            c = cli_rows[r["recording"]]
            assert (r["samples"], f"{r['duration_s']:.3f}", r["method"]) == (int(c["samples"]), c["duration_s"], c["method"])
            if r["status"] == "error":
                continue
            assert f"{r['knee_rms_deg']:.4f}" == c["knee_rms_deg"]
            for name in ("thigh_inclination.csv", "shank_inclination.csv", "knee.csv", "calib.json", "strides.csv", "cycles.csv", "gait.json"):
                assert (out / r["recording"] / name).read_bytes() == (cli_out / r["recording"] / name).read_bytes(), (smooth, r["recording"], name)
            # The gait cycles were cut: the simulated recordings walk.
            assert json.loads((out / r["recording"] / "gait.json").read_text(encoding="utf-8"))["summary"]["strides"] >= 1, r["recording"]
            # The quality report of a recording calibrated here: the same, once parsed.
            quality = out / r["recording"] / "calib_quality.json"
            assert quality.is_file() == (cli_out / r["recording"] / "calib_quality.json").is_file(), r["recording"]
            if quality.is_file():
                q = json.loads(quality.read_text(encoding="utf-8"))
                assert q == json.loads((cli_out / r["recording"] / "calib_quality.json").read_text(encoding="utf-8")), r["recording"]
                assert q["static_asked"] == "1:9.5" and q["not_standing"] is None, q
            # The mounting check: the same report, and its warnings (none here) in the message.
            m = json.loads((out / r["recording"] / "mounting.json").read_text(encoding="utf-8"))
            assert m == json.loads((cli_out / r["recording"] / "mounting.json").read_text(encoding="utf-8")), r["recording"]
            assert m["warnings"] == [] and r["message"] == c["message"], (r, c)
    smoothed, causal = tmp_path / "out-True" / "site_a" / "s0", tmp_path / "out-False" / "site_a" / "s0"
    assert (smoothed / "knee.csv").read_bytes() != (causal / "knee.csv").read_bytes()


def test_several_windows_equal_kneel_batch(client: Client, tmp_path: Path) -> None:
    """A recording whose manifest names two standing windows: a calibration each, the files
    of `kneel batch` (each part's calibration, quality and check), on the cluster and in chunks
    (which take such a recording whole)."""
    cli = cli_binary()
    if cli is None:
        pytest.skip("the kneel CLI is not built (cargo build -p kneel-cli, or set KNEEL_CLI)")
    root = tmp_path / "cohort"
    d = root / "r"
    d.mkdir(parents=True)
    # 2 mph, standing 40–70 s (the shank unit twisted at 42 s), 3 mph to 100 s.
    config = {"shank": {"slip": {"at_s": 42.0, "angle_deg": 10.0}}}
    kneel.simulate(seed=2, speeds_mph=(2.0, 0.0, 3.0), segment_s=30.0, config=config, out_dir=d, format="imul")
    (d / "kneel.toml").write_text('thigh = "thigh.imul"\nshank = "shank.imul"\nstatic = [[1.0, 9.5], [43.0, 69.0]]\n', encoding="utf-8")
    cli_out = tmp_path / "cli"
    p = subprocess.run([str(cli), "--quiet", "batch", str(root), "--out", str(cli_out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    names = ["thigh_inclination.csv", "shank_inclination.csv", "knee.csv", "calib.json", "calib_2.json", "strides.csv", "cycles.csv", "gait.json"]
    parsed = ["calib_quality.json", "calib_quality_2.json", "mounting.json", "mounting_2.json"]
    for out, kwargs in ((tmp_path / "out", {}), (tmp_path / "chunked", {"chunk_s": 30.0, "smooth": False})):
        if kwargs:
            q = subprocess.run([str(cli), "--quiet", "batch", str(root), "--out", str(tmp_path / "cli-causal"), "--causal"],
                               capture_output=True, text=True)
            assert q.returncode == 0, q.stderr
        ref = tmp_path / "cli-causal" if kwargs else cli_out
        summary = kd.run(root, out, client, **kwargs)  # type: ignore[arg-type]
        (row,) = summary.rows
        assert row["status"] == "ok" and row["chunks"] == 1, row
        for name in names:
            assert (out / "r" / name).read_bytes() == (ref / "r" / name).read_bytes(), (kwargs, name)
        for name in parsed:
            assert json.loads((out / "r" / name).read_text(encoding="utf-8")) == json.loads((ref / "r" / name).read_text(encoding="utf-8")), (kwargs, name)
        assert json.loads((out / "r" / "calib_quality_2.json").read_text(encoding="utf-8"))["static_asked"] == "43:69"
        assert not (out / "r" / "calib_3.json").exists()
    # One window again: the second part's files go, as in kneel batch.
    (d / "kneel.toml").write_text('thigh = "thigh.imul"\nshank = "shank.imul"\nstatic = [1.0, 9.5]\n', encoding="utf-8")
    (row,) = kd.run(root, tmp_path / "out", client).rows
    assert row["status"] == "ok" and "calibration 1 of" not in row["message"] and "shank unit may have moved" in row["message"], row
    left = sorted(p.name for p in (tmp_path / "out" / "r").iterdir() if p.name.endswith(".json"))
    assert left == ["calib.json", "calib_quality.json", "eval.json", "gait.json", "mounting.json", "report.json", "summary.json"], left


def long_recording(d: Path, fmt: Literal["csv", "imul"] = "imul") -> kneel.Simulation:
    d.mkdir(parents=True)
    return kneel.simulate(seed=5, segment_s=15.0, speeds_mph=(1.0, 3.0, 5.0), out_dir=d, format=fmt)  # 55 s


def test_long_recording_in_chunks_on_the_cluster_equals_the_unchunked_run(client: Client, tmp_path: Path) -> None:
    root = tmp_path / "long"
    long_recording(root / "r0")
    long_recording(root / "r1", "csv")
    # Chunks are causal: they equal the unchunked causal run (the standing window the fusion's
    # reference pose in both).
    whole = kd.run(root, tmp_path / "whole", None, static_s=STATIC, functional_s=FUNCTIONAL, smooth=False)
    chunked = kd.run(root, tmp_path / "chunked", client, static_s=STATIC, functional_s=FUNCTIONAL, chunk_s=10.0)
    assert [r["status"] for r in chunked.rows] == ["ok", "ok"]
    assert [r["chunks"] for r in whole.rows] == [1, 1]
    # The first chunk reaches past the functional window (31 s), then 10 s each: 4 chunks.
    assert [r["chunks"] for r in chunked.rows] == [4, 4]
    for r in ("r0", "r1"):
        a, b = files_of(tmp_path / "whole" / r), files_of(tmp_path / "chunked" / r)
        assert set(a) == set(b) and not any(k.startswith(".kneel-work") for k in b)
        for f in a:
            if f != "summary.json":
                assert a[f] == b[f], (r, f)
    # Re-run: every chunked recording is complete.
    assert all(r["reused"] for r in kd.run(root, tmp_path / "chunked", client, static_s=STATIC, functional_s=FUNCTIONAL, chunk_s=10.0).rows)
    # Full precision: the chunked computation equals the causal kneel.knee_angle bit for bit (so
    # well within 1e-9), also with one-sample chunks, for both estimators and a calibration file.
    # knee_angle with static_s makes the standing window the fusion's reference pose; the
    # chunks are given the same window.
    dec = kneel.read_logs([root / "r0" / "thigh.imul", root / "r0" / "shank.imul"])
    for method in ("fused", "paper"):
        ref = kneel.knee_angle(dec[0], dec[1], static_s=STATIC, functional_s=FUNCTIONAL, method=method, smooth=False)
        for n in (1, 997, 2500):
            got = kd.knee_angle_chunked(dec[0], dec[1], chunk_samples=n, static_s=STATIC, functional_s=FUNCTIONAL, method=method, reference_s=STATIC) if n != 1 else \
                kd.knee_angle_chunked(dec[0], dec[1], ref.calibration, chunk_samples=n, method=method, reference_s=STATIC)
            for col in ("knee_deg", "sigma_deg", "observability", "flags"):
                np.testing.assert_array_equal(getattr(got, col), getattr(ref, col), err_msg=f"{method}, chunks of {n}: {col}")
            assert got.mounting is not None and ref.mounting is not None
            assert got.mounting.to_dict() == ref.mounting.to_dict(), (method, n)
            assert [(q.start_s, q.end_s) for q in got.parts] == [(q.start_s, q.end_s) for q in ref.parts], (method, n)
            assert np.max(np.abs(got.knee_deg - ref.knee_deg)) <= 1e-9
        assert got.calibration.to_json() == ref.calibration.to_json()
    # Without the reference pose the fused result differs, and still not with the chunking.
    ka = kd.knee_angle_chunked(dec[0], dec[1], chunk_samples=997, static_s=STATIC, functional_s=FUNCTIONAL)
    kb = kd.knee_angle_chunked(dec[0], dec[1], chunk_samples=10**6, static_s=STATIC, functional_s=FUNCTIONAL)
    np.testing.assert_array_equal(ka.knee_deg, kb.knee_deg)
    assert not np.array_equal(ka.knee_deg, kneel.knee_angle(dec[0], dec[1], static_s=STATIC, functional_s=FUNCTIONAL, smooth=False).knee_deg)


class Interrupted(Exception):
    """Stands for a run stopped between its last chunk and the assembly."""


def test_an_interrupted_chunk_chain_resumes_from_its_saved_states(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = tmp_path / "long"
    long_recording(root / "r0")
    args = dict(static_s=STATIC, functional_s=FUNCTIONAL, chunk_s=10.0)
    calls: List[int] = []
    real = kneel._core.knee_chunk

    def counting(*a: object, **k: object) -> object:
        calls.append(1)
        return real(*a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(kneel._core, "knee_chunk", counting)  # the module kneel.distributed calls
    clean = kd.run(root, tmp_path / "clean", None, **args)  # type: ignore[arg-type]
    assert [r["status"] for r in clean.rows] == ["ok"] and len(calls) >= 3, calls

    def stop(*_: object) -> None:
        raise Interrupted()

    out = tmp_path / "resumed"
    monkeypatch.setattr(kd, "_assemble", stop)
    with pytest.raises(Interrupted):
        kd.run(root, out, None, **args)  # type: ignore[arg-type]
    monkeypatch.undo()
    work = out / "r0" / ".kneel-work"
    assert (work / "state-00000.json").exists() and not (out / "r0" / "summary.json").exists()
    # The re-run recomputes no chunk (each one's state and part files are there) and gives
    # the uninterrupted run's outputs.
    calls.clear()
    monkeypatch.setattr(kneel._core, "knee_chunk", counting)
    again = kd.run(root, out, None, **args)  # type: ignore[arg-type]
    assert [r["status"] for r in again.rows] == ["ok"] and calls == []
    a, b = files_of(tmp_path / "clean" / "r0"), files_of(out / "r0")
    assert set(a) == set(b)
    for f in a:
        if f != "summary.json":
            assert a[f] == b[f], f


def test_chunking_limits_are_explained(client: Client, tmp_path: Path) -> None:
    root = tmp_path / "long"
    long_recording(root / "r0")
    with pytest.raises(ValueError, match="smoothers .* cannot be chunked"):
        kd.run(root, tmp_path / "o", client, static_s=STATIC, smooth=True, chunk_s=10.0)
    # Without a functional window the first chunk cannot see the calibration's data.
    rows = kd.run(root, tmp_path / "o", client, static_s=STATIC, chunk_s=10.0).rows
    assert rows[0]["status"] == "error" and "functional window" in rows[0]["message"]
    # Smoothing is fine unchunked (the default there), and differs from the causal filters.
    a = kd.run(root, tmp_path / "s", client, static_s=STATIC).rows
    b = kd.run(root, tmp_path / "c", client, static_s=STATIC, smooth=False).rows
    assert a[0]["status"] == b[0]["status"] == "ok"
    assert (tmp_path / "s" / "r0" / "thigh_inclination.csv").read_bytes() != (tmp_path / "c" / "r0" / "thigh_inclination.csv").read_bytes()
    with pytest.raises(ValueError, match="cannot be chunked"):
        kneel._core.knee_chunk(np.arange(3.0), np.zeros((3, 3)), np.ones((3, 3)), np.arange(3.0), np.zeros((3, 3)), np.ones((3, 3)), smooth=True)


def test_manifest_files(tmp_path: Path) -> None:
    data = tmp_path / "data"
    sim = long_recording(data / "a", "csv")
    sim.calibration.write(data / "a" / "true_calib.json")
    (tmp_path / "cohort.csv").write_text(
        "name,thigh,shank,static,functional,calib,method,truth,out\n"
        "one,data/a/thigh.csv,data/a/shank.csv,1:9.5,,,,,\n"
        "two,data/a/thigh.csv,data/a/shank.csv,,,data/a/true_calib.json,paper,data/a/truth.csv,elsewhere/two\n"
        "bad,data/a/thigh.csv,data/a/shank.csv,1:9.5,,,kalman,,\n",
        encoding="utf-8",
    )
    recs = kd.read_manifest(tmp_path / "cohort.csv", tmp_path / "out")
    assert [r.name for r in recs] == ["one", "two", "bad"]
    assert recs[0].static_s == STATIC and recs[0].thigh == str(tmp_path / "data" / "a" / "thigh.csv")
    assert recs[1].out_dir == str(tmp_path / "out" / "elsewhere" / "two") and recs[1].method == "paper"
    assert recs[2].problem is not None and "kalman" in recs[2].problem and "line 4" in recs[2].problem
    s = kd.run(tmp_path / "cohort.csv", tmp_path / "out")  # no client: one by one here
    assert [r["status"] for r in s.rows] == ["ok", "ok", "error"]
    assert json.loads((tmp_path / "out" / "elsewhere" / "two" / "calib.json").read_text())["hinge_shank"] == sim.calibration.to_dict()["hinge_shank"]
    (tmp_path / "cohort.json").write_text(json.dumps([{"name": "j", "thigh": "data/a/thigh.csv", "shank": "data/a/shank.csv", "static": [1.0, 9.5]}]), encoding="utf-8")
    assert kd.read_manifest(tmp_path / "cohort.json", tmp_path / "out")[0].static_s == STATIC
    assert len(s) == 3 and s.to_pandas().shape == (3, len(kd.COLUMNS))


def test_csv_units_are_settings(tmp_path: Path) -> None:
    # The same recording as SI CSVs and as CSVs in ms, °/s and g: with the units given, the
    # same outputs; the units are refused by name when unknown.
    si = tmp_path / "si"
    long_recording(si, "csv")
    other = tmp_path / "other"
    other.mkdir()
    for name in ("thigh.csv", "shank.csv"):
        lines = (si / name).read_text(encoding="utf-8").splitlines()
        rows = [lines[0]]
        for line in lines[1:]:
            v = line.split(",")
            t = float(v[0]) * 1e3
            g = [float(x) * 180.0 / np.pi for x in v[1:4]]
            a = [float(x) / 9.80665 for x in v[4:7]]
            rows.append(",".join([repr(t), *map(repr, g), *map(repr, a), *v[7:]]))
        (other / name).write_text("\n".join(rows) + "\n", encoding="utf-8")
    rec = {d: kd.Recording(d.name, str(d / "thigh.csv"), str(d / "shank.csv"), str(tmp_path / "out" / d.name)) for d in (si, other)}
    assert kd.process(rec[si], static_s=STATIC)["status"] == "ok"
    row = kd.process(rec[other], static_s=STATIC, gyro_unit="dps", acc_unit="g", time_unit="ms")
    assert row["status"] == "ok", row
    # The unit conversions round, so the angles agree to the CSV's printed precision.
    knee = {d: np.loadtxt(tmp_path / "out" / d.name / "knee.csv", delimiter=",", skiprows=1) for d in (si, other)}
    assert knee[si].shape == knee[other].shape
    assert np.array_equal(knee[si][:, 0], knee[other][:, 0])  # ms divided into s: the same times
    assert np.max(np.abs(knee[si][:, 1] - knee[other][:, 1])) < 1e-3
    # Again with the same units: complete, reused. Without them the settings' fingerprint
    # differs, so it runs again (and, read as seconds, its standing window holds no sample).
    assert kd.process(rec[other], static_s=STATIC, gyro_unit="dps", acc_unit="g", time_unit="ms")["reused"]
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        again = kd.process(rec[other], static_s=STATIC)
    said = [str(w.message) for w in seen]
    for what in ("look like milliseconds", "looks like °/s", "looks like g"):
        assert any(what in m for m in said), said
    assert not again["reused"] and again["status"] == "error" and "static window" in again["message"], again
    with pytest.raises(ValueError, match=r"time_unit: expected one of \"s\", \"ms\", \"us\", \"ns\", found 'min'"):
        kd.run([rec[si]], tmp_path / "out", time_unit="min")


def test_csv_column_names_are_settings(tmp_path: Path) -> None:
    # The same recording with the CSVs' columns renamed: with the map given, the same outputs;
    # the map is part of the settings, and a bad one is refused by name before any work.
    si = tmp_path / "si"
    long_recording(si, "csv")
    other = tmp_path / "other"
    other.mkdir()
    names = {"t": "Time", "gx": "Gyr_X", "gy": "Gyr_Y", "gz": "Gyr_Z", "ax": "Acc_X", "ay": "Acc_Y", "az": "Acc_Z"}
    for name in ("thigh.csv", "shank.csv"):
        lines = (si / name).read_text(encoding="utf-8").splitlines()
        header = ",".join(names.get(c, c) for c in lines[0].split(","))
        (other / name).write_text("\n".join([header, *lines[1:]]) + "\n", encoding="utf-8")
    rec = {d: kd.Recording(d.name, str(d / "thigh.csv"), str(d / "shank.csv"), str(tmp_path / "out" / d.name)) for d in (si, other)}
    assert kd.process(rec[si], static_s=STATIC)["status"] == "ok"
    row = kd.process(rec[other], static_s=STATIC, columns=names)
    assert row["status"] == "ok", row
    knee = {d: (tmp_path / "out" / d.name / "knee.csv").read_bytes() for d in (si, other)}
    assert knee[si] == knee[other]
    assert kd.process(rec[other], static_s=STATIC, columns=names)["reused"]
    again = kd.process(rec[other], static_s=STATIC)
    assert not again["reused"] and again["status"] == "error" and "missing column `t`" in again["message"], again
    with pytest.raises(ValueError, match=r"columns: unknown column `time`"):
        kd.run([rec[si]], tmp_path / "out", columns={"time": "Time"})


def test_without_dask_the_module_says_how_to_get_it() -> None:
    code = "import sys; sys.modules['distributed'] = None\ntry:\n import kneel.distributed\nexcept ImportError as e:\n print(e)\n"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "pip install 'kneel[dask]'" in p.stdout and "crates/py[dask]" in p.stdout


def test_static_auto_per_recording(tmp_path: Path) -> None:
    # "auto" finds each recording's standing window, as `kneel batch --static auto`; the
    # outputs are those of the window's times given by hand. A chain of chunks cannot look.
    d = tmp_path / "r"
    long_recording(d, "csv")
    rec = kd.Recording("r", str(d / "thigh.csv"), str(d / "shank.csv"), str(tmp_path / "auto"))
    row = kd.process(rec, static_s="auto")
    assert row["status"] == "ok", row
    thigh, shank = kneel.read_log(d / "thigh.csv"), kneel.read_log(d / "shank.csv")
    quality = kneel.calibrate(thigh, shank, "auto").quality
    assert quality is not None
    a, b = quality["static_window_s"]
    assert 0.0 <= a < b <= 10.0, (a, b)  # the simulation stands for its first 10 s
    by_hand = kd.Recording("r", str(d / "thigh.csv"), str(d / "shank.csv"), str(tmp_path / "hand"))
    assert kd.process(by_hand, static_s=(a, b))["status"] == "ok"
    assert (tmp_path / "auto" / "knee.csv").read_bytes() == (tmp_path / "hand" / "knee.csv").read_bytes()
    # The report says which window was found, and that it passes as standing.
    q = json.loads((tmp_path / "auto" / "calib_quality.json").read_text(encoding="utf-8"))
    assert q["static_asked"] == "auto" and q["static_window_s"] == [a, b] and q["not_standing"] is None, q
    # In a manifest too.
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"name,thigh,shank,static\nr,{d / 'thigh.csv'},{d / 'shank.csv'},auto\n", encoding="utf-8")
    (entry,) = kd.read_manifest(manifest, tmp_path / "m_out")
    assert entry.static_s == "auto"
    chunked = kd.run([rec], tmp_path / "chunked", None, static_s="auto", functional_s=FUNCTIONAL, chunk_s=10.0)
    (r,) = chunked.rows
    assert r["status"] == "error" and 'static "auto"' in r["message"] and "chain of chunks" in r["message"], r


def test_align_by_motion_equals_kneel_batch(client: Client, tmp_path: Path) -> None:
    """Two loggers without a common sync pulse: aligned by the knee's motion on the cluster
    (whole and in chunks) as ``kneel batch --align-by-motion`` aligns them."""
    cli = cli_binary()
    if cli is None:
        pytest.skip("the kneel CLI is not built (cargo build -p kneel-cli, or set KNEEL_CLI)")
    root = tmp_path / "cohort"
    kneel.simulate(seed=5, speeds_mph=(1.0, 3.0, 5.0), segment_s=60.0, out_dir=root / "r", format="imul", imul_options={"sync": []})
    cli_out = tmp_path / "cli"
    p = subprocess.run([str(cli), "--quiet", "batch", str(root), "--out", str(cli_out), "--static", "1:9.5", "--causal", "--align-by-motion"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    for chunk_s in (None, 60.0):
        out = tmp_path / f"out-{chunk_s}"
        summary = kd.run(root, out, client, static_s=STATIC, smooth=False, chunk_s=chunk_s, functional_s=(10.0, 70.0) if chunk_s else None, align_by_motion=True)
        (row,) = summary.rows
        assert row["status"] == "ok", row
        report = json.loads((out / "r" / "report.json").read_text(encoding="utf-8"))
        assert report["units"][1]["clock_map"]["method"] == "motion"
        if chunk_s is None:
            assert report == json.loads((cli_out / "r" / "report.json").read_text(encoding="utf-8"))
            for name in ("knee.csv", "calib.json", "strides.csv", "gait.json"):
                assert (out / "r" / name).read_bytes() == (cli_out / "r" / name).read_bytes(), name
    # Without it the units share no pulse, and the recording fails by name.
    bare = kd.run(root, tmp_path / "bare", client, static_s=STATIC, smooth=False)
    assert bare.rows[0]["status"] == "error" and "align_by_motion" in bare.rows[0]["message"], bare.rows[0]
    with pytest.raises(ValueError, match="max_lag_s"):
        kd.run(root, tmp_path / "x", client, static_s=STATIC, align_by_motion=True, max_lag_s=-1.0)
    with pytest.raises(TypeError, match="align_by_motion"):
        kd.run(root, tmp_path / "x", client, static_s=STATIC, align_by_motion="yes")  # type: ignore[arg-type]
