"""Cohorts on a Dask cluster: ``kneel batch`` past one machine.

Maps the per-recording pipeline of ``kneel batch`` (decode and align the thigh and shank
logs, both inclination filters, the IMU-only calibration, the knee angle, the score against a
truth when there is one) over a ``dask.distributed`` cluster, one task per recording, writes
each recording's outputs where asked and gathers one summary table::

    from dask.distributed import Client
    import kneel.distributed as kd

    client = Client("tcp://scheduler:8786")          # or LocalCluster(), dask-jobqueue, ...
    summary = kd.run("recordings/", "results/", client, static_s=(1.0, 9.5))
    print(summary.failed)                             # the rows whose status is "error"

A very long recording can run as a chain of chunk tasks (``chunk_s``): the filters' state
travels from one chunk to the next as JSON, and the outputs equal the unchunked run's.

Failures stay per recording: a bad log is a summary row with its error and the others
finish. Re-running skips recordings whose outputs are complete (``summary.json``, written
last, records the inputs and settings they were made from). Progress shows on Dask's own
dashboard (``client.dashboard_link``) or, with ``progress=True``, Dask's progress bar.

Dask is optional: ``pip install 'kneel[dask]'`` (from the repository:
``pip install './crates/py[dask]'``). See docs/distributed.md in the repository.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, cast

import numpy as np

try:
    import distributed
    from distributed import Client, Future
except ImportError as e:  # Dask is an optional dependency
    raise ImportError(
        "kneel.distributed needs Dask's distributed scheduler: pip install 'kneel[dask]' "
        "(from the repository: pip install './crates/py[dask]'), or pip install 'dask[distributed]'"
    ) from e

import kneel
from kneel import _core

__all__ = [
    "COLUMNS",
    "MANIFEST",
    "Recording",
    "Summary",
    "discover",
    "knee_angle_chunked",
    "process",
    "read_manifest",
    "recordings",
    "run",
]

PathLike = Union[str, "os.PathLike[str]"]
Window = Tuple[float, float]
StaticWindow = Union[Window, str]
"""A standing window (start_s, end_s), or ``"auto"`` to find it in each recording."""

MANIFEST = "kneel.toml"
"""The per-folder recording manifest of ``kneel batch`` (keys thigh, shank, static, functional,
calib, method, truth; paths relative to the folder)."""

COLUMNS = ("recording", "status", "samples", "duration_s", "method", "knee_rms_deg", "wall_s", "message", "chunks", "reused")
"""Columns of ``summary.csv``: those of ``kneel batch`` and then the number of chunks and
whether the outputs of an earlier run were reused."""

OUTPUTS = ("thigh_inclination.csv", "shank_inclination.csv", "knee.csv", "calib.json", "strides.csv", "cycles.csv", "gait.json")
"""The outputs every processed recording gets (the gait cycles as ``kneel batch`` cuts them:
``strides.csv``, ``cycles.csv`` and ``gait.json``; plus calib_quality.json when it is calibrated
from a static window, mounting.json (the mounting check, as ``kneel batch`` writes it; a chain
of chunks carries it along), report.json for raw logs, eval.json with a truth, and summary.json
last). A recording with several standing windows gets the calibration's three files once per
window: ``calib_2.json``, ``calib_quality_2.json`` and ``mounting_2.json`` for the second, and so
on, as ``kneel batch`` writes them."""

_DONE = "summary.json"
_WORK = ".kneel-work"
_STATE_VERSION = 1


@dataclass(frozen=True)
class Recording:
    """One recording: a thigh and a shank input (IMUL, CWA or IMU CSV) and where its outputs go.

    Fields left None take the values given to :func:`run` (``static_s``, ``functional_s``,
    ``method``); ``truth`` None means a ``truth.csv`` beside the thigh input when there is one.
    """

    name: str
    """The summary row's name (a relative path in ``kneel batch``)."""
    thigh: str
    """Thigh log or IMU CSV."""
    shank: str
    """Shank log or IMU CSV."""
    out_dir: str
    """The folder the outputs are written to."""
    static_s: Union[StaticWindow, List[Window], None] = None
    """Still standing window (start_s, end_s) for the IMU-only calibration, or ``"auto"``; or
    a list of them, in time order, to calibrate again at each (as ``kneel angle --static A:B
    --static C:D``)."""
    functional_s: Union[Window, List[Window], None] = None
    """Movement window for the hinge axis (default: everything after the static window); with
    several standing windows, a list of one per standing window (or None)."""
    calib: Optional[str] = None
    """A calibration JSON to use instead of calibrating."""
    method: Optional[str] = None
    """``"fused"`` or ``"paper"``."""
    truth: Optional[str] = None
    """A truth CSV (``t,knee_deg[,speed_mph]``) to score the knee angle against."""
    problem: Optional[str] = None
    """Why the recording cannot be processed, found while reading the folder or manifest."""


@dataclass(frozen=True)
class Summary:
    """The summary table of a run: one row per recording (the columns of :data:`COLUMNS`)."""

    rows: List[Dict[str, Any]]
    """One dict per recording, in the order of the recordings."""
    path: Optional[str] = None
    """The summary CSV written, if any."""

    @property
    def failed(self) -> List[Dict[str, Any]]:
        """The rows whose status is ``error``."""
        return [r for r in self.rows if r["status"] == "error"]

    def __getitem__(self, name: str) -> Dict[str, Any]:
        """The row of a recording by name."""
        for r in self.rows:
            if r["recording"] == name:
                return r
        raise KeyError(f"no recording named {name!r}")

    def __len__(self) -> int:
        return len(self.rows)

    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame (needs pandas)."""
        return kneel._pandas().DataFrame(self.rows, columns=list(COLUMNS))


# ---------------------------------------------------------------- finding recordings


def _is_input(p: Path) -> bool:
    return p.suffix.lower() in (".csv", ".imul", ".cwa")


def _pick(files: Sequence[Path], word: str) -> Tuple[Optional[str], Optional[str]]:
    """The one file whose name contains `word` (raw logs win over CSVs), or a problem."""
    hits = [p for p in files if _is_input(p) and word in p.name.lower() and not p.name.startswith(".")]
    raw = [p for p in hits if p.suffix.lower() != ".csv"]
    pool = raw or hits
    if len(pool) > 1:
        names = ", ".join(p.name.lower() for p in pool)
        return None, f"several {word} files ({names}): name the pair in a {MANIFEST}"
    return (pool[0].name if pool else None), None


def _several(v: Any, what: str) -> Optional[List[Window]]:
    """Several windows: a list of windows (``[[A, B], [C, D]]``), or ``"A:B;C:D"`` (a CSV
    manifest's cell); None when `v` is one window or none."""
    if isinstance(v, str) and ";" in v:
        return [cast(Window, _window(x.strip(), f"{what}[{i}]")) for i, x in enumerate(v.split(";"))]
    if isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, (list, tuple, str)) for x in v):
        return [cast(Window, _window(x, f"{what}[{i}]")) for i, x in enumerate(v)]
    return None


def _static(v: Any, what: str, several: bool = False) -> Union[StaticWindow, List[Window], None]:
    """A standing window: as :func:`_window`, or ``"auto"``; with `several`, also a list of
    windows (one recording's, to calibrate again at each)."""
    if isinstance(v, str) and v.strip().lower() == "auto":
        return "auto"
    if kneel._windows(what, v) is not None or (isinstance(v, str) and ";" in v):
        if not several:
            raise ValueError(
                f"{what}: {v!r}: one standing window for every recording here; give a recording's several windows "
                f"in its {MANIFEST} or manifest entry (static = [[A, B], [C, D]])"
            )
        return _several(v, what)
    return _window(v, what)


