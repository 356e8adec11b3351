# Type stubs of the native module kneel._core (private: use the kneel package).
# Checked against the compiled module by `python -m mypy.stubtest kneel`.

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "CalibrationError",
    "DecodeError",
    "FilterError",
    "KneelError",
    "ParameterError",
    "SimulationError",
    "Ekf",
    "InclinationSample",
    "check_params",
    "default_params",
    "incline",
    "incline_many",
    "params_from_toml",
    "params_to_toml",
    "check_config",
    "config_from_toml",
    "config_to_toml",
    "default_config",
    "calibrate",
    "calibration_from_json",
    "calibration_to_json",
    "check_calibration",
    "check_mounting",
    "default_knee_params",
    "default_gait_params",
    "write_strides_csv",
    "gait_outputs",
    "write_cycles_csv",
    "gait_cycles",
    "strides_from_contacts",
    "hinge_angle",
    "knee_angle",
    "csv_columns",
    "not_standing",
    "standing_warning",
    "read_logs",
    "time_finding",
    "unit_findings",
    "write_imu_csv",
    "default_sim_config",
    "simulate",
    "knee_chunk",
    "mounting_block",
    "mounting_report",
    "parse_toml",
    "write_inclination_csv",
    "write_knee_csv",
    "__version__",
]

__version__: str

class KneelError(Exception):
    """Base of the errors kneel raises about data or configuration."""

class DecodeError(KneelError):
    """A log or IMU file could not be decoded (format, CRC, alignment)."""

class CalibrationError(KneelError):
    """The hinge calibration could not be made or read."""

class FilterError(KneelError):
    """The inclination or knee filter could not run on this input."""

class ParameterError(KneelError):
    """A parameter is unknown or out of its valid range."""

class SimulationError(KneelError):
    """The simulator could not run or write its files."""

@final
class InclinationSample:
    """One sample's estimate from the streaming filter."""

    @property
    def roll_deg(self) -> float: ...
    @property
    def pitch_deg(self) -> float: ...
    @property
    def seq(self) -> int: ...
    @property
    def up(self) -> Tuple[float, float, float]: ...
    @property
    def sigma_deg(self) -> float: ...
    @property
    def flags(self) -> int: ...
    @property
    def gyro_bias_rad_s(self) -> Tuple[float, float, float]: ...

@final
class Ekf:
    """One IMU's inclination filter, fed sample by sample."""

    def __new__(cls, params: Optional[Mapping[str, Any]] = None, **overrides: Any) -> Ekf: ...
    def initialize(self, accel_m_s2: npt.ArrayLike, gyro_bias_rad_s: Optional[npt.ArrayLike] = None, *, moving: bool = False) -> None: ...
    def step(self, dt_s: float, gyro_rad_s: npt.ArrayLike, accel_m_s2: npt.ArrayLike) -> InclinationSample: ...
    def run(self, gyr: npt.ArrayLike, acc: npt.ArrayLike, dt_s: Union[float, npt.ArrayLike]) -> Dict[str, Any]: ...
    @property
    def initialized(self) -> bool: ...
    @property
    def sequence(self) -> int: ...
    @property
    def up(self) -> Tuple[float, float, float]: ...
    @property
    def state(self) -> npt.NDArray[np.float64]: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def params(self) -> Dict[str, Any]: ...

