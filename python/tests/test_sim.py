"""The stepping API: a `Sim` stepped to its end saves what `twin run` writes; a restored
state continues bit for bit; one sensor reading per step; manual driving is the loop; calls
that do not fit raise (never an abort of the interpreter)."""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest

import sphere_twin
from conftest import twin

UNEVEN = "assets/scenarios/uneven_mrac.toml"
SMOOTH = "assets/scenarios/table5_smooth.toml"


def run_to_end(sim):
    while not sim.done:
        sim.step(1000)


@pytest.mark.parametrize("name", ["uneven_mrac", "path_circle", "open_loop_pulse"])
def test_a_sim_stepped_to_its_end_saves_what_twin_run_writes(name, tmp_path, twin_bin):
    scenario = f"assets/scenarios/{name}.toml"
    cli = tmp_path / "cli"
    assert twin(twin_bin, "run", scenario, "--out", str(cli), "--quiet").returncode == 0
    sim = sphere_twin.Sim(scenario)
    run_to_end(sim)
    written = sim.save(tmp_path / "py")
    assert {p.name for p in written} == {p.name for p in cli.iterdir()}
    for p in written:
        assert p.read_bytes() == (cli / p.name).read_bytes(), p.name
    series = sim.series()
    np.testing.assert_array_equal(series["t_secs"], sphere_twin.run(scenario).series["t_secs"])


def test_a_restored_state_continues_bit_for_bit():
    sim = sphere_twin.Sim(UNEVEN)
    sim.step(1200)
    state = sim.get_state()
    run_to_end(sim)
    first = sim.series()
    sim.set_state(state)
    sim.push((0.0, 2.0, 0.0))
    sim.step(50)
    sim.set_state(state)
    assert sim.t_secs == pytest.approx(1.2)
    run_to_end(sim)
    again = sim.series()
    for k in first:
        np.testing.assert_array_equal(again[k], first[k], err_msg=k)
    other = sphere_twin.Sim(UNEVEN)
    with pytest.raises(ValueError, match="another Sim"):
        other.set_state(state)


def test_manual_driving_reads_once_per_step_and_holds_its_torques():
    sim = sphere_twin.Sim(SMOOTH, {"duration_secs": 0.5}, manual=True)
    m1, m2 = sim.measure(), sim.measure()
    assert m1.t_secs == m2.t_secs == 0.0 and m1.shell_rate_rad_per_sec == m2.shell_rate_rad_per_sec
    sim.apply(0.2, 0.0)
    sim.step(100)
    st = sim.true_state()
    assert st["applied_torque_nm"][0] == pytest.approx(0.2, rel=0.05)
    assert sim.t_secs == pytest.approx(0.1)
    obs = sim.observe()
    assert obs.shape == (len(sphere_twin.OBSERVATION_FIELDS),)
    i = sphere_twin.OBSERVATION_FIELDS.index("motor_speed_pitch_rps")
    assert obs[i] == sim.measure().motor_speed_rps[0]


def test_the_same_seed_gives_the_same_run_and_another_seed_another():
    def noise(seed):
        sim = sphere_twin.Sim(SMOOTH, {"duration_secs": 0.3})
        sim.reset(seed=seed)
        run_to_end(sim)
        return sim.series()["shell_rate_pitch_rad_per_sec"]

    np.testing.assert_array_equal(noise(7), noise(7))
    assert not np.array_equal(noise(7), noise(8))


def test_calls_that_do_not_fit_raise():
    sim = sphere_twin.Sim(SMOOTH, {"duration_secs": 0.01})
    with pytest.raises(RuntimeError, match="driven by its controller"):
        sim.apply(0.1, 0.0)
    manual = sphere_twin.Sim(SMOOTH, manual=True)
    with pytest.raises(ValueError, match="finite"):
        manual.apply(math.nan, 0.0)
    with pytest.raises(ValueError, match="finite"):
        manual.push((0.0, math.inf, 0.0))
    with pytest.raises(TypeError):
        manual.apply("strong", 0.0)
    run_to_end(sim)
    with pytest.raises(RuntimeError, match="over"):
        sim.step()
    with pytest.raises(ValueError, match="axes"):
        sphere_twin.Sim(SMOOTH, manual=True, axes=["yaw"])
    with pytest.raises(ValueError, match="not both"):
        sphere_twin.Sim(SMOOTH, manual=True, controller=object())
    with pytest.raises(ValueError, match="update"):
        sphere_twin.Sim(SMOOTH, controller=object())


def test_a_diverged_or_lost_run_says_so():
    sim = sphere_twin.Sim(SMOOTH, {"duration_secs": 3.0}, manual=True)
    sim.apply(1.0, 0.0)
    run_to_end(sim)
    status = sim.status()
    assert status["lost_control"] is not None, status
    assert not status["finished"]
    assert sim.summary()["loss_of_control"] is not None


def test_a_recording_equals_twin_runs(tmp_path, twin_bin):
    rerun = shutil.which("rerun")
    assert rerun, "`rerun` (pip rerun-sdk==0.36.*) must be on PATH for this test"
    cli = tmp_path / "cli.rrd"
    assert twin(twin_bin, "run", UNEVEN, "--out", str(tmp_path / "c"), "--quiet",
                "--rrd", str(cli)).returncode == 0
    sim = sphere_twin.Sim(UNEVEN)
    run_to_end(sim)
    mine = tmp_path / "py.rrd"
    sim.save(tmp_path / "p", rrd=mine)
    res = subprocess.run([rerun, "rrd", "compare", "--unordered", str(cli), str(mine)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_render_draws_the_robot():
    sim = sphere_twin.Sim(SMOOTH, {"duration_secs": 0.2})
    sim.step(100)
    img = sim.render(160, 120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    # The robot is drawn at the centre of a following camera: the centre differs from the
    # sky in the top row.
    assert np.abs(img[60, 80].astype(int) - img[0, 80].astype(int)).sum() > 30
