"""kneel — knee flexion/extension angle from two body-worn IMUs (Cooper et al. 2009).

One inclination filter (an extended Kalman filter) per IMU estimates roll, pitch and the
``up`` vector from a 3-axis gyro and a 3-axis accelerometer; a hinge-joint model turns the
thigh's and the shank's inclinations into the knee angle, sample by sample.

Units: time in s, gyro in rad/s, accelerometer in m/s², angles in degrees where a name ends
in ``_deg``. Arrays are NumPy arrays, (N, 3) for vectors; float32 or float64 in C or Fortran
order are accepted. Every computation releases the GIL, so a thread pool over recordings
uses every core.

    >>> import kneel
    >>> sim = kneel.simulate(seed=1, segment_s=10.0)
    >>> inc = kneel.incline(sim.thigh.gyro_rad_s, sim.thigh.accel_m_s2, fs=100.0)
    >>> knee = kneel.knee_angle(sim.thigh, sim.shank, static_s=(1.0, 9.5))

See docs/python.md in the repository for a tour.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import errno
import json
import math
import numbers
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Dict, Iterator, List, Literal, Mapping, Optional, Sequence, Tuple, Union, cast

import numpy as np
import numpy.typing as npt

from . import _core
from ._core import (
    CalibrationError,
    DecodeError,
    Ekf,
    FilterError,
    InclinationSample,
    KneelError,
    ParameterError,
    SimulationError,
    __version__,
)

if TYPE_CHECKING:
    # Optional: without pandas (or its stubs) DataFrame is Any to the type checker.
    import pandas  # type: ignore[import-untyped, import-not-found, unused-ignore]

__all__ = [
    "AngleIntegration",
    "Calibration",
    "CalibrationError",
    "CalibrationWarning",
    "Config",
    "Decoded",
    "DecodeError",
    "Ekf",
    "EkfFlags",
    "FilterError",
    "GaitCycles",
    "GaitWarning",
    "ImuData",
    "Inclination",
    "InclinationSample",
    "Knee",
    "KneeFlags",
    "KneePart",
    "KneelError",
    "MountingCheck",
    "MountingWarning",
    "ParameterError",
    "Params",
    "Simulation",
    "SimulationError",
    "StaticWindow",
    "Truth",
    "UnitWarning",
    "__version__",
    "calibrate",
    "check_mounting",
    "default_config_toml",
    "gait_cycles",
    "hinge_angle",
    "incline",
    "incline_many",
    "knee_angle",
    "read_log",
    "read_logs",
    "simulate",
]

FloatArray = npt.NDArray[np.float64]
PathLike = Union[str, "os.PathLike[str]"]
AngleIntegration = Literal["midpoint", "latest", "paper"]
"""How the filter integrates the angles over a step: ``"midpoint"`` (instantaneous samples),
``"latest"`` (each sample the mean over the period ending at it) or ``"paper"`` (eq. 6)."""

_DEFAULTS: Dict[str, Any] = _core.default_params()


class UnitWarning(UserWarning):
    """The magnitudes of an IMU stream suggest the wrong unit: a gyro in °/s where rad/s is
    expected, an accelerometer in g where m/s² is expected (or the reverse), or an
    accelerometer far from gravity. The computation still runs, on the numbers as given;
    ``warnings.filterwarnings("ignore", category=kneel.UnitWarning)`` silences it."""


def _found(x: Any) -> str:
    """A short description of a wrong argument for an error message: its type and value."""
    r = repr(x)
    if len(r) > 60:
        r = r[:57] + "..."
    return "None" if x is None else f"{type(x).__name__} {r}"


def _atomic_write(path: Any, write: Any) -> None:
    """Write a file through ``write(tmp)`` to a temporary file beside ``path``, then rename it
    into place: a failure leaves neither a partial file nor the temporary one."""
    p = os.fspath(_path("path", path))
    folder = os.path.dirname(os.path.abspath(p))
    if not os.path.isdir(folder):
        raise FileNotFoundError(errno.ENOENT, f"{p}: the folder {folder} does not exist", p)
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(p)}.", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _is_real(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _real(name: str, x: Any, what: str, optional: bool = False) -> Optional[float]:
    """A number argument (``what`` says what it is), or a TypeError naming the argument."""
    if x is None and optional:
        return None
    if not _is_real(x):
        raise TypeError(f"{name}: expected {what}{' or None' if optional else ''}, found {_found(x)}")
    return float(x)


def _bool(name: str, x: Any) -> bool:
    if not isinstance(x, (bool, np.bool_)):
        raise TypeError(f"{name}: expected True or False, found {_found(x)}")
    return bool(x)


def _columns(columns: Any) -> Optional[Dict[str, str]]:
    """The ``columns`` argument checked: None, or a mapping of column keys to header names
    (TypeError for other types, ValueError for unknown keys or clashing names)."""
    if columns is None:
        return None
    if not isinstance(columns, Mapping):
        raise TypeError(f"columns: expected a mapping such as {{\"gx\": \"Gyr_X\"}} or None, found {_found(columns)}")
    for k, v in columns.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise TypeError(f"columns: expected str keys and header names, found {_found(k)}: {_found(v)}")
    return _core.csv_columns(dict(columns))


def _path(name: str, p: Any) -> str:
    """A path argument as a str, or a TypeError naming the argument."""
    if not isinstance(p, (str, os.PathLike)):
        raise TypeError(f"{name}: expected a path (str or os.PathLike), found {_found(p)}")
    path = os.fspath(p)
    if not isinstance(path, str):
        raise TypeError(f"{name}: expected a path (str or os.PathLike), found {_found(p)}")
    return path


def _text(name: str, text: Any, what: str, reader: str) -> str:
    if not isinstance(text, str):
        hint = f"; read a file with {reader}(path)" if isinstance(text, os.PathLike) else ""
        raise TypeError(f"{name}: expected {what} as a str{hint}, found {_found(text)}")
    return text


def _read_text(path: PathLike, error: type, what: str) -> Tuple[str, str]:
    """A text file's name and content; a file that is not UTF-8 is an ``error`` naming it."""
    name = _path("path", path)
    with open(name, "rb") as f:
        raw = f.read()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{name}: expected {what} (UTF-8 text), found a byte that is not UTF-8 at offset {e.start}") from None
    if not text.strip():
        raise error(f"{name}: the file is empty (expected {what})")
    return name, text


def _as3(a: Any) -> Optional["npt.NDArray[np.float64]"]:
    """An (N, 3) float array, or None if it is not one (the call that receives it says so)."""
    if not isinstance(a, np.ndarray) or a.dtype.kind != "f":
        try:
            a = np.asarray(a)
        except (TypeError, ValueError):
            return None
        if a.dtype.kind != "f":
            return None
    if a.ndim != 2 or a.shape[1] != 3:
        return None
    return a


_G0 = 9.80665


def _unit_problems(gyr: Any, acc: Any, gyro_unit: str = "rad", acc_unit: str = "ms2", far: bool = False) -> List[Tuple[str, str]]:
    """What the magnitudes say about the units, by the CLI's own check
    (``kneel_sdlog::unit_findings``): (what was found, what it looks like) pairs. A
    99th-percentile gyro norm above 40 rad/s (2300 °/s) looks like °/s; with ``gyro_unit="dps"``
    one below 0.3 rad/s while the accelerometer moves looks like rad/s; a median accelerometer
    norm near 1 (as m/s²) looks like g, near 96 (as g) like m/s²; with ``far`` also a median far
    from gravity."""
    out: List[Tuple[str, str]] = []
    gyr, acc = _as3(gyr), _as3(acc)
    if gyr is None or acc is None or len(gyr) != len(acc):
        return out  # the computation reports what is wrong with the arrays
    for kind, value, sd in _core.unit_findings(gyr, acc, gyro_unit=gyro_unit, acc_unit=acc_unit):
        if kind == "gyro_looks_dps":
            out.append(("gyro", f"gyro norms reach {value:.0f} rad/s (99th percentile), beyond any body-worn gyro: the gyro looks like °/s"))
        elif kind == "gyro_looks_rad":
            out.append(("gyro_rad", f"with gyro_unit=\"dps\" the gyro norms stay below {value:.2f} rad/s (99th percentile) while the accelerometer norm varies by {sd:.1f} m/s² (SD): the gyro looks like rad/s already"))
        elif kind == "acc_looks_g":
            out.append(("acc", f"the median accelerometer norm is {value:.2f} m/s², about 1 g read as m/s²: the accelerometer looks like g"))
        elif kind == "acc_looks_ms2":
            out.append(("acc", f"the median accelerometer norm is {value / _G0:.1f} g: the accelerometer looks like m/s²"))
        elif kind == "acc_far_from_gravity" and far:
            out.append(("far", f"the median accelerometer norm is {value:.2f} m/s², far from gravity ({_G0} m/s²): check the units and the data"))
    return out


def _time_problem(t: Any, time_unit: str = "s") -> Optional[Tuple[str, int, str]]:
    """What the sample times say about their unit, by the CLI's own check
    (``kneel_sdlog::time_finding``): None, or (the unit they look like, how many of it make a
    second, the message). Body-worn IMUs sample at 2 Hz to 10 kHz; a median interval outside
    0.1 ms – 0.5 s names the unit that would bring it nearest 10 ms."""
    if t is None:
        return None
    try:
        arr = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError):
        return None  # the computation reports what is wrong with the array
    if arr.ndim != 1:
        return None
    found = _core.time_finding(arr, time_unit=time_unit)
    if found is None:
        return None
    dt, unit, name, per_second = found
    read = f"with time_unit=\"{time_unit}\" " if time_unit != "s" else ""
    return unit, int(per_second), (
        f"{read}the median sample interval is {dt:.4g} s ({1.0 / dt:.4g} Hz), outside what body-worn IMUs "
        f"sample at (2 Hz to 10 kHz): the times look like {name}"
    )


def _warn_units(name: str, gyr: Any, acc: Any, t: Any = None) -> None:
    """Warn (:class:`UnitWarning`) when the arrays given to a computation look like °/s or g,
    or their sample times like ms, µs or ns."""
    hints = {
        "gyro": "convert it to rad/s (np.deg2rad, or read_log(..., gyro_unit=\"dps\"))",
        "acc": "convert it to m/s² (× 9.80665, or read_log(..., acc_unit=\"g\"))",
    }
    arr = _as3(gyr)
    time = _time_problem(t) if t is not None and arr is not None and np.shape(t) == (len(arr),) else None
    if time is not None:
        unit, per_second, msg = time
        warnings.warn(
            f"{name}: t: {msg}; divide it by {per_second} (or read_log(..., time_unit=\"{unit}\"))",
            UnitWarning, stacklevel=3,
        )
    for kind, msg in _unit_problems(gyr, acc):
        hint = hints.get(kind)
        warnings.warn(f"{name}: {msg}; {hint}" if hint else f"{name}: {msg}", UnitWarning, stacklevel=3)


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as e:  # pandas is optional
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pandas


