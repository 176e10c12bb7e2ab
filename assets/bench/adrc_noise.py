#!/usr/bin/env python3
"""Where PSO-ADRC's immunity to feedback interference comes from, measured (run by hand).

    python3 assets/bench/adrc_noise.py [TWIN] [GAINS_DIR]

TWIN defaults to target/release/twin, GAINS_DIR to assets/gains. Runs Table V's smooth
condition at 100 rps for 5 s with 1 rad/s of uniform interference on the shell-rate
feedback, over the test set's seeds 101-105, for: LQR and MRAC (tuned), the tuned PSO-ADRC,
and the tuned PSO-ADRC with its ESO replaced by the bandwidth form (3w, 3w^2, w^3) for
several observer bandwidths w (everything else as tuned). Prints the motor-speed error and
variance, mean over the seeds. If the variance does not grow with w, the ESO's filtering is
not what keeps the noise out; the ADRC feeds back the shell angle (the integrated gyro),
which averages white interference, while LQR and MRAC feed back the rate itself.
"""
import json
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

TWIN = sys.argv[1] if len(sys.argv) > 1 else "target/release/twin"
GAINS = Path(sys.argv[2] if len(sys.argv) > 2 else "assets/gains")
SCENARIO = "assets/scenarios/table5_smooth.toml"
SEEDS = [101, 102, 103, 104, 105]


def run(sets):
    out = []
    for seed in SEEDS:
        with tempfile.TemporaryDirectory() as d:
            args = [TWIN, "run", SCENARIO, "--quiet", "--out", d,
                    "--set", f"seed={seed}", "--set", "expect=[]",
                    "--set", "loss_of_control.allowed=true",
                    "--set", "sensors.interference_rad_per_sec=1.0"]
            for s in sets:
                args += ["--set", s]
            subprocess.run(args, check=True, capture_output=True)
            m = json.loads(Path(d, "summary.json").read_text())
            out.append((m["metrics"]["motor_speed_error_pct"],
                        m["metrics"]["motor_speed_variance_rps2"],
                        m["loss_of_control"] is not None))
    n = len(out)
    return (sum(o[0] for o in out) / n, sum(o[1] for o in out) / n, sum(o[2] for o in out))


def gains(kind):
    c = tomllib.loads((GAINS / f"{kind}.toml").read_text())["controller"]
    return [f"controller.{k}={json.dumps(v)}" for k, v in c.items()]


print(f"| controller | error % | variance rps² | lost of {len(SEEDS)} |\n|---|---|---|---|")
for kind in ["lqr", "mrac", "pso_adrc"]:
    e, v, lost = run(gains(kind))
    print(f"| {kind} (tuned) | {e:.2f} | {v:.2f} | {lost} |")
tuned = tomllib.loads((GAINS / "pso_adrc.toml").read_text())["controller"]
r, b0 = tuned["params"][0], tuned["params"][1]
for w in [10.0, 30.0, 100.0, 300.0]:
    params = [r, b0, 3 * w, 3 * w * w, w ** 3]
    sets = [s for s in gains("pso_adrc") if not s.startswith("controller.params=")]
    sets.append(f"controller.params={json.dumps(params)}")
    e, v, lost = run(sets)
    print(f"| pso_adrc, ESO bandwidth {w:g} rad/s | {e:.2f} | {v:.2f} | {lost} |")
