//! A variational (momentum-form) correction for Rapier's multibody step.
//!
//! Rapier integrates a multibody by semi-implicit Euler in velocity form,
//! `M(q_n) (u_{n+1} - u_n) = dt (Q - C(q_n, u_n) u_n)`, then moves the positions with
//! `u_{n+1}`. With a configuration-dependent mass matrix that scheme is not symplectic: a free
//! swing of the XK-I loses 0.28 % of its energy in 5 s at dt = 1 ms, exactly as the same
//! scheme does on the planar model (`tests/rapier_twin.rs` checks both). Symplectic Euler in
//! momentum form conserves it:
//!
//! ```text
//! M(q_n) u_{n+1} = M(q_{n-1}) u_n + dt (Q + Γ(q_n, u_{n+1})),   Γ = Ṁ u - C u
//! ```
//!
//! (`M(q_{n-1}) u_n` is the momentum the last step ended with). The two differ by the
//! generalised impulse
//!
//! ```text
//! ΔP = [M(q_{n-1}) - M(q_n)] u_n + dt Ṁ(q_n, u_n) u_n + dt [Γ(q_n, u_{n+1}) - Γ(q_n, u_n)],
//! ```
//!
//! of order dt², which [`correction_impulse`] computes from the gimbal's kinematics and the
//! twin applies as body torques and forces during the step, so the contact solve sees it.
//! The last term is estimated with the step before (`Γ(q_n, u_n) - Γ(q_n, u_{n-1})`), which
//! leaves an O(dt³) error per step. [`implicit_coriolis_compensation`] removes the other
//! difference from the scheme above: Rapier takes its Coriolis term linearly implicit.
//!
//! Coordinates are Rapier's: the shell's linear and angular velocity in the world frame
//! (the free root), then the pitch and roll joint rates.
//!
//! Limitation, measured: out of the plane the scheme is not exactly variational. The root's
//! orientation is a Lie group (its world-frame angular velocity is not the derivative of
//! coordinates) and rolling in 3D is a nonholonomic constraint. A 5 s free swing at
//! dt = 1 ms keeps its energy to 0.03 % in the plane (α0 = 0.3 rad; Rapier alone: -0.36 %),
//! 0.05 % from (α0, β0) = (0.3, 0.3) rad (-0.47 %) and 0.19 % from (0.6, 0.4) rad
//! (-1.03 %), the last two still first order in dt. The same correction on the free-floating
//! gimbal (no contact, integrated outside Rapier) keeps a 3D tumble to 0.03 % (0.87 %
//! uncorrected), so most of what is left comes with the rolling contact.

use rapier3d_f64::math::{Rotation, Vector};

/// Masses and inertias of the three bodies (all inertias isotropic).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GimbalInertia {
    /// Shell mass, kg.
    pub shell_kg: f64,
    /// Shell inertia, kg m².
    pub shell_kg_m2: f64,
    /// Yoke mass (at the shell's centre), kg.
    pub yoke_kg: f64,
    /// Yoke inertia, kg m².
    pub yoke_kg_m2: f64,
    /// Pendulum mass, kg.
    pub pendulum_kg: f64,
    /// Pendulum inertia about its centre of mass, kg m².
    pub pendulum_kg_m2: f64,
    /// The motors' armature on each joint (Rapier's per-DoF `armature`), kg m².
    pub armature_kg_m2: f64,
}

/// The configuration, as far as the kinetic energy depends on it (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GimbalPose {
    /// The pitch axis (the shell's axle).
    pub pitch_axis: Vector,
    /// The roll axis (the yoke's x).
    pub roll_axis: Vector,
    /// From the pivot (the shell's centre) to the pendulum's centre of mass, m.
    pub arm_m: Vector,
}

/// Generalised velocity in Rapier's coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GimbalVelocity {
    /// The shell's centre velocity, m/s.
    pub linear_m_per_sec: Vector,
    /// The shell's angular velocity, rad/s.
    pub angular_rad_per_sec: Vector,
    /// Pitch joint rate (yoke relative to shell), rad/s.
    pub pitch_rad_per_sec: f64,
    /// Roll joint rate (pendulum relative to yoke), rad/s.
    pub roll_rad_per_sec: f64,
}