class EkfFlags(enum.IntFlag):
    """Per-sample flags of the inclination filter (the ``flags`` column; a bit set)."""

    INIT = 1 << 0
    """The filter was (re-)initialised on this sample."""
    SEQ_SWITCH = 1 << 1
    """The Euler sequence switched (321 ↔ 312) on this sample."""
    ACCEL_MISSING = 1 << 2
    """An accelerometer component was NaN and not used."""
    GYRO_MISSING = 1 << 3
    """A gyro component was NaN and not used."""
    ACCEL_SATURATED = 1 << 4
    """An accelerometer component was at its range and not used."""
    GYRO_SATURATED = 1 << 5
    """A gyro component was at its range and not used."""
    ACCEL_INVALID = 1 << 6
    """The accelerometer vector was zero or absurd and not used."""
    OUTLIER_DOWNWEIGHTED = 1 << 7
    """An accelerometer innovation was an outlier and was down-weighted."""
    OUTLIER_REJECTED = 1 << 8
    """An accelerometer innovation was far outside its covariance and was rejected."""
    COV_REPAIRED = 1 << 9
    """The covariance stopped being positive definite and was repaired."""
    BAD_DT = 1 << 10
    """The time step was not finite or not positive: no prediction."""
    GAP = 1 << 11
    """The time step was longer than max_step_s (sub-steps) or max_gap_s (re-initialised)."""
    REST = 1 << 12
    """The sensor was at rest: a zero-rate pseudo-measurement was applied."""
    SMOOTHED = 1 << 13
    """The output combines the forward and the backward filter (``smooth=True``)."""


class KneeFlags(enum.IntFlag):
    """Per-sample flags of the knee estimate (the ``flags`` column; a bit set)."""

    LOW_OBSERVABILITY = 1
    """Gravity near the hinge axis: the inclination-based angle is not to be trusted."""
    INVALID_INPUT = 2
    """An input was NaN, infinite or zero; the previous angle was held."""
    BRIDGED = 4
    """Fusion: the angle is the gyro prediction alone."""
    DOWNWEIGHTED = 8
    """Fusion: the inclination angle disagreed beyond the gate and was down-weighted."""


@dataclass(frozen=True)
class Params:
    """Parameters of the inclination filter, with the same names, units and defaults as the
    CLI's TOML (``kneel config``). Build with keywords, change with :meth:`replace`; values
    are checked on construction (:class:`ParameterError` names the bad one).

    >>> kneel.Params(accel_meas_std_m_s2=3.0).replace(gyro_range_dps=2000.0)
    """

    gravity_m_s2: float = _DEFAULTS["gravity_m_s2"]
    """Magnitude of gravity, m/s²."""
    accel_corr_rate_1_s: float = _DEFAULTS["accel_corr_rate_1_s"]
    """β_a, the Gauss–Markov correlation rate of the pseudo-inertial acceleration (eq. 2), 1/s."""
    accel_std_m_s2: float = _DEFAULTS["accel_std_m_s2"]
    """q_a, the long-term RMS of the acceleration (eq. 10), m/s²."""
    velocity_damping_1_s2: float = _DEFAULTS["velocity_damping_1_s2"]
    """γ of eq. 2 per second: the velocity feedback is γ·v_p with γ = velocity_damping_1_s2·Δt, so the model means the same thing at every sample rate. It bounds the long-term velocity."""
    rate_corr_rate_1_s: float = _DEFAULTS["rate_corr_rate_1_s"]
    """β_ω, correlation rate of the body angular rate (eq. 4), 1/s."""
    rate_std_rad_s: float = _DEFAULTS["rate_std_rad_s"]
    """q_ω, long-term RMS of the body angular rate, rad/s."""
    bias_corr_rate_1_s: float = _DEFAULTS["bias_corr_rate_1_s"]
    """β_g, correlation rate of the gyro bias (eq. 4), 1/s."""
    bias_std_rad_s: float = _DEFAULTS["bias_std_rad_s"]
    """q_g, long-term RMS of the gyro bias, rad/s."""
    accel_meas_std_m_s2: float = _DEFAULTS["accel_meas_std_m_s2"]
    """Accelerometer measurement noise (1σ per axis), m/s²."""
    gyro_meas_std_rad_s: float = _DEFAULTS["gyro_meas_std_rad_s"]
    """Gyro measurement noise (1σ per axis), rad/s."""
    accel_noise_adapt_s: float = _DEFAULTS["accel_noise_adapt_s"]
    """Time constant of the running mean of squared accelerometer innovations that raises the accelerometer noise during vibration and impacts, s; 0 keeps it fixed (the paper)."""
    init_velocity_std_m_s: float = _DEFAULTS["init_velocity_std_m_s"]
    """Initial 1σ of the velocity, m/s."""
    init_accel_std_m_s2: float = _DEFAULTS["init_accel_std_m_s2"]
    """Initial 1σ of the acceleration, m/s²."""
    init_rate_std_rad_s: float = _DEFAULTS["init_rate_std_rad_s"]
    """Initial 1σ of the angular rate, rad/s."""
    init_bias_std_rad_s: float = _DEFAULTS["init_bias_std_rad_s"]
    """Initial 1σ of the gyro bias, rad/s."""
    init_angle_std_deg: float = _DEFAULTS["init_angle_std_deg"]
    """Initial 1σ of roll and pitch when initialised from a still window, degrees."""
    init_moving_angle_std_deg: float = _DEFAULTS["init_moving_angle_std_deg"]
    """Initial 1σ of roll and pitch when initialised from a sample that may be moving (the start of a recording that is not still, after a gap, streaming), degrees."""
    angle_integration: AngleIntegration = _DEFAULTS["angle_integration"]
    """Angle integration rule: "latest" (default; samples that are means over the period ending at them, as real IMUs that low-pass and decimate deliver them), "midpoint" (instantaneous samples) or "paper" (eq. 6 exactly)."""
    switch_threshold_deg: float = _DEFAULTS["switch_threshold_deg"]
    """Switch Euler sequence when the current sequence's singular angle (θ in 321, φ in 312) exceeds this, degrees. After a switch the new sequence's angle is at most 90° minus this, which gives the hysteresis."""
    gyro_range_dps: float = _DEFAULTS["gyro_range_dps"]
    """Gyro full scale, °/s: a component at or beyond it is saturated and not used."""
    accel_range_g: float = _DEFAULTS["accel_range_g"]
    """Accelerometer full scale, g: a component at or beyond it is saturated and not used."""
    outlier_gate_sigma: float = _DEFAULTS["outlier_gate_sigma"]
    """An accelerometer innovation beyond this many σ is down-weighted (Huber), σ."""
    outlier_reject_sigma: float = _DEFAULTS["outlier_reject_sigma"]
    """An accelerometer innovation beyond this many σ is rejected, σ."""
    max_step_s: float = _DEFAULTS["max_step_s"]
    """A time step longer than this is propagated in sub-steps, s."""
    max_gap_s: float = _DEFAULTS["max_gap_s"]
    """A time step longer than this (a gap in the data) re-initialises the filter, s."""
    rest_min_s: float = _DEFAULTS["rest_min_s"]
    """Rest detection: how long the still conditions must hold before a zero-rate pseudo-measurement is applied, s; 0 disables it (the paper has none)."""
    smooth_converge_s: float = _DEFAULTS["smooth_converge_s"]
    """Offline smoothing: how long a filter that did not start from a still window takes to converge, s; its weight in the smoother ramps up over this time."""
    smooth_gyro_tau_s: float = _DEFAULTS["smooth_gyro_tau_s"]
    """Offline smoothing: time constant of the zero-phase gyro stage after the two filters (their ``up`` averaged with the bias-corrected gyro's attitude pulled to the forward–backward low-passed accelerometer), s; 0 leaves the two-filter estimate alone."""
    rest_gyro_max_rad_s: float = _DEFAULTS["rest_gyro_max_rad_s"]
    """Rest: bias-corrected gyro norm below this, rad/s."""
    rest_gyro_dev_rad_s: float = _DEFAULTS["rest_gyro_dev_rad_s"]
    """Rest: gyro within this of its 0.25 s low-pass, rad/s."""
    rest_accel_dev_m_s2: float = _DEFAULTS["rest_accel_dev_m_s2"]
    """Rest: accelerometer within this of its low-pass, and its norm within this of gravity, m/s²."""
    rest_rate_std_rad_s: float = _DEFAULTS["rest_rate_std_rad_s"]
    """Rest: 1σ of the zero-rate pseudo-measurement, rad/s."""
    init_window_s: float = _DEFAULTS["init_window_s"]
    """Length of the window at the start searched for still samples to initialise from, s."""
    still_gyro_max_rad_s: float = _DEFAULTS["still_gyro_max_rad_s"]
    """A start sample is still when its gyro norm is below this, rad/s."""
    still_accel_tol_m_s2: float = _DEFAULTS["still_accel_tol_m_s2"]
    """... and its accelerometer norm is within this of gravity, m/s²."""

    def __post_init__(self) -> None:
        _core.check_params(self.to_dict())

    def to_dict(self) -> Dict[str, Any]:
        """The parameters as a plain dict (the TOML keys)."""
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> "Params":
        """A copy with some values changed (checked)."""
        return dataclasses.replace(self, **changes)

    def to_toml(self) -> str:
        """The parameters as TOML text, readable by ``kneel incline --config``."""
        return _core.params_to_toml(self.to_dict())

    @classmethod
    def from_toml(cls, text: str) -> "Params":
        """Parse TOML text; missing keys take their defaults, unknown keys are an error."""
        return cls(**_core.params_from_toml(_text("text", text, "TOML text", "Params.read")))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "Params":
        """From a mapping of names to values; missing keys take their defaults."""
        if isinstance(values, Params):
            return values
        if not isinstance(values, Mapping):
            raise TypeError(f"values: expected a mapping of parameter names to values, found {_found(values)}")
        _core.check_params(dict(values))
        return cls(**values)

    @classmethod
    def read(cls, path: PathLike) -> "Params":
        """Read a TOML parameter file (a :class:`ParameterError` names the file)."""
        name, text = _read_text(path, ParameterError, "a TOML parameter file")
        try:
            return cls.from_toml(text)
        except ParameterError as e:
            raise ParameterError(f"{name}: {e}") from None


_CONFIG_DEFAULTS: Dict[str, Any] = _core.default_config()
# The sections of a Config besides [ekf] (a Params), in the parameter file's order.
_CONFIG_SECTIONS = ("knee", "fusion", "calibrate", "gait")


