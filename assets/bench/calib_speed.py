"""How fast is `twin fit`? Issue 20's speed benchmark (run by hand, the README reports the
figures).

    python3 assets/bench/calib_speed.py [--repeats 3] [--twin target/release/twin]
        [--out out/calib_speed] [--plant rapier] [--only-four]

From the repository's root, after `cargo build --release -p twin`; Python 3.11+, standard
library only, Linux (peak memory from `wait4`). Logs of the bundled PRBS
(`assets/scenarios/sysid_prbs.toml` on the planar plant, rolling resistance 0.03, cut to
5, 10 and 20 s) on the true robot `assets/logs/xk1_truth.toml` at dt = 0.25 ms, sampled at
1 kHz, fitted from the bundled robot at dt = 1 ms with 0.5 s windows:

1. The issue's case: four fields (pendulum mass, Coulomb and viscous friction, C_rr; the gyro
   bias and the delay fixed at the truth) of the 20 s log, to convergence, `--repeats` times:
   wall seconds (the issue's aim: under 60 s on the 2-core machine), steps, each value's
   error against the truth, and the plant steps simulated (`plant_steps` in the report:
   the fit's cost in simulation, the same on every run, where the wall time moves by a
   fifth with the machine's load).
2. The cost against the log's length and the threads: the six fields, `--max-iterations 10`
   (the window states' first fit included), with `RAYON_NUM_THREADS` 1 and 2: wall seconds,
   peak memory.

With `--plant rapier` the logs are made on the contact twin and fitted on it, first on the
planar plant (`--warm-start planar`, `--max-iterations 150`): the README's contact speed
case. `--only-four` skips part 2. Writes `speed.json` into `--out`.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from calib_coverage import PARAMS, ROOT, scenario_text, truth_values  # noqa: E402

FOUR = PARAMS[:4]


def run_measured(cmd: list[str], env: dict[str, str]) -> tuple[float, float, int, str]:
    """Runs `cmd` and waits for it with `wait4`: wall seconds, peak memory (MB), exit code,
    stderr."""
    start = time.monotonic()
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert p.stderr is not None
    err = p.stderr.read().decode(errors="replace")
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.monotonic() - start
    return wall, usage.ru_maxrss / 1024.0, p.returncode, err


def synth(twin: str, out: Path, seconds: float, plant: str) -> Path:
    """A log of the PRBS cut to `seconds` on `plant`; returns its sidecar."""
    scenario = out / f"prbs_{seconds:g}s.toml"
    scenario.write_text(scenario_text(seconds, plant))
    log_dir = out / f"log_{seconds:g}s"
    subprocess.run([twin, "synth-log", str(scenario), "--truth",
                    str(ROOT / "assets/logs/xk1_truth.toml"), "--out", str(log_dir),
                    "--name", "log"], check=True, capture_output=True)
    return log_dir / "log.toml"


def fit_cmd(twin: str, log: Path, out: Path, params: list[str], extra: list[str],
            plant: str) -> list[str]:
    plant_args = ["--warm-start", "planar"] if plant == "rapier" else ["--plant", plant]
    return [twin, "fit", str(log), *plant_args, "--dt-secs", "0.001",
            "--window-secs", "0.5", "--params", ",".join(params),
            "--start", "terrain.rolling_resistance=0", "--out", str(out), *extra]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--twin", default=str(ROOT / "target/release/twin"))
    ap.add_argument("--out", default=str(ROOT / "out/calib_speed"))
    ap.add_argument("--plant", choices=["planar", "rapier"], default="planar")
    ap.add_argument("--only-four", action="store_true")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    truth = truth_values()
    lengths = (20.0,) if a.only_four else (5.0, 10.0, 20.0)
    logs = {s: synth(a.twin, out, s, a.plant) for s in lengths}
    iterations = "150" if a.plant == "rapier" else "400"
    env = dict(os.environ)

    print("1. four fields of the 20 s log, to convergence (bias and delay fixed at the truth)")
    fix = [f"--fix={name}={truth[name]}" for name in PARAMS[4:]]
    four = []
    for k in range(a.repeats):
        fit_dir = out / f"four_{k}"
        wall, rss, code, err = run_measured(
            fit_cmd(a.twin, logs[20.0], fit_dir, FOUR, ["--max-iterations", iterations, *fix],
                    a.plant), env)
        report = json.loads((fit_dir / "report.json").read_text())
        errors = {p["name"]: p["value"] / truth[p["name"]] - 1.0 for p in report["params"]}
        worst = max(errors, key=lambda n: abs(errors[n]))
        warm = report.get("warm_start")
        steps = report["plant_steps"]
        four.append({"wall_secs": wall, "peak_mb": rss, "exit": code,
                     "status": report["status"], "iterations": report["iterations"],
                     "plant_steps": steps, "warm_start": warm, "relative_errors": errors})
        first = (f" (first stage {warm['wall_secs']:.1f} s, {warm['iterations']} steps)"
                 if warm else "")
        print(f"  run {k + 1}: {wall:.1f} s, {report['status']} in {report['iterations']} steps"
              f"{first}, peak {rss:.0f} MB; largest error {worst} {100 * errors[worst]:+.2f} %;"
              f" {steps['rapier'] / 1e6:.3f}M Rapier and {steps['analytic'] / 1e6:.2f}M analytic"
              " plant steps", flush=True)
        if code not in (0, 6):
            raise SystemExit(f"calib_speed: twin fit exited {code}: {err.strip()}")

    cost = []
    if not a.only_four:
        print("\n2. six fields, 10 steps, against the log's length and the threads")
        print("| log | 1 thread, s | 2 threads, s | 2 threads, peak MB |")
        print("|---|---|---|---|")
    for seconds, log in ({} if a.only_four else logs).items():
        row = {"seconds": seconds}
        for threads in (1, 2):
            e = dict(env, RAYON_NUM_THREADS=str(threads))
            fit_dir = out / f"cost_{seconds:g}s_{threads}"
            wall, rss, code, err = run_measured(
                fit_cmd(a.twin, log, fit_dir, PARAMS, ["--max-iterations", "10"], a.plant), e)
            if code not in (0, 6):
                raise SystemExit(f"calib_speed: twin fit exited {code}: {err.strip()}")
            row[f"wall_secs_{threads}"] = wall
            row[f"peak_mb_{threads}"] = rss
        cost.append(row)
        print(f"| {seconds:g} s | {row['wall_secs_1']:.2f} | {row['wall_secs_2']:.2f} | "
              f"{row['peak_mb_2']:.0f} |", flush=True)
    tmp = out / "speed.json.tmp"
    tmp.write_text(json.dumps({"plant": a.plant, "four_fields_20s": four, "cost": cost}, indent=1))
    tmp.replace(out / "speed.json")


if __name__ == "__main__":
    main()