def incline(
    gyr: npt.ArrayLike,
    acc: npt.ArrayLike,
    fs: Optional[float] = None,
    *,
    t: Optional[npt.ArrayLike] = None,
    params: Optional[Mapping[str, Any]] = None,
    smooth: bool = False,
    **overrides: Any,
) -> Dict[str, Any]: ...
def incline_many(
    recordings: Sequence[Tuple[npt.ArrayLike, npt.ArrayLike, Optional[npt.ArrayLike]]],
    fs: Optional[float] = None,
    *,
    params: Optional[Mapping[str, Any]] = None,
    smooth: bool = False,
    **overrides: Any,
) -> List[Dict[str, Any]]: ...
def check_params(params: Optional[Mapping[str, Any]] = None, **overrides: Any) -> None: ...
def default_params() -> Dict[str, Any]: ...
def params_to_toml(params: Optional[Mapping[str, Any]] = None, **overrides: Any) -> str: ...
def params_from_toml(text: str) -> Dict[str, Any]: ...
def default_config() -> Dict[str, Dict[str, Any]]: ...
def config_from_toml(text: str) -> Dict[str, Dict[str, Any]]: ...
def config_to_toml(config: Optional[Mapping[str, Any]] = None) -> str: ...
def check_config(config: Mapping[str, Any]) -> Dict[str, Dict[str, Any]]: ...
def calibrate(
    thigh_t: npt.ArrayLike,
    thigh_gyr: npt.ArrayLike,
    thigh_acc: npt.ArrayLike,
    shank_t: npt.ArrayLike,
    shank_gyr: npt.ArrayLike,
    shank_acc: npt.ArrayLike,
    static_s: Union[Tuple[float, float], str],
    functional_s: Optional[Tuple[float, float]] = None,
    params: Optional[Mapping[str, Any]] = None,
    calib_params: Optional[Mapping[str, Any]] = None,
) -> Tuple[Dict[str, Any], Dict[str, Any]]: ...
def knee_angle(
    thigh_t: npt.ArrayLike,
    thigh_gyr: npt.ArrayLike,
    thigh_acc: npt.ArrayLike,
    shank_t: npt.ArrayLike,
    shank_gyr: npt.ArrayLike,
    shank_acc: npt.ArrayLike,
    calib: Optional[Mapping[str, Any]] = None,
    static_s: Optional[Union[Tuple[float, float], str]] = None,
    functional_s: Optional[Tuple[float, float]] = None,
    method: str = "fused",
    params: Optional[Mapping[str, Any]] = None,
    fusion_params: Optional[Mapping[str, Any]] = None,
    paper_params: Optional[Mapping[str, Any]] = None,
    calib_params: Optional[Mapping[str, Any]] = None,
    smooth: bool = True,
    *,
    static_windows: Optional[Sequence[Tuple[float, float]]] = None,
    functional_windows: Optional[Sequence[Tuple[float, float]]] = None,
    inclinations: bool = False,
) -> Dict[str, Any]: ...
def hinge_angle(
    up_thigh: npt.ArrayLike,
    up_shank: npt.ArrayLike,
    calib: Mapping[str, Any],
    sigma_thigh_deg: Optional[npt.ArrayLike] = None,
    sigma_shank_deg: Optional[npt.ArrayLike] = None,
    paper_params: Optional[Mapping[str, Any]] = None,
) -> Dict[str, Any]: ...
def check_calibration(calib: Mapping[str, Any]) -> Dict[str, Any]: ...
def check_mounting(
    thigh_t: npt.ArrayLike,
    thigh_gyr: npt.ArrayLike,
    thigh_acc: npt.ArrayLike,
    shank_t: npt.ArrayLike,
    shank_gyr: npt.ArrayLike,
    shank_acc: npt.ArrayLike,
    calib: Mapping[str, Any],
    params: Optional[Mapping[str, Any]] = None,
    calib_params: Optional[Mapping[str, Any]] = None,
) -> Dict[str, Any]: ...
def calibration_from_json(text: str) -> Dict[str, Any]: ...
def calibration_to_json(calib: Mapping[str, Any]) -> str: ...
def default_knee_params() -> Dict[str, Dict[str, Any]]: ...
def gait_cycles(
    shank_t: npt.ArrayLike,
    shank_gyr: npt.ArrayLike,
    hinge_shank: npt.ArrayLike,
    knee_t: npt.ArrayLike,
    knee_deg: npt.ArrayLike,
    knee_flags: Optional[npt.ArrayLike] = None,
    params: Optional[Mapping[str, Any]] = None,
    shank_acc: Optional[npt.ArrayLike] = None,
) -> Dict[str, Any]: ...
def strides_from_contacts(
    contacts_t: npt.ArrayLike,
    knee_t: npt.ArrayLike,
    knee_deg: npt.ArrayLike,
    knee_flags: Optional[npt.ArrayLike] = None,
    params: Optional[Mapping[str, Any]] = None,
) -> Dict[str, Any]: ...
def default_gait_params() -> Dict[str, Any]: ...
def gait_outputs(
    shank_t: npt.ArrayLike,
    shank_gyr: npt.ArrayLike,
    part_starts: Sequence[float],
    part_hinges: Sequence[Sequence[float]],
    knee_t: npt.ArrayLike,
    knee_deg: npt.ArrayLike,
    knee_flags: Optional[npt.ArrayLike] = None,
    params: Optional[Mapping[str, Any]] = None,
    shank_acc: Optional[npt.ArrayLike] = None,
) -> Dict[str, Any]: ...
def write_strides_csv(path: Union[str, PathLike[str]], strides: Mapping[str, npt.ArrayLike]) -> None: ...
def write_cycles_csv(path: Union[str, PathLike[str]], start_s: npt.ArrayLike, duration_s: npt.ArrayLike, cycles: npt.ArrayLike, points: int) -> None: ...
def csv_columns(columns: Mapping[str, str]) -> Dict[str, str]: ...
def not_standing(quality: Mapping[str, Any], calib_params: Optional[Mapping[str, Any]] = None) -> Optional[str]: ...
def standing_warning(quality: Mapping[str, Any], calib_params: Optional[Mapping[str, Any]] = None) -> Optional[str]: ...
def read_logs(
    paths: Sequence[Union[str, PathLike[str]]],
    *,
    rate_hz: Optional[float] = None,
    align_by_start_time: bool = False,
    align_by_motion: bool = False,
    max_lag_s: float = 5.0,
    strict: bool = False,
    gyro_unit: str = "rad",
    acc_unit: str = "ms2",
    time_unit: str = "s",
    columns: Optional[Mapping[str, str]] = None,
) -> Tuple[List[Dict[str, Any]], Dict[str, Any]]: ...
def time_finding(t_s: npt.ArrayLike, *, time_unit: str = "s") -> Optional[Tuple[float, str, str, float]]: ...
def unit_findings(
    gyro_rad_s: npt.ArrayLike,
    accel_m_s2: npt.ArrayLike,
    *,
    gyro_unit: str = "rad",
    acc_unit: str = "ms2",
) -> List[Tuple[str, float, float]]: ...
def write_imu_csv(
    path: Union[str, PathLike[str]],
    t_s: npt.ArrayLike,
    gyro_rad_s: npt.ArrayLike,
    accel_m_s2: npt.ArrayLike,
    flags: Optional[npt.ArrayLike] = None,
) -> None: ...
def simulate(
    config: Optional[Mapping[str, Any]] = None,
    *,
    ideal_sensors: bool = False,
    random_mountings: bool = False,
    out_dir: Optional[Union[str, PathLike[str]]] = None,
    format: str = "csv",
    imul_options: Optional[Mapping[str, Any]] = None,
) -> Dict[str, Any]: ...
def default_sim_config() -> Dict[str, Any]: ...
def knee_chunk(
    thigh_t: npt.ArrayLike,
    thigh_gyr: npt.ArrayLike,
    thigh_acc: npt.ArrayLike,
    shank_t: npt.ArrayLike,
    shank_gyr: npt.ArrayLike,
    shank_acc: npt.ArrayLike,
    state: Optional[str] = None,
    calib: Optional[Mapping[str, Any]] = None,
    static_s: Optional[Union[Tuple[float, float], str]] = None,
    functional_s: Optional[Tuple[float, float]] = None,
    method: str = "fused",
    params: Optional[Mapping[str, Any]] = None,
    fusion_params: Optional[Mapping[str, Any]] = None,
    paper_params: Optional[Mapping[str, Any]] = None,
    calib_params: Optional[Mapping[str, Any]] = None,
    *,
    whole: bool = False,
    smooth: bool = False,
    reference_s: Optional[Union[Tuple[float, float], str]] = None,
    mounting_block: Optional[int] = None,
) -> Dict[str, Any]: ...
def mounting_report(state: str) -> Optional[Dict[str, Any]]: ...
def mounting_block(t_s: npt.ArrayLike) -> int: ...
def parse_toml(text: str) -> Any: ...
def write_inclination_csv(
    path: Union[str, PathLike[str]],
    t_s: npt.ArrayLike,
    roll_deg: npt.ArrayLike,
    pitch_deg: npt.ArrayLike,
    seq: npt.ArrayLike,
    up: npt.ArrayLike,
    sigma_deg: npt.ArrayLike,
    flags: npt.ArrayLike,
    *,
    header: bool = True,
) -> None: ...
def write_knee_csv(
    path: Union[str, PathLike[str]],
    t_s: npt.ArrayLike,
    knee_deg: npt.ArrayLike,
    sigma_deg: npt.ArrayLike,
    observability: npt.ArrayLike,
    flags: npt.ArrayLike,
    *,
    header: bool = True,
) -> None: ...
