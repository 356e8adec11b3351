"""Parity with the `kneel` command line on the same files: the CLI prints rounded values, so
each number must agree with the package's to the CLI's printed precision; `kneel config`
must read back as the package's defaults."""

from __future__ import annotations

import csv
import os
import subprocess
from decimal import Decimal
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np
import pytest

import kneel

from conftest import REPO, sim


def cli_binary() -> Optional[Path]:
    env = os.environ.get("KNEEL_CLI")
    if env:
        p = Path(env)
        if not p.is_file():
            raise FileNotFoundError(f"KNEEL_CLI={env} does not exist: build it with `cargo build -p kneel-cli`")
        return p
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for profile in ("debug", "release"):
        p = target / profile / "kneel"
        if p.is_file():
            return p
    return None


@pytest.fixture(scope="module")
def cli() -> Path:
    p = cli_binary()
    if p is None:
        pytest.skip("the kneel CLI is not built (cargo build -p kneel-cli, or set KNEEL_CLI)")
    return p


def run(cli: Path, *args: object) -> str:
    r = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, f"kneel {args} failed ({r.returncode}): {r.stderr}"
    return r.stdout


def read_text_columns(path: Path) -> Dict[str, List[str]]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return {h: [r[k] for r in rows[1:]] for k, h in enumerate(rows[0])}


def assert_same_to_printed_precision(name: str, ours: np.ndarray, printed: List[str]) -> None:
    assert len(ours) == len(printed), name
    for i, (x, text) in enumerate(zip(ours, printed)):
        exp = Decimal(text).as_tuple().exponent
        half_ulp = 0.5 * 10.0 ** int(exp) if isinstance(exp, int) else 0.0
        # Half a unit of the last printed digit, plus the error of the decimal rounding itself.
        assert abs(float(x) - float(text)) <= half_ulp * (1 + 1e-9) + 1e-12, f"{name}[{i}]: package {x!r}, CLI {text}"


def test_config_defaults_are_the_clis(cli: Path) -> None:
    text = run(cli, "config")
    assert kneel.Config.from_toml(text) == kneel.Config()


def test_incline_matches_the_cli(cli: Path, tmp_path: Path) -> None:
    s = sim(seed=11, speeds_mph=(2.0, 5.0), segment_s=15.0)
    imu = tmp_path / "shank.csv"
    s.shank.to_csv(imu)
    out = tmp_path / "incline.csv"
    run(cli, "incline", imu, "-o", out)
    inc = kneel.read_log(imu).incline()
    cols = read_text_columns(out)
    for name, values in inc.to_dict().items():
        if name in cols:
            assert_same_to_printed_precision(name, np.asarray(values), cols[name])
    assert {"t", "roll_deg", "pitch_deg", "seq", "up_x", "up_y", "up_z", "sigma_deg", "flags"} <= set(cols)
    # Written by the package: the CLI's bytes.
    inc.to_csv(tmp_path / "ours.csv")
    assert (tmp_path / "ours.csv").read_bytes() == out.read_bytes()


@pytest.mark.parametrize("method", ["paper", "fused"])
def test_knee_angle_matches_the_cli(cli: Path, tmp_path: Path, method: str) -> None:
    s = sim(seed=11, speeds_mph=(2.0, 5.0), segment_s=15.0)
    th, sh = tmp_path / "thigh.csv", tmp_path / "shank.csv"
    s.thigh.to_csv(th)
    s.shank.to_csv(sh)
    out = tmp_path / "knee.csv"
    run(cli, "angle", "--thigh", th, "--shank", sh, "--static", "1:9.5", "--method", method, "-o", out)
    knee = kneel.knee_angle(kneel.read_log(th), kneel.read_log(sh), static_s=(1.0, 9.5), method=method)  # type: ignore[arg-type]
    cols = read_text_columns(out)
    for name, values in knee.to_dict().items():
        assert_same_to_printed_precision(name, np.asarray(values), cols[name])
    knee.to_csv(tmp_path / "ours.csv")
    assert (tmp_path / "ours.csv").read_bytes() == out.read_bytes()