@dataclass(frozen=True)
class Config:
    """The parameter file of the command line (``kneel config``, ``--config FILE``): one
    section per library — ``[ekf]`` (:class:`Params`), ``[knee]`` (the paper estimator),
    ``[fusion]`` (the gyro-aided fusion), ``[calibrate]`` (the IMU-only calibration) and
    ``[gait]`` (the gait cycles). Missing sections and keys take their defaults; unknown ones
    are a :class:`ParameterError`. Pass it as ``params=`` to :func:`incline`,
    :func:`calibrate`, :func:`knee_angle` or :func:`gait_cycles`.
    """

    ekf: Params = field(default_factory=Params)
    """The inclination filter's parameters."""
    knee: Dict[str, Any] = field(default_factory=lambda: dict(_CONFIG_DEFAULTS["knee"]))
    """The paper estimator's settings (min_observability, inclination_sigma_deg, max_sigma_deg)."""
    fusion: Dict[str, Any] = field(default_factory=lambda: dict(_CONFIG_DEFAULTS["fusion"]))
    """The fusion filter's settings."""
    calibrate: Dict[str, Any] = field(default_factory=lambda: dict(_CONFIG_DEFAULTS["calibrate"]))
    """The IMU-only calibration's settings and acceptance limits."""
    gait: Dict[str, Any] = field(default_factory=lambda: dict(_CONFIG_DEFAULTS["gait"]))
    """The gait cycles' settings (:func:`gait_cycles`, ``kneel gait``)."""

    def __post_init__(self) -> None:
        if not isinstance(self.ekf, (Params, Mapping)):
            raise TypeError(f"ekf: expected a Params or a mapping of parameter names to values, found {_found(self.ekf)}")
        for k in _CONFIG_SECTIONS:
            if not isinstance(getattr(self, k), Mapping):
                raise TypeError(f"{k}: expected a mapping of the [{k}] settings' names to values, found {_found(getattr(self, k))}")
        ekf = self.ekf if isinstance(self.ekf, Params) else Params.from_dict(self.ekf)
        full = _core.check_config({"ekf": ekf.to_dict(), **{k: getattr(self, k) for k in _CONFIG_SECTIONS}})
        object.__setattr__(self, "ekf", ekf)
        for k in _CONFIG_SECTIONS:
            object.__setattr__(self, k, full[k])

    def to_dict(self) -> Dict[str, Any]:
        """The sections as plain dicts."""
        return {"ekf": self.ekf.to_dict(), **{k: dict(getattr(self, k)) for k in _CONFIG_SECTIONS}}

    def to_toml(self) -> str:
        """The parameter file's TOML text (readable by ``kneel ... --config``)."""
        return _core.config_to_toml(self.to_dict())

    @classmethod
    def from_toml(cls, text: str) -> "Config":
        """Parse the parameter file's TOML text."""
        d = _core.config_from_toml(_text("text", text, "the parameter file's TOML text", "Config.read"))
        return cls(Params(**d["ekf"]), d["knee"], d["fusion"], d["calibrate"], d["gait"])

    @classmethod
    def read(cls, path: PathLike) -> "Config":
        """Read a parameter file (the format of ``kneel config``; a :class:`ParameterError`
        names the file)."""
        name, text = _read_text(path, ParameterError, "a TOML parameter file")
        try:
            return cls.from_toml(text)
        except ParameterError as e:
            raise ParameterError(f"{name}: {e}") from None


def default_config_toml() -> str:
    """The default parameter file as TOML text (the content of ``kneel config``)."""
    return Config().to_toml()


def _params_dict(params: Union[Params, Config, Mapping[str, Any], None], overrides: Mapping[str, Any]) -> Dict[str, Any]:
    base: Dict[str, Any] = {}
    if isinstance(params, Config):
        base = params.ekf.to_dict()
    elif isinstance(params, Params):
        base = params.to_dict()
    elif isinstance(params, Mapping):
        base = dict(params)
    elif params is not None:
        hint = " (read a parameter file with kneel.Config.read(path))" if isinstance(params, (str, os.PathLike)) else ""
        raise TypeError(f"params: expected a Params, a Config or a mapping of parameter names to values, found {_found(params)}{hint}")
    base.update(overrides)
    return base


def _section(params: Union[Params, Config, Mapping[str, Any], None], name: str, given: Optional[Mapping[str, Any]]) -> Optional[Mapping[str, Any]]:
    """Explicit settings win; else the section of a Config; else the defaults (None)."""
    if given is not None:
        return given
    if isinstance(params, Config):
        section: Mapping[str, Any] = getattr(params, name)
        return section
    return None


def _frame(columns: Mapping[str, Any]) -> "pandas.DataFrame":
    return _pandas().DataFrame(dict(columns))


def _split3(prefix: str, a: FloatArray, names: Sequence[str] = ("x", "y", "z")) -> Dict[str, FloatArray]:
    return {f"{prefix}{n}": a[:, k] for k, n in enumerate(names)}


@dataclass(frozen=True, eq=False)
class ImuData:
    """One IMU's samples: times (s), gyro (rad/s) and accelerometer (m/s²) in the sensor
    frame, and per-sample flags (saturation, gap, interpolated; see the IMU CSV format)."""

    label: str
    """Unit label (from the log header, else the file stem)."""
    t_s: FloatArray
    """Sample times, s, strictly increasing, shape (N,)."""
    gyro_rad_s: FloatArray
    """Angular rate, rad/s, shape (N, 3); NaN for an accelerometer-only device."""
    accel_m_s2: FloatArray
    """Specific force, m/s², shape (N, 3)."""
    flags: npt.NDArray[np.uint8] = field(default_factory=lambda: np.zeros(0, dtype=np.uint8))
    """Per-sample flags: 1 gyro saturated, 2 accelerometer saturated, 4 gap, 8 interpolated."""
    report: Optional[Dict[str, Any]] = None
    """The decode report of this unit (read_log), else None."""

    def __post_init__(self) -> None:
        if np.ndim(self.t_s) != 1:
            raise ValueError(f"t_s: expected shape (N,), found shape {np.shape(self.t_s)}")
        n = len(self.t_s)
        for name in ("gyro_rad_s", "accel_m_s2"):
            shape = np.shape(getattr(self, name))
            if shape != (n, 3):
                raise ValueError(f"{name}: expected shape ({n}, 3) (the length of t_s), found shape {shape}")
        if len(self.flags) == 0 and n > 0:
            object.__setattr__(self, "flags", np.zeros(n, dtype=np.uint8))
        elif np.shape(self.flags) != (n,):
            raise ValueError(f"flags: expected shape ({n},) (the length of t_s), found shape {np.shape(self.flags)}")

    @classmethod
    def from_arrays(
        cls,
        gyr: npt.ArrayLike,
        acc: npt.ArrayLike,
        fs: Optional[float] = None,
        *,
        t: Optional[npt.ArrayLike] = None,
        label: str = "",
    ) -> "ImuData":
        """Wrap arrays: gyro (rad/s) and accelerometer (m/s²), (N, 3), with the sample rate
        ``fs`` (Hz; times k/fs) or the sample times ``t`` (s)."""
        g = np.asarray(gyr, dtype=np.float64)
        a = np.asarray(acc, dtype=np.float64)
        for name, x in (("gyr", g), ("acc", a)):
            if x.ndim != 2 or x.shape[1] != 3:
                raise ValueError(f"{name}: expected shape (N, 3), found shape {x.shape}")
        if len(a) != len(g):
            raise ValueError(f"acc: expected {len(g)} samples (the length of gyr), found {len(a)}")
        if (fs is None) == (t is None):
            raise TypeError("give either fs (Hz) or t (s)")
        if t is not None:
            ts = np.asarray(t, dtype=np.float64)
            if ts.shape != (len(g),):
                raise ValueError(f"t: expected shape ({len(g)},), found shape {ts.shape}")
        else:
            assert fs is not None
            if not (np.isfinite(fs) and fs > 0):
                raise ValueError(f"fs: expected a sample rate > 0 Hz, found {fs}")
            ts = np.arange(len(g), dtype=np.float64) / float(fs)
        return cls(label, ts, g, a, np.zeros(len(g), dtype=np.uint8))

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def rate_hz(self) -> float:
        """Median sample rate, Hz (NaN with fewer than two samples)."""
        if len(self.t_s) < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.t_s)))

    def window(self, start_s: float, end_s: float) -> "ImuData":
        """The samples whose time lies in [start_s, end_s]."""
        k = (self.t_s >= start_s) & (self.t_s <= end_s)
        return ImuData(self.label, self.t_s[k], self.gyro_rad_s[k], self.accel_m_s2[k], self.flags[k], self.report)

    def incline(self, params: Union[Params, Config, Mapping[str, Any], None] = None, smooth: bool = False, **overrides: Any) -> "Inclination":
        """The inclination filter over this stream (see :func:`incline`)."""
        return incline(self.gyro_rad_s, self.accel_m_s2, t=self.t_s, params=params, smooth=smooth, **overrides)

    def to_dict(self) -> Dict[str, Any]:
        """Columns of the IMU CSV: t, gx, gy, gz, ax, ay, az, flags."""
        return {
            "t": self.t_s,
            **_split3("g", self.gyro_rad_s),
            **_split3("a", self.accel_m_s2),
            "flags": self.flags,
        }

    def to_pandas(self) -> "pandas.DataFrame":
        """A DataFrame with the IMU CSV's columns (needs pandas)."""
        return _frame(self.to_dict())

    def to_csv(self, path: PathLike) -> None:
        """Write the IMU CSV (t,gx,gy,gz,ax,ay,az,flags; s, rad/s, m/s²), atomically."""
        _atomic_write(path, lambda tmp: _core.write_imu_csv(tmp, self.t_s, self.gyro_rad_s, self.accel_m_s2, self.flags))

    def __repr__(self) -> str:
        return f"ImuData(label={self.label!r}, samples={len(self)}, rate_hz={self.rate_hz:.6g})"


def _imu_from(d: Mapping[str, Any], report: Optional[Dict[str, Any]] = None) -> ImuData:
    return ImuData(d["label"], d["t_s"], d["gyro_rad_s"], d["accel_m_s2"], d["flags"], report)


