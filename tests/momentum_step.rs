//! The gimbal kinematics behind the momentum-form correction (`twin::plant::rapier::momentum`), against
//! independent computations on random poses and velocities:
//! - the generalised momentum is the gradient of the kinetic energy in the velocities;
//! - `Ṁ u - Γ` (finite differences of the momentum along the motion, minus Γ) is the
//!   Coriolis and centripetal force `Σ J_iᵀ W_i J̇_i u` built from the bodies' accelerations,
//!   and the closed-form `Ṁ u` equals the finite difference;
//! - the correction impulse is of second order in dt.

use rand::Rng;
use rapier3d_f64::math::{Rotation, Vector};
use sphere_twin_tests::rng;
use twin::plant::rapier::momentum::{
    Generalised, GimbalInertia, GimbalPose, GimbalVelocity, advance, configuration_force,
    correction_impulse, kinetic_energy, momentum, momentum_rate,
};

const INERTIA: GimbalInertia = GimbalInertia {
    shell_kg: 0.6,
    shell_kg_m2: 0.009,
    yoke_kg: 0.05,
    yoke_kg_m2: 2e-4,
    pendulum_kg: 0.51,
    pendulum_kg_m2: 0.0017,
    // The motors' armature: a diagonal, configuration-independent term of M.
    armature_kg_m2: 1e-3,
};

fn unit(rng: &mut impl Rng) -> Vector {
    Vector::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize()
}

/// A pose from a random yoke orientation and roll angle: pitch axis = yoke y, roll axis =
/// yoke x, the arm 0.1 m along the rolled pendulum's -z.
fn random_pose(rng: &mut impl Rng) -> GimbalPose {
    let yoke = Rotation::from_scaled_axis(unit(rng) * rng.random_range(0.0..3.0));
    let roll = Rotation::from_axis_angle(Vector::X, rng.random_range(-1.0..1.0));
    GimbalPose {
        pitch_axis: yoke * Vector::Y,
        roll_axis: yoke * Vector::X,
        arm_m: yoke * (roll * Vector::new(0.0, 0.0, -0.1)),
    }
}

fn random_velocity(rng: &mut impl Rng) -> GimbalVelocity {
    GimbalVelocity {
        linear_m_per_sec: unit(rng) * rng.random_range(0.0..2.0),
        angular_rad_per_sec: unit(rng) * rng.random_range(0.0..8.0),
        pitch_rad_per_sec: rng.random_range(-8.0..8.0),
        roll_rad_per_sec: rng.random_range(-8.0..8.0),
    }
}

fn as_array(g: &Generalised) -> [f64; 8] {
    [
        g.linear.x,
        g.linear.y,
        g.linear.z,
        g.angular.x,
        g.angular.y,
        g.angular.z,
        g.pitch,
        g.roll,
    ]
}

fn with_component(u: &GimbalVelocity, k: usize, delta: f64) -> GimbalVelocity {
    let mut v = *u;
    match k {
        0..3 => v.linear_m_per_sec[k] += delta,
        3..6 => v.angular_rad_per_sec[k - 3] += delta,
        6 => v.pitch_rad_per_sec += delta,
        _ => v.roll_rad_per_sec += delta,
    }
    v
}

fn close(a: &[f64; 8], b: &[f64; 8], tol: f64) -> bool {
    let scale = b.iter().fold(1e-3_f64, |m, x| m.max(x.abs()));
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * scale)
}

#[test]
fn momentum_is_the_velocity_gradient_of_kinetic_energy() {
    let mut rng = rng(3);
    for _ in 0..50 {
        let (pose, u) = (random_pose(&mut rng), random_velocity(&mut rng));
        let h = 1e-6;
        let mut grad = [0.0; 8];
        for (k, g) in grad.iter_mut().enumerate() {
            *g = (kinetic_energy(&INERTIA, &pose, &with_component(&u, k, h))
                - kinetic_energy(&INERTIA, &pose, &with_component(&u, k, -h)))
                / (2.0 * h);
        }
        let p = as_array(&momentum(&INERTIA, &pose, &u));
        assert!(close(&p, &grad, 1e-7), "M u {p:?} vs ∂T/∂u {grad:?}");
        // And T = ½ uᵀ M u.
        let t = kinetic_energy(&INERTIA, &pose, &u);
        let u_arr = as_array(&Generalised {
            linear: u.linear_m_per_sec,
            angular: u.angular_rad_per_sec,
            pitch: u.pitch_rad_per_sec,
            roll: u.roll_rad_per_sec,
        });
        let half_upu: f64 = 0.5 * p.iter().zip(&u_arr).map(|(a, b)| a * b).sum::<f64>();
        assert!((t - half_upu).abs() < 1e-12 * t.max(1.0));
    }
}

