"""Shared fixtures of the Python tests: simulated recordings, the shared real data and the
Rust reference tool."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable, Dict, Optional

import pytest

import kneel

REPO = Path(__file__).resolve().parents[3]
DATA = REPO.parent / "shared" / "data"


def data_dir(sub: str) -> Optional[Path]:
    """The shared real-data folder `sub`, or None (with a printed note) when absent."""
    d = DATA / sub
    if not d.is_dir():
        print(f"shared data folder {d} is absent: skipping the checks on real recordings", file=sys.stderr)
        return None
    return d


def require_data(sub: str) -> Path:
    d = data_dir(sub)
    if d is None:
        pytest.skip(f"shared data {sub}/ absent (expected at ../shared/data/{sub} from the repository root)")
    return d


def reference_tool() -> Optional[Path]:
    """The `py_reference` example binary: KNEEL_PY_REFERENCE (must exist when set), else the
    workspace's debug build if there is one."""
    env = os.environ.get("KNEEL_PY_REFERENCE")
    if env:
        p = Path(env)
        if not p.is_file():
            raise FileNotFoundError(f"KNEEL_PY_REFERENCE={env} does not exist: build it with `cargo build -p kneel-py --examples`")
        return p
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for profile in ("debug", "release"):
        p = target / profile / "examples" / "py_reference"
        if p.is_file():
            return p
    return None


@pytest.fixture(scope="session")
def reference() -> Callable[..., None]:
    tool = reference_tool()
    if tool is None:
        pytest.skip("py_reference not built (cargo build -p kneel-py --examples, or set KNEEL_PY_REFERENCE)")

    def run(*args: object) -> None:
        r = subprocess.run([str(tool), *map(str, args)], capture_output=True, text=True)
        assert r.returncode == 0, f"py_reference {args} failed: {r.stderr}"

    return run


_SIMS: Dict[tuple, kneel.Simulation] = {}


def sim(**kw: object) -> kneel.Simulation:
    """A cached simulation (they are deterministic in their arguments)."""
    key = tuple(sorted(kw.items()))
    if key not in _SIMS:
        _SIMS[key] = kneel.simulate(**kw)  # type: ignore[arg-type]
    return _SIMS[key]


@pytest.fixture(scope="session")
def short_sim() -> kneel.Simulation:
    """Standing 10 s, then 3 mph for 20 s."""
    return sim(seed=7, speeds_mph=(3.0,), segment_s=20.0)


@pytest.fixture()
def tmp(tmp_path: Path) -> Path:
    return tmp_path


__all__ = ["DATA", "REPO", "data_dir", "require_data", "sim", "shutil"]
