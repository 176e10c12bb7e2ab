"""A PID on the pitch motor speed, in Python, run in the twin's loop: the torque from the
motor-speed error (rev/s), its integral and the pendulum's swing rate (a damping term the
speed loop alone lacks). Its Table V error on ``table5_smooth.toml`` at 50, 100 and 150 rps
is printed (the README states it).

Run it::

    python python/examples/pid.py            # from the repository's root
"""

from __future__ import annotations

import math


class MotorSpeedPid:
    """``u = kp e + ki ∫e dt - kd_swing α̇`` with ``e = n* - n`` (rev/s), the torque clamped
    at ``torque_limit_nm`` and the integral frozen while it is (anti-windup)."""

    def __init__(self, gear_ratio: float, torque_limit_nm: float, kp: float = 0.01,
                 ki: float = 0.004, kd_swing: float = 0.1):
        self.gear_ratio = gear_ratio
        self.limit = torque_limit_nm
        self.kp, self.ki, self.kd_swing = kp, ki, kd_swing
        self.integral = 0.0
        self.saturated = False

    def update(self, m, r, dt):
        target_rps = r.shell_rate_rad_per_sec[0] * self.gear_ratio / (2.0 * math.pi)
        e = target_rps - m.motor_speed_rps[0]
        swing = m.pendulum_attitude_rate_rad_per_sec[0]
        u = self.kp * e + self.ki * (self.integral + e * dt) - self.kd_swing * swing
        self.saturated = abs(u) > self.limit
        if not self.saturated:
            self.integral += e * dt
        return max(-self.limit, min(self.limit, u)), 0.0

    def reset(self):
        self.integral = 0.0
        self.saturated = False

    def signals(self):
        return {"pid_integral": self.integral}


def table5_error(rps: float, **gains) -> float:
    import sphere_twin

    scenario = "assets/scenarios/table5_smooth.toml"
    set_point = {"reference.pitch_motor_rps": [[0.0, rps]]}
    probe = sphere_twin.Sim(scenario, set_point)
    pid = MotorSpeedPid(probe.gear_ratio, probe.motor_limits[0], **gains)
    sim = sphere_twin.Sim(scenario, set_point, controller=pid, axes=["pitch"])
    while not sim.done:
        sim.step(1000)
    return sim.summary()["metrics"]["motor_speed_error_pct"]


if __name__ == "__main__":
    for rps in (50.0, 100.0, 150.0):
        print(f"PID on the motor speed, {rps:.0f} rps: Table V error {table5_error(rps):.2f} %")