def _functional(v: Any, what: str) -> Union[Window, List[Window], None]:
    """A movement window, or one per standing window."""
    w = _several(v, what)
    return w if w is not None else _window(v, what)


def _window(v: Any, what: str) -> Optional[Window]:
    """A window from [a, b], (a, b) or "A:B"."""
    if v is None or v == "":
        return None
    if isinstance(v, str):
        a, sep, b = v.partition(":")
        if not sep:
            raise ValueError(f"{what}: expected A:B (seconds), found {v!r}")
        try:
            v = (float(a), float(b) if b.strip() else math.inf)
        except ValueError:
            raise ValueError(f"{what}: expected A:B (seconds), found {v!r}") from None
    if isinstance(v, (bytes, Mapping)) or not isinstance(v, (Sequence, np.ndarray)):
        raise TypeError(f"{what}: expected [start_s, end_s] or \"A:B\" (seconds), found {type(v).__name__} {v!r}")
    if len(v) != 2:
        raise ValueError(f"{what}: expected [start_s, end_s], found {v!r}")
    if not all(isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) for x in v):
        raise TypeError(f"{what}: expected [start_s, end_s] (numbers, seconds), found {v!r}")
    w = (float(v[0]), float(v[1]))
    if not w[0] < w[1]:
        raise ValueError(f"{what}: expected start < end, found {w}")
    return w


def _method(v: Any, what: str) -> Optional[str]:
    if v is None or v == "":
        return None
    if v not in ("fused", "paper"):
        raise ValueError(f"{what}: method: expected \"fused\" or \"paper\", found {v!r}")
    return str(v)


_MANIFEST_KEYS = ("thigh", "shank", "static", "functional", "calib", "method", "truth")


def _from_entry(entry: Mapping[str, Any], base: Path, name: str, out_dir: Path, where: str) -> Recording:
    """A recording from a manifest entry (paths relative to `base`); problems become `problem`."""

    def rel(v: Any) -> Optional[str]:
        if v is None or v == "":
            return None
        p = Path(str(v))
        return str(p if p.is_absolute() else base / p)

    try:
        unknown = sorted(set(entry) - set(_MANIFEST_KEYS) - {"name", "out"})
        if unknown:
            raise ValueError(f"{where}: unknown keys {unknown}; expected {list(_MANIFEST_KEYS)}")
        thigh, shank = rel(entry.get("thigh")), rel(entry.get("shank"))
        if thigh is None or shank is None:
            raise ValueError(f"{where}: expected keys `thigh` and `shank`")
        return Recording(
            name, thigh, shank, str(out_dir),
            static_s=_static(entry.get("static"), f"{where}: static", several=True),
            functional_s=_functional(entry.get("functional"), f"{where}: functional"),
            calib=rel(entry.get("calib")), method=_method(entry.get("method"), where), truth=rel(entry.get("truth")),
        )
    except (ValueError, TypeError) as e:
        return Recording(name, "", "", str(out_dir), problem=str(e))


def discover(root: PathLike, out: PathLike) -> List[Recording]:
    """The recordings of a folder tree, found as ``kneel batch`` finds them: every folder with
    a ``kneel.toml``, or with one file whose name contains ``thigh`` and one with ``shank``
    (``.imul``, ``.cwa`` or ``.csv``; raw logs win over CSVs). The output folder and hidden
    folders are skipped. Outputs go to ``out/<the folder's path relative to root>``."""
    root_p, out_p = Path(root), Path(out)
    if not root_p.is_dir():
        raise NotADirectoryError(f"{root_p}: expected a folder of recordings")
    skip = out_p.resolve() if out_p.exists() else None
    found: List[Recording] = []
    stack = [root_p]
    while stack:
        d = stack.pop()
        if skip is not None and d.resolve() == skip:
            continue
        entries = sorted(d.iterdir())
        stack.extend(p for p in entries if p.is_dir() and not p.name.startswith("."))
        files = [p for p in entries if p.is_file()]
        rel = d.relative_to(root_p)
        name = "." if str(rel) in ("", ".") else rel.as_posix()
        dest = out_p if name == "." else out_p / rel
        mf = d / MANIFEST
        if mf.is_file():
            try:
                entry = _core.parse_toml(mf.read_text(encoding="utf-8"))
            except (ValueError, OSError, UnicodeDecodeError) as e:
                found.append(Recording(name, "", "", str(dest), problem=f"{mf}: {e}"))
                continue
            found.append(_from_entry(entry, d, name, dest, str(mf)))
            continue
        (t, et), (s, es) = _pick(files, "thigh"), _pick(files, "shank")
        if et or es:
            found.append(Recording(name, "", "", str(dest), problem=et or es))
        elif t and s:
            found.append(Recording(name, str(d / t), str(d / s), str(dest)))
        elif t or s:
            missing = "shank" if t else "thigh"
            found.append(Recording(name, "", "", str(dest), problem=f"no {missing} file beside the other one"))
    found.sort(key=lambda r: r.name)
    return found


def read_manifest(path: PathLike, out: PathLike) -> List[Recording]:
    """Recordings listed in a manifest file: a CSV with a header row, or a JSON list of
    objects, with the keys ``name`` (optional, default the row number), ``thigh``, ``shank``,
    ``static``, ``functional`` (``A:B`` in a CSV, ``[A, B]`` in JSON; several standing windows,
    each calibrated on, as ``A:B;C:D`` or ``[[A, B], [C, D]]``), ``calib``, ``method``,
    ``truth`` and ``out`` (the output folder, default ``<out>/<name>``). Relative paths are
    relative to the manifest's folder (``out`` to `out`); empty cells are unset."""
    p = Path(path)
    base = p.parent
    if p.suffix.lower() == ".json":
        entries = json.loads(p.read_text(encoding="utf-8"))
        if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
            raise ValueError(f"{p}: expected a JSON list of objects")
    else:
        with open(p, newline="", encoding="utf-8") as f:
            entries = [{k.strip(): (v or "").strip() for k, v in row.items() if k is not None} for row in csv.DictReader(f)]
    recs: List[Recording] = []
    seen: Dict[str, int] = {}
    for i, e in enumerate(entries):
        line = f"{p}: line {i + 2}" if p.suffix.lower() != ".json" else f"{p}: entry {i}"
        name = str(e.get("name") or f"{i + 1:05d}")
        if name in seen:
            recs.append(Recording(name, "", "", str(Path(out) / f"{name}.duplicate"), problem=f"{line}: name {name!r} is used twice"))
            continue
        seen[name] = i
        o = e.get("out") or name
        dest = Path(str(o)) if Path(str(o)).is_absolute() else Path(out) / str(o)
        entry = {k: v for k, v in e.items() if k not in ("name", "out")}
        recs.append(_from_entry(entry, base, name, dest, line))
    return recs


def recordings(source: Union[PathLike, Sequence[Recording]], out: PathLike) -> List[Recording]:
    """The recordings of `source`: a folder tree (:func:`discover`), a manifest file
    (:func:`read_manifest`) or a list of :class:`Recording` (returned as is)."""
    if isinstance(source, (str, os.PathLike)):
        p = Path(source)
        return discover(p, out) if p.is_dir() else read_manifest(p, out)
    return list(source)


# ---------------------------------------------------------------- settings and outputs


_DEFAULT_UNITS = {"gyro_unit": "rad", "acc_unit": "ms2", "time_unit": "s"}
_UNIT_CHOICES = {"gyro_unit": ("rad", "dps"), "acc_unit": ("ms2", "g"), "time_unit": ("s", "ms", "us", "ns")}