@dataclass(frozen=True, eq=False)
class Inclination:
    """The inclination filter's output per sample (the inclination CSV's columns)."""

    t_s: FloatArray
    """Sample times, s."""
    roll_deg: FloatArray
    """Roll in the sample's Euler sequence, degrees."""
    pitch_deg: FloatArray
    """Pitch in the sample's Euler sequence, degrees."""
    seq: npt.NDArray[np.uint16]
    """The Euler sequence of each sample: 321 or 312."""
    up: FloatArray
    """The inertial z axis in the sensor frame (unit vectors), shape (N, 3)."""
    sigma_deg: FloatArray
    """1-σ inclination uncertainty, degrees."""
    flags: npt.NDArray[np.uint16]
    """What the filter did with each sample (:class:`EkfFlags`)."""
    gyro_bias_rad_s: FloatArray
    """Estimated gyro bias, rad/s, shape (N, 3)."""

    def __len__(self) -> int:
        return len(self.t_s)

    def to_dict(self) -> Dict[str, Any]:
        """Columns of the inclination CSV (t, roll_deg, pitch_deg, seq, up_x, up_y, up_z,
        sigma_deg, flags) and the bias (bias_x, bias_y, bias_z, rad/s)."""
        return {
            "t": self.t_s,
            "roll_deg": self.roll_deg,
            "pitch_deg": self.pitch_deg,
            "seq": self.seq,
            **_split3("up_", self.up),
            "sigma_deg": self.sigma_deg,
            "flags": self.flags,
            **_split3("bias_", self.gyro_bias_rad_s),
        }

    def to_pandas(self) -> "pandas.DataFrame":
        """A DataFrame with the columns of :meth:`to_dict` (needs pandas)."""
        return _frame(self.to_dict())

    def to_csv(self, path: PathLike) -> None:
        """Write the inclination CSV as ``kneel incline`` does (the same bytes), atomically."""
        _atomic_write(path, lambda tmp: _core.write_inclination_csv(
            tmp, self.t_s, self.roll_deg, self.pitch_deg, self.seq, self.up, self.sigma_deg, self.flags))

    def __repr__(self) -> str:
        return f"Inclination(samples={len(self)})"


def _inclination(d: Mapping[str, Any]) -> Inclination:
    return Inclination(d["t_s"], d["roll_deg"], d["pitch_deg"], d["seq"], d["up"], d["sigma_deg"], d["flags"], d["gyro_bias_rad_s"])


def incline(
    gyr: npt.ArrayLike,
    acc: npt.ArrayLike,
    fs: Optional[float] = None,
    *,
    t: Optional[npt.ArrayLike] = None,
    params: Union[Params, Config, Mapping[str, Any], None] = None,
    smooth: bool = False,
    **overrides: Any,
) -> Inclination:
    """Run the inclination filter over a whole recording (``kneel incline``).

    Args:
        gyr: gyro, rad/s, shape (N, 3), sensor frame.
        acc: accelerometer (specific force), m/s², shape (N, 3), sensor frame.
        fs: sample rate, Hz (sample k at k/fs s) — or give ``t`` instead.
        t: sample times, s, shape (N,), strictly increasing (each sample's own step is used).
        params: a :class:`Params` or a mapping of parameter names to values.
        smooth: the offline smoother (a forward and a time-reversed filter combined, then
            the zero-phase gyro stage; ``kneel incline --smooth``) instead of the causal filter.
        **overrides: parameter values by name, e.g. ``accel_meas_std_m_s2=3.0``.

    The filter starts from the still samples at the beginning (roll, pitch and gyro bias
    from their means). NaN components are missing data. Raises ValueError for wrong shapes or
    a bad time axis, :class:`ParameterError` for a bad parameter, :class:`FilterError` when no
    sample has a usable accelerometer vector.
    """
    p = _params_dict(params, overrides)
    _warn_units("gyr/acc", gyr, acc, t)
    d = _core.incline(gyr, acc, _real("fs", fs, "a sample rate in Hz", optional=True), t=t, params=p, smooth=_bool("smooth", smooth))
    return _inclination(d)


# What `incline_many` takes per recording.
RecordingLike = Union[ImuData, Tuple[npt.ArrayLike, npt.ArrayLike], Tuple[npt.ArrayLike, npt.ArrayLike, Optional[npt.ArrayLike]]]


def incline_many(
    recordings: Sequence[RecordingLike],
    fs: Optional[float] = None,
    *,
    params: Union[Params, Config, Mapping[str, Any], None] = None,
    smooth: bool = False,
    **overrides: Any,
) -> List[Inclination]:
    """Run the inclination filter over several recordings at once: a cohort's worth.

    The recordings are stepped together, four filters at a time in the lanes of the CPU's
    vector unit, on one core (with ``smooth``, the forward and backward filters of two
    recordings at a time); the result for each is exactly what :func:`incline` gives for it
    (every value, bit for bit), only sooner. It releases the GIL, so several threads can each
    run a share of a cohort.

    Args:
        recordings: each an :class:`ImuData`, a tuple ``(gyr, acc)`` (sample k at k/fs s), or
            ``(gyr, acc, t)`` as the arguments of :func:`incline`.
        fs: sample rate, Hz, for the recordings given without times.
        params: a :class:`Params` or a mapping of parameter names to values, for all of them.
        smooth: the offline smoother, as ``incline(..., smooth=True)``.
        **overrides: parameter values by name.

    Returns one :class:`Inclination` per recording, in order. A recording that :func:`incline`
    would refuse makes the call raise the same error, its message starting with
    ``recording k:`` (k from 0); nothing is returned then.
    """
    p = _params_dict(params, overrides)
    items = []
    for k, r in enumerate(recordings):
        gyr: npt.ArrayLike
        acc: npt.ArrayLike
        t: Optional[npt.ArrayLike]
        if isinstance(r, ImuData):
            gyr, acc, t = r.gyro_rad_s, r.accel_m_s2, r.t_s
        elif isinstance(r, tuple) and len(r) in (2, 3):
            gyr, acc, t = r[0], r[1], (r[2] if len(r) == 3 else None)
        else:
            raise TypeError(f"recording {k}: expected an ImuData or a tuple (gyr, acc[, t]), found {type(r).__name__}")
        _warn_units(f"recording {k}: gyr/acc", gyr, acc, t)
        items.append((gyr, acc, t))
    fs_hz = _real("fs", fs, "a sample rate in Hz", optional=True)
    return [_inclination(d) for d in _core.incline_many(items, fs_hz, params=p, smooth=_bool("smooth", smooth))]


@dataclass(frozen=True, eq=False)
class Calibration:
    """The hinge calibration (the calibration JSON): the knee's hinge axis in both IMU frames
    and ``m12_0``, the rotation from thigh-IMU to shank-IMU coordinates in the standing pose,
    where the knee angle is ``knee0_deg``. The axis points to the subject's left; flexion is a
    right-handed rotation of the shank relative to the thigh about it."""

    hinge_thigh: FloatArray
    """Hinge axis in the thigh-IMU frame (unit vector), shape (3,)."""
    hinge_shank: FloatArray
    """Hinge axis in the shank-IMU frame (unit vector), shape (3,)."""
    m12_0: FloatArray
    """Rotation thigh-IMU → shank-IMU coordinates at the calibration instant, (3, 3) rows."""
    knee0_deg: float = 0.0
    """Knee angle at the calibration instant, degrees."""
    quality: Optional[Dict[str, Any]] = None
    """How good an IMU-only calibration is (residuals, conditioning, windows), else None."""

    def __post_init__(self) -> None:
        d = _core.check_calibration(self.to_dict())
        object.__setattr__(self, "hinge_thigh", np.asarray(self.hinge_thigh, dtype=np.float64))
        object.__setattr__(self, "hinge_shank", np.asarray(self.hinge_shank, dtype=np.float64))
        object.__setattr__(self, "m12_0", np.asarray(self.m12_0, dtype=np.float64))
        object.__setattr__(self, "knee0_deg", float(d["knee0_deg"]))

    def to_dict(self) -> Dict[str, Any]:
        """The calibration JSON's layout as plain lists."""
        return {
            "hinge_thigh": np.asarray(self.hinge_thigh, dtype=np.float64).tolist(),
            "hinge_shank": np.asarray(self.hinge_shank, dtype=np.float64).tolist(),
            "m12_0": np.asarray(self.m12_0, dtype=np.float64).tolist(),
            "knee0_deg": float(self.knee0_deg),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], quality: Optional[Dict[str, Any]] = None) -> "Calibration":
        """From the calibration JSON's layout."""
        if not isinstance(d, Mapping):
            raise TypeError(f"d: expected a mapping with the calibration JSON's fields, found {_found(d)}")
        for k in ("hinge_thigh", "hinge_shank", "m12_0", "knee0_deg"):
            if k not in d:
                raise CalibrationError(f"calibration: missing field `{k}`")
        return cls(np.asarray(d["hinge_thigh"]), np.asarray(d["hinge_shank"]), np.asarray(d["m12_0"]), float(d["knee0_deg"]), quality)

    def to_json(self) -> str:
        """The calibration JSON (``kneel calibrate -o``)."""
        return _core.calibration_to_json(self.to_dict())

    @classmethod
    def from_json(cls, text: str) -> "Calibration":
        """Parse calibration JSON (raises :class:`CalibrationError` for a bad one)."""
        return cls.from_dict(_core.calibration_from_json(_text("text", text, "the calibration JSON", "Calibration.read")))

    @classmethod
    def read(cls, path: PathLike) -> "Calibration":
        """Read a calibration JSON file (a :class:`CalibrationError` names the file)."""
        name, text = _read_text(path, CalibrationError, "the calibration JSON")
        try:
            return cls.from_json(text)
        except (CalibrationError, ParameterError) as e:
            raise CalibrationError(f"{name}: {e}") from None

    def write(self, path: PathLike) -> None:
        """Write the calibration JSON file."""
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.to_json() + "\n")

    def __repr__(self) -> str:
        h = np.round(self.hinge_shank, 4).tolist()
        return f"Calibration(hinge_shank={h}, knee0_deg={self.knee0_deg})"


def _imu_args(name: str, imu: ImuData) -> Tuple[Any, Any, Any]:
    if not all(hasattr(imu, a) for a in ("t_s", "gyro_rad_s", "accel_m_s2")):
        raise TypeError(f"{name}: expected an ImuData (t_s, gyro_rad_s, accel_m_s2), found {type(imu).__name__}")
    return imu.t_s, imu.gyro_rad_s, imu.accel_m_s2


def _window(name: str, w: Any, optional: bool = True) -> Optional[Tuple[float, float]]:
    """A (start_s, end_s) window argument, or an error naming the argument and what it is."""
    expected = f"{name}: expected a (start_s, end_s) pair of times in s"
    if w is None:
        if optional:
            return None
        raise TypeError(f"{expected}, found None")
    if isinstance(w, (str, bytes, Mapping)) or not isinstance(w, (Sequence, np.ndarray)):
        raise TypeError(f"{expected}, found {_found(w)}")
    if len(w) != 2 or (isinstance(w, np.ndarray) and w.ndim != 1):
        found = f"shape {w.shape}" if isinstance(w, np.ndarray) else f"{len(w)} value{'' if len(w) == 1 else 's'} {tuple(w)!r}"
        raise ValueError(f"{expected}, found {found}")
    for x in w:
        if not _is_real(x):
            raise TypeError(f"{expected} (numbers), found {_found(x)} in {_found(w)}")
    return (float(w[0]), float(w[1]))


