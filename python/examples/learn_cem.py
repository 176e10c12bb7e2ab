"""A learning check of the Gymnasium environment: the cross-entropy method on a linear
policy, in numpy alone, on the vector environment (one twin per candidate). The policy is
linear in the observation, ``a = clip(theta . phi(obs), -1, 1)``, with ``phi`` a scaling of
five of its entries (the motor-speed error over its set-point, the pendulum's attitude and
rate, the shell-rate error) and a bias.

It shows that the environment is learnable and its reward sound: the mean return rises over
the iterations, and the learnt policy, run as a controller in the twin's loop (held for
``frame_skip`` steps, as in the environment), holds Table V's 50 rps on flat ground.

Run it::

    python python/examples/learn_cem.py        # 3 seeds, from the repository's root
"""

from __future__ import annotations

import math
import sys

import numpy as np

import sphere_twin
import sphere_twin.gym as sg

F = sphere_twin.OBSERVATION_FIELDS
I_SPEED = F.index("motor_speed_pitch_rps")
I_REF = F.index("reference_rate_pitch_rad_per_sec")
I_ATT = F.index("pendulum_attitude_pitch_rad")
I_ATT_RATE = F.index("pendulum_attitude_rate_pitch_rad_per_sec")
I_RATE = F.index("shell_rate_pitch_rad_per_sec")
GEAR = 100.0  # the bundled robot's gear ratio (checked against the Sim below)


def features(obs: np.ndarray) -> np.ndarray:
    """``(..., 21) -> (..., 6)``: scaled entries of the observation and a bias."""
    ref_rps = obs[..., I_REF] * GEAR / (2 * math.pi)
    scale = np.maximum(np.abs(ref_rps), 1.0)
    return np.stack(
        [
            (ref_rps - obs[..., I_SPEED]) / scale,
            obs[..., I_ATT],
            obs[..., I_ATT_RATE],
            obs[..., I_REF] - obs[..., I_RATE],
            np.ones_like(scale),
            ref_rps / 100.0,
        ],
        axis=-1,
    )


def policy(theta: np.ndarray, obs: np.ndarray) -> np.ndarray:
    return np.clip(np.sum(features(obs) * theta, axis=-1, keepdims=True), -1.0, 1.0)


def episode_returns(venv, thetas: np.ndarray, seed: int) -> np.ndarray:
    """One episode per twin, twin i driven by ``thetas[i]``; the sum of its rewards."""
    obs, _ = venv.reset(seed=seed)
    total = np.zeros(len(thetas))
    alive = np.ones(len(thetas), dtype=bool)
    while alive.any():
        a = np.array([policy(t, o) for t, o in zip(thetas, obs)])
        obs, r, term, trunc, _ = venv.step(a)
        total += np.where(alive, r, 0.0)
        alive &= ~(term | trunc)
    return total


def learn(seed: int, iterations: int = 30, population: int = 16, elite: int = 4,
          episode_secs: float = 3.0):
    """CEM from a zero-mean Gaussian: the mean return of each iteration's population and
    the final mean policy."""
    rng = np.random.default_rng(seed)
    venv = sg.SphereTwinVectorEnv(population, episode_secs=episode_secs)
    mean, std = np.zeros(6), np.full(6, 0.5)
    history = []
    for k in range(iterations):
        thetas = mean + std * rng.standard_normal((population, 6))
        returns = episode_returns(venv, thetas, seed=seed * 1000 + k)
        history.append(float(returns.mean()))
        best = thetas[np.argsort(returns)[-elite:]]
        mean, std = best.mean(axis=0), best.std(axis=0) + 0.02
    return history, mean


class HeldPolicy:
    """The learnt policy as a controller in the twin's loop, its action held for
    ``frame_skip`` twin steps as the environment holds it."""

    def __init__(self, theta, torque_limit_nm, frame_skip=10):
        self.theta, self.limit, self.frame_skip = theta, torque_limit_nm, frame_skip
        self.k, self.u = 0, 0.0

    def update(self, m, r, dt):
        if self.k % self.frame_skip == 0:
            obs = np.zeros(len(F))
            obs[I_SPEED] = m.motor_speed_rps[0]
            obs[I_REF] = r.shell_rate_rad_per_sec[0]
            obs[I_ATT] = m.pendulum_attitude_rad[0]
            obs[I_ATT_RATE] = m.pendulum_attitude_rate_rad_per_sec[0]
            obs[I_RATE] = m.shell_rate_rad_per_sec[0]
            self.u = float(policy(self.theta, obs)[0]) * self.limit
        self.k += 1
        return self.u, 0.0


def table5_error(theta, rps: float = 50.0) -> float:
    """The policy's Table V error on ``table5_smooth.toml`` (flat ground) at ``rps``."""
    scenario = sg.DEFAULT_SCENARIO
    set_point = {"reference.pitch_motor_rps": [[0.0, rps]]}
    probe = sphere_twin.Sim(scenario, set_point)
    assert probe.gear_ratio == GEAR
    sim = sphere_twin.Sim(scenario, set_point, axes=["pitch"],
                          controller=HeldPolicy(theta, probe.motor_limits[0]))
    while not sim.done:
        sim.step(1000)
    s = sim.summary()
    if s["loss_of_control"] is not None:
        return math.inf
    return s["metrics"]["motor_speed_error_pct"]


if __name__ == "__main__":
    seeds = [int(s) for s in sys.argv[1:]] or [0, 1, 2]
    for seed in seeds:
        history, theta = learn(seed)
        print(f"seed {seed}: mean return {history[0]:.1f} -> {history[-1]:.1f} "
              f"(of at most 301: 300 steps of 10 ms and the final one); Table V error at 50 rps "
              f"{table5_error(theta):.2f} %; theta {np.round(theta, 3).tolist()}")