def _units(gyro_unit: str, acc_unit: str, time_unit: str, columns: Optional[Mapping[str, str]] = None) -> Dict[str, Any]:
    """The units of IMU CSV inputs, and their column names when given, checked (as ``kneel
    batch --gyro-unit/--acc-unit/--time-unit/--columns``): the keyword arguments of
    :func:`kneel.read_log`."""
    units: Dict[str, Any] = {"gyro_unit": gyro_unit, "acc_unit": acc_unit, "time_unit": time_unit}
    for name, value in units.items():
        if value not in _UNIT_CHOICES[name]:
            choices = ", ".join(f'"{c}"' for c in _UNIT_CHOICES[name])
            raise ValueError(f"{name}: expected one of {choices}, found {value!r}")
    renamed = kneel._columns(columns)
    if renamed:
        # Only a map that renames something: the standard names are the default settings.
        units["columns"] = renamed
    return units


def _settings(
    static_s: Optional[StaticWindow], functional_s: Optional[Window], method: str,
    params: Union[kneel.Params, kneel.Config, Mapping[str, Any], None], smooth: Optional[bool], chunk_s: Optional[float],
    units: Optional[Dict[str, Any]] = None,
    align: Optional[Dict[str, Any]] = None,
) -> Dict[str, Any]:
    if method not in ("fused", "paper"):
        raise ValueError(f"method: expected \"fused\" or \"paper\", found {method!r}")
    cfg = params if isinstance(params, kneel.Config) else kneel.Config(ekf=kneel.Params.from_dict(kneel._params_dict(params, {})))
    if chunk_s is not None:
        if not (math.isfinite(chunk_s) and chunk_s > 0):
            raise ValueError(f"chunk_s: expected a positive duration, s, found {chunk_s}")
        if smooth:
            raise ValueError(
                "smooth: the offline smoothers run forward and backward over the whole recording and cannot be chunked; "
                "drop chunk_s (one task per recording) or pass smooth=False"
            )
    if smooth is None:
        # As kneel batch: the offline smoothers on whole recordings; chunks are causal.
        smooth = chunk_s is None
    return {
        "static_s": _static(static_s, "static_s"), "functional_s": _window(functional_s, "functional_s"),
        "method": method, "config": cfg.to_dict(), "smooth": bool(smooth), "chunk_s": chunk_s,
        "units": dict(_DEFAULT_UNITS) if units is None else units,
        "align": align,
    }


def _align(align_by_motion: Any, max_lag_s: Any) -> Optional[Dict[str, Any]]:
    """The motion alignment's settings, checked (None when not asked for)."""
    on = kneel._bool("align_by_motion", align_by_motion)
    lag = kneel._real("max_lag_s", max_lag_s, "a time in s")
    if not (lag is not None and math.isfinite(lag) and lag > 0):
        raise ValueError(f"max_lag_s: expected a finite time > 0 s, found {max_lag_s!r}")
    return {"align_by_motion": True, "max_lag_s": lag} if on else None


def _effective(rec: Recording, s: Mapping[str, Any]) -> Dict[str, Any]:
    """The settings of one recording: its own entries win over the run's."""
    calib = rec.calib
    static = rec.static_s if rec.static_s is not None else (None if calib else s["static_s"])
    # A recording's several standing windows take its own movement windows only (as kneel batch).
    functional = rec.functional_s if rec.functional_s is not None or isinstance(static, list) else s["functional_s"]
    truth = rec.truth
    if truth is None and rec.thigh:
        beside = Path(rec.thigh).parent / "truth.csv"
        truth = str(beside) if beside.is_file() else None
    e = {
        "static_s": static, "functional_s": functional, "calib": calib, "method": rec.method or s["method"],
        "truth": truth, "config": s["config"], "smooth": s["smooth"], "chunk_s": s["chunk_s"],
        # As kneel batch: the standing window calibrated on is the fusion's reference pose
        # (with several, each part's own, set where it is calibrated).
        "reference_s": static if calib is None and not isinstance(static, list) else None,
    }
    # The CSV units are part of the settings (and so of the outputs' fingerprint) only when
    # they are not the defaults, so that outputs made before they existed stay current.
    if s["units"] != _DEFAULT_UNITS:
        e["units"] = s["units"]
    # The same for the alignment by the knee's motion.
    if s["align"] is not None:
        e["align"] = s["align"]
    return e


def _inputs_of(e: Mapping[str, Any], rec: Recording) -> Dict[str, Any]:
    """Size and modification time of every input, to tell whether outputs are still current."""
    out: Dict[str, Any] = {}
    for p in (rec.thigh, rec.shank, e["calib"], e["truth"]):
        if p:
            st = os.stat(p)
            out[str(p)] = [st.st_size, st.st_mtime_ns]
    return out


def _fingerprint(e: Mapping[str, Any], rec: Recording) -> str:
    text = json.dumps({"v": _STATE_VERSION, "kneel": kneel.__version__, "settings": e, "thigh": rec.thigh, "shank": rec.shank}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _tmp(dest: Path) -> Path:
    return dest.with_name(f".{dest.name}.{os.getpid()}.tmp")


def _atomic_text(dest: Path, text: str) -> None:
    tmp = _tmp(dest)
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)


def _complete(rec: Recording, e: Mapping[str, Any]) -> Optional[Dict[str, Any]]:
    """The stored summary row when the outputs of an earlier run are complete and current."""
    marker = Path(rec.out_dir) / _DONE
    try:
        done = json.loads(marker.read_text(encoding="utf-8"))
        current = done.get("fingerprint") == _fingerprint(e, rec) and done.get("inputs") == _inputs_of(e, rec)
        files_ok = all((Path(rec.out_dir) / f).stat().st_size == n for f, n in done["files"].items())
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if not (current and files_ok):
        return None
    row = dict(done["row"])
    row["reused"] = True
    return row


def _row(rec: Recording, status: str, method: str, wall_s: float, message: str = "", samples: int = 0,
         duration_s: float = 0.0, knee_rms_deg: Optional[float] = None, chunks: int = 0) -> Dict[str, Any]:
    return {
        "recording": rec.name, "status": status, "samples": samples, "duration_s": duration_s, "method": method,
        "knee_rms_deg": knee_rms_deg, "wall_s": wall_s, "message": message, "chunks": chunks, "reused": False,
    }


def _error(rec: Recording, method: str, t0: float, err: BaseException) -> Dict[str, Any]:
    msg = str(err) or type(err).__name__
    if rec.thigh and rec.thigh not in msg and rec.shank not in msg and not isinstance(err, kneel.KneelError):
        msg = f"{msg} ({rec.thigh}, {rec.shank})"
    return _row(rec, "error", method, time.time() - t0, f"{type(err).__name__}: {msg}")


def _is_csv(path: str) -> bool:
    return Path(path).suffix.lower() == ".csv"


def _load(rec: Recording, e: Mapping[str, Any]) -> Tuple[kneel.ImuData, kneel.ImuData, Optional[Dict[str, Any]]]:
    """Both streams: two IMU CSVs as they are, otherwise the logs decoded together and aligned
    by their sync pulses, or with ``align_by_motion`` by the knee's motion where they have none
    (as ``kneel batch``); CSVs in the units of the settings."""
    units = e.get("units", _DEFAULT_UNITS)
    align = e.get("align") or {}
    if _is_csv(rec.thigh) and _is_csv(rec.shank) and not align:
        return kneel.read_log(rec.thigh, **units), kneel.read_log(rec.shank, **units), None
    dec = kneel.read_logs([rec.thigh, rec.shank], **units, **align)
    if len(dec) != 2:
        raise kneel.DecodeError(f"expected two IMU streams from {rec.thigh} and {rec.shank}, found {len(dec)}")
    return dec[0], dec[1], dec.report