/// A generalised force or impulse in the same coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Generalised {
    /// On the root's translation.
    pub linear: Vector,
    /// On the root's rotation.
    pub angular: Vector,
    /// On the pitch joint.
    pub pitch: f64,
    /// On the roll joint.
    pub roll: f64,
}

impl std::ops::Add for Generalised {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
            pitch: self.pitch + o.pitch,
            roll: self.roll + o.roll,
        }
    }
}

impl std::ops::Sub for Generalised {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        self + o * -1.0
    }
}

impl std::ops::Mul<f64> for Generalised {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self {
            linear: self.linear * k,
            angular: self.angular * k,
            pitch: self.pitch * k,
            roll: self.roll * k,
        }
    }
}

/// The bodies' angular velocities (yoke, pendulum) and the pendulum's centre velocity.
fn twists(pose: &GimbalPose, u: &GimbalVelocity) -> (Vector, Vector, Vector) {
    let w_yoke = u.angular_rad_per_sec + pose.pitch_axis * u.pitch_rad_per_sec;
    let w_pend = w_yoke + pose.roll_axis * u.roll_rad_per_sec;
    let v_pend = u.linear_m_per_sec + w_pend.cross(pose.arm_m);
    (w_yoke, w_pend, v_pend)
}

/// Kinetic energy, J.
pub fn kinetic_energy(m: &GimbalInertia, pose: &GimbalPose, u: &GimbalVelocity) -> f64 {
    let (w_yoke, w_pend, v_pend) = twists(pose, u);
    0.5 * ((m.shell_kg + m.yoke_kg) * u.linear_m_per_sec.length_squared()
        + m.pendulum_kg * v_pend.length_squared()
        + m.shell_kg_m2 * u.angular_rad_per_sec.length_squared()
        + m.yoke_kg_m2 * w_yoke.length_squared()
        + m.pendulum_kg_m2 * w_pend.length_squared()
        + m.armature_kg_m2 * (u.pitch_rad_per_sec.powi(2) + u.roll_rad_per_sec.powi(2)))
}

/// Generalised momentum `M(q) u = ∂T/∂u`.
pub fn momentum(m: &GimbalInertia, pose: &GimbalPose, u: &GimbalVelocity) -> Generalised {
    let (w_yoke, w_pend, v_pend) = twists(pose, u);
    let p_pend = v_pend * m.pendulum_kg;
    let l_pend = w_pend * m.pendulum_kg_m2 + pose.arm_m.cross(p_pend);
    let l_yoke = w_yoke * m.yoke_kg_m2;
    Generalised {
        linear: u.linear_m_per_sec * (m.shell_kg + m.yoke_kg) + p_pend,
        angular: u.angular_rad_per_sec * m.shell_kg_m2 + l_yoke + l_pend,
        pitch: pose.pitch_axis.dot(l_yoke + l_pend) + m.armature_kg_m2 * u.pitch_rad_per_sec,
        roll: pose.roll_axis.dot(l_pend) + m.armature_kg_m2 * u.roll_rad_per_sec,
    }
}

/// `Ṁ(q, u) u`: how the momentum of the fixed velocity `u` changes as the configuration moves
/// with `u` (the pitch axis is carried by the shell, the roll axis by the yoke, the arm by the
/// pendulum).
pub fn momentum_rate(m: &GimbalInertia, pose: &GimbalPose, u: &GimbalVelocity) -> Generalised {
    let (w_yoke, w_pend, v_pend) = twists(pose, u);
    let (a_p, a_r, r) = (pose.pitch_axis, pose.roll_axis, pose.arm_m);
    let da_p = u.angular_rad_per_sec.cross(a_p);
    let da_r = w_yoke.cross(a_r);
    let dr = w_pend.cross(r);
    let dw_yoke = da_p * u.pitch_rad_per_sec;
    let dw_pend = dw_yoke + da_r * u.roll_rad_per_sec;
    let dv_pend = dw_pend.cross(r) + w_pend.cross(dr);
    let p_pend = v_pend * m.pendulum_kg;
    let dp_pend = dv_pend * m.pendulum_kg;
    let l_yoke = w_yoke * m.yoke_kg_m2;
    let l_pend = w_pend * m.pendulum_kg_m2 + r.cross(p_pend);
    let dl_yoke = dw_yoke * m.yoke_kg_m2;
    let dl_pend = dw_pend * m.pendulum_kg_m2 + dr.cross(p_pend) + r.cross(dp_pend);
    Generalised {
        linear: dp_pend,
        angular: dl_yoke + dl_pend,
        pitch: da_p.dot(l_yoke + l_pend) + a_p.dot(dl_yoke + dl_pend),
        roll: da_r.dot(l_pend) + a_r.dot(dl_pend),
    }
}

