//! The full-contact twin in Rapier (f64): a dynamic shell with a ball collider, the pendulum
//! hung from the shell centre through a two-axis gimbal (pitch about the shell's axle, then
//! roll about the light yoke's x axis), as a multibody with exact joint constraints and
//! Rapier's default joint damping zeroed. The inner parts have no colliders.
//!
//! - Motors: each motor torque acts as an equal and opposite pair of torques (shell/yoke
//!   about the axle; yoke/pendulum about the roll axis), as the drivetrain delivers it
//!   ([`super::drivetrain`]: driver limit, torque-speed line). The rotors' reflected inertia
//!   is Rapier's per-DoF joint `armature`, the viscous friction half Rapier's (implicit)
//!   joint damping and half an explicit torque at the step's start rate (the trapezoidal
//!   rule: second order where all implicit is first), the Coulomb friction a joint torque:
//!   against the joint's motion; over a step in which its rate may reverse, the friction's
//!   exact mean or the torque that stops it (`reversal_torques`, from one or two copies of
//!   the world); on a joint at rest, the torque that holds it, predicted from the last step,
//!   within ±F (`RapierPlant::step`). With a Rapier motor capped at the friction the step is
//!   first order across a reversal (`tests/rapier_twin/step_order.rs`), and the switch to it
//!   at rest was a jump in the state (`tests/rapier_twin/stick_continuity.rs`).
//! - Mass: the shell's mass m1 and thin-shell inertia I1 are set explicitly (a ball
//!   collider's own inertia would be a solid sphere's); the yoke's small mass is taken out of
//!   the shell's, so the total mass and the centre of mass are the robot's.
//! - Rolling resistance (Rapier has none): a torque `-C_rr N r ω̂` on the shell, `N` the
//!   normal contact impulse of the previous step over dt, `ω̂ = ω / max(|ω|, ε)`; it only
//!   ever removes energy. Over a step it is the mean of the law at the step's start rate and
//!   at the rate extrapolated to its end from the last step (the trapezoidal rule; taken at
//!   the start alone it is first order in dt, 13x the error at 1 ms, `tests/rapier_twin/
//!   step_order.rs`).
//! - Integration (measured choices, see the constants): one Rapier solver iteration per
//!   step (its iterations are substeps that reuse a stale contact point and inject energy on
//!   a rolling ball: +10 % in a 5 s free swing at 2), a stiff contact
//!   ([`CONTACT_FREQUENCY_HZ`]), small allowed penetration, sleeping off, dt as given (1 ms
//!   by default).
//! - Rapier's multibody step is velocity-form semi-implicit Euler: a 5 s free swing loses
//!   0.28 % of its energy at 1 ms. [`momentum`] turns it into the momentum form
//!   with a generalised force each step (and cancels Rapier's linearly implicit Coriolis
//!   term), which keeps the swing's energy to 0.001 %.
//! - Rapier leaves a multibody's rigid bodies with the velocities of the step's start; the
//!   plant sets them from the new generalised velocity after each step, so every reading is
//!   of one instant. Symplectic Euler moves the positions with the step's end velocities, so
//!   its positions lead the velocities by half a step: the plant reads every position (the
//!   shell's centre and angles, the pendulum's angles, the steering joint) half a step back
//!   along its rate, and [`Plant::set_state`] puts the given positions half a step ahead, so
//!   a state reads back as set. Read at the step's end instead, the encoders' error is first
//!   order in dt (3-5x larger at 1 ms on the calibration's logs). This reading is exact for
//!   a torque held over each step: Rapier's step gives the step's impulse at once, which is
//!   the impulse over the step placed at its middle, and the trajectory of such kicks
//!   passes through the exact one at the step ends (the midpoint rule of `∫ (t - s) τ(s)
//!   ds`, exact for a torque constant over each step); a position-dependent force is taken
//!   at the position half a step ahead, the kick's own instant (Störmer-Verlet). (Round 25
//!   also took `dt²/8` times the acceleration off the reading, from a Taylor expansion about
//!   the kick: wrong wherever the torque steps, where it left an offset of `dt²/8` times the
//!   acceleration's change at each step of it; its gain on jittered logs came from where
//!   their command changes fell within the steps, below. Taken out in round 26: the 1 ms
//!   encoder error of `tests/rapier_twin/step_order.rs`'s torque steps with Coulomb friction
//!   went from 2.8e-6 to 9.5e-7 rad.) Where the torque changes within the step, the kick's
//!   first moment is off; `RapierPlant::step` moves it into the next step. That leaves the
//!   joint rates off by the moved moment over the one step between, and the positions at
//!   the end of the first of the two steps off by half a step times that (exact again from
//!   the second's end on): the joint angles there are read half a step back along the
//!   rates without it (round 27; at that one sample per command change the 1 ms encoder
//!   error of `tests/rapier_twin/step_order.rs`'s off-grid changes was 1.9e-6 to 3.0e-6
//!   rad, 0.4-0.7 of the encoders' noise, and is now 5e-8 to 2.8e-7 rad, that of the
//!   samples around it). The energy is read at the same instant.
//! - The terrain heightfield is built with `FIX_INTERNAL_EDGES`, rotated so its up axis is
//!   the world's z. The shell-terrain contact itself comes from [`terrain_contact`]
//!   (exact for a sphere, one manifold per contact), with contact recycling off, so an
//!   all-zero heightfield rolls exactly like flat ground.

