# Type stubs of kneel.distributed (cohorts on a Dask cluster; needs the `dask` extra).
# Checked against the module by `python -m mypy.stubtest kneel`.

import os
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from distributed import Client

import kneel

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

PathLike = Union[str, os.PathLike[str]]
Window = Tuple[float, float]
StaticWindow = Union[Window, str]

MANIFEST: str
COLUMNS: Tuple[str, ...]
OUTPUTS: Tuple[str, ...]

@dataclass(frozen=True)
class Recording:
    name: str
    thigh: str
    shank: str
    out_dir: str
    static_s: Union[StaticWindow, List[Window], None] = None
    functional_s: Union[Window, List[Window], None] = None
    calib: Optional[str] = None
    method: Optional[str] = None
    truth: Optional[str] = None
    problem: Optional[str] = None

@dataclass(frozen=True)
class Summary:
    rows: List[Dict[str, Any]]
    path: Optional[str] = None
    @property
    def failed(self) -> List[Dict[str, Any]]: ...
    def __getitem__(self, name: str) -> Dict[str, Any]: ...
    def __len__(self) -> int: ...
    def to_pandas(self) -> Any: ...

def discover(root: PathLike, out: PathLike) -> List[Recording]: ...
def read_manifest(path: PathLike, out: PathLike) -> List[Recording]: ...
def recordings(source: Union[PathLike, Sequence[Recording]], out: PathLike) -> List[Recording]: ...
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
) -> Dict[str, Any]: ...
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
) -> kneel.Knee: ...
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
) -> Summary: ...