/// `Σ J_iᵀ W_i J̇_i u` from the bodies' velocity-product accelerations (the accelerations the
/// bodies have when every generalised acceleration is zero).
fn coriolis_from_accelerations(pose: &GimbalPose, u: &GimbalVelocity) -> [f64; 8] {
    let m = INERTIA;
    let (a_p, a_r, r) = (pose.pitch_axis, pose.roll_axis, pose.arm_m);
    let w = u.angular_rad_per_sec;
    let w_yoke = w + a_p * u.pitch_rad_per_sec;
    let w_pend = w_yoke + a_r * u.roll_rad_per_sec;
    // Axes carried by their bodies: the pitch axis by the shell, the roll axis by the yoke.
    let alpha_yoke = w.cross(a_p) * u.pitch_rad_per_sec;
    let alpha_pend = alpha_yoke + w_yoke.cross(a_r) * u.roll_rad_per_sec;
    let acc_pend = alpha_pend.cross(r) + w_pend.cross(w_pend.cross(r));
    // Jᵀ of the wrenches (m a, I α).
    let f_pend = acc_pend * m.pendulum_kg;
    let t_yoke = alpha_yoke * m.yoke_kg_m2;
    let t_pend = alpha_pend * m.pendulum_kg_m2 + r.cross(f_pend);
    as_array(&Generalised {
        linear: f_pend,
        angular: t_yoke + t_pend,
        pitch: a_p.dot(t_yoke + t_pend),
        roll: a_r.dot(t_pend),
    })
}

#[test]
fn m_dot_u_minus_gamma_is_the_coriolis_force() {
    let mut rng = rng(4);
    for _ in 0..50 {
        let (pose, u) = (random_pose(&mut rng), random_velocity(&mut rng));
        let h = 1e-5;
        let m_dot_u = (momentum(&INERTIA, &advance(&pose, &u, h), &u)
            - momentum(&INERTIA, &advance(&pose, &u, -h), &u))
            * (0.5 / h);
        let c = as_array(&(m_dot_u - configuration_force(&INERTIA, &pose, &u)));
        let expected = coriolis_from_accelerations(&pose, &u);
        assert!(
            close(&c, &expected, 1e-6),
            "Ṁu - Γ {c:?} vs Σ Jᵀ W J̇ u {expected:?}"
        );
        // The closed-form Ṁu the twin steps with, against the finite difference.
        let analytic = as_array(&momentum_rate(&INERTIA, &pose, &u));
        assert!(
            close(&analytic, &as_array(&m_dot_u), 1e-6),
            "Ṁu {analytic:?} vs finite difference {:?}",
            as_array(&m_dot_u)
        );
    }
}

#[test]
fn correction_impulse_is_second_order_in_dt() {
    let mut rng = rng(6);
    for _ in 0..20 {
        let (pose, u) = (random_pose(&mut rng), random_velocity(&mut rng));
        let accel = random_velocity(&mut rng);
        let size = |dt: f64| {
            let before = GimbalVelocity {
                linear_m_per_sec: u.linear_m_per_sec - accel.linear_m_per_sec * dt,
                angular_rad_per_sec: u.angular_rad_per_sec - accel.angular_rad_per_sec * dt,
                pitch_rad_per_sec: u.pitch_rad_per_sec - accel.pitch_rad_per_sec * dt,
                roll_rad_per_sec: u.roll_rad_per_sec - accel.roll_rad_per_sec * dt,
            };
            let previous = advance(&pose, &u, -dt);
            let g = as_array(&correction_impulse(
                &INERTIA, &previous, &pose, &u, &before, dt,
            ));
            g.iter().map(|x| x * x).sum::<f64>().sqrt()
        };
        let (coarse, fine) = (size(1e-3), size(5e-4));
        assert!(coarse > 0.0);
        let ratio = coarse / fine;
        assert!(
            (ratio - 4.0).abs() < 0.2,
            "halving dt should quarter the impulse: ratio {ratio}"
        );
    }
}
