"""Speed of the twin from Python, side by side with the native twin and with MuJoCo's own
Python loop (a benchmark run by hand; the README reports its figures).

    python python/bench/speed.py [--seconds 5] [--repeats 5]

From the repository's root, with the wheel installed (``pip install ./python``) and, for
the MuJoCo rows, ``pip install mujoco``. Every figure is twin (or MuJoCo) steps per second
of simulated 1 ms steps, the median of ``--repeats`` interleaved repetitions:

- native: ``twin bench --only 'rapier flat'``, the plant's step alone and the loop with
  MRAC and sensors (no Python);
- (a) ``sim.step()`` alone, one call per step, a manual run (no controller, the sensors
  read, nothing recorded);
- (b) ``sim.measure()``, a Python controller (the LQR port), ``sim.apply()``,
  ``sim.step()`` per step;
- (c) ``env.step()`` of ``SphereTwin-v0`` with ``frame_skip=1`` (one twin step per call)
  and with its default 10;
- MuJoCo: ``mj_step`` once per Python call on ``python/bench/xk1.xml``, and ``mj_step``
  with ``nstep`` = 1000 (MuJoCo's loop in C);
- the vector environment with 1, 2, 16 and 64 twins on 1 and 2 threads (total steps/s,
  ``frame_skip`` 10).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import sphere_twin
import sphere_twin.gym as sg

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python" / "examples"))
import lqr  # noqa: E402

SCENARIO = "assets/scenarios/table5_smooth.toml"


def native(seconds: float, mode: str) -> float:
    """``twin bench``'s figure for the Rapier twin on flat ground: ``bare`` (the plant's
    step alone) or ``loop`` (MRAC and sensors)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        subprocess.run(
            [str(ROOT / "target/release/twin"), "bench", "--only", "rapier flat", "--no-pso",
             "--runs", "1", "--seconds", str(seconds), "--json", str(out)],
            capture_output=True, text=True, check=True, cwd=ROOT,
        )
        rows = json.loads(out.read_text())["rows"]
    return next(r["steps_per_sec"] for r in rows if r["mode"] == mode)


def sim_step(seconds: float) -> float:
    sim = sphere_twin.Sim(SCENARIO, {"duration_secs": seconds + 1}, manual=True, record=False)
    n = int(seconds * 1000)
    t = time.perf_counter()
    for _ in range(n):
        sim.step()
    return n / (time.perf_counter() - t)


def python_controller(seconds: float) -> float:
    sim = sphere_twin.Sim(SCENARIO, {"duration_secs": seconds + 1}, manual=True, record=False)
    c = lqr.Lqr(lqr.design_k(str(ROOT / "target/release/twin")), *sim.motor_limits)
    dt = sim.dt_secs
    n = int(seconds * 1000)
    t = time.perf_counter()
    for _ in range(n):
        tp, tr = c.update(sim.measure(), sim.reference(), dt)
        sim.apply(tp, tr)
        sim.step()
    return n / (time.perf_counter() - t)


def env_step(seconds: float, frame_skip: int) -> float:
    env = sg.SphereTwinEnv(frame_skip=frame_skip, episode_secs=seconds + 1)
    env.reset(seed=0)
    a = np.zeros(1, dtype=np.float32)
    calls = int(seconds * 1000 / frame_skip)
    t = time.perf_counter()
    for _ in range(calls):
        env.step(a)
    return calls * frame_skip / (time.perf_counter() - t)


def mujoco_python(seconds: float, nstep: int) -> float:
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(ROOT / "python/bench/xk1.xml"))
    data = mujoco.MjData(model)
    n = int(seconds * 1000)
    t = time.perf_counter()
    if nstep == 1:
        for _ in range(n):
            data.ctrl[0] = 0.1
            mujoco.mj_step(model, data)
    else:
        for _ in range(n // nstep):
            data.ctrl[0] = 0.1
            mujoco.mj_step(model, data, nstep=nstep)
    return n / (time.perf_counter() - t)


def vector(seconds: float, num_envs: int, threads: int) -> float:
    venv = sg.SphereTwinVectorEnv(num_envs, episode_secs=seconds + 1, threads=threads)
    venv.reset(seed=0)
    a = np.zeros((num_envs, 1))
    calls = int(seconds * 100)
    t = time.perf_counter()
    for _ in range(calls):
        venv.step(a)
    return num_envs * calls * 10 / (time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", type=Path, help="also write the medians here")
    a = p.parse_args()
    try:
        import mujoco  # noqa: F401

        have_mujoco = True
    except ImportError:
        have_mujoco = False
        print("mujoco is not installed: its rows are left out (pip install mujoco)")
    cases = {
        "native twin, bare step (twin bench)": lambda: native(a.seconds, "bare"),
        "native twin loop, MRAC + sensors (twin bench)": lambda: native(a.seconds, "loop"),
        "(a) sim.step() per call": lambda: sim_step(a.seconds),
        "(b) measure + Python LQR + apply + step": lambda: python_controller(a.seconds),
        "(c) env.step(), frame_skip 1": lambda: env_step(a.seconds, 1),
        "(c) env.step(), frame_skip 10": lambda: env_step(a.seconds, 10),
    }
    if have_mujoco:
        cases["MuJoCo mj_step per Python call"] = lambda: mujoco_python(a.seconds, 1)
        cases["MuJoCo mj_step(nstep=1000)"] = lambda: mujoco_python(a.seconds, 1000)
    for n in (1, 2, 16, 64):
        for th in (1, 2):
            cases[f"vector env, {n} twins, {th} thread(s), total"] = (
                lambda n=n, th=th: vector(a.seconds / max(1, n // 4), n, th))
    runs: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(a.repeats):
        for k, f in cases.items():
            runs[k].append(f())
    medians = {k: statistics.median(v) for k, v in runs.items()}
    width = max(map(len, medians))
    for k, v in medians.items():
        spread = f"{min(runs[k]) / 1e3:.1f}-{max(runs[k]) / 1e3:.1f}k"
        print(f"{k:<{width}}  {v / 1e3:8.1f}k steps/s  (range {spread})")
    if a.json:
        a.json.write_text(json.dumps({"medians_steps_per_sec": medians, "runs": runs}, indent=2))


if __name__ == "__main__":
    main()