mod ground;
pub mod momentum;
mod readout;
mod start;
mod step;
pub mod terrain_contact;

pub use ground::heightfield_collider;
use ground::*;
use start::GimbalStart;

use super::delay::DelayLine;
use super::drivetrain::Drivetrain;
use super::{
    Diverged, LivePerturbation, PerturbUnsupported, Plant, PlantKind, PlantState,
    ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC, TrueState,
};
use crate::robot::RobotParams;
use crate::terrain::{HeightGrid, Terrain};
use ctrl::{MotorLimits, MotorTorques};
use momentum::{
    Generalised, GimbalInertia, GimbalPose, GimbalVelocity, MomentumCorrection, advance, coriolis,
    implicit_coriolis_compensation, kinetic_energy, mass_matrix,
};
use rapier3d_f64::parry::query::{DefaultQueryDispatcher, QueryDispatcher};
use rapier3d_f64::parry::utils::Array2;
use rapier3d_f64::prelude::*;
use std::f64::consts::{FRAC_PI_2, TAU};
use terrain_contact::SphereTerrainDispatcher;

/// A joint slower than this (rad/s) is at rest: the gearbox's Coulomb friction holds it there
/// or lets it break away, its torque predicted from the last step; from twice this the step
/// is taken across a possible reversal, and in between the two torques are blended
/// (`RapierPlant::step`).
pub const STICK_RATE_RAD_PER_SEC: f64 = 1e-6;

/// The bound `1/I2 + 1/I1` on a joint's rate change per N m and second, 1/(kg m²): what
/// `RapierPlant::step` bounds a reversal within a step by, and the start value of the
/// measured `joint_inverse_inertia`.
pub(crate) fn joint_inverse_inertia_bound(p: &RobotParams) -> f64 {
    1.0 / p.pendulum.inertia_kg_m2 + 1.0 / p.shell.inertia_kg_m2
}

/// Natural frequency of the contact constraint's softness, Hz.
pub const CONTACT_FREQUENCY_HZ: f64 = 1000.0;
/// Fraction of the shell's mass m1 given to the light yoke between the two gimbal axes (it
/// sits at the shell's centre, so the total mass and the centre of mass stay exact).
pub const YOKE_MASS_FRACTION: f64 = 1e-3;
/// Fraction of the pendulum's inertia I2 given to the yoke (it turns with the pendulum's
/// pitch; this much is the only inertia the twin adds to the robot's).
pub const YOKE_INERTIA_FRACTION: f64 = 1e-4;

