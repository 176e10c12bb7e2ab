"""Is `python/bench/xk1.xml` the twin's robot? The 0.2 N m pulse (`assets/scenarios/
open_loop_pulse.toml`: 0.2 N m of pitch torque for 1 s, then none for 2 s, from rest) on
MuJoCo against the twin's exact planar model (run by hand; the README reports the figures).

    python python/bench/fidelity.py [--twin target/release/twin] [--dt-secs 0.001]

From the repository's root, with ``pip install mujoco numpy``. The planar model is the
twin's closed-form rolling model with the bundled robot's drivetrain (armature, viscous and
Coulomb friction), run by `twin run ... --set plant="planar"` at dt 1 ms; MuJoCo steps the
MJCF at its own timestep. Compared over the 3 s: the distance rolled, the shell's pitch rate
and the pendulum's absolute angle, each as the largest difference relative to the planar
model's largest value. Exit 0 when all three are within 1 %, 1 otherwise.

A motor on MuJoCo's pitch hinge (shell -> yoke) turns the yoke and pendulum by +u and the
shell by -u; the twin's pitch torque acts on the shell, so MuJoCo is driven with -u.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
TOLERANCE = 0.01


def planar(twin: str) -> dict[str, np.ndarray]:
    with tempfile.TemporaryDirectory() as d:
        subprocess.run(
            [twin, "run", str(ROOT / "assets/scenarios/open_loop_pulse.toml"), "--quiet",
             "--out", d, "--set", 'plant="planar"', "--set", "expect=[]"],
            check=True, capture_output=True)
        rows = list(csv.DictReader(open(Path(d) / "timeseries.csv")))
    col = lambda k: np.array([float(r[k]) for r in rows])
    return {"t": col("t_secs"), "x": col("x_m"), "rate": col("shell_rate_pitch_rad_per_sec"),
            "alpha": col("pendulum_pitch_rad")}


def mujoco_run(dt: float) -> dict[str, np.ndarray]:
    model = mujoco.MjModel.from_xml_path(str(ROOT / "python/bench/xk1.xml"))
    model.opt.timestep = dt
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    shell = model.body("shell").id
    pend = model.body("pendulum").id
    pitch = model.actuator("pitch").id
    t, x, rate, alpha = [], [], [], []
    steps = int(round(3.0 / dt))
    for k in range(steps + 1):
        now = k * dt
        # The pendulum's absolute pitch angle from the arm, shell centre to bob, in the world
        # x-z plane (positive about +y: the bob swinging back, -x).
        arm = data.xipos[pend] - data.xipos[shell]
        t.append(now)
        x.append(data.xpos[shell][0])
        w_world = data.xmat[shell].reshape(3, 3) @ data.qvel[3:6]
        rate.append(w_world[1])
        alpha.append(np.arctan2(-arm[0], -arm[2]))
        if k == steps:
            break
        data.ctrl[pitch] = -0.2 if now < 1.0 - 1e-12 else 0.0
        mujoco.mj_step(model, data)
    return {"t": np.array(t), "x": np.array(x) - x[0], "rate": np.array(rate),
            "alpha": np.array(alpha)}


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--twin", default=str(ROOT / "target/release/twin"))
    p.add_argument("--dt-secs", type=float, default=0.001)
    a = p.parse_args()
    ref = planar(a.twin)
    ref["x"] = ref["x"] - ref["x"][0]
    mj = mujoco_run(a.dt_secs)
    ok = True
    print(f"MuJoCo {mujoco.__version__}, {ROOT / 'python/bench/xk1.xml'} at dt {a.dt_secs} s "
          "against the twin's planar model at 1 ms")
    print("| quantity | planar max | MuJoCo max | largest difference, % of the planar max |")
    print("|---|---|---|---|")
    for key, name in [("x", "distance (m)"), ("rate", "shell pitch rate (rad/s)"),
                      ("alpha", "pendulum angle (rad)")]:
        mj_on = np.interp(ref["t"], mj["t"], mj[key])
        scale = np.max(np.abs(ref[key]))
        diff = np.max(np.abs(mj_on - ref[key])) / scale
        ok &= diff <= TOLERANCE
        print(f"| {name} | {scale:.5f} | {np.max(np.abs(mj[key])):.5f} | {100 * diff:.3f} |")
    print(f"final distance: planar {ref['x'][-1]:.5f} m, MuJoCo {mj['x'][-1]:.5f} m")
    print("within 1 %" if ok else "NOT within 1 %")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
