"""Gymnasium environments on the twin.

- :class:`SphereTwinEnv` (registered as ``SphereTwin-v0``): one twin, an agent on the
  motors of one or both axes.
- :class:`SphereTwinVectorEnv`: N twins stepped together in Rust (rayon), one Python call
  per step for all of them; autoreset mode ``NEXT_STEP`` (Gymnasium's default: the step
  after an episode ends resets that twin and returns its first observation, reward 0).

**Observation**: the sensors' reading, as the twin's controllers see it, then the
set-points: ``OBSERVATION_FIELDS`` (21 float64 values; angles in rad, rates in rad/s,
motor speeds in rev/s, position in m).

**Action**: joint torques normalised to ``[-1, 1]`` per driven axis (times the robot's
torque limit); the motor of an axis the agent does not drive does what the scenario's
``[idle_motor]`` says. The action is held for ``frame_skip`` twin steps (default 10: the
agent acts at 100 Hz on the 1 kHz twin).

**Reward** per step, in ``[-effort_weight, 1]``::

    reward = 1 - min(|n - n*| / max(|n*|, 1 rps), 1) - effort_weight * mean(action**2)

with ``n`` the measured pitch motor speed and ``n*`` its set-point (rev/s): 1 for perfect
tracking, 0 at 100 % error or worse, less the effort. ``terminated`` on a loss of control
(the scenario's limits) or a divergence (``info["diverged"]``); ``truncated`` at the
episode's length.

**Reset**: ``reset(seed=...)`` draws the sensor and interference seed from the seed; with
``terrain="random"`` a Gaussian heightfield and a start point too, and with
``randomize=True`` the robot's perturbations of the robustness study (pendulum mass x
0.7-1.3, rolling resistance + 0-0.05, ground friction x 0.5-1, interference 0-1 rad/s).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from . import OBSERVATION_FIELDS, Sim, VecSim

DEFAULT_SCENARIO = "assets/scenarios/table5_smooth.toml"
_MOTOR_SPEED = OBSERVATION_FIELDS.index("motor_speed_pitch_rps")
_REF_RATE = OBSERVATION_FIELDS.index("reference_rate_pitch_rad_per_sec")
#: The observation space's bound on every entry: the twin's divergence bound (a state entry
#: beyond it ends the run as diverged, so no observation reaches it).
OBSERVATION_BOUND = 1e9


def reward_of(obs: np.ndarray, action: np.ndarray, gear_ratio: float, effort_weight: float):
    """The reward of observations ``obs`` (``(..., 21)``) after ``action`` (``(..., k)``);
    see the module's documentation."""
    target_rps = obs[..., _REF_RATE] * gear_ratio / (2.0 * math.pi)
    err = np.abs(obs[..., _MOTOR_SPEED] - target_rps) / np.maximum(np.abs(target_rps), 1.0)
    effort = np.mean(np.square(action), axis=-1)
    return 1.0 - np.minimum(err, 1.0) - effort_weight * effort


def _axes(axes: Sequence[str]) -> tuple[str, ...]:
    axes = tuple(axes)
    if not axes or any(a not in ("pitch", "roll") for a in axes) or len(set(axes)) != len(axes):
        raise ValueError(f"axes: {axes!r}; give ('pitch',), ('roll',) or ('pitch', 'roll')")
    return axes


def _torques(action: np.ndarray, axes: tuple[str, ...], limit_nm: float) -> tuple[float, float]:
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (len(axes),):
        raise ValueError(f"action: shape {a.shape}, expected ({len(axes)},)")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action: {a} is not finite")
    a = np.clip(a, -1.0, 1.0) * limit_nm
    u = {"pitch": 0.0, "roll": 0.0}
    for name, v in zip(axes, a):
        u[name] = float(v)
    return u["pitch"], u["roll"]


