"""Type stubs of the dfmav bindings (checked by mypy against tests/typing_example.py)."""

from os import PathLike
from collections.abc import Sequence
from typing import Any, Literal, Optional, TypedDict, Union

import numpy as np
import numpy.typing as npt
import pandas as pd

_Path = str | PathLike[str]
_Value = bool | int | float | str | list[Any] | tuple[Any, ...] | dict[str, Any]
_Floats = npt.NDArray[np.float64]

def version() -> str:
    """The version of the Rust crates behind this module."""

class ScenarioError(ValueError):
    """A scenario that cannot be used; ``str(e)`` is the CLI's message."""

    path: str
    line: Optional[int]
    column: Optional[int]
    key: Optional[str]
    message: str
    argument: Optional[str]

class Scenario:
    """A validated scenario (immutable; pickles by its TOML text and overrides)."""

    @staticmethod
    def load(path: _Path) -> Scenario:
        """Reads and validates a scenario file."""
    @staticmethod
    def from_toml(text: str, name: str = "<text>") -> Scenario:
        """Parses and validates scenario text; ``name`` stands for the file."""
    def with_overrides(self, overrides: dict[str, _Value]) -> Scenario:
        """A new scenario with overrides by the CLI's ``--set`` dotted paths."""
    def get(self, key: str) -> Any:
        """The effective value of a dotted key (defaults, derived values, overrides)."""
    def to_toml(self) -> str:
        """The effective document: the file's TOML with the overrides applied."""
    @property
    def path(self) -> str:
        """The file (or the name given to ``from_toml``)."""
    @property
    def text(self) -> str:
        """The text as in the file, without overrides."""
    @property
    def overrides(self) -> list[str]:
        """The overrides as ``KEY=VALUE`` arguments."""
    @property
    def phase_names(self) -> list[str]:
        """The plan's phase names, by index."""
    @property
    def hash(self) -> str:
        """The hash of text and overrides, as in the log's metadata."""

class Run:
    """A run's trajectory at every controller tick, its events and summary."""

    t: _Floats
    """Tick times, s, ``(n,)``."""
    state: _Floats
    """True ``(x, xdot, z, zdot, theta, thetadot)``, ``(n, 6)``."""
    measured: _Floats
    """What the sensors reported, ``(n, 6)``."""
    mode: npt.NDArray[np.uint8]
    """0 free flight, 1 wall contact, ``(n,)``."""
    phase: npt.NDArray[np.uint8]
    """Phase index, ``(n,)``."""
    phase_names: list[str]
    """Phase names, by index."""
    command: _Floats
    """The controller's ``(u_M, u_F)``, N and rad, ``(n, 2)``."""
    applied: _Floats
    """The applied input, ``(n, 2)``."""
    reference: _Floats
    """The reference ``xi*``, ``(n, 6)``."""
    contact: _Floats
    """``(F_X, N, alpha_V)``: N, N (NaN in free flight), m, ``(n, 3)``."""
    impact_count: npt.NDArray[np.uint32]
    """The latched impact counter, ``(n,)``."""
    estimate: _Floats
    """The flight computer's estimate, same columns as ``state``, ``(n, 6)``; NaN without an
    estimator (``[sensors] kind = "imu"``) or a valid estimate."""
    estimate_var: _Floats
    """The estimator's covariance diagonal ``(x, z, xdot, zdot, theta, b_g, b_ax, b_az, wall)``,
    ``(n, 9)``."""
    estimator: _Floats
    """``(status, wall, b_g, b_ax, b_az, innovation_x, innovation_z, innovation_theta)``,
    ``(n, 8)``; status 0 initialising, 1 valid, 2 diverged."""
    sensors: _Floats
    """``(gyro, accel_x, accel_z, fix_taken, fix_x, fix_z, fix_theta)``, ``(n, 7)``: the IMU
    sample and the fix that arrived at the tick (NaN when absent)."""
    events: list[dict[str, Any]]
    """Every event, in time order."""
    summary: Optional[dict[str, Any]]
    """The CLI's summary JSON as a dict (``None`` for a log read back)."""
    log: Optional[str]
    """The log written (or read), if any."""
    def __len__(self) -> int: ...

