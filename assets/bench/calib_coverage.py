"""Are `twin fit`'s intervals honest? Its 95 % intervals' coverage over noise seeds (issue 20's
"honest uncertainty" benchmark; run by hand, the README reports the figures).

    python3 assets/bench/calib_coverage.py [--seeds 20] [--first-seed 1] [--seconds 3]
        [--fit-dt-secs 0.00025] [--plant planar] [--warm-start planar] [--step-check]
        [--twin target/release/twin] [--out out/coverage] [--reuse]

From the repository's root, after `cargo build --release -p twin`; Python 3.11+, standard
library only. For each of the `--seeds` N seeds from `--first-seed` S (S..S+N-1; 1..N by
default, another S for a held-out set): `twin synth-log` makes a log of the bundled PRBS
(`assets/scenarios/sysid_prbs.toml`, cut to `--seconds`, on `--plant`, rolling resistance
0.03) on the true robot `assets/logs/xk1_truth.toml` at dt = 0.25 ms with that seed's sensor
noise and jitter; `twin fit` fits six fields to it from the bundled robot at `--fit-dt-secs`
with 0.5 s windows. Per parameter it prints how many of the N intervals hold the truth (with a
95 % Wilson interval on that fraction), the estimates' mean error, their spread (sample
standard deviation), the mean predicted standard error, and the ratio of the two (with an
approximate 95 % interval from the spread's own sampling error, 1.96 / sqrt(2 (N - 1))). The
issue's aims: coverage 85-99 %, ratio 0.7-1.4. Where the fits' standard errors differ from
seed to seed, the spread estimates their root mean square, not their mean (each estimate's
variance is its own standard error squared, and the sample variance averages those), so the
tables also give the RMS standard error over the spread; the mean is the benchmark's ratio.
Where the estimates are biased (the contact twin's at 1 ms, by its step), the spread leaves
the bias out while an interval widened by the step error holds it: the last column is the
RMS standard error over the estimates' RMS error about the truth.
The same for the cluster-robust intervals (`robust_ci95`, the windows as clusters) in a
second table, and with `--step-check` (each fit again at half its step) a third for the
intervals widened by the step error (`ci95_with_step_error`), a fourth for the values
extrapolated to a vanishing step with the classical interval moved onto them, and the mean
error of the extrapolated values. `--warm-start` is passed to `twin fit` (for `--plant rapier`): with
`--plant rapier --warm-start planar` and the default fit step (the log's own, where the
contact twin's model is exact to the noise) it checks the classical intervals on the contact
twin; with `--fit-dt-secs 0.001 --step-check` those widened by the 1 ms step's error. Writes
`coverage.json` into `--out`. `--reuse` makes no logs and runs no fits: it reads the reports
an earlier run left in `--out` (run with the same other arguments) and prints the tables
again.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PARAMS = [
    "pendulum.mass_kg",
    "motor.coulomb_friction_nm",
    "motor.viscous_friction_nm_per_rad_per_sec",
    "terrain.rolling_resistance",
    "sensors.gyro_bias_rad_per_sec",
    "motor.command_delay_secs",
]
ROLLING_RESISTANCE = 0.03


def truth_values() -> dict[str, float]:
    """The true robot's values of PARAMS, read from its file (the ground's from the scenario)."""
    robot = tomllib.loads((ROOT / "assets/logs/xk1_truth.toml").read_text())
    out = {}
    for name in PARAMS:
        if name == "terrain.rolling_resistance":
            out[name] = ROLLING_RESISTANCE
            continue
        section, key = name.split(".", 1)
        out[name] = float(robot[section][key])
    return out


def scenario_text(seconds: float, plant: str) -> str:
    """The bundled PRBS scenario, cut to `seconds`, on `plant`, with the ground's C_rr."""
    text = (ROOT / "assets/scenarios/sysid_prbs.toml").read_text()
    for old, new in [('plant = "rapier"', f'plant = "{plant}"'),
                     ("duration_secs = 20.0", f"duration_secs = {seconds}"),
                     ("rolling_resistance = 0.0", f"rolling_resistance = {ROLLING_RESISTANCE}")]:
        if old not in text:
            raise SystemExit(f"calib_coverage: sysid_prbs.toml no longer holds `{old}`")
        text = text.replace(old, new, 1)
    return text


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k / n."""
    z = 1.96
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # At k = 0 or n one end is 0 or 1 exactly; rounding must not put it a hair outside.
    return max(0.0, centre - half), min(1.0, centre + half)


def coverage_table(runs: list[dict], truth: dict[str, float], interval: str, std_error: str,
                   title: str, value: str = "value") -> list[dict]:
    """Prints and returns, per parameter, the coverage of the reports' `interval` and their
    `std_error` against the spread of the estimates `value`."""
    # A report can lack an interval: `--step-check` widens none where its half-step fit did
    # not converge. Those runs are left out of this table, and the table says how many.
    withheld = sum(any(p[interval] is None for p in r["params"]) for r in runs)
    runs = [r for r in runs if all(p[interval] is not None for p in r["params"])]
    n = len(runs)
    half = 1.96 / math.sqrt(2 * (n - 1))
    print(f"\n{title}" + (f" ({withheld} runs without this interval left out)" if withheld else ""))
    print("| parameter | truth | covered | coverage (95 % interval) | mean error | spread | "
          "mean std error | std error / spread (95 % interval) | RMS std error / spread | "
          "RMS std error / RMS error |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for name in PARAMS:
        ps = [next(p for p in r["params"] if p["name"] == name) for r in runs]
        t = truth[name]
        covered = sum(p[interval][0] <= t <= p[interval][1] for p in ps)
        lo, hi = wilson(covered, n)
        values = [p[value] for p in ps]
        spread = statistics.stdev(values)
        predicted = statistics.fmean(p[std_error] for p in ps)
        rms = math.sqrt(statistics.fmean(p[std_error] ** 2 for p in ps))
        # The estimates' RMS error about the truth: the spread and the mean error (a step's
        # bias) together.
        rmse = math.sqrt(statistics.fmean((v - t) ** 2 for v in values))
        ratio = predicted / spread
        ratio_ci = [ratio / (1 + half), ratio / max(1 - half, 1e-9)]
        mean_error = statistics.fmean(values) - t
        rows.append({"name": name, "truth": t, "covered": covered, "n": n,
                     "coverage_ci95": [lo, hi], "mean_error": mean_error, "spread": spread,
                     "mean_std_error": predicted, "ratio": ratio, "ratio_ci95": ratio_ci,
                     "rms_std_error": rms, "rms_ratio": rms / spread, "rms_error": rmse,
                     "rms_over_rms_error": rms / rmse})
        print(f"| `{name}` | {t:.6g} | {covered}/{n} | {100 * covered / n:.0f} % "
              f"({100 * lo:.0f}-{100 * hi:.0f} %) | {mean_error:+.3g} | {spread:.3g} | "
              f"{predicted:.3g} | {ratio:.2f} ({ratio_ci[0]:.2f}-{ratio_ci[1]:.2f}) | "
              f"{rms / spread:.2f} | {rms / rmse:.2f} |")
    return rows


def fit_once(a: argparse.Namespace, scenario: Path, log_dir: Path, seed: int) -> None:
    """Makes seed `seed`'s log in `log_dir` and fits it (the report in `log_dir/fit`)."""
    subprocess.run([a.twin, "synth-log", str(scenario), "--truth",
                    str(ROOT / "assets/logs/xk1_truth.toml"), "--seed", str(seed),
                    "--out", str(log_dir), "--name", "log",
                    "--jitter-secs", str(a.jitter_secs)],
                   check=True, capture_output=True)
    fit = subprocess.run([a.twin, "fit", str(log_dir / "log.toml"), "--plant", a.plant,
                          "--dt-secs", str(a.fit_dt_secs), "--window-secs", "0.5",
                          "--max-iterations", "400", "--params", ",".join(PARAMS),
                          "--start", "terrain.rolling_resistance=0",
                          "--out", str(log_dir / "fit")]
                         + (["--warm-start", a.warm_start] if a.warm_start else [])
                         + (["--step-check"] if a.step_check else []),
                         capture_output=True, text=True)
    if not (log_dir / "fit/report.json").exists():
        raise SystemExit(f"calib_coverage: seed {seed}: no report ({fit.stderr.strip()})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--fit-dt-secs", type=float, default=0.00025)
    ap.add_argument("--plant", default="planar")
    ap.add_argument("--warm-start", default=None)
    ap.add_argument("--step-check", action="store_true")
    ap.add_argument("--jitter-secs", type=float, default=0.00025)
    ap.add_argument("--twin", default=str(ROOT / "target/release/twin"))
    ap.add_argument("--out", default=str(ROOT / "out/coverage"))
    ap.add_argument("--reuse", action="store_true")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    scenario = out / "prbs.toml"
    if not a.reuse:
        scenario.write_text(scenario_text(a.seconds, a.plant))
    truth = truth_values()
    runs = []
    for seed in range(a.first_seed, a.first_seed + a.seeds):
        log_dir = out / f"seed{seed}"
        report_path = log_dir / "fit/report.json"
        if a.reuse:
            if not report_path.exists():
                raise SystemExit(f"calib_coverage: --reuse: no report {report_path} (run "
                                 "without --reuse first)")
        else:
            fit_once(a, scenario, log_dir, seed)
        report = json.loads(report_path.read_text())
        runs.append(report)
        print(f"seed {seed}: {report['status']}, {report['iterations']} steps, "
              f"residual variance {report['residual_variance']:.3f}, "
              f"{report['wall_secs']:.1f} s", flush=True)

    n = len(runs)
    print(f"\n{n} seeds ({a.first_seed}-{a.first_seed + n - 1}), {a.seconds} s logs on "
          f"`{a.plant}`, truth at dt = 0.25 ms, fitted at dt = {a.fit_dt_secs * 1e3:g} ms; "
          f"not converged: "
          f"{sum(r['status'] != 'converged' for r in runs)}")
    rows = coverage_table(runs, truth, "ci95", "std_error", "classical intervals, s² (JᵀJ)⁻¹")
    robust_rows = coverage_table(runs, truth, "robust_ci95", "robust_std_error",
                                 "cluster-robust intervals, the windows as clusters")
    widened_rows, extrapolated_rows = [], []
    if a.step_check:
        for r in runs:
            for p in r["params"]:
                w = p["ci95_with_step_error"]
                p["widened_std_error"] = (w[1] - w[0]) / (2 * 1.96) if w else math.nan
        widened_rows = coverage_table(runs, truth, "ci95_with_step_error", "widened_std_error",
                                      "classical intervals widened by the step error "
                                      "(--step-check)")
        # The extrapolated values with the classical interval moved onto them (round 25:
        # the 1 ms contact fit's own spread is then about its standard error, and the
        # extrapolation takes out most of the step's bias).
        moved = [r for r in runs if all(p["extrapolated"] is not None for p in r["params"])]
        for r in moved:
            for p in r["params"]:
                h = (p["ci95"][1] - p["ci95"][0]) / 2
                p["ci95_extrapolated"] = [p["extrapolated"] - h, p["extrapolated"] + h]
        extrapolated_rows = coverage_table(moved, truth, "ci95_extrapolated", "std_error",
                                           "extrapolated values (--step-check) with the "
                                           "classical interval moved onto them",
                                           value="extrapolated")
        print("\nextrapolated to a vanishing step: mean error (relative), spread")
        for name in PARAMS:
            xs = [x for r in runs
                  if (x := next(p for p in r["params"] if p["name"] == name)["extrapolated"])
                  is not None]
            t = truth[name]
            print(f"  {name}: {(statistics.fmean(xs) - t) / t:+.3%}, "
                  f"{statistics.stdev(xs) / t:.3%}")
    summary = {"seeds": n, "first_seed": a.first_seed, "seconds": a.seconds, "plant": a.plant,
               "fit_dt_secs": a.fit_dt_secs, "truth_dt_secs": 0.00025,
               "residual_variance": [r["residual_variance"] for r in runs],
               "status": [r["status"] for r in runs], "params": rows,
               "robust": robust_rows, "widened": widened_rows,
               "extrapolated": extrapolated_rows}
    tmp = out / "coverage.json.tmp"
    tmp.write_text(json.dumps(summary, indent=1))
    tmp.replace(out / "coverage.json")


if __name__ == "__main__":
    main()
