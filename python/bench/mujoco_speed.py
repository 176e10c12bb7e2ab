"""The twin's step against MuJoCo's on the same robot, side by side in one run (by hand; the
README reports the figures).

    python python/bench/mujoco_speed.py [--seconds 5] [--repeats 5] [--twin target/release/twin]...

From the repository's root, with ``pip install mujoco numpy`` (MuJoCo 4.x). Repetitions are
interleaved (this machine is noisy) and each figure is the median, in steps per second of
simulated 1 ms steps:

- the twin: ``twin bench --only rapier --runs 1`` per repetition, the plant's step alone
  (``bare``: a slow torque sine through ``apply``) and the full loop (MRAC, sensors), flat
  ground and the 10 m and 20 m 128 x 128 heightfields;
- MuJoCo: ``mj_step(model, data, nstep=1000)`` (MuJoCo's loop in C, one thread) on
  ``python/bench/xk1.xml`` (the same robot, checked by ``python/bench/fidelity.py``: the
  0.2 N m pulse within 1 % of the twin's planar model), on its plane and on a 10 m
  128 x 128 heightfield (``terrains/uneven.csv``: the twin's 10 m bench field is another
  realisation of the same statistics), with the same torque sine on the pitch motor.

``--twin`` may be given more than once (two builds side by side, each repetition running
every one of them); each twin row is then labelled with its binary's path. Besides the
median, the best repetition is printed: on a machine whose speed comes and goes, the
fastest repetition is the least disturbed one.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def heightfield_xml() -> str:
    """The MJCF with its plane replaced by the 10 m, 128 x 128 field of terrains/uneven.csv."""
    xml = (ROOT / "python/bench/xk1.xml").read_text()
    hfield = ('<asset><hfield name="uneven" nrow="128" ncol="128" size="5 5 1 0.1"/></asset>\n'
              "  <worldbody>")
    xml = xml.replace("<worldbody>", hfield, 1)
    return xml.replace(
        '<geom name="ground" type="plane" size="50 50 0.1"',
        '<geom name="ground" type="hfield" hfield="uneven"', 1)


def load(heightfield: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    if not heightfield:
        model = mujoco.MjModel.from_xml_path(str(ROOT / "python/bench/xk1.xml"))
        data = mujoco.MjData(model)
        return model, data
    model = mujoco.MjModel.from_xml_string(heightfield_xml())
    h = np.loadtxt(ROOT / "terrains/uneven.csv", delimiter=",")
    lo, hi = float(h.min()), float(h.max())
    model.hfield_size[0][2] = hi - lo
    model.hfield_data[:] = ((h - lo) / (hi - lo)).ravel()
    model.geom("ground").pos[2] = lo
    data = mujoco.MjData(model)
    # Start 3 m back on the field, resting above its highest point.
    data.qpos[0] = -3.0
    data.qpos[2] = hi + 0.15 + 0.01
    mujoco.mj_forward(model, data)
    return model, data


def mujoco_rate(heightfield: bool, seconds: float) -> float:
    model, data = load(heightfield)
    pitch = model.actuator("pitch").id
    n = int(round(seconds / model.opt.timestep))
    chunk = 1000
    t0 = time.perf_counter()
    for k in range(0, n, chunk):
        # The twin's bare-step schedule, held over each chunk of 1000 steps (1 s).
        data.ctrl[pitch] = -0.2 * np.sin(np.pi * k * model.opt.timestep)
        mujoco.mj_step(model, data, nstep=chunk)
    return n / (time.perf_counter() - t0)


def twin_rates(twin: str, seconds: float) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "bench.json"
        subprocess.run([twin, "bench", "--only", "rapier", "--runs", "1", "--seconds",
                        str(seconds), "--no-pso", "--json", str(out)],
                       check=True, capture_output=True)
        rows = json.loads(out.read_text())["rows"]
    return {f"twin {r['plant']}, {r['mode']}": r["steps_per_sec"] for r in rows}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--twin", action="append",
                   help="a twin binary (default target/release/twin); may be repeated")
    a = p.parse_args()
    twins = a.twin or [str(ROOT / "target/release/twin")]
    samples: dict[str, list[float]] = {}
    for _ in range(a.repeats):
        for twin in twins:
            for name, rate in twin_rates(twin, a.seconds).items():
                label = name if len(twins) == 1 else f"{name} [{twin}]"
                samples.setdefault(label, []).append(rate)
        for name, hf in [("MuJoCo flat, mj_step nstep=1000", False),
                         ("MuJoCo heightfield 128x128 10m, mj_step nstep=1000", True)]:
            samples.setdefault(name, []).append(mujoco_rate(hf, a.seconds))
    print(f"MuJoCo {mujoco.__version__}; {a.repeats} interleaved repetitions of {a.seconds} s; "
          "median (range), steps/s")
    print("| what | median steps/s | best | range |\n|---|---|---|---|")
    for name, v in samples.items():
        print(f"| {name} | {statistics.median(v) / 1e3:.1f}k | {max(v) / 1e3:.1f}k | "
              f"{min(v) / 1e3:.1f}k-{max(v) / 1e3:.1f}k |")


if __name__ == "__main__":
    main()