def _windows(name: str, w: Any) -> Optional[List[Tuple[float, float]]]:
    """A list of (start_s, end_s) windows (a sequence whose items are pairs), or None when `w`
    is not one (a single window, "auto", None)."""
    if isinstance(w, (str, bytes, Mapping, np.ndarray)) or not isinstance(w, Sequence) or len(w) == 0:
        return None
    if not all(isinstance(x, (Sequence, np.ndarray)) and not isinstance(x, (str, bytes)) for x in w):
        return None
    return [cast(Tuple[float, float], _window(f"{name}[{i}]", x, optional=False)) for i, x in enumerate(w)]


def _static(name: str, w: Any, optional: bool = True) -> Union[None, Tuple[float, float], str]:
    """A standing window argument: a (start_s, end_s) window, or ``"auto"`` to find it."""
    if isinstance(w, str):
        if w.strip().lower() == "auto":
            return "auto"
        raise TypeError(f"{name}: expected a (start_s, end_s) pair of times in s or \"auto\", found {_found(w)}")
    return _window(name, w, optional)


def _calibration(name: str, calib: Any, optional: bool = False) -> Optional[Calibration]:
    """A Calibration argument (the calibration JSON's layout as a mapping is taken too)."""
    if isinstance(calib, Calibration) or (calib is None and optional):
        return calib
    if isinstance(calib, Mapping):
        return Calibration.from_dict(calib)
    hint = " (read a calibration file with kneel.Calibration.read(path))" if isinstance(calib, (str, os.PathLike)) else ""
    raise TypeError(f"{name}: expected a Calibration{' or None' if optional else ''}, found {_found(calib)}{hint}")


def _method(method: Any) -> str:
    if not isinstance(method, str):
        raise TypeError(f'method: expected "fused" or "paper", found {_found(method)}')
    return method


StaticWindow = Union[Tuple[float, float], Literal["auto"]]
"""A still standing window (start_s, end_s), or ``"auto"`` to find it in the recording."""


def calibrate(
    thigh: ImuData,
    shank: ImuData,
    static_s: StaticWindow,
    functional_s: Optional[Tuple[float, float]] = None,
    *,
    params: Union[Params, Config, Mapping[str, Any], None] = None,
    calib_params: Optional[Mapping[str, Any]] = None,
) -> Calibration:
    """The hinge calibration from the IMUs alone (``kneel calibrate``).

    Args:
        thigh, shank: the two IMUs' streams on one time base (see :func:`read_logs`).
        static_s: a still standing window (start_s, end_s) on the streams' time axis; the
            knee angle there is 0 by definition. ``"auto"`` finds it (``kneel calibrate
            --static auto``): the first stretch of at least 2 s in which both units are
            still and whose pose passes as standing (gravity makes one angle with the hinge
            axis in both frames, the thigh is near its attitude over the movement, the knee
            comes near the pose); ``.quality["static_window_s"]`` says which.
        functional_s: the movement window the hinge axis is fitted on (default: everything
            after the static window).
        params: inclination filter parameters (:class:`Params`), or a :class:`Config` whose
            ``[calibrate]`` section is also used.
        calib_params: settings and acceptance limits of the IMU-only calibration
            (``kneel._core.default_knee_params()["calibration"]`` lists them).

    Raises :class:`CalibrationError` when a window is too short, not still, does not move the
    knee, or when gravity is along the hinge axis, or when ``"auto"`` finds no standing window.
    Warns (:class:`CalibrationWarning`) when the static window's pose does not pass as standing.
    """
    t1, g1, a1 = _imu_args("thigh", thigh)
    t2, g2, a2 = _imu_args("shank", shank)
    static = _static("static_s", static_s, optional=False)
    assert static is not None
    functional = _window("functional_s", functional_s)
    p = _params_dict(params, {})
    _warn_units("thigh", g1, a1, t1)
    _warn_units("shank", g2, a2, t2)
    cp = _section(params, "calibrate", calib_params)
    c, q = _core.calibrate(t1, g1, a1, t2, g2, a2, static, functional, p, cp)
    _warn_not_standing(q, cp, stacklevel=3)
    return Calibration.from_dict(c, q)


class CalibrationWarning(UserWarning):
    """A calibration that succeeded but whose static window may not be standing."""


def _warn_not_standing(q: Optional[Mapping[str, Any]], calib_params: Optional[Mapping[str, Any]], stacklevel: int) -> None:
    """As the CLI: warn when the static window's pose does not pass as standing."""
    if q is None:
        return
    message = _core.standing_warning(dict(q), calib_params)
    if message is not None:
        warnings.warn(message, CalibrationWarning, stacklevel=stacklevel)


class GaitWarning(UserWarning):
    """Strides that do not look like gait cut at its initial contacts (:attr:`GaitCycles.warning`)."""


class MountingWarning(UserWarning):
    """A unit may have moved on its segment since the calibration (:func:`check_mounting`)."""


@dataclass(frozen=True, eq=False)
class MountingCheck:
    """Whether the units stayed where they were calibrated (``kneel check``): the hinge axes
    fitted again in each window of movement against the calibration's, and the knee angle of
    every still standing pose against the calibration pose's."""

    windows: List[Dict[str, Any]]
    """Per window, in time order: ``window_s`` (first and last sample time), ``axis_change_deg``
    (the angle between the window's hinge axis and the calibration's, thigh and shank frame; None
    when skipped), ``axes`` (the window's axes in both frames), ``residual_rms_rad_s``,
    ``conditioning`` and ``skipped`` (why it was not fitted, or None)."""
    standing: List[Dict[str, Any]]
    """Per still stretch whose pose passes as standing: ``window_s``, ``knee_deg`` and
    ``change_deg`` (from the calibration pose's angle)."""
    warnings: List[str]
    """What the check found, by the limits of the ``[calibrate]`` settings (empty when all is
    well); :func:`knee_angle` gives each as a :class:`MountingWarning`."""
    summary: str
    """One line: the axes' largest change and the standing poses' largest difference."""
    recalibrate_s: Optional[Tuple[float, float]] = None
    """Where to calibrate again after what the warnings found: the first still standing pose
    after it with movement after that (first and last sample time, s), or None. Give it to
    :func:`knee_angle` as a second standing window, ``static_s=[(a, b), recalibrate_s]``."""

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "MountingCheck":
        w = d.get("recalibrate_s")
        return cls(list(d["windows"]), list(d["standing"]), list(d["warnings"]), str(d["summary"]),
                   None if w is None else (float(w[0]), float(w[1])))

    @property
    def max_axis_change_deg(self) -> Optional[Tuple[float, float]]:
        """The largest axis change over the fitted windows, thigh and shank, degrees (None when
        no window was fitted)."""
        fitted = [w["axis_change_deg"] for w in self.windows if w["axis_change_deg"] is not None]
        if not fitted:
            return None
        return (max(float(c[0]) for c in fitted), max(float(c[1]) for c in fitted))

    def to_dict(self) -> Dict[str, Any]:
        """The report as ``kneel check -o`` writes it."""
        w = self.recalibrate_s
        return {"windows": self.windows, "standing": self.standing, "warnings": self.warnings, "summary": self.summary,
                "recalibrate_s": None if w is None else [w[0], w[1]]}

    def to_json(self) -> str:
        """The report's JSON (as ``kneel check -o`` writes it, the same once parsed)."""
        return json.dumps(self.to_dict(), indent=2)

    def write(self, path: PathLike) -> None:
        """Write the report's JSON file, atomically."""
        text = self.to_json() + "\n"

        def write(tmp: str) -> None:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)

        _atomic_write(path, write)

    def to_pandas(self) -> "pandas.DataFrame":
        """The windows as a DataFrame (needs pandas): start_s, end_s, thigh_axis_deg,
        shank_axis_deg, residual_rms_rad_s, skipped."""
        nan = float("nan")
        cols: Dict[str, List[Any]] = {k: [] for k in ("start_s", "end_s", "thigh_axis_deg", "shank_axis_deg", "residual_rms_rad_s", "skipped")}
        for w in self.windows:
            change = w["axis_change_deg"] or (nan, nan)
            for k, v in zip(cols, (w["window_s"][0], w["window_s"][1], change[0], change[1],
                                   nan if w["residual_rms_rad_s"] is None else w["residual_rms_rad_s"], w["skipped"])):
                cols[k].append(v)
        return _frame(cols)

    def __repr__(self) -> str:
        return f"MountingCheck(windows={len(self.windows)}, standing={len(self.standing)}, warnings={len(self.warnings)})"


def _warn_mounting(check: Optional[MountingCheck], stacklevel: int) -> None:
    """As ``kneel angle``: each of the mounting check's warnings, the last with where to
    calibrate again when the check found a place (:attr:`MountingCheck.recalibrate_s`)."""
    if check is None:
        return
    for k, message in enumerate(check.warnings):
        if k == len(check.warnings) - 1 and check.recalibrate_s is not None:
            a, b = check.recalibrate_s
            a, b = math.ceil(a * 10.0) / 10.0, math.floor(b * 10.0) / 10.0
            message += (f"; the subject stands still at {a:.1f}..{b:.1f} s after it: to calibrate again there, "
                        f"give that window too, static_s=[(A, B), ({a:.1f}, {b:.1f})] (MountingCheck.recalibrate_s)")
        warnings.warn(message, MountingWarning, stacklevel=stacklevel)


def check_mounting(
    thigh: ImuData,
    shank: ImuData,
    calib: Calibration,
    *,
    params: Union[Params, Config, Mapping[str, Any], None] = None,
    calib_params: Optional[Mapping[str, Any]] = None,
) -> MountingCheck:
    """Whether the units stayed where they were at the calibration ``calib`` (``kneel check``).

    A strap that slips turns its unit against the segment, and every angle after it is off by
    up to the turn. The hinge axes are fitted again from the gyros in each window of movement
    (``calib_params["mounting_window_s"]``, 30 s) and compared with the calibration's: a turn
    about any line but the knee's axis moves the axis in that unit's frame. Each still stretch
    whose pose passes as standing is compared with the calibration pose: a turn about the knee's
    axis shows there as knee angle. The limits are ``max_axis_change_deg`` and
    ``max_standing_change_deg`` (5°). :func:`knee_angle` runs the same check (``Knee.mounting``)
    and warns (:class:`MountingWarning`).
    """
    t1, g1, a1 = _imu_args("thigh", thigh)
    t2, g2, a2 = _imu_args("shank", shank)
    cal = _calibration("calib", calib)
    assert cal is not None
    p = _params_dict(params, {})
    d = _core.check_mounting(t1, g1, a1, t2, g2, a2, cal.to_dict(), p, _section(params, "calibrate", calib_params))
    return MountingCheck.from_dict(d)


