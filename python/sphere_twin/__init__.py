"""sphere-twin from Python: the digital twin of the XK-I pendulum-driven spherical robot.

- :func:`run` runs a scenario exactly as ``twin run`` does (the same files, bit for bit) and
  returns its summary and time series.
- :class:`Sim` takes a scenario's run one step at a time: ``measure()``, ``apply()``,
  ``step()``, ``push()``, ``reset()``, ``get_state()``/``set_state()``; or runs your own
  controller (any object with ``update(measurement, reference, dt) -> (torque_pitch_nm,
  torque_roll_nm)``) in the twin's loop.
- :mod:`sphere_twin.gym`: a Gymnasium environment (``SphereTwin-v0``) and a vector
  environment that steps N twins in Rust.

Units are SI and radians; names carry them (``torque_pitch_nm``, ``dt_secs``).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ._native import (
    OBSERVATION_FIELDS,
    VERSION,
    Measurement,
    Reference,
    Sim,
    SimState,
    VecSim,
    run_scenario as _run_scenario,
)

__all__ = [
    "OBSERVATION_FIELDS",
    "VERSION",
    "Measurement",
    "Reference",
    "RunResult",
    "Sim",
    "SimState",
    "VecSim",
    "run",
    "repo_path",
]

__version__ = VERSION

#: Exit codes of ``twin run`` (and :attr:`RunResult.exit_code`).
EXIT_OK, EXIT_DIVERGED, EXIT_EXPECTATION_FAILED, EXIT_LOST_CONTROL = 0, 3, 4, 5


@dataclass
class RunResult:
    """What :func:`run` returns: the run's summary (``summary.json`` as a dict), its time
    series (the columns of ``timeseries.csv`` as numpy arrays), the exit code ``twin run``
    would give, and the folder the files are in (``None`` when they were written to a
    temporary folder, since removed)."""

    summary: dict[str, Any]
    series: dict[str, np.ndarray]
    exit_code: int
    out: Path | None = None
    stdout: str = field(default="", repr=False)

    def to_pandas(self):
        """The time series as a ``pandas.DataFrame`` (pandas must be installed)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("to_pandas() needs pandas: pip install pandas") from e
        return pd.DataFrame(self.series)


def run(
    scenario: str | os.PathLike,
    overrides: Mapping[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    rrd: str | os.PathLike | None = None,
) -> RunResult:
    """Runs ``scenario`` as ``twin run SCENARIO --set KEY=VALUE ...`` does, in this process.

    ``overrides`` maps dotted scenario keys to values (``{"controller.kind": "lqr",
    "duration_secs": 2.0}``). With ``out``, the run's files (``timeseries.csv``,
    ``summary.json``, ``path.png`` for a run that steers) are written there, byte for byte
    what ``twin run`` writes; with ``rrd``, a Rerun recording too (a wheel built with the
    ``rerun`` feature). A bad scenario or override raises ``ValueError`` with the twin's
    message (the file, the field, the fix).
    """
    if out is None:
        with tempfile.TemporaryDirectory(prefix="sphere-twin-") as tmp:
            code, stdout, summary, series = _run_scenario(
                Path(scenario), Path(tmp), dict(overrides or {}), None if rrd is None else Path(rrd)
            )
        return RunResult(summary, series, code, None, stdout)
    code, stdout, summary, series = _run_scenario(
        Path(scenario), Path(out), dict(overrides or {}), None if rrd is None else Path(rrd)
    )
    return RunResult(summary, series, code, Path(out), stdout)


def repo_path(*parts: str) -> Path:
    """A path in the sphere-twin repository this package was built from (its bundled
    scenarios, robots and gains), e.g. ``repo_path("assets", "scenarios",
    "table5_smooth.toml")``; ``SPHERE_TWIN_ROOT`` overrides where that is."""
    root = os.environ.get("SPHERE_TWIN_ROOT")
    if root:
        return Path(root).joinpath(*parts)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "assets" / "scenarios").is_dir() and (parent / "twin").is_dir():
            return parent.joinpath(*parts)
    raise FileNotFoundError(
        "the sphere-twin repository was not found above "
        f"{here}; set SPHERE_TWIN_ROOT to the repository's folder"
    )
