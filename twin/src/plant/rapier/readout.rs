//! What the Rapier twin reads out of its world: the gimbal's state and inertia, the
//! pendulum's angles, the heading, the contact's velocity and force, the bodies' poses and
//! the energy.

use super::*;

impl RapierPlant {
    /// Velocity of the shell's material point at the contact (`c - r n`, n the last contact
    /// normal; the lowest point before any contact), m/s: zero when rolling without slip.
    pub fn contact_point_velocity(&self) -> [f64; 3] {
        let b = &self.world.bodies[self.shell];
        let v = b.linvel()
            + b.angvel()
                .cross(-self.contact_normal * self.params.shell.radius_m);
        [v.x, v.y, v.z]
    }

    /// The world transform of each body, `world_from_body` as (translation, quaternion
    /// `[x, y, z, w]`), for recording: shell, yoke, pendulum.
    pub fn poses(&self) -> [([f64; 3], [f64; 4]); 3] {
        [self.shell, self.yoke, self.pendulum].map(|h| {
            let pose = self.world.bodies[h].position();
            let t = pose.translation;
            let q = pose.rotation;
            ([t.x, t.y, t.z], [q.x, q.y, q.z, q.w])
        })
    }

    /// The shell's angular rate about the gimbal's own axes `[pitch, roll]`, rad/s: about the
    /// axle (the shell's y) and about the yoke's roll axis, as a gyro on the robot sees it
    /// (on level, straight runs these are the world's y and x components).
    pub(super) fn shell_axis_rates(pose: &GimbalPose, u: &GimbalVelocity) -> [f64; 2] {
        let w = u.angular_rad_per_sec;
        [w.dot(pose.pitch_axis), w.dot(pose.roll_axis)]
    }

    /// True motor speeds, rev/s: the gear ratio times each joint's rate (the shell relative
    /// to the pendulum).
    pub(super) fn motor_speed_rps(&self) -> [f64; 2] {
        let (_, u) = self.gimbal();
        self.motor_speed_of(&u)
    }

    pub(super) fn motor_speed_of(&self, u: &GimbalVelocity) -> [f64; 2] {
        joint_rates(u).map(|x| self.params.motor.gear_ratio * x / TAU)
    }

    /// Normal contact force of the last step, N.
    pub fn normal_force_n(&self) -> f64 {
        self.normal_force_n
    }

    /// Rapier's generalised acceleration `a` solves `M a = F - C u - dt K a`: with the step's
    /// applied force F (the compensation included) its implicit term is
    /// `M a - (F - C u)`, which should cancel the compensation.
    pub(super) fn check_implicit_coriolis(
        &mut self,
        pose: &GimbalPose,
        u: &GimbalVelocity,
        applied: &Generalised,
    ) {
        let mi = self.gimbal_inertia();
        let Some(mb) = self.world.multibody_joints.get_multibody(self.robot) else {
            return;
        };
        let acc = mb.generalized_acceleration();
        if acc.len() != 8 {
            return;
        }
        let a = nalgebra::SVector::<f64, 8>::from_iterator(acc.iter().copied());
        let mut m_a = mass_matrix(&mi, pose) * a;
        let mut rhs = (*applied - coriolis(&mi, pose, u)).to_array();
        // Rapier's implicit joint damping (the viscous friction's implicit half): `+ dt D a`
        // on the left, `- D u` on the right.
        let (d, dt) = (
            implicit_joint_damping(&self.params),
            self.world.integration_parameters.dt,
        );
        for (k, rate) in [(6, u.pitch_rad_per_sec), (7, u.roll_rad_per_sec)] {
            m_a[k] += dt * d * a[k];
            rhs[k] -= d * rate;
        }
        let comp = self.last_compensation.to_array();
        let (mut diff, mut size) = (0.0_f64, 0.0_f64);
        for k in 0..8 {
            let implicit = m_a[k] - rhs[k];
            diff = diff.max((implicit + comp[k]).abs());
            size = size.max(comp[k].abs());
        }
        if size > 1e-9 {
            self.implicit_mismatch = self.implicit_mismatch.max(diff / size);
        }
    }

    /// Rapier's step leaves the rigid bodies of a multibody with the velocities of the step's
    /// start (it copies the multibody's generalised velocity into them at the beginning of the
    /// next step): set them from the new generalised velocity and the link Jacobians (computed
    /// at the new configuration), so everything read after a step is of the same instant.
    pub(super) fn sync_body_velocities(&mut self) {
        let world = &mut self.world;
        let Some(mb) = world.multibody_joints.get_multibody(self.robot) else {
            return;
        };
        let gv = mb.generalized_velocity();
        for link in mb.links() {
            let vel = mb.body_jacobian(link.link_id()) * gv;
            if let Some(b) = world.bodies.get_mut(link.rigid_body_handle()) {
                b.set_linvel(dvec(vel[0], vel[1], vel[2]), false);
                b.set_angvel(dvec(vel[3], vel[4], vel[5]), false);
            }
        }
    }

    /// The gimbal's pose and generalised velocity now: the end of the last step's, or read
    /// from the bodies when something changed the world since.
    pub(super) fn gimbal(&self) -> (GimbalPose, GimbalVelocity) {
        self.gimbal_now.unwrap_or_else(|| self.gimbal_state())
    }

