"""The Gymnasium environments: `check_env` passes with warnings as errors; the same seed and
actions give the same observations; the vector environment's twins are the single
environment's, autoreset `NEXT_STEP`; bad actions raise."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sphere_twin
import sphere_twin.gym as sg


def test_check_env_passes_with_warnings_as_errors():
    for kwargs in [{}, {"terrain": "random", "randomize": True, "axes": ("pitch", "roll")}]:
        # Through gymnasium.make (the registered SphereTwin-v0), so that the checker also
        # tries the other render modes.
        env = gym.make("SphereTwin-v0", render_mode="rgb_array", **kwargs)
        assert isinstance(env.unwrapped, sg.SphereTwinEnv)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped, skip_render_check=False)


def rollout(env, seed, steps=60):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        a = rng.uniform(-0.3, 0.3, size=env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        out.append(np.append(obs, r))
        if term or trunc:
            break
    return out, info


def test_the_same_seed_and_actions_give_the_same_observations():
    env = sg.SphereTwinEnv(terrain="random", randomize=True)
    a, _ = rollout(env, 5)
    b, _ = rollout(env, 5)
    c, _ = rollout(env, 6)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_an_episode_ends_truncated_at_its_length_or_terminated_on_loss_of_control():
    env = sg.SphereTwinEnv(episode_secs=0.2)
    env.reset(seed=1)
    steps, trunc = 0, False
    while not trunc:
        _, _, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
        assert not term
        steps += 1
    # 0.2 s at 10 twin steps per env step, and the final record.
    assert steps == 21 and info["lost_control"] is None
    env = sg.SphereTwinEnv(episode_secs=5.0)
    env.reset(seed=1)
    term = False
    for _ in range(500):
        _, r, term, trunc, info = env.step(np.ones(1, dtype=np.float32))
        if term or trunc:
            break
    assert term and info["lost_control"], info


def test_bad_actions_raise():
    env = sg.SphereTwinEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2, dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan], dtype=np.float32))
    venv = sg.SphereTwinVectorEnv(3)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((3, 1), np.inf))


def test_the_vector_env_twins_are_the_single_envs_and_autoreset_next_step():
    n = 4
    venv = sg.SphereTwinVectorEnv(n, episode_secs=0.1, threads=2)
    obs, _ = venv.reset(seed=10)
    assert obs.shape == (n, len(sphere_twin.OBSERVATION_FIELDS))
    rng = np.random.default_rng(1)
    actions = [rng.uniform(-0.5, 0.5, size=(n, 1)) for _ in range(13)]
    seen = [obs]
    flags = []
    for a in actions:
        obs, r, term, trunc, _ = venv.step(a)
        seen.append(obs)
        flags.append((r.copy(), term.copy(), trunc.copy()))
    # Twin i is a manual Sim with seed 10 + i, driven by the same torques.
    for i in range(n):
        sim = sphere_twin.Sim(sg.DEFAULT_SCENARIO, {"reference.pitch_motor_rps": [[0.0, 50.0]],
                                                    "duration_secs": 0.1},
                              manual=True, axes=["pitch"], record=False)
        sim.reset(seed=10 + i)
        np.testing.assert_array_equal(seen[0][i], sim.observe())
        for k in range(11):
            sim.apply(float(np.clip(actions[k][i, 0], -1, 1)) * venv.torque_limit_nm, 0.0)
            sim.step(10)
            np.testing.assert_array_equal(seen[k + 1][i], sim.observe(), err_msg=f"{i} {k}")
        # 0.1 s: the 11th step records the final state and truncates.
        assert flags[10][2][i] and not flags[10][1][i]
        # The next step resets the twin (seed 10 + i + n): its first observation, reward 0.
        r, term, trunc = flags[11]
        assert r[i] == 0.0 and not term[i] and not trunc[i]
        fresh = sphere_twin.Sim(sg.DEFAULT_SCENARIO, {"reference.pitch_motor_rps": [[0.0, 50.0]],
                                                      "duration_secs": 0.1},
                                manual=True, axes=["pitch"], record=False)
        fresh.reset(seed=10 + i + n)
        np.testing.assert_array_equal(seen[12][i], fresh.observe())
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