/// Initial state of the Rapier twin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RapierInit {
    /// Shell centre (x, y), m; the shell is set down on the terrain there, touching it (the
    /// lowest centre height with no penetration).
    pub position_xy_m: [f64; 2],
    /// Pendulum angles from the vertical `[α, β]` (the shell starts unrotated, so these are
    /// also the joint angles), rad. The robot starts at rest.
    pub pendulum_rad: [f64; 2],
}

/// The Rapier plant.
pub struct RapierPlant {
    world: PhysicsWorld,
    shell: RigidBodyHandle,
    /// The multibody the shell roots (shell, yoke, pendulum).
    robot: MultibodyIndex,
    yoke: RigidBodyHandle,
    pendulum: RigidBodyHandle,
    shell_collider: ColliderHandle,
    ground_collider: ColliderHandle,
    params: RobotParams,
    drivetrain: Drivetrain,
    torques_nm: [f64; 2],
    /// Rolling-resistance coefficient C_rr (dimensionless).
    rolling_resistance_coefficient: f64,
    normal_force_n: f64,
    shell_angle_rad: [f64; 2],
    t_secs: f64,
    start_height_m: f64,
    contact_normal: Vector,
    momentum_correction: bool,
    /// The momentum-form correction's memory of the last step.
    correction: MomentumCorrection,
    last_compensation: Generalised,
    check_implicit_term: bool,
    implicit_mismatch: f64,
    /// The terrain (with the current friction and C_rr), for [`Plant::set_state`].
    terrain: std::sync::Arc<Terrain>,
    /// The robot's command delay (None: none).
    delay: Option<DelayLine>,
    /// The gimbal's pose and velocity at the end of the last step (`None` after anything
    /// else changed the world): read once a step, not by each of `apply`, `step` and
    /// `true_state` again.
    gimbal_now: Option<(GimbalPose, GimbalVelocity)>,
    /// The shell's horizontal angular velocity at the last step's start and that step's
    /// length (None after a rebuild, a push or a perturbation), for the rolling resistance's
    /// trapezoidal rule.
    shell_rate_before: Option<(Vector, f64)>,
    /// The joints' rates (pitch, roll) at the last step's start, that step's length and its
    /// motor torques (None after a rebuild, a push or a perturbation), to predict a reversal
    /// of the Coulomb friction and the torque that holds a joint at rest.
    joint_rates_before: Option<([f64; 2], f64, [f64; 2])>,
    /// The next step's command changes ([`Plant::set_step_switches`]) as delivered torques:
    /// per joint `(fraction, before, after)`, N m; cleared by the step.
    step_switches: [Option<(f64, f64, f64)>; 2],
    /// The gearbox's Coulomb friction torques (pitch, roll) the last step applied, N m: the
    /// start of the next step's hold of a joint at rest (`RapierPlant::step`).
    coulomb_nm: [f64; 2],
    /// The share of each joint's torque (pitch, roll; the joint torques' sign) that the last
    /// step moved into this one, N m: the first moment of the last step's joint torque about
    /// its middle (`RapierPlant::step`).
    moment_pending_nm: [f64; 2],
    /// Each joint's rate change per N m and second (pitch, roll), 1/(kg m²), as the last step
    /// across a possible reversal measured it (contacts and coupling included); the bound
    /// `1/I2 + 1/I1` until one has.
    joint_inverse_inertia: [f64; 2],
    /// Steps in which a slipping joint reversed outside the bound that `step` places
    /// reversals within (zero is the design).
    missed_reversals: u64,
    /// Steps taken across a possible reversal (`reversal_torques`: one or two copies of the
    /// world, and their allocations).
    placed_reversals: u64,
    /// Of those, the steps tried plainly first, as a rate expected to stay on its side of
    /// zero, that crossed it (`reversal_torques`: the plant went back to its start).
    expected_wrongly: u64,
}

