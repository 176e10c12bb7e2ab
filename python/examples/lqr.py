"""The twin's LQR, written in Python: ``u = K (x_ref - x)`` on the pitch subsystem, saturated
at the motor limits as the twin's controllers are. With ``K`` from ``twin design lqr
--json`` it reproduces the Rust LQR's run of ``table5_smooth.toml`` bit for bit
(``python/tests/test_controller.py``).

Run it::

    python python/examples/lqr.py            # from the repository's root
"""

from __future__ import annotations

import json
import subprocess
import sys


def saturate(torque_nm: float, motor_speed_rps: float, torque_limit_nm: float,
             speed_limit_rps: float) -> tuple[float, bool]:
    """The twin's motor limits (``ctrl::MotorLimits::saturate``): the torque clamped to the
    limit, and cut when the motor is at its speed limit and the torque would speed it up."""
    if torque_nm != torque_nm or torque_nm in (float("inf"), float("-inf")):
        return 0.0, True
    t = min(max(torque_nm, -torque_limit_nm), torque_limit_nm)
    if abs(motor_speed_rps) >= speed_limit_rps and t * motor_speed_rps > 0.0:
        t = 0.0
    return t, t != torque_nm


class Lqr:
    """State feedback on the pitch subsystem ``[shell angle, shell rate, pendulum angle,
    pendulum rate]`` reconstructed from the encoder and the gyro, as the twin's controllers
    reconstruct it."""

    def __init__(self, k, torque_limit_nm: float, speed_limit_rps: float):
        self.k = [float(v) for v in k]
        self.limits = (torque_limit_nm, speed_limit_rps)
        self.saturated = False

    def update(self, m, r, dt):
        shell, rate = m.shell_angle_rad[0], m.shell_rate_rad_per_sec[0]
        x = (shell, rate, shell - m.encoder_rad[0], rate - m.encoder_rate_rad_per_sec[0])
        x_ref = (r.shell_angle_rad[0], r.shell_rate_rad_per_sec[0], r.lean_rad[0], 0.0)
        u = 0.0
        for k, a, b in zip(self.k, x_ref, x):
            u += k * (a - b)
        t, self.saturated = saturate(u, m.motor_speed_rps[0], *self.limits)
        return t, 0.0

    def reset(self):
        self.saturated = False


def design_k(twin: str = "target/release/twin") -> list[float]:
    """The pitch LQR's gain from ``twin design lqr --json``."""
    out = subprocess.run([twin, "design", "lqr", "--json"], check=True, capture_output=True,
                         text=True).stdout
    return json.loads(out)["k"]


if __name__ == "__main__":
    import sphere_twin

    scenario = "assets/scenarios/table5_smooth.toml"
    twin = sys.argv[1] if len(sys.argv) > 1 else "target/release/twin"
    probe = sphere_twin.Sim(scenario)
    sim = sphere_twin.Sim(scenario, controller=Lqr(design_k(twin), *probe.motor_limits),
                          axes=["pitch"])
    while not sim.done:
        sim.step(1000)
    m = sim.summary()["metrics"]
    print(f"Python LQR on {scenario}: motor-speed error {m['motor_speed_error_pct']:.3f} %")