def run(scenario: Scenario, log: Optional[_Path] = None, *, force: bool = False) -> Run:
    """Runs a scenario (GIL released); with ``log``, writes the MCAP."""

def read_log(path: _Path) -> Run:
    """Reads a log written by the CLI or by Python into a ``Run``."""

class _Grid(TypedDict):
    """Every value in turn (the sweep is the product of the grids; the first varies slowest)."""

    grid: Sequence[_Value]

class _Uniform(TypedDict):
    """A seeded draw, uniform in ``[low, high)``."""

    uniform: tuple[float, float] | Sequence[float]

class _Normal(TypedDict):
    """A seeded draw from a normal distribution ``(mean, standard deviation)``."""

    normal: tuple[float, float] | Sequence[float]

class _Choice(TypedDict):
    """A seeded draw of one of the values, each equally likely."""

    choice: Sequence[_Value]

_Variation = Union[_Grid, _Uniform, _Normal, _Choice]
"""How one key varies: the sweep file's ``[[vary]]`` table without its ``key``."""

def sweep(
    base: Scenario,
    variations: dict[str, _Variation],
    n: Optional[int] = None,
    seed: int = 0,
    jobs: Optional[int] = None,
    *,
    shard: Optional[tuple[int, int]] = None,
) -> Union[pd.DataFrame, dict[str, npt.NDArray[Any]]]:
    """Runs a sweep with the CLI's engine (GIL released; Ctrl-C stops it).

    ``variations`` maps dotted keys (the CLI's ``--set`` paths) to ``{"grid": [...]}``,
    ``{"uniform": (low, high)}``, ``{"normal": (mean, std)}`` or ``{"choice": [...]}``, in
    column order; ``n`` draws per grid point (``None``: 1); ``seed`` seeds the draws and each
    run's ``run.seed``; ``jobs`` worker threads (``None``: one per core); ``shard=(index,
    count)`` only the runs ``i`` with ``i % count == index``. One row per run in run order,
    with the columns of the CLI's CSV: a pandas DataFrame when pandas can be imported,
    otherwise a dict of NumPy arrays.
    """

def _schema_fields(schema: bytes, message: str) -> dict[str, int]:
    """Field numbers by name of a message type of a protobuf schema (tests)."""

class SensorFrame(TypedDict):
    """What ``Simulator.sensors()`` returns."""

    t_ns: int
    t: float
    state: _Floats
    contact: bool
    impact_count: int

class FlightComputer:
    """The Rust flight computer of a scenario, fed by the caller."""

    def __init__(self, scenario: Scenario) -> None: ...
    def tick(self, t_ns: int, state: npt.ArrayLike, contact: bool, impact_count: int) -> tuple[float, float]:
        """The periodic evaluation: measured state in, ``(u_M, u_F)`` out."""
    def interrupt(self, t_ns: int, state: npt.ArrayLike, contact: bool, impact_count: int) -> tuple[float, float]:
        """The off-grid evaluation at a contact-sensor edge."""
    def telemetry(self) -> dict[str, Any]:
        """What happened in the last evaluation."""
    def safe_command(self) -> tuple[float, float]:
        """Hover thrust, flap neutral."""
    @property
    def phase(self) -> str:
        """The current phase's name."""
    @property
    def phase_index(self) -> int:
        """The current phase's index."""
    @property
    def faults(self) -> list[str]:
        """Every fault raised so far."""
    @property
    def tick_ns(self) -> int:
        """The tick period, ns."""

class Simulator:
    """A scenario's simulation, one controller period per ``step``."""

    def __init__(self, scenario: Scenario, controller: Literal["builtin", "external"] = "builtin") -> None: ...
    def sensors(self) -> Optional[SensorFrame]:
        """The frame the flight computer sees at the next tick (``None`` once done)."""
    def step(self, u_M: Optional[float] = None, u_F: Optional[float] = None) -> bool:
        """Advances one controller period; returns ``done``."""
    def telemetry(self) -> dict[str, Any]:
        """The built-in flight computer's telemetry."""
    def summary(self) -> dict[str, Any]:
        """The run summary, once done."""
    def result(self) -> Run:
        """The whole run, once done."""
    @property
    def done(self) -> bool: ...
    @property
    def t(self) -> float: ...
    @property
    def t_ns(self) -> int: ...
    @property
    def tick_ns(self) -> int: ...
