//! The robot's true state ([`TrueState`]): what a plant reports each step, what the
//! sensors read and what the recorders write. It sits below `plant`, `sensors` and
//! `record`, so that none of them needs another to name it.

/// The true state of the robot, in the world frame (x forward, y left, z up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrueState {
    /// Simulated time, s.
    pub t_secs: f64,
    /// Shell centre, m.
    pub position_m: [f64; 3],
    /// Shell centre velocity, m/s.
    pub velocity_m_per_sec: [f64; 3],
    /// Shell rolling angles `[θ, φ]`, integrated from `shell_rate_rad_per_sec`, rad.
    pub shell_angle_rad: [f64; 2],
    /// Shell angular velocity about the pitch axle and the roll axis `[θ̇, φ̇]`, rad/s (the
    /// Rapier twin: about the shell's axle and the yoke's roll axis, as an on-board gyro
    /// reads it; the analytic plants' axles stay along world y and x).
    pub shell_rate_rad_per_sec: [f64; 2],
    /// Shell angular velocity about world z, rad/s (zero in the analytic models).
    pub shell_yaw_rate_rad_per_sec: f64,
    /// Pendulum angles from the vertical `[α, β]`, rad: α about the axle, β the sideways
    /// lean about the robot's forward direction (the Rapier twin: in the frame of the axle's
    /// heading, so a turned robot's lean is still β).
    pub pendulum_rad: [f64; 2],
    /// The steering joint's angle, the shell relative to the pendulum about the roll axis
    /// (what the roll encoder reads), rad. The Rapier twin limits it to the robot file's
    /// `pendulum.steering_range_rad`.
    pub steering_joint_rad: f64,
    /// The robot's heading: the direction in the ground plane square to the drive axle
    /// (forward for a positive pitch rate), rad, as an on-board compass reads it; defined at
    /// rest too (the analytic plants: 0, their axle stays along world y).
    pub axle_heading_rad: f64,
    /// Pendulum angle rates `[α̇, β̇]`, rad/s.
    pub pendulum_rate_rad_per_sec: [f64; 2],
    /// Torques applied during the last step (after the motor limits), N m.
    pub applied_torque_nm: [f64; 2],
    /// Motor speeds (true), rev/s.
    pub motor_speed_rps: [f64; 2],
    /// Speed of the shell's material point at the contact relative to the ground, m/s (0 in
    /// the analytic models, which roll without slip by construction).
    pub slip_m_per_sec: f64,
    /// Orientation of the shell, `world_from_shell` as a unit quaternion `[x, y, z, w]`
    /// (analytic plants: `R_x(φ) R_y(θ)`, for display; the isotropic shell's dynamics do not
    /// depend on it).
    pub world_from_shell_xyzw: [f64; 4],
    /// Orientation of the pendulum, `world_from_pendulum` `[x, y, z, w]` (`R_y(α) R_x(β)` in
    /// the analytic plants).
    pub world_from_pendulum_xyzw: [f64; 4],
    /// Ground contact: unit normal (ground to shell), world frame.
    pub contact_normal: [f64; 3],
    /// Ground contact: normal force, N.
    pub contact_normal_force_n: f64,
    /// Total mechanical energy, J (kinetic + potential, zero hanging at rest on the start
    /// height).
    pub energy_j: f64,
}

impl TrueState {
    /// Ground speed of the shell centre, m/s.
    pub fn speed_m_per_sec(&self) -> f64 {
        let [vx, vy, _] = self.velocity_m_per_sec;
        vx.hypot(vy)
    }

    /// Direction of travel in the ground plane (`atan2(vy, vx)`), rad; 0 when at rest.
    pub fn heading_rad(&self) -> f64 {
        let [vx, vy, _] = self.velocity_m_per_sec;
        if vx.hypot(vy) < 1e-9 {
            0.0
        } else {
            vy.atan2(vx)
        }
    }
}