@dataclass(frozen=True, eq=False)
class KneePart:
    """A part of a :class:`Knee` with a calibration of its own (:func:`knee_angle` with several
    standing windows; a single calibration is one part)."""

    start_s: float
    """Time of its first sample, s."""
    end_s: float
    """Time of its last sample, s."""
    calibration: "Calibration"
    """Its calibration."""
    mounting: MountingCheck
    """The mounting check of that calibration over the part."""


@dataclass(frozen=True, eq=False)
class Knee:
    """The knee angle per sample (the knee CSV's columns)."""

    t_s: FloatArray
    """Sample times, s."""
    knee_deg: FloatArray
    """Knee flexion, degrees, positive in flexion, knee0_deg in the calibration pose."""
    sigma_deg: FloatArray
    """1-σ uncertainty of knee_deg, degrees."""
    observability: FloatArray
    """Observability amplitude A in [0, 1] (0: gravity along the hinge axis)."""
    flags: npt.NDArray[np.uint32]
    """Per-sample flags (:class:`KneeFlags`)."""
    calibration: Calibration
    """The calibration used."""
    mounting: Optional[MountingCheck] = None
    """The mounting check of the calibration over the recording (:func:`knee_angle`; None from
    :func:`hinge_angle`); with several standing windows, the first part's."""
    parts: Tuple[KneePart, ...] = ()
    """The parts with a calibration each, in time order (:func:`knee_angle`: one for a single
    calibration, one per standing window with several)."""

    def __len__(self) -> int:
        return len(self.t_s)

    def to_dict(self) -> Dict[str, Any]:
        """Columns of the knee CSV: t, knee_deg, sigma_deg, observability, flags."""
        return {"t": self.t_s, "knee_deg": self.knee_deg, "sigma_deg": self.sigma_deg, "observability": self.observability, "flags": self.flags}

    def to_pandas(self) -> "pandas.DataFrame":
        """A DataFrame with the knee CSV's columns (needs pandas)."""
        return _frame(self.to_dict())

    def to_csv(self, path: PathLike) -> None:
        """Write the knee CSV as ``kneel angle`` does (the same bytes), atomically."""
        _atomic_write(path, lambda tmp: _core.write_knee_csv(
            tmp, self.t_s, self.knee_deg, self.sigma_deg, self.observability, self.flags))

    def __repr__(self) -> str:
        return f"Knee(samples={len(self)})"


def knee_angle(
    thigh: ImuData,
    shank: ImuData,
    calib: Optional[Calibration] = None,
    *,
    static_s: Union[StaticWindow, Sequence[Tuple[float, float]], None] = None,
    functional_s: Union[Tuple[float, float], Sequence[Tuple[float, float]], None] = None,
    method: Literal["fused", "paper"] = "fused",
    params: Union[Params, Config, Mapping[str, Any], None] = None,
    fusion_params: Optional[Mapping[str, Any]] = None,
    paper_params: Optional[Mapping[str, Any]] = None,
    calib_params: Optional[Mapping[str, Any]] = None,
    smooth: bool = True,
) -> Knee:
    """The knee flexion/extension angle (``kneel angle``).

    Runs the inclination filter on both IMUs, then either the paper's hinge estimator
    (``method="paper"``: eq. 13's closed-form minimiser, sample by sample) or the gyro-aided
    fusion (``method="fused"``, the default: the knee rate ``h2·ω2 − h1·ω1`` from the gyros
    fused with the paper's angle). Like ``kneel angle``, whole recordings are processed offline
    by default (``smooth=True``: the inclination smoother and the fusion's RTS smoother);
    ``smooth=False`` gives the causal, real-time estimate (``kneel angle --causal``). With
    ``static_s`` the standing window (given, or found with ``"auto"``) is also the fusion's
    reference pose. The result's ``mounting`` is :func:`check_mounting`'s report on the same
    inclinations; each of its warnings is given as a :class:`MountingWarning`.

    Args:
        thigh, shank: the two IMUs' streams on one time base.
        calib: a :class:`Calibration` — or give ``static_s`` to calibrate from the IMUs.
        static_s, functional_s: windows for the IMU-only calibration (see :func:`calibrate`).
            A list of standing windows calibrates again part-way through (``kneel angle
            --static A:B --static C:D``: a unit strapped on again, or moved, while the subject
            stood): each calibration serves from its window's start (the first from the
            recording's) to the next window's, the knee estimator starting afresh there;
            ``functional_s`` is then a list with one movement window per standing window, or
            None for the movement after each up to the next. ``Knee.parts`` has each part's
            calibration and mounting check; ``Knee.calibration`` and ``Knee.mounting`` are the
            first part's.
        params: inclination filter parameters (:class:`Params`), or a :class:`Config` whose
            other sections are used too.
        fusion_params, paper_params, calib_params: settings of the fusion filter, the paper
            estimator and the IMU-only calibration by name
            (``kneel._core.default_knee_params()`` lists them).
    """
    t1, g1, a1 = _imu_args("thigh", thigh)
    t2, g2, a2 = _imu_args("shank", shank)
    given = _calibration("calib", calib, optional=True)
    several = _windows("static_s", static_s)
    windows = functionals = None
    if several is not None and len(several) > 1:
        windows = several
        if functional_s is not None:
            functionals = _windows("functional_s", functional_s)
            if functionals is None:
                raise TypeError("functional_s: with several standing windows, a list of (start_s, end_s) windows, one per standing window")
        static, functional = None, None
    else:
        static = several[0] if several is not None else _static("static_s", static_s)
        functional = _window("functional_s", functional_s)
    p = _params_dict(params, {})
    _warn_units("thigh", g1, a1, t1)
    _warn_units("shank", g2, a2, t2)
    cp = _section(params, "calibrate", calib_params)
    d = _core.knee_angle(
        t1, g1, a1, t2, g2, a2, None if given is None else given.to_dict(), static, functional, _method(method),
        p, _section(params, "fusion", fusion_params), _section(params, "knee", paper_params),
        cp, _bool("smooth", smooth), static_windows=windows, functional_windows=functionals,
    )
    t_s = d["t_s"]
    parts = []
    for part in d["parts"]:
        _warn_not_standing(part["quality"], cp, stacklevel=3)
        used = given if given is not None else Calibration.from_dict(part["calibration"], part["quality"])
        # (With several windows each warning names its calibration, as in `kneel angle`.)
        mounting = MountingCheck.from_dict(part["mounting"])
        _warn_mounting(mounting, stacklevel=3)
        a, b = part["start"], part["end"]
        span = (float(t_s[a]), float(t_s[b - 1])) if b > a else (float("nan"), float("nan"))
        parts.append(KneePart(span[0], span[1], used, mounting))
    return Knee(t_s, d["knee_deg"], d["sigma_deg"], d["observability"], d["flags"], parts[0].calibration, parts[0].mounting, tuple(parts))


def hinge_angle(
    up_thigh: npt.ArrayLike,
    up_shank: npt.ArrayLike,
    calib: Calibration,
    *,
    t: Optional[npt.ArrayLike] = None,
    sigma_thigh_deg: Optional[npt.ArrayLike] = None,
    sigma_shank_deg: Optional[npt.ArrayLike] = None,
    paper_params: Optional[Mapping[str, Any]] = None,
) -> Knee:
    """The paper's hinge estimator (eq. 13's closed-form minimiser) on given inclinations.

    ``up_thigh``, ``up_shank``: (N, 3) ``up`` vectors in each sensor's frame, from any filter
    (for instance another library's, to compare filters through the same knee estimator);
    ``sigma_*_deg``: their 1-σ, degrees (both or neither; default the estimator's). ``t``: the
    sample times for the result (default 0, 1, 2, …).
    """
    cal = _calibration("calib", calib)
    assert cal is not None
    u1 = np.ascontiguousarray(up_thigh, dtype=np.float64)
    u2 = np.ascontiguousarray(up_shank, dtype=np.float64)
    s1 = None if sigma_thigh_deg is None else np.ascontiguousarray(sigma_thigh_deg, dtype=np.float64)
    s2 = None if sigma_shank_deg is None else np.ascontiguousarray(sigma_shank_deg, dtype=np.float64)
    d = _core.hinge_angle(u1, u2, cal.to_dict(), s1, s2, paper_params)
    n = len(d["knee_deg"])
    t_s = np.arange(n, dtype=np.float64) if t is None else np.ascontiguousarray(t, dtype=np.float64)
    if t_s.shape != (n,):
        raise ValueError(f"t: expected {n} sample times, found shape {t_s.shape}")
    return Knee(t_s, d["knee_deg"], d["sigma_deg"], d["observability"], d["flags"], cal)


