"""Your own controller in the twin's loop: a Python port of the LQR reproduces the Rust
LQR's run bit for bit; the PID example holds Table V's set-points; a controller's signals
are recorded; its errors surface as Python exceptions."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import sphere_twin
from conftest import ROOT, twin

sys.path.insert(0, str(ROOT / "python" / "examples"))
import lqr  # noqa: E402
import pid  # noqa: E402

SMOOTH = "assets/scenarios/table5_smooth.toml"


def test_the_python_lqr_reproduces_the_rust_lqr_bit_for_bit(tmp_path, twin_bin):
    cli = tmp_path / "cli"
    res = twin(twin_bin, "run", SMOOTH, "--set", "controller.kind=lqr", "--out", str(cli),
               "--quiet")
    assert res.returncode == 0, res.stderr
    probe = sphere_twin.Sim(SMOOTH)
    k = lqr.design_k(str(twin_bin))
    sim = sphere_twin.Sim(SMOOTH, {"controller.kind": "lqr"},
                          controller=lqr.Lqr(k, *probe.motor_limits), axes=["pitch"])
    while not sim.done:
        sim.step(1000)
    sim.save(tmp_path / "py")
    assert (tmp_path / "py" / "timeseries.csv").read_bytes() == (
        cli / "timeseries.csv").read_bytes()
    assert (tmp_path / "py" / "summary.json").read_bytes() == (
        cli / "summary.json").read_bytes()


@pytest.mark.parametrize("rps", [50.0, 100.0, 150.0])
def test_the_pid_example_holds_table_v_set_points(rps):
    # The README states these errors (python python/examples/pid.py): 1.44, 2.64, 3.28 %.
    err = pid.table5_error(rps)
    assert err < {50.0: 1.6, 100.0: 2.9, 150.0: 3.6}[rps], err


class Recording:
    """A controller with signals and a `reset`, to see the loop use them."""

    def __init__(self):
        self.calls = 0
        self.resets = 0

    def update(self, m, r, dt):
        self.calls += 1
        return 0.0, 0.0

    def signals(self):
        return {"calls": float(self.calls), "half": self.calls / 2.0}

    def reset(self):
        self.resets += 1


def test_signals_are_recorded_and_reset_is_called():
    c = Recording()
    sim = sphere_twin.Sim(SMOOTH, {"duration_secs": 0.1}, controller=c)
    assert sim.signal_names == ["calls", "half"]
    while not sim.done:
        sim.step(1000)
    s = sim.series()
    # One update per step, 101 steps (0 to 0.1 s), recorded every 10th step and the last.
    assert c.calls == 101
    np.testing.assert_array_equal(s["calls"], [1.0 + 10 * k for k in range(11)])
    np.testing.assert_array_equal(s["half"], s["calls"] / 2.0)
    sim.reset(seed=3)
    assert c.resets == 1


class Broken:
    def __init__(self, mode):
        self.mode = mode

    def update(self, m, r, dt):
        if self.mode == "raise":
            raise ZeroDivisionError("inside the controller")
        if self.mode == "nan":
            return math_nan(), 0.0
        if self.mode == "shape":
            return (1.0, 2.0, 3.0)
        return "x"


def math_nan():
    return float("nan")


@pytest.mark.parametrize("mode,error", [("raise", ZeroDivisionError), ("nan", ValueError),
                                        ("shape", ValueError), ("type", ValueError)])
def test_a_broken_controller_raises_and_the_run_can_go_on(mode, error):
    sim = sphere_twin.Sim(SMOOTH, {"duration_secs": 0.1}, controller=Broken(mode))
    with pytest.raises(error):
        sim.step()
    # The step was not taken: the run is where it was.
    assert sim.t_secs == 0.0 and not sim.done