/// `Γ = d/dt(M u) - M u̇ - (Q - C u) = Σ_i J̇_iᵀ W_i J_i u`: what the momentum gains from the
/// configuration's motion at fixed velocity (`∂T/∂q` for true coordinates; the root's
/// world-frame velocities are not, so the root components are not zero).
pub fn configuration_force(
    m: &GimbalInertia,
    pose: &GimbalPose,
    u: &GimbalVelocity,
) -> Generalised {
    let (w_yoke, w_pend, v_pend) = twists(pose, u);
    let (a_p, a_r, r) = (pose.pitch_axis, pose.roll_axis, pose.arm_m);
    let w = u.angular_rad_per_sec;
    // The pitch axis is fixed in the shell, the roll axis in the yoke, the arm in the pendulum.
    let da_p = w.cross(a_p);
    let da_r = w_yoke.cross(a_r);
    let dr = w_pend.cross(r);
    let p_pend = v_pend * m.pendulum_kg;
    let l_pend = w_pend * m.pendulum_kg_m2;
    let l_yoke = w_yoke * m.yoke_kg_m2;
    Generalised {
        linear: Vector::ZERO,
        angular: dr.cross(p_pend),
        pitch: da_p.dot(l_yoke + l_pend) + (da_p.cross(r) + a_p.cross(dr)).dot(p_pend),
        roll: da_r.dot(l_pend) + (da_r.cross(r) + a_r.cross(dr)).dot(p_pend),
    }
}

/// The pose moved by `u` for time `dt` (negative: back), as Rapier moves it: the whole robot
/// turns at the root's angular velocity, then the pitch and roll joints turn.
pub fn advance(pose: &GimbalPose, u: &GimbalVelocity, dt: f64) -> GimbalPose {
    let root = Rotation::from_scaled_axis(u.angular_rad_per_sec * dt);
    let a_p = root * pose.pitch_axis;
    let pitch = Rotation::from_axis_angle(a_p, u.pitch_rad_per_sec * dt);
    let a_r = pitch * (root * pose.roll_axis);
    let roll = Rotation::from_axis_angle(a_r, u.roll_rad_per_sec * dt);
    GimbalPose {
        pitch_axis: a_p,
        roll_axis: a_r,
        arm_m: roll * (pitch * (root * pose.arm_m)),
    }
}

/// The correction's memory across steps, and the generalised force it asks for.
#[derive(Debug, Clone, Copy, Default)]
pub struct MomentumCorrection {
    /// Pose and velocity the last step started from.
    last: Option<(GimbalPose, GimbalVelocity)>,
}

impl MomentumCorrection {
    /// Forgets the history (after an impulse such as a push): the next step is uncorrected.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The generalised force, N or N m, to apply during the step that starts from
    /// `(pose, u)`, and remembers the step.
    pub fn force(
        &mut self,
        m: &GimbalInertia,
        pose: &GimbalPose,
        u: &GimbalVelocity,
        dt: f64,
    ) -> Generalised {
        let mut impulse = Generalised::default();
        if let Some((previous, u_before)) = self.last {
            impulse = correction_impulse(m, &previous, pose, u, &u_before, dt);
        }
        self.last = Some((*pose, *u));
        impulse * (1.0 / dt)
    }
}

/// The generalised impulse ΔP (module docs) that turns Rapier's velocity-form step from
/// `(pose, u)` into the momentum-form step: `previous` is the pose the last step started from,
/// `u_before` the velocity it started with.
pub fn correction_impulse(
    m: &GimbalInertia,
    previous: &GimbalPose,
    pose: &GimbalPose,
    u: &GimbalVelocity,
    u_before: &GimbalVelocity,
    dt: f64,
) -> Generalised {
    let carried = momentum(m, previous, u) - momentum(m, pose, u);
    let m_dot_u = momentum_rate(m, pose, u) * dt;
    let gamma_change =
        (configuration_force(m, pose, u) - configuration_force(m, pose, u_before)) * dt;
    carried + m_dot_u + gamma_change
}