@dataclass(frozen=True, eq=False)
class GaitCycles:
    """The instrumented leg's strides and the knee angle over each (:func:`gait_cycles`,
    ``kneel gait``): a stride runs from one initial contact to the next; angles are the knee's
    (flexion positive), degrees; percentages are of the stride's duration from its first
    contact."""

    strides: Dict[str, FloatArray]
    """The strides kept, in time order: one array per column of the strides CSV of ``kneel
    gait`` (``start_s``, ``end_s``, ``duration_s``, ``cadence_spm`` (steps per minute,
    ``120 / duration_s``), ``knee_contact_deg`` (at the initial contact), ``stance_peak_deg``
    and ``stance_peak_pct`` (the loading response's peak flexion, in the first
    ``stance_split_pct`` of the cycle), ``stance_min_deg`` and ``stance_min_pct`` (the least
    flexion between it and the swing's peak), ``swing_peak_deg`` and ``swing_peak_pct``,
    ``rom_deg`` (largest less least flexion), ``swing_rate_rad_s`` (the shank's peak forward
    rate in the stride's swing; NaN for strides between given contacts))."""
    cycles: FloatArray
    """The knee over each stride at the points of :attr:`percent`, degrees, shape (strides,
    cycle_points) (linear interpolation between the knee's samples)."""
    percent: FloatArray
    """The percent of the cycle of each point of :attr:`cycles` (0 to 100 inclusive)."""
    rejected: List[Dict[str, Any]]
    """The strides left out, in time order: ``start_s``, ``end_s`` and ``reason`` (too short
    or too long, far from its neighbours' length, over a gap or a missing gyro sample, the knee
    not covering it or held over an invalid input)."""
    events: Dict[str, FloatArray]
    """The events the strides were cut at: ``mid_swing_s`` (the swings' peaks),
    ``swing_rate_rad_s`` (the smoothed forward rate there) and ``contact_s`` (the initial
    contact after each swing; NaN where none was found) and ``contact_by_impact`` (per contact,
    whether the landing's impact timed it, with ``contact="impact"``). With ``contacts_s``, ``contact_s`` is
    the contacts given and the other two are empty."""
    summary: Optional[Dict[str, Any]]
    """Mean ± SD of the strides' parameters (``{"mean": …, "sd": …}`` each: ``duration_s``,
    ``cadence_spm``, ``knee_contact_deg``, ``stance_peak_deg``, ``stance_min_deg``,
    ``swing_peak_deg``, ``swing_peak_pct``, ``rom_deg``), ``strides`` (their number) and the
    mean cycle and its SD point by point (``cycle_mean_deg``, ``cycle_sd_deg``), as the
    ``summary`` of ``kneel gait --json``; None when no stride was kept."""
    warning: Optional[str] = None
    """Why the strides do not look like gait cut at its initial contacts (fewer than half have
    the knee's largest flexion at 50–90 % of the cycle: a hinge axis of the wrong sign, a
    calibration of another unit, a movement that is not gait), as ``kneel gait`` warns; None
    when they do. :func:`gait_cycles` also gives it as a :class:`GaitWarning`."""

    def __len__(self) -> int:
        """The number of strides kept."""
        return len(self.strides["start_s"])

    def to_dict(self) -> Dict[str, Any]:
        """Columns of the strides CSV of ``kneel gait``: ``stride`` (numbered from 1), then
        those of :attr:`strides`."""
        return {"stride": np.arange(1, len(self) + 1), **self.strides}

    def to_pandas(self) -> "pandas.DataFrame":
        """A DataFrame with the strides CSV's columns, a row per stride (needs pandas)."""
        return _frame(self.to_dict())

    def to_csv(self, path: PathLike) -> None:
        """Write the strides CSV as ``kneel gait -o`` does (the same bytes), atomically."""
        strides = {k: np.asarray(v, dtype=np.float64) for k, v in self.strides.items()}
        _atomic_write(path, lambda tmp: _core.write_strides_csv(tmp, strides))

    def cycles_to_csv(self, path: PathLike) -> None:
        """Write the cycles CSV as ``kneel gait --cycles`` does (the same bytes), atomically."""
        c = np.ascontiguousarray(self.cycles, dtype=np.float64)
        points = c.shape[1] if c.ndim == 2 else len(self.percent)
        _atomic_write(path, lambda tmp: _core.write_cycles_csv(
            tmp, self.strides["start_s"], self.strides["duration_s"], c.ravel(), points))

    def __repr__(self) -> str:
        return f"GaitCycles(strides={len(self)}, rejected={len(self.rejected)})"


def _gait_params(params: Any) -> Optional[Dict[str, Any]]:
    """The gait settings argument: a mapping of their names to values, or a Config's ``[gait]``."""
    if params is None:
        return None
    if isinstance(params, Config):
        return dict(params.gait)
    if isinstance(params, Mapping):
        return dict(params)
    if isinstance(params, Params):
        hint = " (a Params is the inclination filter's; the gait settings are a Config's [gait] section)"
    elif isinstance(params, (str, os.PathLike)):
        hint = " (read a parameter file with kneel.Config.read(path))"
    else:
        hint = ""
    raise TypeError(
        "params: expected a mapping of gait settings (kneel._core.default_gait_params() lists them) "
        f"or a Config (its [gait] section), found {_found(params)}{hint}"
    )


def gait_cycles(
    knee: Any,
    shank: Optional[ImuData] = None,
    calib: Optional[Calibration] = None,
    *,
    contacts_s: Optional[npt.ArrayLike] = None,
    params: Union[Config, Mapping[str, Any], None] = None,
) -> GaitCycles:
    """The instrumented leg's strides and the knee angle over each (``kneel gait``).

    The initial contacts come from the shank unit's gyro: its forward rate about the hinge
    axis (``-hinge_shank · ω``) peaks once per stride in mid-swing and falls through zero as
    the leg lands (the first downward zero crossing after each swing, interpolated between
    samples). Consecutive contacts make a stride; strides too short or too long, far from
    their neighbours' length, over a gap or a missing gyro sample, or where the knee is not
    covered or was held over an invalid input (:attr:`KneeFlags.INVALID_INPUT`) are left out,
    each with the reason (:attr:`GaitCycles.rejected`). A recording without swings gives no
    strides (and ``summary`` None), not an error.

    Args:
        knee: the knee angle, a :class:`Knee` (:func:`knee_angle`'s result) — or any object
            with ``t_s`` (s, strictly increasing) and ``knee_deg`` arrays and optionally
            ``flags`` (:class:`KneeFlags`), such as :attr:`Simulation.truth` or the columns of
            a knee CSV.
        shank: the shank unit's stream (an :class:`ImuData`: its ``t_s`` and ``gyro_rad_s``)
            on the knee's time base, the one the knee was computed from. Or give ``contacts_s``.
        calib: the :class:`Calibration` whose hinge axis in the shank frame gives the forward
            rate; default ``knee.calibration`` (with several standing windows, the first
            part's). Only with ``shank``.
        contacts_s: initial contacts measured otherwise (a foot switch, a force plate,
            :attr:`Simulation.heel_strikes_s`), s, increasing, on the knee's time base
            (``kneel gait --contacts``); instead of ``shank``.
        params: the gait settings by name (``kneel._core.default_gait_params()`` lists them:
            ``min_swing_rate_rad_s``, ``min_stride_s``, ``max_stride_s``, ``cycle_points``,
            …), or a :class:`Config` whose ``[gait]`` section is used.

    Raises TypeError for arguments of the wrong kind (both or neither of ``shank`` and
    ``contacts_s``, no calibration), ValueError for arrays of the wrong shape or length, times
    that do not increase, or a knee and a shank stream that are not on one time base, and
    :class:`ParameterError` for an unknown setting or one out of range.
    """
    if not (hasattr(knee, "t_s") and hasattr(knee, "knee_deg")):
        raise TypeError(f"knee: expected a Knee (knee_angle's result) or an object with t_s and knee_deg arrays, found {_found(knee)}")
    flags = getattr(knee, "flags", None)
    gp = _gait_params(params)
    if shank is not None and contacts_s is not None:
        raise TypeError("give either shank (initial contacts from its gyro) or contacts_s (initial contacts measured otherwise, s), not both")
    if contacts_s is not None:
        if calib is not None:
            raise TypeError("calib: only with shank (its hinge axis gives the shank's forward rate); strides between contacts_s need none")
        if isinstance(contacts_s, (str, bytes, Mapping)):
            raise TypeError(f"contacts_s: expected an array of contact times, s, found {_found(contacts_s)}")
        d = _core.strides_from_contacts(contacts_s, knee.t_s, knee.knee_deg, flags, gp)
    elif shank is not None:
        if not all(hasattr(shank, a) for a in ("t_s", "gyro_rad_s")):
            raise TypeError(f"shank: expected an ImuData (t_s, gyro_rad_s), found {_found(shank)}")
        cal = _calibration("calib", calib, optional=True)
        if cal is None:
            cal = getattr(knee, "calibration", None)
            if not isinstance(cal, Calibration):
                raise TypeError(
                    "calib: expected a Calibration (its hinge axis in the shank frame gives the shank's forward rate); "
                    f"the knee given has none ({_found(knee)}): pass calib="
                )
        acc = getattr(shank, "accel_m_s2", None)
        d = _core.gait_cycles(shank.t_s, shank.gyro_rad_s, cal.hinge_shank, knee.t_s, knee.knee_deg, flags, gp, acc)
    else:
        raise TypeError("give shank (an ImuData: the initial contacts from its gyro) or contacts_s (initial contacts measured otherwise, s)")
    g = GaitCycles(d["strides"], d["cycles"], d["percent"], d["rejected"], d["events"], d["summary"], d["warning"])
    if g.warning is not None:
        warnings.warn(g.warning, GaitWarning, stacklevel=2)
    return g


@dataclass(frozen=True, eq=False)
class Decoded:
    """Logs decoded onto one time base: the units in input order and the decode report."""

    units: List[ImuData]
    """One stream per input log, in input order."""
    report: Dict[str, Any]
    """The decode report (``report.json`` of ``kneel decode``)."""

    def __getitem__(self, key: Union[int, str]) -> ImuData:
        """A unit by position or by label."""
        if isinstance(key, int):
            return self.units[key]
        for u in self.units:
            if u.label == key:
                return u
        raise KeyError(f"no unit labelled {key!r}; labels: {[u.label for u in self.units]}")

    def __iter__(self) -> Iterator[ImuData]:
        return iter(self.units)

    def __len__(self) -> int:
        return len(self.units)

    @property
    def data_loss(self) -> bool:
        """Whether any unit lost data (gaps, CRC failures, truncation)."""
        return bool(self.report.get("data_loss", False))


GyroUnit = Literal["rad", "dps"]
TimeUnit = Literal["s", "ms", "us", "ns"]
AccelUnit = Literal["ms2", "g"]


def read_logs(
    paths: Sequence[PathLike],
    *,
    rate_hz: Optional[float] = None,
    align_by_start_time: bool = False,
    align_by_motion: bool = False,
    max_lag_s: float = 5.0,
    strict: bool = False,
    gyro_unit: GyroUnit = "rad",
    acc_unit: AccelUnit = "ms2",
    time_unit: TimeUnit = "s",
    columns: Optional[Mapping[str, str]] = None,
) -> Decoded:
    """Decode logs (IMUL v1, Axivity CWA or IMU CSV, detected by content) and align them on
    the first one's clock by their sync pulses (``kneel decode``).

    Two units that saw no common sync pulse (two Axivity logs, CSVs each on its own clock):
    ``align_by_motion=True`` aligns the second (the shank) to the first (the thigh) by the
    knee's own motion, with the clocks' drift (``kneel decode --align-by-motion``); the report's
    clock map then has the method ``"motion"``. ``max_lag_s`` is the largest lag looked for
    either way. Sync pulses align to a fraction of a millisecond, the motion to a few (the
    movement must include some start, stop or turn; steady strides alone repeat).

    Several logs are resampled onto one grid (``rate_hz``, default the first log's nominal
    rate); a single log keeps its own samples unless ``rate_hz`` is given. ``strict`` fails on
    the first damaged record instead of recovering. ``gyro_unit``/``acc_unit``/``time_unit``
    are the units of CSV inputs (``time_unit``: ``"s"``, ``"ms"``, ``"us"`` or ``"ns"``), and
    ``columns`` maps their columns to other header names, for files exported with a device's
    own (``{"t": "SampleTimeFine", "gx": "Gyr_X", ...}``; keys ``t``, ``gx`` … ``az``,
    ``flags``; those not given keep their names). Raises :class:`DecodeError` (with the file and byte offset or line) or
    OSError; ``paths`` is a list (a single path is a TypeError: :func:`read_log` reads one).
    Warns (:class:`UnitWarning`) when a stream's magnitudes look like the wrong unit, or a
    CSV's sample times like another time unit.
    """
    return _read_logs(paths, rate_hz, align_by_start_time, strict, gyro_unit, acc_unit, time_unit, columns, stacklevel=3, align_by_motion=align_by_motion, max_lag_s=max_lag_s)