/// A copy that continues bit for bit: every Rapier set is cloned (bodies, colliders, joints,
/// the multibody, the broad and narrow phases with their contact manifolds and warm-start
/// impulses, the islands, the CCD state); the physics and collision pipelines, which
/// Rapier documents as workspace only, start fresh (`tests/python_api.rs` checks the
/// continuation).
impl Clone for RapierPlant {
    fn clone(&self) -> Self {
        let w = &self.world;
        let world = PhysicsWorld {
            gravity: w.gravity,
            integration_parameters: w.integration_parameters,
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: w.islands.clone(),
            broad_phase: w.broad_phase.clone(),
            narrow_phase: w.narrow_phase.clone(),
            bodies: w.bodies.clone(),
            colliders: w.colliders.clone(),
            impulse_joints: w.impulse_joints.clone(),
            multibody_joints: w.multibody_joints.clone(),
            soft_bodies: w.soft_bodies.clone(),
            ccd_solver: w.ccd_solver.clone(),
        };
        Self {
            world,
            shell: self.shell,
            robot: self.robot,
            yoke: self.yoke,
            pendulum: self.pendulum,
            shell_collider: self.shell_collider,
            ground_collider: self.ground_collider,
            params: self.params.clone(),
            drivetrain: self.drivetrain,
            torques_nm: self.torques_nm,
            rolling_resistance_coefficient: self.rolling_resistance_coefficient,
            normal_force_n: self.normal_force_n,
            shell_angle_rad: self.shell_angle_rad,
            t_secs: self.t_secs,
            start_height_m: self.start_height_m,
            contact_normal: self.contact_normal,
            momentum_correction: self.momentum_correction,
            correction: self.correction,
            last_compensation: self.last_compensation,
            check_implicit_term: self.check_implicit_term,
            implicit_mismatch: self.implicit_mismatch,
            terrain: self.terrain.clone(),
            delay: self.delay.clone(),
            gimbal_now: self.gimbal_now,
            shell_rate_before: self.shell_rate_before,
            joint_rates_before: self.joint_rates_before,
            step_switches: self.step_switches,
            coulomb_nm: self.coulomb_nm,
            moment_pending_nm: self.moment_pending_nm,
            joint_inverse_inertia: self.joint_inverse_inertia,
            missed_reversals: self.missed_reversals,
            placed_reversals: self.placed_reversals,
            expected_wrongly: self.expected_wrongly,
        }
    }
}

/// The implicit half of the gearbox's viscous friction, N m per rad/s: Rapier's joint
/// damping (the step adds the explicit half at the step's start rate).
fn implicit_joint_damping(p: &RobotParams) -> f64 {
    0.5 * p.motor.viscous_friction_nm_per_rad_per_sec
}

fn dvec(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x, y, z)
}

impl RapierPlant {
    /// Builds the twin on `terrain` with time step `dt_secs`.
    pub fn new(p: &RobotParams, terrain: &Terrain, init: RapierInit, dt_secs: f64) -> Self {
        let [alpha, beta] = init.pendulum_rad;
        let state = PlantState {
            generalised: [0.0, 0.0, alpha, 0.0, 0.0, 0.0, beta, 0.0],
            position_xy_m: init.position_xy_m,
            ..PlantState::default()
        };
        Self::new_at(p, terrain, &state, dt_secs)
    }