impl GimbalVelocity {
    fn to_array(self) -> [f64; 8] {
        let (v, w) = (self.linear_m_per_sec, self.angular_rad_per_sec);
        [
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z,
            self.pitch_rad_per_sec,
            self.roll_rad_per_sec,
        ]
    }

    fn from_array(x: &[f64; 8]) -> Self {
        Self {
            linear_m_per_sec: Vector::new(x[0], x[1], x[2]),
            angular_rad_per_sec: Vector::new(x[3], x[4], x[5]),
            pitch_rad_per_sec: x[6],
            roll_rad_per_sec: x[7],
        }
    }
}

impl Generalised {
    /// As `[linear, angular, pitch, roll]`, Rapier's order of the generalised coordinates.
    pub fn to_array(self) -> [f64; 8] {
        let (v, w) = (self.linear, self.angular);
        [v.x, v.y, v.z, w.x, w.y, w.z, self.pitch, self.roll]
    }
}

/// The Coriolis and centripetal force `C(q, u) u = Ṁ u - Γ`, the quadratic velocity term of
/// Rapier's multibody equations.
pub fn coriolis(m: &GimbalInertia, pose: &GimbalPose, u: &GimbalVelocity) -> Generalised {
    momentum_rate(m, pose, u) - configuration_force(m, pose, u)
}

/// The mass matrix `M(q)`, column k the momentum of the k-th unit velocity.
pub fn mass_matrix(m: &GimbalInertia, pose: &GimbalPose) -> nalgebra::SMatrix<f64, 8, 8> {
    let mut out = nalgebra::SMatrix::<f64, 8, 8>::zeros();
    for k in 0..8 {
        let mut e = [0.0; 8];
        e[k] = 1.0;
        let column = momentum(m, pose, &GimbalVelocity::from_array(&e)).to_array();
        out.set_column(k, &nalgebra::SVector::<f64, 8>::from(column));
    }
    out
}

/// Rapier takes the Coriolis term linearly implicit: it solves `(M + dt K) a = F - C u` for
/// the unconstrained acceleration, `K = ∂(C u)/∂u`, which is `C u` evaluated at `u + dt a`
/// rather than at `u`: an O(dt) change of the force, which matters once motors accelerate the
/// joints. This returns `dt K a` (with `a = M⁻¹ (F - C u)`, F the `applied` generalised force
/// without contacts), to be added to F so the step's Coriolis term is the explicit `C(u) u`
/// the momentum-form correction assumes. `C` is quadratic in u, so
/// `K w = C(u + w) - C(u) - C(w)` exactly. With joint damping `d` on both joints (Rapier's
/// implicit `(M + dt D) a = F - C u - D u`) the acceleration estimate takes it in too.
pub fn implicit_coriolis_compensation(
    m: &GimbalInertia,
    pose: &GimbalPose,
    u: &GimbalVelocity,
    applied: &Generalised,
    joint_damping: f64,
    dt: f64,
) -> Generalised {
    let cu = coriolis(m, pose, u);
    let mut rhs = nalgebra::SVector::<f64, 8>::from((*applied - cu).to_array());
    let mut mass = mass_matrix(m, pose);
    for (k, rate) in [(6, u.pitch_rad_per_sec), (7, u.roll_rad_per_sec)] {
        rhs[k] -= joint_damping * rate;
        mass[(k, k)] += dt * joint_damping;
    }
    let Some(chol) = mass.cholesky() else {
        return Generalised::default();
    };
    let w = chol.solve(&rhs) * dt;
    let w_arr: [f64; 8] = w.into();
    let u_arr = u.to_array();
    let u_plus_w = GimbalVelocity::from_array(&std::array::from_fn(|i| u_arr[i] + w_arr[i]));
    coriolis(m, pose, &u_plus_w) - cu - coriolis(m, pose, &GimbalVelocity::from_array(&w_arr))
}