def _data_loss_lines(report: Mapping[str, Any]) -> List[str]:
    """What a decode lost, per unit (the lines ``kneel batch`` puts in its message)."""
    out = []
    for u in report.get("units", []):
        if not u.get("data_loss"):
            continue
        parts = []
        if u.get("samples_missing", 0) > 0 or u.get("gaps"):
            parts.append(f"{u.get('samples_missing', 0)} samples missing in {len(u.get('gaps', []))} gaps")
        crc = u.get("crc_failures", [])
        if crc:
            first = ", ".join(str(o) for o in crc[:3])
            parts.append(f"{len(crc)} records failed their CRC (bytes {first}{', …' if len(crc) > 3 else ''})")
        if u.get("bad_magic"):
            parts.append(f"{len(u['bad_magic'])} slots with a bad record magic")
        if u.get("duplicates", 0) > 0:
            parts.append(f"{u['duplicates']} duplicated records dropped")
        if u.get("conflicts"):
            parts.append(f"{len(u['conflicts'])} conflicting records (first copy kept)")
        if u.get("truncated"):
            parts.append("truncated (no end-of-session record or a partial last record)")
        out.append(f"{u.get('label')} ({u.get('file')}): {'; '.join(parts) or 'data repaired (see report.json)'}")
    return out


def _core_args(e: Mapping[str, Any]) -> Dict[str, Any]:
    c = e["config"]
    return {"method": e["method"], "params": c["ekf"], "fusion_params": c["fusion"], "paper_params": c["knee"], "calib_params": c["calibrate"]}


def _calib_arg(e: Mapping[str, Any]) -> Optional[Dict[str, Any]]:
    return kneel.Calibration.read(e["calib"]).to_dict() if e["calib"] else None


def _check_calibration(rec: Recording, e: Mapping[str, Any]) -> None:
    if e["calib"] is None and e["static_s"] is None:
        raise ValueError(f"no calibration: pass static_s=(A, B) or give `static` or `calib` in the recording's {MANIFEST} or manifest entry")
    if e["calib"] is None and isinstance(e["functional_s"], list) and not isinstance(e["static_s"], list):
        raise ValueError(
            f"functional = {e['functional_s']!r}: several movement windows go with as many standing windows (static = [[A, B], [C, D], …])"
        )


def _write_inclination(path: Path, t: Any, c: Mapping[str, Any], header: bool = True) -> None:
    _core.write_inclination_csv(path, t, c["roll_deg"], c["pitch_deg"], c["seq"], c["up"], c["sigma_deg"], c["flags"], header=header)


def _write_knee(path: Path, t: Any, k: Mapping[str, Any], header: bool = True) -> None:
    _core.write_knee_csv(path, t, k["knee_deg"], k["sigma_deg"], k["observability"], k["flags"], header=header)


def _atomic(dest: Path, write: Any) -> None:
    """Write through `write(tmp_path)` to a temporary name beside `dest`, then rename."""
    tmp = _tmp(dest)
    try:
        write(tmp)
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)


def _score_np(truth: str, t_s: np.ndarray, knee_deg: np.ndarray) -> Dict[str, Any]:
    """The knee angle against a truth CSV, as ``kneel eval --by speed_mph`` scores it
    (eval.json): the truth interpolated onto the estimate's times, speeds by nearest sample."""
    try:
        import pandas  # type: ignore[import-untyped, import-not-found, unused-ignore]  # optional: faster than NumPy on a long CSV
    except ImportError:
        with open(truth, encoding="utf-8") as f:
            header = [h.strip() for h in f.readline().split(",")]
        data = np.loadtxt(truth, delimiter=",", skiprows=1, ndmin=2)
        col = {h: data[:, i] for i, h in enumerate(header)}
    else:
        frame = pandas.read_csv(truth, skipinitialspace=True)
        col = {str(h).strip(): frame[h].to_numpy(dtype=np.float64) for h in frame.columns}
        header = list(col)
    if "t" not in col or "knee_deg" not in col:
        raise ValueError(f"{truth}: expected columns t and knee_deg, found {header}")
    t_ref = col["t"]
    inside = (t_s >= t_ref[0]) & (t_s <= t_ref[-1])
    ref = np.where(inside, np.interp(t_s, t_ref, col["knee_deg"]), np.nan)
    err = knee_deg - ref
    keep = np.isfinite(err)

    def row(group: str, value: Optional[float], e: np.ndarray) -> Dict[str, Any]:
        n = len(e)
        return {
            "group": group, "value": value, "samples": int(n),
            "rms_deg": float(np.sqrt(np.mean(e * e))) if n else math.nan,
            "mean_deg": float(np.mean(e)) if n else math.nan,
            "max_abs_deg": float(np.max(np.abs(e))) if n else math.nan,
        }

    rows = [row("all", None, err[keep])]
    by = None
    if "speed_mph" in col:
        by = "speed_mph"
        i = np.clip(np.searchsorted(t_ref, t_s, side="right") - 1, 0, len(t_ref) - 1)
        j = np.minimum(i + 1, len(t_ref) - 1)
        w = np.where(t_ref[j] > t_ref[i], (t_s - t_ref[i]) / np.where(t_ref[j] > t_ref[i], t_ref[j] - t_ref[i], 1.0), 0.0)
        g = np.where(w > 0.5, col["speed_mph"][j], col["speed_mph"][i])
        for v in np.unique(g[keep & np.isfinite(g)]):
            rows.append(row(f"{v:g}", float(v), err[keep & (g == v)]))
    return {"quantity": "knee_deg", "by": by, "skipped": int((~keep).sum()), "rows": rows}


def _range_text(w: Any) -> str:
    """A window as ``kneel batch`` names it: ``A:B`` to the millisecond (an open end empty), or
    ``auto``."""
    if isinstance(w, str):
        return w

    def num(x: float) -> str:
        if math.isinf(x):
            return ""
        r = repr(round(x * 1000.0) / 1000.0)
        return r[:-2] if r.endswith(".0") else r

    return f"{num(float(w[0]))}:{num(float(w[1]))}"


def _quality_text(quality: Mapping[str, Any], e: Mapping[str, Any], asked: Any = None) -> str:
    """calib_quality.json, as ``kneel batch`` writes it: the calibration's quality report, the
    static window as asked (`asked`, else the recording's) and why its pose does not pass as
    standing (or null)."""
    q = dict(quality)
    q["static_asked"] = _range_text(e["static_s"] if asked is None else asked)
    q["not_standing"] = _core.not_standing(dict(quality), e["config"].get("calibrate"))
    return json.dumps(q, indent=2, sort_keys=True) + "\n"


_PER_PART = ("calib.json", "calib_quality.json", "mounting.json")
"""The files a recording gets once per calibration: with several standing windows, the
second's are ``calib_2.json``, ``calib_quality_2.json`` and ``mounting_2.json``, and so on."""


def _part_file(name: str, k: int) -> str:
    """The name of the `k`-th (from 0) calibration's file `name`, as ``kneel batch`` names it."""
    return name if k == 0 else f"{name[:-len('.json')]}_{k + 1}.json"


