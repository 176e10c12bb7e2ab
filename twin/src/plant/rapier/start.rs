//! The start pose of the gimbal: the shell's rotation and the joints' angles that give an
//! asked-for pendulum lean and shell angles (`RapierPlant::new_at`).

use super::*;

/// The shell's angular velocity and the gimbal's joint angles and rates that give a
/// [`PlantState`] exactly as [`RapierPlant`]'s `true_state` reads it back (shell rotated by
/// `R_x(φ) R_y(θ)`, so its heading frame is the world's): the pendulum's angles in the
/// heading frame, the shell's rates about its pitch axis, the yoke's roll axis and world z,
/// the pendulum's rates about the horizontal axle and its swing plane.
#[derive(Debug, Clone, Copy)]
pub(super) struct GimbalStart {
    pub(super) pitch_joint_rad: f64,
    pub(super) roll_joint_rad: f64,
    pub(super) shell_rad_per_sec: Vector,
    pub(super) pitch_joint_rate: f64,
    pub(super) roll_joint_rate: f64,
}

impl GimbalStart {
    pub(super) fn solve(s: &PlantState) -> Self {
        let [
            theta,
            theta_dot,
            alpha,
            alpha_dot,
            phi,
            phi_dot,
            beta,
            beta_dot,
        ] = s.generalised;
        // The pendulum's down direction in the (world-aligned) heading frame, seen from the
        // tilted shell: `R_x(-φ) d = R_y(α') R_x(q7) (0, 0, -1)`, α' = θ + q6.
        let d = dvec(
            -alpha.sin() * beta.cos(),
            beta.sin(),
            -alpha.cos() * beta.cos(),
        );
        let e = Rotation::from_axis_angle(Vector::X, -phi) * d;
        let roll_joint_rad = e.y.clamp(-1.0, 1.0).asin();
        let pitch_abs = (-e.x).atan2(-e.z);
        let tilt = Rotation::from_axis_angle(Vector::X, phi);
        let a_p = tilt * Vector::Y;
        let a_r = tilt * (Rotation::from_axis_angle(Vector::Y, pitch_abs) * Vector::X);
        // The shell's rate: ω·a_p = θ̇, ω·a_r = φ̇, ω·z = ψ̇.
        let m = nalgebra::Matrix3::new(a_p.x, a_p.y, a_p.z, a_r.x, a_r.y, a_r.z, 0.0, 0.0, 1.0);
        let rhs = nalgebra::Vector3::new(theta_dot, phi_dot, s.yaw_rate_rad_per_sec);
        let w = m.lu().solve(&rhs).unwrap_or(rhs);
        let omega = dvec(w[0], w[1], w[2]);
        // The pendulum's rate ω + q̇6 a_p + q̇7 a_r about the horizontal axle (y) and about
        // e_r = x cos α - z sin α.
        let e_r = dvec(alpha.cos(), 0.0, -alpha.sin());
        let m2 = nalgebra::Matrix2::new(a_p.y, a_r.y, a_p.dot(e_r), a_r.dot(e_r));
        let rhs2 = nalgebra::Vector2::new(alpha_dot - omega.y, beta_dot - omega.dot(e_r));
        let q = m2.lu().solve(&rhs2).unwrap_or(rhs2);
        Self {
            pitch_joint_rad: pitch_abs - theta,
            roll_joint_rad,
            shell_rad_per_sec: omega,
            pitch_joint_rate: q[0],
            roll_joint_rate: q[1],
        }
    }
}
