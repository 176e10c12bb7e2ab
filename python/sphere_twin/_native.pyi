"""Type stubs of ``sphere_twin._native`` (the Rust extension module)."""

import os
from typing import Any, Mapping, Protocol, Sequence

import numpy as np
import numpy.typing as npt

VERSION: str
#: The entries of an observation (``Sim.observe()``, the Gymnasium environments), in order.
OBSERVATION_FIELDS: tuple[str, ...]

class Measurement:
    """What the sensors read at one step (the ``Measurement`` the twin's controllers see);
    pairs are ``(pitch, roll)``."""

    t_secs: float
    encoder_rad: tuple[float, float]
    encoder_rate_rad_per_sec: tuple[float, float]
    shell_rate_rad_per_sec: tuple[float, float]
    shell_angle_rad: tuple[float, float]
    motor_speed_rps: tuple[float, float]
    pendulum_attitude_rad: tuple[float, float]
    pendulum_attitude_rate_rad_per_sec: tuple[float, float]
    position_xy_m: tuple[float, float]
    heading_rad: float

class Reference:
    """The set-points of one step; pairs are ``(pitch, roll)``."""

    shell_angle_rad: tuple[float, float]
    shell_rate_rad_per_sec: tuple[float, float]
    lean_rad: tuple[float, float]

class Controller(Protocol):
    """What ``Sim(controller=...)`` takes (``reset``, ``signals`` and ``saturated`` are
    optional)."""

    def update(
        self, measurement: Measurement, reference: Reference, dt: float
    ) -> tuple[float, float]: ...

class SimState:
    """A copy of a run's whole dynamic state, from ``Sim.get_state()``."""

class Sim:
    def __init__(
        self,
        scenario: str | os.PathLike[str],
        overrides: Mapping[str, Any] | None = None,
        controller: Controller | None = None,
        manual: bool = False,
        axes: Sequence[str] | None = None,
        record: bool = True,
    ) -> None: ...
    def measure(self) -> Measurement: ...
    def reference(self) -> Reference: ...
    def observe(self) -> npt.NDArray[np.float64]: ...
    def true_state(self) -> dict[str, Any]: ...
    def apply(self, torque_pitch_nm: float, torque_roll_nm: float) -> None: ...
    def step(self, n: int = 1) -> int: ...
    def push(self, impulse_n_s: tuple[float, float, float]) -> None: ...
    def reset(self, seed: int | None = None) -> None: ...
    def get_state(self) -> SimState: ...
    def set_state(self, state: SimState) -> None: ...
    @property
    def t_secs(self) -> float: ...
    @property
    def dt_secs(self) -> float: ...
    @property
    def duration_secs(self) -> float: ...
    @property
    def motor_limits(self) -> tuple[float, float]: ...
    @property
    def gear_ratio(self) -> float: ...
    @property
    def signal_names(self) -> list[str]: ...
    @property
    def done(self) -> bool: ...
    def status(self) -> dict[str, Any]: ...
    def summary(self) -> dict[str, Any]: ...
    def series(self) -> dict[str, npt.NDArray[np.float64]]: ...
    def render(self, width: int = 320, height: int = 240) -> npt.NDArray[np.uint8]: ...
    def save(
        self, out: str | os.PathLike[str], rrd: str | os.PathLike[str] | None = None
    ) -> list[os.PathLike[str]]: ...

class VecSim:
    def __init__(
        self,
        scenario: str | os.PathLike[str],
        n: int,
        overrides: Mapping[str, Any] | None = None,
        axes: Sequence[str] | None = None,
        frame_skip: int = 10,
        threads: int | None = None,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def motor_limits(self) -> tuple[float, float]: ...
    def reset(self, seed: int | None = None) -> npt.NDArray[np.float64]: ...
    def step(
        self, torques_nm: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
    ]: ...

def run_scenario(
    scenario: str | os.PathLike[str],
    out: str | os.PathLike[str],
    overrides: Mapping[str, Any] | None = None,
    rrd: str | os.PathLike[str] | None = None,
) -> tuple[int, str, dict[str, Any], dict[str, npt.NDArray[np.float64]]]: ...
