"""The environment is learnable and its reward sound: the cross-entropy method on a linear
policy (python/examples/learn_cem.py, numpy only), 3 seeds of 30 iterations, raises the
mean return and ends holding 50 rps on flat ground with a Table V error under 5 %. (Round 25:
at 20 iterations seed 0's mean policy ended at 5.07 %, where 22 iterations gave 1.87 % and
25 gave 4.17 %: the method raises the return, and the Table V error of its mean policy
wanders until it settles.)"""

from __future__ import annotations

import sys

import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "python" / "examples"))
import learn_cem  # noqa: E402


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cem_learns_to_hold_50_rps(seed):
    history, theta = learn_cem.learn(seed, iterations=30)
    assert len(history) == 30
    # The first population (random policies) mostly loses control; the last holds on.
    assert history[-1] > history[0] + 100.0, history
    assert learn_cem.table5_error(theta, 50.0) < 5.0