def _remove_stale(out: Path, count: int, quality: bool) -> None:
    """An earlier run's files that this one does not write (as ``kneel batch``): the quality
    reports when the calibration comes from a file, the files of calibrations past `count`."""
    try:
        names = [p.name for p in out.iterdir()]
    except OSError:
        return
    for name in names:
        for base in _PER_PART:
            stem = base[: -len(".json")]
            if name == base:
                k = 1
            elif name.startswith(stem + "_") and name.endswith(".json"):
                n = name[len(stem) + 1: -len(".json")]
                if not (n.isascii() and n.isdigit() and not n.startswith("0") and int(n) >= 2):
                    continue
                k = int(n)
            else:
                continue
            if k > count or (not quality and base == "calib_quality.json"):
                (out / name).unlink(missing_ok=True)


def _part(calibration: Mapping[str, Any], quality: Optional[Mapping[str, Any]], mounting: Optional[Mapping[str, Any]],
          static_s: Any = None) -> Dict[str, Any]:
    """One calibration's outputs, as :func:`_finish` writes them: its calibration, its quality
    (None from a file), its mounting check (None when a chain carried none) and the standing
    window asked for (None: the recording's)."""
    return {"calibration": calibration, "quality": quality, "mounting": mounting, "static_s": static_s}


def _gait(out: Path, e: Mapping[str, Any], shank_t: Any, shank_gyro: Any, shank_accel: Any, starts: Sequence[float],
          calibrations: Sequence[Mapping[str, Any]], t: Any, knee_deg: Any, flags: Any) -> Optional[str]:
    """The gait cycles as ``kneel batch`` writes them (strides.csv, cycles.csv, gait.json; each
    calibration part from its start with its own hinge axis); the warning for the message."""
    hinges = [list(map(float, c["hinge_shank"])) for c in calibrations]
    g = _core.gait_outputs(shank_t, shank_gyro, [float(a) for a in starts], hinges, t, knee_deg, flags, e["config"]["gait"], shank_accel)
    _atomic_text(out / "strides.csv", g["strides_csv"])
    _atomic_text(out / "cycles.csv", g["cycles_csv"])
    _atomic_text(out / "gait.json", g["json"])
    w: Optional[str] = g["warning"]
    return w


def _finish(rec: Recording, e: Mapping[str, Any], out: Path, t0: float, samples: int, duration_s: float,
            parts: Sequence[Mapping[str, Any]], report: Optional[Dict[str, Any]],
            score: Optional[Dict[str, Any]], chunks: int, gait_warning: Optional[str]) -> Dict[str, Any]:
    """Write each calibration's files (`parts`, from :func:`_part`): calib.json, calib_quality.json
    when it was calibrated here, mounting.json (``_2``, ``_3``, … for the later parts), then
    report.json, eval.json and, last, summary.json; the summary row (its message: what the
    decode lost, then the mounting checks' warnings)."""
    files = [f for f in OUTPUTS if f != "calib.json"]
    _remove_stale(out, len(parts), parts[0]["quality"] is not None)
    warned: List[str] = []
    for k, part in enumerate(parts):
        name = _part_file("calib.json", k)
        _atomic_text(out / name, kneel.Calibration.from_dict(part["calibration"]).to_json() + "\n")
        files.append(name)
        if part["quality"] is not None:
            name = _part_file("calib_quality.json", k)
            _atomic_text(out / name, _quality_text(part["quality"], e, part["static_s"]))
            files.append(name)
        if part["mounting"] is not None:
            name = _part_file("mounting.json", k)
            _atomic_text(out / name, json.dumps(part["mounting"], indent=2) + "\n")
            files.append(name)
            warned.extend(part["mounting"]["warnings"])
        elif k == 0:
            # An earlier run's (a chain of chunks staged before the check carried it).
            (out / "mounting.json").unlink(missing_ok=True)
    if gait_warning is not None:
        warned.append(f"gait cycles: {gait_warning}")
    loss: List[str] = []
    if report is not None:
        _atomic_text(out / "report.json", json.dumps(report, indent=2) + "\n")
        files.append("report.json")
        loss = _data_loss_lines(report) if report.get("data_loss") else []
    knee_rms = None
    if score is not None:
        _atomic_text(out / "eval.json", json.dumps(score, indent=2) + "\n")
        files.append("eval.json")
        knee_rms = score["rows"][0]["rms_deg"]
    row = _row(rec, "data_loss" if loss else "ok", e["method"], time.time() - t0, "; ".join(loss + warned),
               samples, duration_s, knee_rms, chunks)
    done = {
        "version": _STATE_VERSION, "row": row, "fingerprint": _fingerprint(e, rec), "inputs": _inputs_of(e, rec),
        "files": {f: (out / f).stat().st_size for f in files},
    }
    _atomic_text(out / _DONE, json.dumps(done, indent=2) + "\n")
    return row


def _start(rec: Recording, e: Mapping[str, Any], force: bool) -> Tuple[Optional[Dict[str, Any]], Path]:
    """Reuse complete outputs, or clear the marker of stale ones before they are rewritten."""
    out = Path(rec.out_dir)
    if not force:
        row = _complete(rec, e)
        if row is not None:
            shutil.rmtree(out / _WORK, ignore_errors=True)
            return row, out
    (out / _DONE).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    return None, out


# ---------------------------------------------------------------- one recording


def _begin(rec: Recording, e: Mapping[str, Any], force: bool) -> Tuple[Optional[Dict[str, Any]], Path]:
    """A recording's first steps, whole or in chunks: its problem found while searching, its
    calibration settings, then :func:`_start` (the row of a complete earlier run, else the
    output folder made ready)."""
    if rec.problem:
        raise ValueError(rec.problem)
    _check_calibration(rec, e)
    return _start(rec, e, force)


def _process(rec: Recording, s: Mapping[str, Any], force: bool) -> Dict[str, Any]:
    """One recording, whole, in this process (a Dask task); never raises."""
    t0 = time.time()
    e = _effective(rec, s)
    try:
        reused, out = _begin(rec, e, force)
        if reused is not None:
            return reused
        thigh, shank, report = _load(rec, e)
        calib = _calib_arg(e)
        if calib is None and isinstance(e["static_s"], list):
            return _process_parts(rec, e, out, t0, thigh, shank, report)
        r = _core.knee_chunk(
            thigh.t_s, thigh.gyro_rad_s, thigh.accel_m_s2, shank.t_s, shank.gyro_rad_s, shank.accel_m_s2,
            None, calib, None if calib else e["static_s"], None if calib else e["functional_s"],
            whole=True, smooth=e["smooth"], reference_s=e["reference_s"], **_core_args(e),
        )
        t = r["t_s"]
        _atomic(out / "thigh_inclination.csv", lambda p: _write_inclination(p, t, r["thigh"]))
        _atomic(out / "shank_inclination.csv", lambda p: _write_inclination(p, t, r["shank"]))
        _atomic(out / "knee.csv", lambda p: _write_knee(p, t, r["knee"]))
        gait = _gait(out, e, shank.t_s, shank.gyro_rad_s, shank.accel_m_s2, [float(t[0]) if len(t) else 0.0], [r["calibration"]], t, r["knee"]["knee_deg"], r["knee"]["flags"])
        score = _score_np(e["truth"], t, r["knee"]["knee_deg"]) if e["truth"] else None
        duration = float(t[-1] - t[0]) if len(t) else 0.0
        return _finish(rec, e, out, t0, len(t), duration, [_part(r["calibration"], r["quality"], r["mounting"])], report, score, 1, gait)
    except Exception as err:  # a failure stays with its recording
        return _error(rec, e["method"], t0, err)