class SphereTwinEnv(gym.Env):
    """One twin of a scenario (default ``table5_smooth.toml``: flat ground, the bundled
    robot) holding a pitch motor-speed set-point of ``motor_rps``; see the module's
    documentation for the observation, action, reward and reset."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        scenario: str = DEFAULT_SCENARIO,
        motor_rps: float | None = 50.0,
        axes: Sequence[str] = ("pitch",),
        frame_skip: int = 10,
        episode_secs: float | None = 5.0,
        terrain: str = "scenario",
        terrain_rms_height_m: float = 0.01,
        randomize: bool = False,
        effort_weight: float = 0.01,
        overrides: dict[str, Any] | None = None,
        render_mode: str | None = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r}; use 'rgb_array' or None")
        if terrain not in ("scenario", "random"):
            raise ValueError(f"terrain: {terrain!r}; use 'scenario' or 'random'")
        if frame_skip < 1:
            raise ValueError("frame_skip must be at least 1")
        self.scenario = scenario
        self.axes = _axes(axes)
        self.frame_skip = int(frame_skip)
        self.terrain = terrain
        self.terrain_rms_height_m = terrain_rms_height_m
        self.randomize = randomize
        self.effort_weight = effort_weight
        self.render_mode = render_mode
        self.base = dict(overrides or {})
        if motor_rps is not None:
            self.base["reference.pitch_motor_rps"] = [[0.0, float(motor_rps)]]
        if episode_secs is not None:
            self.base["duration_secs"] = float(episode_secs)
        self.sim = self._make(dict(self.base))
        self.torque_limit_nm, _ = self.sim.motor_limits
        self.observation_space = spaces.Box(
            -OBSERVATION_BOUND, OBSERVATION_BOUND, shape=(len(OBSERVATION_FIELDS),),
            dtype=np.float64,
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(len(self.axes),), dtype=np.float32)
        self.drawn: dict[str, Any] = {}

    def _make(self, overrides: dict[str, Any]) -> Sim:
        return Sim(self.scenario, overrides, manual=True, axes=list(self.axes), record=False)

    def _draw(self) -> dict[str, Any]:
        """This episode's conditions from ``self.np_random``."""
        rng = self.np_random
        o: dict[str, Any] = {"seed": int(rng.integers(0, 2**31 - 1))}
        if self.terrain == "random":
            o["terrain"] = {
                "kind": "generated",
                "family": "gaussian",
                "seed": int(rng.integers(0, 2**31 - 1)),
                "rms_height_m": self.terrain_rms_height_m,
                "correlation_m": 0.5,
                "size_m": 20.0,
                "cells": 128,
                "friction": 1.0,
                "rolling_resistance": 0.005,
            }
            o["initial.position_xy_m"] = [float(v) for v in rng.uniform(-2.0, 2.0, size=2)]
        if self.randomize:
            o["disturbances.pendulum_mass_scale"] = float(rng.uniform(0.7, 1.3))
            o["disturbances.rolling_resistance_add"] = float(rng.uniform(0.0, 0.05))
            o["disturbances.friction_scale"] = float(rng.uniform(0.5, 1.0))
            o["sensors.interference_rad_per_sec"] = float(rng.uniform(0.0, 1.0))
        return o

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        drawn = self._draw()
        if options:
            drawn.update(options)
        self.drawn = drawn
        self.sim = self._make({**self.base, **drawn})
        return self.sim.observe(), {"conditions": dict(drawn)}

    def step(self, action):
        tp, tr = _torques(action, self.axes, self.torque_limit_nm)
        self.sim.apply(tp, tr)
        self.sim.step(self.frame_skip)
        obs = self.sim.observe()
        status = self.sim.status()
        reward = float(
            reward_of(obs, np.asarray(action, dtype=np.float64), self.sim.gear_ratio,
                      self.effort_weight)
        )
        terminated = status["lost_control"] is not None or status["diverged"] is not None
        truncated = bool(status["finished"]) and not terminated
        info = {
            "t_secs": self.sim.t_secs,
            "lost_control": status["lost_control"],
            "diverged": status["diverged"],
        }
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.sim.render(320, 240)
        return None


class SphereTwinVectorEnv(VectorEnv):
    """``num_envs`` twins of one scenario stepped together in Rust on ``threads`` workers
    (default: all cores), one Python call per step; autoreset ``NEXT_STEP``. Observation,
    action and reward as :class:`SphereTwinEnv`; each twin draws new sensor and
    interference seeds at each reset (its terrain and robot stay)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        scenario: str = DEFAULT_SCENARIO,
        motor_rps: float | None = 50.0,
        axes: Sequence[str] = ("pitch",),
        frame_skip: int = 10,
        episode_secs: float | None = 5.0,
        effort_weight: float = 0.01,
        overrides: dict[str, Any] | None = None,
        threads: int | None = None,
    ):
        self.axes = _axes(axes)
        base = dict(overrides or {})
        if motor_rps is not None:
            base["reference.pitch_motor_rps"] = [[0.0, float(motor_rps)]]
        if episode_secs is not None:
            base["duration_secs"] = float(episode_secs)
        self.sims = VecSim(scenario, num_envs, base, list(self.axes), frame_skip, threads)
        self.num_envs = num_envs
        self.torque_limit_nm, _ = self.sims.motor_limits
        self.effort_weight = effort_weight
        probe = Sim(scenario, base, manual=True, axes=list(self.axes), record=False)
        self.gear_ratio = probe.gear_ratio
        self.single_observation_space = spaces.Box(
            -OBSERVATION_BOUND, OBSERVATION_BOUND, shape=(len(OBSERVATION_FIELDS),),
            dtype=np.float64,
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(len(self.axes),), dtype=np.float32)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._index = [0 if a == "pitch" else 1 for a in self.axes]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None and not isinstance(seed, int):
            raise ValueError("seed: one int (twin i draws seed + i)")
        return self.sims.reset(seed), {}

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, len(self.axes)):
            raise ValueError(f"actions: shape {a.shape}, expected {(self.num_envs, len(self.axes))}")
        if not np.all(np.isfinite(a)):
            raise ValueError("actions: every entry must be finite")
        u = np.zeros((self.num_envs, 2))
        u[:, self._index] = np.clip(a, -1.0, 1.0) * self.torque_limit_nm
        obs, terminated, truncated, was_reset = self.sims.step(u)
        reward = reward_of(obs, a, self.gear_ratio, self.effort_weight)
        reward[was_reset] = 0.0
        return obs, reward, terminated, truncated, {}


gym.register(id="SphereTwin-v0", entry_point="sphere_twin.gym:SphereTwinEnv")
