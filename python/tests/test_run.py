"""`sphere_twin.run()` is `twin run`: the same files byte for byte on every bundled scenario,
the time series as numpy arrays equal to the CSV's numbers, bad input as `ValueError` with
the twin's message."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import sphere_twin
from conftest import bundled_scenarios, twin


@pytest.mark.parametrize("scenario", bundled_scenarios(), ids=lambda p: p.stem)
def test_run_writes_what_twin_run_writes(scenario, tmp_path, twin_bin):
    cli = tmp_path / "cli"
    res = twin(twin_bin, "run", str(scenario), "--out", str(cli), "--quiet")
    assert res.returncode == 0, res.stderr
    mine = tmp_path / "py"
    r = sphere_twin.run(scenario, out=mine)
    assert r.exit_code == 0
    for name in ["timeseries.csv", "summary.json"] + (
        ["path.png"] if (cli / "path.png").exists() else []
    ):
        assert (mine / name).read_bytes() == (cli / name).read_bytes(), name
    assert r.summary == json.loads((cli / "summary.json").read_text())
    with open(cli / "timeseries.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array(rows[1:], dtype=np.float64)
    assert list(r.series) == header
    for k, name in enumerate(header):
        np.testing.assert_array_equal(r.series[name], values[:, k])


def test_overrides_are_typed_values(tmp_path, twin_bin):
    scenario = "assets/scenarios/table5_smooth.toml"
    cli = tmp_path / "cli"
    res = twin(
        twin_bin, "run", scenario, "--out", str(cli), "--quiet",
        "--set", "controller.kind=lqr", "--set", "duration_secs=1.5",
        "--set", "reference.pitch_motor_rps=[[0.0, 80.0]]",
    )
    # 1.5 s is too short for the scenario's expectations: exit code 4, the files written.
    assert res.returncode == 4, res.stderr
    r = sphere_twin.run(scenario, {"controller.kind": "lqr", "duration_secs": 1.5,
                                   "reference.pitch_motor_rps": [[0.0, 80.0]]},
                        out=tmp_path / "py")
    assert (tmp_path / "py" / "timeseries.csv").read_bytes() == (
        cli / "timeseries.csv").read_bytes()
    assert r.summary["controller"] == "lqr"
    assert r.exit_code == 4


def test_bad_input_raises_value_error_with_the_twins_message(tmp_path):
    with pytest.raises(ValueError, match=r"controller\.kind.*unknown variant `nope`"):
        sphere_twin.run("assets/scenarios/table5_smooth.toml", {"controller.kind": "nope"})
    with pytest.raises(ValueError, match="no_such.toml"):
        sphere_twin.run(tmp_path / "no_such.toml")
    with pytest.raises(ValueError, match="duration_secs"):
        sphere_twin.run("assets/scenarios/table5_smooth.toml", {"duration_secs": object()})
    with pytest.raises(ValueError, match="duration_secs"):
        sphere_twin.run("assets/scenarios/table5_smooth.toml", {"duration_secs": -1.0})


def test_to_pandas_or_a_clear_import_error():
    r = sphere_twin.run("assets/scenarios/default.toml")
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install pandas"):
            r.to_pandas()
    else:
        df = r.to_pandas()
        assert list(df.columns) == list(r.series)