def _process_parts(rec: Recording, e: Mapping[str, Any], out: Path, t0: float, thigh: kneel.ImuData,
                   shank: kneel.ImuData, report: Optional[Dict[str, Any]]) -> Dict[str, Any]:
    """A recording with several standing windows, whole: a calibration per window, as
    ``kneel batch`` (and ``kneel angle --static A:B --static C:D``) makes them."""
    f = e["functional_s"]
    r = _core.knee_angle(
        thigh.t_s, thigh.gyro_rad_s, thigh.accel_m_s2, shank.t_s, shank.gyro_rad_s, shank.accel_m_s2,
        smooth=e["smooth"], static_windows=e["static_s"], functional_windows=f if isinstance(f, list) or f is None else [f],
        inclinations=True, **_core_args(e),
    )
    t = r["t_s"]
    _atomic(out / "thigh_inclination.csv", lambda p: _write_inclination(p, t, r["thigh"]))
    _atomic(out / "shank_inclination.csv", lambda p: _write_inclination(p, t, r["shank"]))
    _atomic(out / "knee.csv", lambda p: _write_knee(p, t, r))
    gait = _gait(out, e, shank.t_s, shank.gyro_rad_s, shank.accel_m_s2, [float(t[min(p["start"], len(t) - 1)]) for p in r["parts"]], [p["calibration"] for p in r["parts"]],
                 t, r["knee_deg"], r["flags"])
    score = _score_np(e["truth"], t, r["knee_deg"]) if e["truth"] else None
    duration = float(t[-1] - t[0]) if len(t) else 0.0
    parts = [_part(p["calibration"], p["quality"], p["mounting"], w) for p, w in zip(r["parts"], e["static_s"])]
    return _finish(rec, e, out, t0, len(t), duration, parts, report, score, 1, gait)


def process(
    recording: Recording,
    *,
    static_s: Optional[StaticWindow] = None,
    functional_s: Optional[Window] = None,
    method: str = "fused",
    params: Union[kneel.Params, kneel.Config, Mapping[str, Any], None] = None,
    smooth: bool = True,
    force: bool = False,
    gyro_unit: str = "rad",
    acc_unit: str = "ms2",
    time_unit: str = "s",
    columns: Optional[Mapping[str, str]] = None,
    align_by_motion: bool = False,
    max_lag_s: float = 5.0,
) -> Dict[str, Any]:
    """Process one recording in this process, without Dask, as one task of :func:`run` does:
    the summary row (errors are rows too, never raised)."""
    units = _units(gyro_unit, acc_unit, time_unit, columns)
    align = _align(align_by_motion, max_lag_s)
    return _process(recording, _settings(static_s, functional_s, method, params, smooth, None, units, align), force)


# ---------------------------------------------------------------- one recording in chunks


def _work(out: Path) -> Path:
    return out / _WORK


def _stage(rec: Recording, s: Mapping[str, Any], force: bool) -> Dict[str, Any]:
    """Decode a long recording once into memory-mappable arrays and plan its chunks (a Dask
    task). A recording that fits in one chunk is processed whole right here."""
    t0 = time.time()
    e = _effective(rec, s)
    try:
        reused, out = _begin(rec, e, force)
        if reused is not None:
            return {"row": reused}
        if e["calib"] is None and isinstance(e["static_s"], list):
            # A calibration per standing window: the recording is processed whole.
            return {"row": _process(rec, s, True)}
        fp = _fingerprint(e, rec)
        work = _work(out)
        plan_path = work / "plan.json"
        try:
            plan = json.loads(plan_path.read_text(encoding="utf-8"))
            if plan.get("fingerprint") == fp and plan.get("inputs") == _inputs_of(e, rec):
                return {"plan": plan}
        except (OSError, ValueError):
            pass
        shutil.rmtree(work, ignore_errors=True)
        thigh, shank, report = _load(rec, e)
        t = np.asarray(thigh.t_s)
        if len(t) == 0:
            raise kneel.DecodeError(f"{rec.thigh}: no samples")
        bounds = _chunk_bounds(t, float(e["chunk_s"]), e, thigh, shank)
        if len(bounds) <= 2:
            return {"row": _process(rec, s, True)}
        work.mkdir(parents=True)
        for seg, d in (("thigh", thigh), ("shank", shank)):
            np.save(work / f"{seg}_t.npy", np.asarray(d.t_s, dtype=np.float64))
            np.save(work / f"{seg}_gyro.npy", np.ascontiguousarray(d.gyro_rad_s, dtype=np.float64))
            np.save(work / f"{seg}_accel.npy", np.ascontiguousarray(d.accel_m_s2, dtype=np.float64))
        plan = {
            "fingerprint": fp, "inputs": _inputs_of(e, rec), "bounds": bounds, "report": report,
            "samples": len(t), "duration_s": float(t[-1] - t[0]), "t0": t0,
            # The mounting check's still blocks, as the whole recording's check takes them.
            "mounting_block": _core.mounting_block(t),
        }
        _atomic_text(plan_path, json.dumps(plan))
        return {"plan": plan}
    except Exception as err:
        return {"row": _error(rec, e["method"], t0, err)}


def _chunk_bounds(t: np.ndarray, chunk_s: float, e: Mapping[str, Any], thigh: kneel.ImuData, shank: kneel.ImuData) -> List[int]:
    """Sample indices of the chunk boundaries: every `chunk_s` s; the first chunk reaches past
    the calibration windows and the filters' initialisation window."""
    if len(shank.t_s) != len(t):
        raise ValueError(f"thigh and shank have {len(t)} and {len(shank.t_s)} samples: not one recording")
    first_end = t[0] + chunk_s
    init = float(e["config"]["ekf"]["init_window_s"])
    first_end = max(first_end, t[0] + init)
    if e["calib"] is None and e["static_s"] is not None:
        if e["static_s"] == "auto":
            raise ValueError(
                'chunk_s: static "auto" looks for the standing window in the whole recording, which a chain of '
                "chunks does not see at once; give its times (static_s=(A, B) or `static` in the manifest), or drop chunk_s"
            )
        if e["functional_s"] is None:
            raise ValueError(
                "chunk_s: calibrating a chunked recording needs an explicit functional window (functional_s, or "
                "`functional` in the manifest): by default it is everything after the static window, which the first "
                "chunk cannot see; or give a calibration file"
            )
        first_end = max(first_end, e["static_s"][1], e["functional_s"][1])
    bounds = [0, int(np.searchsorted(t, first_end, side="right")) + 1]
    while bounds[-1] < len(t):
        bounds.append(int(np.searchsorted(t, t[bounds[-1]] + chunk_s, side="left")))
        if bounds[-1] <= bounds[-2]:
            bounds[-1] = bounds[-2] + 1
    bounds[-1] = len(t)
    return [b for i, b in enumerate(bounds) if i == 0 or b > bounds[i - 1]]


def _save_npy(path: Path, a: np.ndarray) -> None:
    """`np.save` to exactly `path` (a temporary name without the .npy suffix), closed before the
    rename."""
    with open(path, "wb") as f:
        np.save(f, a)