    /// Builds the twin on `terrain` in state `s` (see [`Plant::set_state`]): the shell set
    /// down at `s.position_xy_m` with its axle tilted by φ and turned by θ about it, the
    /// gimbal's joints at `α - θ` and `β - φ`, the shell spinning at `θ̇` about the axle, `φ̇`
    /// about x and the yaw rate about z, rolling without slip, the joints at `α̇ - θ̇` and
    /// `β̇ - φ̇`.
    pub fn new_at(p: &RobotParams, terrain: &Terrain, s: &PlantState, dt_secs: f64) -> Self {
        // The positions go in half a step ahead along their rates, where symplectic Euler
        // keeps them (module docs); the readings take them back.
        let mut ahead = *s;
        let half = 0.5 * dt_secs;
        for k in [0, 2, 4, 6] {
            ahead.generalised[k] += half * s.generalised[k + 1];
        }
        let v = GimbalStart::solve(s)
            .shell_rad_per_sec
            .cross(dvec(0.0, 0.0, p.shell.radius_m));
        ahead.position_xy_m[0] += half * v.x;
        ahead.position_xy_m[1] += half * v.y;
        let s = &ahead;
        let init = RapierInit {
            position_xy_m: s.position_xy_m,
            pendulum_rad: [s.generalised[2], s.generalised[6]],
        };
        let [theta, theta_dot, _, alpha_dot, phi, phi_dot, _, beta_dot] = s.generalised;
        let gimbal = GimbalStart::solve(s);
        let mut world = PhysicsWorld::new();
        // Exact sphere-on-heightfield contacts (one manifold per contact instead of one per
        // triangle under the ball); every other pair goes through Rapier's default.
        world.narrow_phase = NarrowPhase::with_query_dispatcher(
            SphereTerrainDispatcher.chain(DefaultQueryDispatcher),
        );
        world.gravity = dvec(0.0, 0.0, -p.environment.gravity_m_s2);
        let ip = &mut world.integration_parameters;
        ip.dt = dt_secs;
        // One solver iteration: Rapier's iterations are substeps that reuse the step's contact
        // geometry, and on a rolling ball that stale contact point injects energy (+17 % in a
        // 5 s free swing at 4 substeps, measured); one substep per step does not.
        ip.num_solver_iterations = 1;
        ip.num_internal_pgs_iterations = 1;
        // The ground's friction in the biased pass too (Rapier's default solves it only in
        // the relaxing pass, after the positions have moved): otherwise each step moves the
        // positions with velocities that lack the step's friction impulse, a lag of about
        // `dt²` times the acceleration the friction gives; at 1 ms the steering joint read
        // 1.1 dt² times its acceleration off (round 25: on the calibration's 3 s log
        // replayed on its true robot at 1 ms the encoders' residuals fell from 7.5e-6 and
        // 1.0e-5 rad to 4.7e-6 and 4.6e-6, their noise 4.4e-6).
        ip.friction_in_bias_pass = true;
        ip.normalized_allowed_linear_error = 1e-3;
        // Contact recycling (on by default) keeps a pair's contact points while its relative pose
        // moves less than a threshold: on a rolling ball the kept point rides up the shell and the
        // ball sinks 1-3 µm. Off, the heightfield contact equals the half-space one to 1e-15 m.
        ip.contact_recycling = false;
        // Stiff contact (1 kHz instead of 30/60 Hz): the default lets the ball sink 7e-5 m
        // and the pendulum's swing pumps that compliance.
        ip.contact_softness.natural_frequency = CONTACT_FREQUENCY_HZ;
        ip.static_contact_softness.natural_frequency = CONTACT_FREQUENCY_HZ;
        // Rapier's simplified friction: Coulomb friction plus a "twist" constraint against spin
        // about the contact normal, standing for the contact patch's spin friction (a real
        // shell touches over a patch, not a point). The open-loop validation cases are the
        // same with `FrictionModel::Coulomb` to the printed digits.
        ip.friction_model = FrictionModel::Simplified;
        let surface = terrain.surface();
        let r = p.shell.radius_m;
        let (ground_collider, centre_z) =
            insert_ground(&mut world, terrain, surface.friction, init.position_xy_m, r);
        let l = p.pendulum.length_m;
        let [x0, y0] = init.position_xy_m;
        let centre = dvec(x0, y0, centre_z);
        let shell_rotation = (Rotation::from_axis_angle(Vector::X, phi)
            * Rotation::from_axis_angle(Vector::Y, theta))
        .to_scaled_axis();
        let shell = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(centre)
                .rotation(shell_rotation)
                .can_sleep(false),
        );
        let shell_collider = world.colliders.insert_with_parent(
            ColliderBuilder::ball(r)
                .mass_properties(MassProperties::new(
                    Vector::ZERO,
                    (1.0 - YOKE_MASS_FRACTION) * p.shell.mass_kg,
                    Vector::splat(p.shell.inertia_kg_m2),
                ))
                .friction(surface.friction)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .restitution(0.0),
            shell,
            &mut world.bodies,
        );
        let yoke = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(centre)
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    YOKE_MASS_FRACTION * p.shell.mass_kg,
                    Vector::splat(YOKE_INERTIA_FRACTION * p.pendulum.inertia_kg_m2),
                ))
                .can_sleep(false),
        );
        let pendulum = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(centre - dvec(0.0, 0.0, l))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    p.pendulum.mass_kg,
                    Vector::splat(p.pendulum.inertia_kg_m2),
                ))
                .can_sleep(false),
        );
        // Pitch about the shell's axle (its local y) through its centre; roll about the
        // yoke's local x; the pendulum's centre of mass hangs l below the pivot.
        let pitch = RevoluteJointBuilder::new(Vector::Y)
            .local_anchor1(Vector::ZERO)
            .local_anchor2(Vector::ZERO);
        // The steering joint's end stops (the robot file's range).
        let range = p.pendulum.steering_range_rad;
        let roll = RevoluteJointBuilder::new(Vector::X)
            .local_anchor1(Vector::ZERO)
            .local_anchor2(dvec(0.0, 0.0, l))
            .limits([-range, range]);
        // (The gearbox's Coulomb friction is a joint torque of the step's, `step.rs`.)
        // Both joints join the shell's multibody; building it cannot fail for this tree of
        // three fresh bodies, so the multibody's index is a hard invariant from here on.
        let h2 = world
            .insert_multibody_joint(shell, yoke, pitch)
            .and_then(|_| world.insert_multibody_joint(yoke, pendulum, roll));
        if let Some((mb, _)) = h2.and_then(|h| world.multibody_joints.get_mut(h)) {
            // Rapier gives each joint DOF a default damping of 0.1: zero it (and the root's);
            // the joints' own damping is the implicit half of the gearbox's viscous friction
            // (the step applies the other half explicitly), and their armature the rotors'
            // reflected inertia.
            mb.damping_mut().fill(0.0);
            if mb.ndofs() >= 8 {
                for dof in [6, 7] {
                    mb.damping_mut()[dof] = implicit_joint_damping(p);
                    mb.armature_mut()[dof] = p.motor.armature_kg_m2();
                }
            }
            // Generalised coordinates: 6 for the free root (the shell), then pitch, roll.
            let ndofs = mb.ndofs();
            let mut disp = vec![0.0; ndofs];
            if ndofs >= 8 {
                // The shell's rotation is its body's (set when it was built); the joints
                // are relative to it.
                disp[6] = gimbal.pitch_joint_rad;
                disp[7] = gimbal.roll_joint_rad;
            }
            mb.apply_displacements(&disp);
            mb.forward_kinematics(&world.bodies, true);
            mb.update_rigid_bodies(&mut world.bodies, false);
        }
        let robot = world
            .multibody_joints
            .rigid_body_link(shell)
            .map(|link| link.multibody)
            .unwrap_or_else(|| unreachable!("the shell roots the robot's multibody"));
        let mut plant = Self {
            world,
            shell,
            robot,
            yoke,
            pendulum,
            shell_collider,
            ground_collider,
            params: p.clone(),
            drivetrain: Drivetrain::from_robot(p),
            torques_nm: [0.0; 2],
            rolling_resistance_coefficient: surface.rolling_resistance,
            normal_force_n: (p.shell.mass_kg + p.pendulum.mass_kg) * p.environment.gravity_m_s2,
            shell_angle_rad: [0.0; 2],
            t_secs: 0.0,
            start_height_m: centre_z,
            contact_normal: Vector::Z,
            momentum_correction: true,
            correction: MomentumCorrection::default(),
            last_compensation: Generalised::default(),
            check_implicit_term: false,
            implicit_mismatch: 0.0,
            terrain: std::sync::Arc::new(terrain.clone()),
            delay: DelayLine::new(p.motor.command_delay_secs),
            gimbal_now: None,
            shell_rate_before: None,
            joint_rates_before: None,
            step_switches: [None; 2],
            coulomb_nm: [0.0; 2],
            moment_pending_nm: [0.0; 2],
            joint_inverse_inertia: [joint_inverse_inertia_bound(p); 2],
            missed_reversals: 0,
            placed_reversals: 0,
            expected_wrongly: 0,
        };
        plant.shell_angle_rad = [theta, phi];
        plant.t_secs = s.t_secs;
        // A zero-length step applies the new bodies and joints (mass properties, contacts)
        // without advancing time, so the state reads right before the first real step.
        plant.world.integration_parameters.dt = 0.0;
        plant.world.step();
        plant.world.integration_parameters.dt = dt_secs;
        let moving = [
            theta_dot,
            alpha_dot,
            phi_dot,
            beta_dot,
            s.yaw_rate_rad_per_sec,
        ];
        if moving.iter().any(|v| *v != 0.0) {
            let w = gimbal.shell_rad_per_sec;
            let v = w.cross(dvec(0.0, 0.0, r));
            if let Some(mb) = plant.world.multibody_joints.get_multibody_mut(plant.robot) {
                let mut gv = mb.generalized_velocity_mut();
                if gv.len() >= 8 {
                    for (k, x) in [v.x, v.y, v.z, w.x, w.y, w.z].into_iter().enumerate() {
                        gv[k] = x;
                    }
                    gv[6] = gimbal.pitch_joint_rate;
                    gv[7] = gimbal.roll_joint_rate;
                }
                mb.update_rigid_bodies(&mut plant.world.bodies, false);
            }
            plant.sync_body_velocities();
        }
        plant
    }

    /// With ideal motor sources limited only by `limits` (no torque-speed line); the
    /// gearbox friction and armature stay.
    pub fn with_limits(mut self, limits: MotorLimits) -> Self {
        self.drivetrain = self.drivetrain.with_limits(limits);
        self
    }

    /// With or without the momentum-form correction of Rapier's step (on by default; see
    /// [`momentum`]). Off, this is Rapier's own velocity-form semi-implicit Euler.
    pub fn with_momentum_correction(mut self, on: bool) -> Self {
        self.momentum_correction = on;
        self
    }

    /// With a per-step check that the compensation of Rapier's implicit Coriolis term equals
    /// the term Rapier applied, read back from its generalised acceleration (off by default;
    /// see [`Self::implicit_coriolis_mismatch`]).
    pub fn with_implicit_coriolis_check(mut self, on: bool) -> Self {
        self.check_implicit_term = on;
        self
    }

    /// Largest relative mismatch, over the steps so far, between the compensation of Rapier's
    /// implicit Coriolis term and the term Rapier applied (needs
    /// [`Self::with_implicit_coriolis_check`]).
    pub fn implicit_coriolis_mismatch(&self) -> f64 {
        self.implicit_mismatch
    }

    /// Steps so far in which a slipping joint's rate reversed without the step placing the
    /// reversal of its Coulomb friction (`Plant::step`'s bound missed it; zero by design).
    pub fn missed_reversals(&self) -> u64 {
        self.missed_reversals
    }

    /// Steps so far tried plainly first, a joint's rate expected to stay on its side of zero,
    /// in which it crossed zero (`Plant::step` then took the step again from its start, with
    /// two copies of the world).
    pub fn expected_wrongly(&self) -> u64 {
        self.expected_wrongly
    }

    /// Steps so far taken across a possible reversal of the Coulomb friction: each copies the
    /// world once or twice (the only steps of the flat steady state that allocate).
    pub fn placed_reversals(&self) -> u64 {
        self.placed_reversals
    }

    /// With a rolling-resistance coefficient (overrides the terrain's).
    pub fn with_rolling_resistance(mut self, c_rr: f64) -> Self {
        self.rolling_resistance_coefficient = c_rr;
        self
    }
}