def _read_logs(paths: Any, rate_hz: Any, align_by_start_time: Any, strict: Any, gyro_unit: Any, acc_unit: Any, time_unit: Any, columns: Any, stacklevel: int, align_by_motion: Any = False, max_lag_s: Any = 5.0) -> Decoded:
    """read_logs; ``stacklevel`` points the unit warnings at the caller of the public function."""
    if isinstance(paths, (str, bytes, os.PathLike)):
        raise TypeError(f"paths: expected a list of paths, found a single path {_found(paths)}: pass [path], or use read_log for one log")
    if isinstance(paths, Mapping) or not hasattr(paths, "__iter__"):
        raise TypeError(f"paths: expected a list of paths, found {_found(paths)}")
    names = [_path(f"paths[{i}]", p) for i, p in enumerate(paths)]
    units, report = _core.read_logs(
        names, rate_hz=_real("rate_hz", rate_hz, "a sample rate in Hz", optional=True),
        align_by_start_time=_bool("align_by_start_time", align_by_start_time), strict=_bool("strict", strict),
        align_by_motion=_bool("align_by_motion", align_by_motion), max_lag_s=cast(float, _real("max_lag_s", max_lag_s, "a time in s")),
        gyro_unit=gyro_unit, acc_unit=acc_unit, time_unit=time_unit, columns=_columns(columns),
    )
    # As the CLI after decoding (the units of an IMU CSV are the caller's to say).
    hints = {"gyro": '; pass gyro_unit="dps" (the unit of IMU CSV inputs)', "gyro_rad": '; drop gyro_unit="dps"', "acc": '; pass acc_unit="g" (the unit of IMU CSV inputs)', "far": ""}
    if acc_unit == "g":
        hints["acc"] = '; drop acc_unit="g"'
    per_unit = report.get("units", [])
    for i, (name, u) in enumerate(zip(names, units)):
        # The time unit is the caller's to say for CSVs only (raw logs carry their own clock).
        time = _time_problem(u["t_s"], time_unit) if i < len(per_unit) and per_unit[i].get("format") == "csv" else None
        if time is not None:
            unit, _, msg = time
            hint = f'drop time_unit="{time_unit}"' if unit == "s" else f'pass time_unit="{unit}" (the unit of IMU CSV inputs)'
            warnings.warn(f"{name}: t: {msg}; {hint}", UnitWarning, stacklevel=stacklevel)
        for kind, msg in _unit_problems(u["gyro_rad_s"], u["accel_m_s2"], gyro_unit, acc_unit, far=True):
            warnings.warn(f"{name}: {msg}{hints[kind]}", UnitWarning, stacklevel=stacklevel)
    return Decoded([_imu_from(u, per_unit[i] if i < len(per_unit) else None) for i, u in enumerate(units)], report)


def read_log(
    path: PathLike,
    *,
    rate_hz: Optional[float] = None,
    strict: bool = False,
    gyro_unit: GyroUnit = "rad",
    acc_unit: AccelUnit = "ms2",
    time_unit: TimeUnit = "s",
    columns: Optional[Mapping[str, str]] = None,
) -> ImuData:
    """Decode one log (IMUL v1, CWA or IMU CSV) with its reconstructed sample times; the
    unit's decode report is ``.report``. See :func:`read_logs` for several units and for
    ``columns`` (a CSV's own column names)."""
    return _read_logs([_path("path", path)], rate_hz, False, strict, gyro_unit, acc_unit, time_unit, columns, stacklevel=3)[0]


@dataclass(frozen=True, eq=False)
class Truth:
    """The simulator's ground truth per sample (the truth CSV's content and more)."""

    t_s: FloatArray
    """Sample times, s."""
    knee_deg: FloatArray
    """True knee flexion, degrees (0 standing)."""
    speed_mph: FloatArray
    """Nominal treadmill speed of the segment, mph (0 while standing)."""
    belt_speed_mph: FloatArray
    """Actual speed including the transitions, mph."""
    segment: npt.NDArray[np.uint32]
    """Segment index: 0 standing, then 1, 2, ... per speed."""
    up_thigh: FloatArray
    """True thigh up vector, shape (N, 3)."""
    up_shank: FloatArray
    """True shank up vector, shape (N, 3)."""
    gyro_thigh_rad_s: FloatArray
    """Error-free thigh gyro, rad/s."""
    gyro_shank_rad_s: FloatArray
    """Error-free shank gyro, rad/s."""
    accel_thigh_m_s2: FloatArray
    """Error-free thigh accelerometer, m/s²."""
    accel_shank_m_s2: FloatArray
    """Error-free shank accelerometer, m/s²."""

    def __len__(self) -> int:
        return len(self.t_s)

    def to_dict(self) -> Dict[str, Any]:
        """Columns of the truth CSV: t, knee_deg, speed_mph, up1_x..up2_z."""
        return {"t": self.t_s, "knee_deg": self.knee_deg, "speed_mph": self.speed_mph, **_split3("up1_", self.up_thigh), **_split3("up2_", self.up_shank)}

    def to_pandas(self) -> "pandas.DataFrame":
        """A DataFrame with the truth CSV's columns (needs pandas)."""
        return _frame(self.to_dict())


@dataclass(frozen=True, eq=False)
class Simulation:
    """A simulated recording: both IMUs' streams, the truth and the true calibration."""

    thigh: ImuData
    """Thigh IMU stream."""
    shank: ImuData
    """Shank IMU stream."""
    truth: Truth
    """Ground truth."""
    calibration: Calibration
    """The true calibration."""
    standing_window_s: Tuple[float, float]
    """The still standing window at the start, s."""
    config: Dict[str, Any]
    """The full simulator config used."""
    heel_strikes_s: FloatArray
    """True heel strikes of the instrumented leg (the instants the stride phase reaches 1, 2,
    3, …), s: the reference for :func:`gait_cycles` (``contacts_s=``); ``heel_strikes.csv``."""


def simulate(
    *,
    seed: int = 1,
    speeds_mph: Sequence[float] = (1.0, 2.0, 3.0, 4.0, 5.0),
    segment_s: float = 60.0,
    standing_s: float = 10.0,
    rate_hz: float = 100.0,
    ideal_sensors: bool = False,
    random_mountings: bool = False,
    config: Optional[Mapping[str, Any]] = None,
    out_dir: Optional[PathLike] = None,
    format: Literal["csv", "imul"] = "csv",
    imul_options: Optional[Mapping[str, Any]] = None,
) -> Simulation:
    """Simulate a treadmill recording with ground truth (``kneel simulate``).

    The paper's protocol by default: standing ``standing_s`` s, then each speed in
    ``speeds_mph`` for ``segment_s`` s, sampled at ``rate_hz``; seeded and deterministic.
    ``ideal_sensors`` turns off every sensor error and samples instantaneously (for such
    samples ``Params(angle_integration="midpoint")`` is the exact rule); ``random_mountings`` mounts both IMUs in
    random orientations. ``config``, a mapping, overrides any other field of the simulator's
    config (nested mappings merge; ``kneel._core.default_sim_config()`` shows them all; a file
    name is a TypeError: load the file into a dict first).

    With ``out_dir`` the files of ``kneel simulate --out`` are written too: ``thigh.csv``,
    ``shank.csv``, ``truth.csv``, ``heel_strikes.csv`` (column ``t``, s), ``calibration.json``,
    ``config.json``, and with
    ``format="imul"`` the two units' raw logs ``thigh.imul`` and ``shank.imul`` (each on its
    own drifting clock, with sync pulses; ``imul_options`` sets the clocks, the sync trains
    and injected faults) for :func:`read_logs` to decode and align.
    """
    if not isinstance(seed, numbers.Integral) or isinstance(seed, bool):
        raise TypeError(f"seed: expected an integer, found {_found(seed)}")
    if isinstance(speeds_mph, (str, bytes)) or not isinstance(speeds_mph, (Sequence, np.ndarray)):
        raise TypeError(f"speeds_mph: expected a sequence of treadmill speeds in mph, found {_found(speeds_mph)}")
    speeds = [_real(f"speeds_mph[{i}]", v, "a speed in mph") for i, v in enumerate(speeds_mph)]
    if config is not None and not isinstance(config, Mapping):
        hint = " (a file: load it into a dict first, e.g. json.load or tomllib.load)" if isinstance(config, (str, os.PathLike)) else ""
        raise TypeError(
            f"config: expected a mapping of simulator config fields to override "
            f"(kneel._core.default_sim_config() shows them) or None, found {_found(config)}{hint}"
        )
    cfg: Dict[str, Any] = {
        "seed": int(seed),
        "rate_hz": _real("rate_hz", rate_hz, "a sample rate in Hz"),
        "standing_s": _real("standing_s", standing_s, "a duration in s"),
        "segments": [{"speed_mph": v, "duration_s": _real("segment_s", segment_s, "a duration in s")} for v in speeds],
    }
    over = dict(config or {})
    d = _core.simulate(
        _merge(cfg, over), ideal_sensors=_bool("ideal_sensors", ideal_sensors), random_mountings=_bool("random_mountings", random_mountings),
        out_dir=None if out_dir is None else _path("out_dir", out_dir), format=format, imul_options=imul_options,
    )
    tr = d["truth"]
    truth = Truth(
        tr["t_s"], tr["knee_deg"], tr["speed_mph"], tr["belt_speed_mph"], tr["segment"], tr["up_thigh"], tr["up_shank"],
        tr["gyro_thigh_rad_s"], tr["gyro_shank_rad_s"], tr["accel_thigh_m_s2"], tr["accel_shank_m_s2"],
    )
    w = d["standing_window_s"]
    return Simulation(
        _imu_from(d["thigh"]), _imu_from(d["shank"]), truth, Calibration.from_dict(d["calibration"]), (float(w[0]), float(w[1])), d["config"],
        d["heel_strikes_s"],
    )


def _merge(base: Dict[str, Any], over: Mapping[str, Any]) -> Dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _merge(dict(out[k]), v)
        else:
            out[k] = v
    return out