def _chunk(rec: Recording, s: Mapping[str, Any], k: int, staged: Mapping[str, Any], prev: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    """Chunk `k` of a staged recording, continuing from the previous chunk's state (a Dask
    task). Its outputs are part files; a chunk whose part files and state exist is not redone."""
    if "row" in staged:
        return {"row": staged["row"]}
    if prev is not None and "row" in prev:
        return {"row": prev["row"]}
    e = _effective(rec, s)
    plan = staged["plan"]
    work = _work(Path(rec.out_dir))
    try:
        state_path = work / f"state-{k:05d}.json"
        try:
            kept = json.loads(state_path.read_text(encoding="utf-8"))
            if kept.get("fingerprint") == plan["fingerprint"]:
                return kept
        except (OSError, ValueError):
            pass
        a, b = plan["bounds"][k], plan["bounds"][k + 1]
        arr = {f"{seg}_{q}": np.load(work / f"{seg}_{q}.npy", mmap_mode="r")[a:b] for seg in ("thigh", "shank") for q in ("t", "gyro", "accel")}
        calib = _calib_arg(e) if k == 0 else None
        first = k == 0 and calib is None
        r = _core.knee_chunk(
            arr["thigh_t"], arr["thigh_gyro"], arr["thigh_accel"], arr["shank_t"], arr["shank_gyro"], arr["shank_accel"],
            None if k == 0 else prev["state"] if prev else None, calib,
            e["static_s"] if first else None, e["functional_s"] if first else None,
            reference_s=e["reference_s"] if k == 0 else None,
            mounting_block=plan.get("mounting_block") if k == 0 else None, **_core_args(e),
        )
        t = r["t_s"]
        header = k == 0
        _atomic(work / f"thigh_inclination.{k:05d}.part", lambda p: _write_inclination(p, t, r["thigh"], header))
        _atomic(work / f"shank_inclination.{k:05d}.part", lambda p: _write_inclination(p, t, r["shank"], header))
        _atomic(work / f"knee.{k:05d}.part", lambda p: _write_knee(p, t, r["knee"], header))
        _atomic(work / f"knee_deg.{k:05d}.npy", lambda p: _save_npy(p, np.asarray(r["knee"]["knee_deg"])))
        _atomic(work / f"knee_flags.{k:05d}.npy", lambda p: _save_npy(p, np.asarray(r["knee"]["flags"])))
        # The first chunk's calibration quality travels with the states to the assembly.
        quality = r["quality"] if k == 0 else (prev or {}).get("quality")
        result = {"fingerprint": plan["fingerprint"], "state": r["state"], "calibration": r["calibration"], "quality": quality, "k": k}
        _atomic_text(state_path, json.dumps(result))
        return result
    except Exception as err:
        return {"row": _error(rec, e["method"], float(plan["t0"]), err)}


def _assemble(rec: Recording, s: Mapping[str, Any], staged: Mapping[str, Any], last: Mapping[str, Any]) -> Dict[str, Any]:
    """Join a chunked recording's part files into its outputs and write summary.json (a Dask task)."""
    if "row" in last:
        return dict(last["row"])
    if "row" in staged:
        return dict(staged["row"])
    e = _effective(rec, s)
    plan = staged["plan"]
    t0 = float(plan["t0"])
    out = Path(rec.out_dir)
    work = _work(out)
    n = len(plan["bounds"]) - 1
    try:
        for name in ("thigh_inclination", "shank_inclination", "knee"):

            def join(p: Path, name: str = name) -> None:
                with open(p, "wb") as dst:
                    for k in range(n):
                        with open(work / f"{name}.{k:05d}.part", "rb") as src:
                            shutil.copyfileobj(src, dst, 1 << 20)

            _atomic(out / f"{name}.csv", join)
        knee_deg = np.concatenate([np.load(work / f"knee_deg.{k:05d}.npy") for k in range(n)])
        knee_flags = np.concatenate([np.load(work / f"knee_flags.{k:05d}.npy") for k in range(n)])
        t = np.asarray(np.load(work / "thigh_t.npy", mmap_mode="r"))
        gait = _gait(out, e, np.asarray(np.load(work / "shank_t.npy", mmap_mode="r")), np.asarray(np.load(work / "shank_gyro.npy", mmap_mode="r")),
                     np.asarray(np.load(work / "shank_accel.npy", mmap_mode="r")),
                     [float(t[0]) if len(t) else 0.0], [last["calibration"]], t, knee_deg, knee_flags)
        score = _score_np(e["truth"], t, knee_deg) if e["truth"] else None
        # wall_s of a chunked recording: from its staging to here, on whichever workers.
        mounting = _core.mounting_report(last["state"])
        row = _finish(rec, e, out, t0, int(plan["samples"]), float(plan["duration_s"]), [_part(last["calibration"], last.get("quality"), mounting)],
                      plan["report"], score, n, gait)
        shutil.rmtree(work, ignore_errors=True)
        return row
    except Exception as err:
        return _error(rec, e["method"], t0, err)


def knee_angle_chunked(
    thigh: kneel.ImuData,
    shank: kneel.ImuData,
    calib: Optional[kneel.Calibration] = None,
    *,
    chunk_samples: int,
    static_s: Optional[Window] = None,
    functional_s: Optional[Window] = None,
    method: str = "fused",
    params: Union[kneel.Params, kneel.Config, Mapping[str, Any], None] = None,
    reference_s: Optional[Window] = None,
) -> kneel.Knee:
    """:func:`kneel.knee_angle` computed chunk by chunk in this process, the state carried
    between chunks as JSON text as the chunk tasks of :func:`run` carry it. Equals
    ``kneel.knee_angle`` on the same arguments bit for bit, the mounting check included
    (``Knee.mounting``, carried along the chunks). The first chunk is lengthened to
    hold the calibration windows and the filters' initialisation window; calibrating needs an
    explicit ``functional_s``. ``reference_s``: a window in the calibration pose for the
    fusion (what :func:`run` gives it, as ``kneel batch`` does; ``kneel.knee_angle`` has none)."""
    if chunk_samples < 1:
        raise ValueError(f"chunk_samples: expected at least 1, found {chunk_samples}")
    if kneel._windows("static_s", static_s) is not None:
        raise ValueError(
            f"static_s: {static_s!r}: a chain of chunks takes one standing window; to calibrate again at several, "
            "use kneel.knee_angle(static_s=[(A, B), (C, D)]) on the whole recording"
        )
    s = _settings(static_s, functional_s, method, params, False, 1.0)
    e = {"config": s["config"], "method": method}
    t = np.asarray(thigh.t_s)
    n = len(t)
    first_end = float(t[0]) + float(s["config"]["ekf"]["init_window_s"]) if n else 0.0
    if calib is None and s["static_s"] == "auto":
        raise ValueError('static_s: "auto" looks for the standing window in the whole recording; give its times, or use kneel.knee_angle')
    if calib is None and static_s is not None and functional_s is not None:
        first_end = max(first_end, float(static_s[1]), float(functional_s[1]))
    first = max(chunk_samples, int(np.searchsorted(t, first_end, side="right")) + 1)
    bounds = list(range(0, n, chunk_samples)) if first <= chunk_samples else [0] + list(range(first, n, chunk_samples))
    bounds = [b for b in bounds if b < n] + [n]
    state: Optional[str] = None
    parts: List[Dict[str, Any]] = []
    cal: Optional[Dict[str, Any]] = calib.to_dict() if calib is not None else None
    quality: Optional[Dict[str, Any]] = None
    used: Dict[str, Any] = {}
    for k in range(len(bounds) - 1):
        a, b = bounds[k], bounds[k + 1]
        r = _core.knee_chunk(
            thigh.t_s[a:b], thigh.gyro_rad_s[a:b], thigh.accel_m_s2[a:b], shank.t_s[a:b], shank.gyro_rad_s[a:b], shank.accel_m_s2[a:b],
            state, cal if k == 0 else None, s["static_s"] if k == 0 and cal is None else None,
            s["functional_s"] if k == 0 and cal is None else None,
            reference_s=_window(reference_s, "reference_s") if k == 0 else None,
            mounting_block=_core.mounting_block(t) if k == 0 else None, **_core_args(e),
        )
        state = r["state"]
        if k == 0:
            quality = r["quality"]
            used = r["calibration"]
        parts.append(r["knee"])
    cat = {key: np.concatenate([p[key] for p in parts]) for key in ("knee_deg", "sigma_deg", "observability", "flags")}
    c = calib if calib is not None else kneel.Calibration.from_dict(used, quality)
    report = _core.mounting_report(state) if state is not None else None
    mounting = kneel.MountingCheck.from_dict(report) if report is not None else None
    # As kneel.knee_angle: the mounting check's warnings.
    kneel._warn_mounting(mounting, stacklevel=2)
    t_s = np.asarray(thigh.t_s, dtype=np.float64)
    parts = (kneel.KneePart(float(t_s[0]), float(t_s[-1]), c, mounting),) if mounting is not None and n else ()
    return kneel.Knee(t_s, cat["knee_deg"], cat["sigma_deg"], cat["observability"], cat["flags"], c, mounting, parts)


# ---------------------------------------------------------------- the run


def _write_summary(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    def fmt(k: str, v: Any) -> str:
        if v is None:
            return ""
        if k == "knee_rms_deg":
            return f"{v:.4f}"
        if k in ("duration_s", "wall_s"):
            return f"{v:.3f}"
        if k == "reused":
            return "1" if v else "0"
        return str(v)

    def write(p: Path) -> None:
        with open(p, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(COLUMNS)
            for r in rows:
                w.writerow([fmt(k, r[k]) for k in COLUMNS])

    _atomic(path, write)


def run(
    source: Union[PathLike, Sequence[Recording]],
    out: PathLike,
    client: Optional[Client] = None,
    *,
    static_s: Optional[StaticWindow] = None,
    functional_s: Optional[Window] = None,
    method: str = "fused",
    params: Union[kneel.Params, kneel.Config, Mapping[str, Any], None] = None,
    smooth: Optional[bool] = None,
    chunk_s: Optional[float] = None,
    force: bool = False,
    progress: bool = False,
    gyro_unit: str = "rad",
    acc_unit: str = "ms2",
    time_unit: str = "s",
    columns: Optional[Mapping[str, str]] = None,
    align_by_motion: bool = False,
    max_lag_s: float = 5.0,
) -> Summary:
    """Process every recording of `source` on the Dask cluster of `client` and write
    ``out/summary.csv``.

    Args:
        source: a folder tree (found as ``kneel batch`` does, :func:`discover`), a manifest
            file (CSV or JSON, :func:`read_manifest`) or a list of :class:`Recording`.
        out: the output root: ``summary.csv`` and, for a folder tree or a manifest, one
            folder per recording.
        client: a ``dask.distributed.Client``; None runs the recordings one by one in this
            process (the same code, without Dask's scheduler).
        static_s, functional_s, method: for recordings that do not set their own.
        params: a :class:`kneel.Config` (every section) or the inclination filter's
            :class:`kneel.Params`.
        smooth: the offline smoothers (the inclination filters' smoother and the
            fusion's RTS smoother), as ``kneel batch`` runs by default; False for the causal
            filters (``kneel batch --causal``). Default: smoothed, except with `chunk_s`, whose
            chunks are causal (smoothing needs the whole recording: True with `chunk_s` is an
            error).
        chunk_s: split recordings longer than this (s) into chunks that run as a chain of
            tasks, the filters' state passed along; the outputs equal the unchunked causal
            run's (``smooth=False``).
        force: recompute recordings whose outputs are complete.
        progress: show Dask's progress bar (``distributed.progress``) while waiting.
        gyro_unit, acc_unit, time_unit: the units of IMU CSV inputs, as for
            :func:`kneel.read_log` (``kneel batch --gyro-unit/--acc-unit/--time-unit``).
        columns: the header names of IMU CSV inputs' columns, as for :func:`kneel.read_log`
            (``kneel batch --columns``).
        align_by_motion, max_lag_s: align each recording's two units by the knee's motion
            where their sync pulses do not match (``kneel batch --align-by-motion --max-lag``,
            :func:`kneel.read_logs`); the pairs of CSVs go through the decoder then too.

    Every task catches its recording's failure: the row has status ``error`` and the message;
    nothing is left that looks complete. Rows of reused outputs have ``reused`` True.
    """
    s = _settings(static_s, functional_s, method, params, smooth, chunk_s, _units(gyro_unit, acc_unit, time_unit, columns), _align(align_by_motion, max_lag_s))
    recs = recordings(source, out)
    out_p = Path(out)
    out_p.mkdir(parents=True, exist_ok=True)
    names = [r.name for r in recs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"recording names must be unique; used twice: {dup}")
    if client is None:
        rows = [_run_local(r, s, force) for r in recs]
    else:
        rows = _run_dask(client, recs, s, force, progress)
    path = out_p / "summary.csv"
    _write_summary(path, rows)
    return Summary(rows, str(path))


def _run_local(rec: Recording, s: Mapping[str, Any], force: bool) -> Dict[str, Any]:
    if s["chunk_s"] is None:
        return _process(rec, s, force)
    staged = _stage(rec, s, force)
    if "row" in staged:
        return dict(staged["row"])
    prev: Optional[Dict[str, Any]] = None
    for k in range(len(staged["plan"]["bounds"]) - 1):
        prev = _chunk(rec, s, k, staged, prev)
    assert prev is not None
    return _assemble(rec, s, staged, prev)


def _key(prefix: str, rec: Recording, s: Mapping[str, Any]) -> str:
    h = hashlib.sha1(json.dumps([rec.name, rec.out_dir, time.time_ns()], default=str).encode()).hexdigest()[:12]
    return f"kneel-{prefix}-{h}"


def _run_dask(client: Client, recs: Sequence[Recording], s: Mapping[str, Any], force: bool, progress: bool) -> List[Dict[str, Any]]:
    final: Dict[int, Future] = {}
    if s["chunk_s"] is None:
        for i, r in enumerate(recs):
            final[i] = client.submit(_process, r, s, force, key=_key("recording", r, s), pure=False)
    else:
        staged = {i: client.submit(_stage, r, s, force, key=_key("stage", r, s), pure=False) for i, r in enumerate(recs)}
        if progress:
            distributed.progress(list(staged.values()))
        for fut in distributed.as_completed(list(staged.values())):
            i = next(j for j, f in staged.items() if f is fut)
            r = recs[i]
            try:
                st = fut.result()
            except Exception as err:
                st = {"row": _error(r, _effective(r, s)["method"], time.time(), err)}
            if "row" in st:
                final[i] = fut
                continue
            prev: Optional[Future] = None
            for k in range(len(st["plan"]["bounds"]) - 1):
                prev = client.submit(_chunk, r, s, k, fut, prev, key=_key(f"chunk{k}", r, s), pure=False)
            final[i] = client.submit(_assemble, r, s, fut, prev, key=_key("assemble", r, s), pure=False)
    if progress:
        distributed.progress(list(final.values()))
    rows: List[Dict[str, Any]] = []
    for i, r in enumerate(recs):
        try:
            res = final[i].result()
            row = dict(res["row"]) if "row" in res and "recording" not in res else dict(res)
        except Exception as err:  # the task itself died (a worker lost, out of memory, ...)
            row = _error(r, _effective(r, s)["method"], time.time(), err)
            row["wall_s"] = math.nan
        rows.append(row)
    return rows