    /// The gimbal's pose and generalised velocity (Rapier's coordinates) from the bodies.
    pub(super) fn gimbal_state(&self) -> (GimbalPose, GimbalVelocity) {
        let bodies = &self.world.bodies;
        let (shell, yoke, pend) = (
            &bodies[self.shell],
            &bodies[self.yoke],
            &bodies[self.pendulum],
        );
        let pose = GimbalPose {
            pitch_axis: *shell.rotation() * Vector::Y,
            roll_axis: *yoke.rotation() * Vector::X,
            arm_m: pend.center_of_mass() - shell.center_of_mass(),
        };
        let (ws, wy, wp) = (shell.angvel(), yoke.angvel(), pend.angvel());
        let u = GimbalVelocity {
            linear_m_per_sec: shell.linvel(),
            angular_rad_per_sec: ws,
            pitch_rad_per_sec: (wy - ws).dot(pose.pitch_axis),
            roll_rad_per_sec: (wp - wy).dot(pose.roll_axis),
        };
        (pose, u)
    }

    pub(super) fn gimbal_inertia(&self) -> GimbalInertia {
        let p = &self.params;
        GimbalInertia {
            shell_kg: (1.0 - YOKE_MASS_FRACTION) * p.shell.mass_kg,
            shell_kg_m2: p.shell.inertia_kg_m2,
            yoke_kg: YOKE_MASS_FRACTION * p.shell.mass_kg,
            yoke_kg_m2: YOKE_INERTIA_FRACTION * p.pendulum.inertia_kg_m2,
            pendulum_kg: p.pendulum.mass_kg,
            pendulum_kg_m2: p.pendulum.inertia_kg_m2,
            armature_kg_m2: p.motor.armature_kg_m2(),
        }
    }

    /// The pendulum's absolute angles and rates from its orientation and angular velocity.
    pub(super) fn pendulum_angles(&self) -> ([f64; 2], [f64; 2]) {
        let b = &self.world.bodies[self.pendulum];
        let (forward, axle) = self.heading_frame();
        let down = *b.rotation() * dvec(0.0, 0.0, -1.0);
        let beta = down.dot(axle).clamp(-1.0, 1.0).asin();
        let alpha = (-down.dot(forward)).atan2(-down.z);
        let w = b.angvel();
        let e_r = forward * alpha.cos() - Vector::Z * alpha.sin();
        ([alpha, beta], [w.dot(axle), w.dot(e_r)])
    }

    /// The robot's heading frame: unit vectors along the ground plane, forward (square to
    /// the axle) and along the axle's horizontal projection (left).
    pub(super) fn heading_frame(&self) -> (Vector, Vector) {
        let a = *self.world.bodies[self.shell].rotation() * Vector::Y;
        let h = dvec(a.x, a.y, 0.0);
        // The axle is never vertical while the ball rolls on it (the pendulum keeps it
        // within the steering range of horizontal); fall back to world y if it were.
        let axle = if h.length() > 1e-9 {
            h.normalize()
        } else {
            Vector::Y
        };
        (axle.cross(Vector::Z), axle)
    }

    /// The steering joint's angle, shell relative to pendulum about the yoke's x axis, rad.
    pub(super) fn steering_joint_angle(&self) -> f64 {
        let yoke = self.world.bodies[self.yoke].rotation();
        let pend = self.world.bodies[self.pendulum].rotation();
        let rel = yoke.inverse() * *pend;
        -2.0 * rel.x.atan2(rel.w)
    }

    /// Mechanical energy (zero hanging at rest on the start height), J, evaluated half a step
    /// back, where Rapier's velocities belong: its symplectic Euler updates the velocities,
    /// then moves the positions with the new ones, so after a step the velocities are those
    /// of `t - dt/2`. The configuration is moved back to `t - dt/2` with those velocities
    /// ([`momentum::advance`]) and the kinetic and potential energy taken there.
    /// Read at `t` instead, the energy of a free swing oscillates by ±1 % at dt = 1 ms.
    pub(super) fn kinetic_potential_energy(&self, pose: &GimbalPose, u: &GimbalVelocity) -> f64 {
        let g = self.params.environment.gravity_m_s2;
        let half_dt = 0.5 * self.world.integration_parameters.dt;
        let mid = advance(pose, u, -half_dt);
        let m = self.gimbal_inertia();
        let centre_z =
            self.world.bodies[self.shell].center_of_mass().z - u.linear_m_per_sec.z * half_dt;
        let potential =
            g * ((m.shell_kg + m.yoke_kg) * centre_z + m.pendulum_kg * (centre_z + mid.arm_m.z));
        let p = &self.params;
        let rest = p.shell.mass_kg * g * self.start_height_m
            + p.pendulum.mass_kg * g * (self.start_height_m - p.pendulum.length_m);
        kinetic_energy(&m, &mid, u) + potential - rest
    }
}

/// The joint rates in the motors' convention (the shell relative to the pendulum), rad/s:
/// Rapier's joint coordinates turn the child against the parent, hence the sign.
pub(super) fn joint_rates(u: &GimbalVelocity) -> [f64; 2] {
    [-u.pitch_rad_per_sec, -u.roll_rad_per_sec]
}

pub(super) fn quat_of(q: &Rotation) -> [f64; 4] {
    [q.x, q.y, q.z, q.w]
}
