//! The contact twin as a [`Plant`]: apply torques through the drivetrain, step Rapier with
//! the momentum correction, read the true state, take pushes and live perturbations.

use super::readout::{joint_rates, quat_of};
use super::*;

impl Plant for RapierPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::Rapier
    }

    /// Sets the pendulum body's mass (its inertia stays), the shell's and the ground's
    /// friction (combined by the minimum, so the pair's is `friction`) and C_rr. The
    /// momentum-form correction and the hold of a joint at rest restart, since their memory
    /// of the last step holds the old mass (the hold's joint inertia is measured again by
    /// the next step's two copies).
    fn perturb(&mut self, p: &LivePerturbation) -> Result<(), PerturbUnsupported> {
        self.gimbal_now = None;
        let body = &mut self.world.bodies[self.pendulum];
        body.set_additional_mass_properties(
            MassProperties::new(
                Vector::ZERO,
                p.pendulum_mass_kg,
                Vector::splat(self.params.pendulum.inertia_kg_m2),
            ),
            true,
        );
        self.params.pendulum.mass_kg = p.pendulum_mass_kg;
        for c in [self.shell_collider, self.ground_collider] {
            self.world.colliders[c].set_friction(p.friction);
        }
        self.rolling_resistance_coefficient = p.rolling_resistance;
        self.terrain = std::sync::Arc::new(match self.terrain.as_ref() {
            Terrain::Flat(_) => Terrain::Flat(crate::terrain::Surface {
                friction: p.friction,
                rolling_resistance: p.rolling_resistance,
            }),
            Terrain::Heightfield(g, _) => Terrain::Heightfield(
                g.clone(),
                crate::terrain::Surface {
                    friction: p.friction,
                    rolling_resistance: p.rolling_resistance,
                },
            ),
        });
        self.correction.reset();
        self.shell_rate_before = None;
        self.joint_rates_before = None;
        Ok(())
    }

    /// The bodies form one multibody whose state is its generalised velocity, so the push
    /// changes the free root's linear velocity: every link gains `J / m_total` (an impulse on
    /// the whole robot through its centre; the ground's friction then converts part of it
    /// into rolling).
    fn push(&mut self, impulse_n_s: [f64; 3]) {
        self.gimbal_now = None;
        let total = self.params.shell.mass_kg + self.params.pendulum.mass_kg;
        if let Some(mb) = self.world.multibody_joints.get_multibody_mut(self.robot) {
            let mut gv = mb.generalized_velocity_mut();
            for k in 0..3 {
                gv[k] += impulse_n_s[k] / total;
            }
            mb.update_rigid_bodies(&mut self.world.bodies, false);
        }
        self.sync_body_velocities();
        // The push is an impulse at this configuration: restart the momentum bookkeeping.
        self.correction.reset();
        self.shell_rate_before = None;
        self.joint_rates_before = None;
    }

    /// The changes as delivered torques (each through the drivetrain at the motor's speed
    /// now, as `apply`'s mean is).
    fn set_step_switches(&mut self, switches: [Option<crate::plant::StepSwitch>; 2]) {
        let speed = self.motor_speed_rps();
        self.step_switches = std::array::from_fn(|k| {
            switches[k].map(|w| {
                (
                    w.fraction,
                    self.drivetrain.deliver(w.before_nm, speed[k]),
                    self.drivetrain.deliver(w.after_nm, speed[k]),
                )
            })
        });
    }

    fn apply(&mut self, torques: MotorTorques) -> [f64; 2] {
        let command = crate::plant::delay::received(&mut self.delay, self.t_secs, torques);
        self.torques_nm = self
            .drivetrain
            .deliver_both(command, self.motor_speed_rps());
        self.torques_nm
    }

    /// Rebuilds the world in state `s` ([`Self::new_at`]), keeping the plant's settings
    /// (drivetrain, C_rr, momentum correction, its current parameters).
    fn set_state(&mut self, s: &PlantState) {
        let dt = self.world.integration_parameters.dt;
        let mut fresh = Self::new_at(&self.params, &self.terrain, s, dt);
        fresh.drivetrain = self.drivetrain;
        fresh.rolling_resistance_coefficient = self.rolling_resistance_coefficient;
        fresh.momentum_correction = self.momentum_correction;
        fresh.check_implicit_term = self.check_implicit_term;
        *self = fresh;
    }

    fn state(&self) -> PlantState {
        let mut s = PlantState::of(&self.true_state());
        let axle = *self.world.bodies[self.shell].rotation() * Vector::Y;
        // The tilt half a step back, as every position (module docs).
        s.generalised[4] = axle.z.clamp(-1.0, 1.0).asin()
            - 0.5 * self.world.integration_parameters.dt * s.generalised[5];
        s
    }

    /// A step. With gearbox Coulomb friction, each joint has the friction as a joint torque:
    /// against its motion, or, where its rate could reach zero within the step, the
    /// friction's exact mean over the step or the torque that stops it
    /// (`reversal_torques`); a joint at rest is held by the torque that keeps it there,
    /// predicted from the last step, up to the friction.
    ///
    /// Rapier's step gives each joint its torque's impulse over the step at once, which the
    /// readout (half a step back) places at the step's middle: exact while the torque is
    /// constant over the step. Where it changes within the step (a motor's command change,
    /// `Plant::set_step_switches`; the friction's reversal, stop or break-away) the impulse's
    /// first moment about the middle, `h² m` with `m = ∫ (s - 1/2) τ(s) ds` over the step's
    /// unit time, is not: a change by `Δτ` at the fraction `w` leaves every later position
    /// off by `Δτ h² w (1 - w) / (2 I)`, a shift that depends on where the change falls
    /// on the step grid (round 26: at 1 ms, about the encoders' quantisation at each ±0.2 N m
    /// switch of the PRBS). So this step takes `m` out of its joint torque and the next
    /// step adds it (`moment_pending_nm`): the same impulse over the two steps, its first
    /// moment moved by `m h²`. The rate between the two steps is then off by `m h / I` for
    /// that one step, where the positions stay right after it.
    fn step(&mut self, dt_secs: f64) -> Result<(), Diverged> {
        let switches = std::mem::take(&mut self.step_switches);
        self.world.integration_parameters.dt = dt_secs;
        // The motor torques over this step (the delay line's mean), once for all the copies
        // that a step across a reversal takes.
        if let Some(d) = &mut self.delay {
            let c = MotorTorques::from_array(d.over_step(self.t_secs, dt_secs));
            self.torques_nm = self.drivetrain.deliver_both(c, self.motor_speed_rps());
        }
        let v = self.gimbal_joint_rates();
        // The first moments: the last step's moved share, and the motor's change within
        // this one (the motor enters the joint torque with the opposite sign).
        let pending = std::mem::take(&mut self.moment_pending_nm);
        let motor_moment: [f64; 2] = std::array::from_fn(|k| {
            switches[k].map_or(0.0, |(w, before, after)| {
                -(after - before) * w * (1.0 - w) / 2.0
            })
        });
        let shift: [f64; 2] = std::array::from_fn(|k| pending[k] - motor_moment[k]);
        // The motor torques as the joints feel them, with the shift (for the hold's
        // prediction from the last step, whose own shift its entry holds).
        let felt: [f64; 2] = std::array::from_fn(|k| self.torques_nm[k] - shift[k]);
        let before = self.joint_rates_before.replace((v, dt_secs, felt));
        let f = self.params.motor.coulomb_friction_nm;
        if f <= 0.0 {
            self.step_with(dt_secs, shift)?;
            self.moment_pending_nm = motor_moment;
            return Ok(());
        }
        // The rates the joints would have without the last step's moved moment (with the
        // change per N m the last placement measured), whose sign the friction opposes: the
        // plain try below and the placement then judge a reversal on the same path.
        let rho_est: [f64; 2] = std::array::from_fn(|k| dt_secs * self.joint_inverse_inertia[k]);
        let start: [f64; 2] = std::array::from_fn(|k| v[k] + rho_est[k] * pending[k]);
        let against: [f64; 2] = std::array::from_fn(|k| -f * start[k].signum());
        let history = before.filter(|b| b.1 > 0.0);
        // A joint at rest (slower than `STICK_RATE_RAD_PER_SEC`) is held by the friction: the
        // torque that ends the step at rest where the last step's free change of its rate
        // carries on, and its motor's change is taken up (Rapier's step is affine in the
        // joint torques), within ±F. It needs no copy of the world, where the exact torque
        // below needs two; its error is the change of the rest of the load from one step to
        // the next, and the next step takes it up. From twice that rate the joint is treated
        // as below, and in between the two torques are blended, so that the torque is
        // continuous in the state. (A Rapier motor capped at the friction once held a joint
        // at rest: it let the held joint gain up to half the friction's impulse in a step,
        // and a joint that came to rest just before or just after a step's end was held by
        // it one step apart, a jump in a fit's residuals, README.)
        let rest = STICK_RATE_RAD_PER_SEC;
        let weight: [f64; 2] = std::array::from_fn(|k| match history {
            Some(_) => ((v[k].abs() - rest) / rest).clamp(0.0, 1.0),
            None => 1.0,
        });
        // The hold and its first moment.
        let held: [(f64, f64); 2] = std::array::from_fn(|k| match history {
            Some((v_prev, h_prev, felt_prev)) if weight[k] < 1.0 => {
                let inertia = 1.0 / self.joint_inverse_inertia[k];
                let hold = self.coulomb_nm[k] + (felt[k] - felt_prev[k])
                    - inertia * (v[k] / dt_secs + (v[k] - v_prev[k]) / h_prev);
                match switches[k] {
                    // Held until the motor's change, and perhaps breaking away at it: the
                    // drive (what the hold cancels, less the shift) before and after the
                    // change.
                    Some(w) => {
                        let rho = dt_secs * self.joint_inverse_inertia[k];
                        let [d0, d1] = switch_drives(-hold - shift[k], w);
                        coulomb_moments(0.0, rho, d0, d1, w.0, f)
                    }
                    None => (hold.clamp(-f, f), 0.0),
                }
            }
            _ => (against[k], 0.0),
        });
        // The friction torques of a step without copies: against the motion, or the hold.
        let base: [(f64, f64); 2] = std::array::from_fn(|k| {
            if weight[k] < 1.0 {
                held[k]
            } else {
                (against[k], 0.0)
            }
        });
        // A reversal is possible where the rate, moved on by up to three times the last
        // step's change and by the most that the change of the torques from the last step's
        // (the motors', and the friction's if this step takes `base`, on both joints) can
        // add, reaches zero, and always where nothing is known of the last step. The bound
        // is what makes the step continuous in the robot's fields: where no reversal comes
        // the two ways give the same step, and a reversal outside it is counted
        // (`missed_reversals`, asserted zero in `tests/rapier_twin/step_order.rs`). (The
        // friction's change was once bounded by 4 F, the most it can be: with the
        // calibration's 3x friction that put every joint slower than 0.24 rad/s inside the
        // bound, and 2995 of the 3000 steps of the PRBS log took two copies.)
        let rho_max = dt_secs * super::joint_inverse_inertia_bound(&self.params);
        let friction_change =
            (base[0].0 - self.coulomb_nm[0]).abs() + (base[1].0 - self.coulomb_nm[1]).abs();
        // Per joint: the last step's change of its rate, and the change of the torques on
        // both joints (`None` where nothing is known of the last step).
        let reach: [Option<(f64, f64)>; 2] = match history {
            Some((v_prev, h_prev, felt_prev)) => {
                let torque_change = (felt[0] - felt_prev[0]).abs()
                    + (felt[1] - felt_prev[1]).abs()
                    + friction_change;
                std::array::from_fn(|k| {
                    let change = (v[k] - v_prev[k]) * (dt_secs / h_prev);
                    Some((change.abs(), torque_change))
                })
            }
            None => [None; 2],
        };
        let near: [bool; 2] = std::array::from_fn(|k| {
            weight[k] > 0.0 && reach[k].is_none_or(|(c, t)| v[k].abs() <= 3.0 * c + rho_max * t)
        });
        // Inside the bound but expected to stay on its side of zero (the last step's change
        // carried on, the torques' change through the joint's measured inertia): the step is
        // tried plainly first (`reversal_torques`).
        let stays: [bool; 2] = std::array::from_fn(|k| {
            let rho = dt_secs * self.joint_inverse_inertia[k];
            weight[k] >= 1.0 && reach[k].is_some_and(|(c, t)| v[k].abs() > c + rho * t)
        });
        // The shift each joint takes in a step without copies (the near joints' friction
        // moment is known after them).
        let plain_shift: [f64; 2] = std::array::from_fn(|k| {
            if near[k] {
                shift[k]
            } else {
                shift[k] - base[k].1
            }
        });
        let any_near = near.iter().any(|n| *n);
        let (torques, moments) = if any_near {
            let how = ReversalStep {
                v,
                near,
                stays,
                base: base.map(|b| b.0),
                against,
                switches,
                shift: plain_shift,
                start,
                rho_est,
                motor_moment,
            };
            match self.reversal_torques(dt_secs, &how)? {
                Some(placed) => {
                    let mix = |k: usize| {
                        if near[k] {
                            (
                                weight[k] * placed[k].0 + (1.0 - weight[k]) * held[k].0,
                                weight[k] * placed[k].1 + (1.0 - weight[k]) * held[k].1,
                            )
                        } else {
                            base[k]
                        }
                    };
                    let t = [mix(0), mix(1)];
                    ([t[0].0, t[1].0], [t[0].1, t[1].1])
                }
                None => {
                    // The step with `base` (`against` on the near joints, no friction
                    // moment) stands (`reversal_torques`).
                    let moments = std::array::from_fn(|k| if near[k] { 0.0 } else { base[k].1 });
                    self.end_step(base.map(|b| b.0), moments, motor_moment, shift);
                    return Ok(());
                }
            }
        } else {
            (base.map(|b| b.0), base.map(|b| b.1))
        };
        let applied: [f64; 2] = std::array::from_fn(|k| torques[k] + shift[k] - moments[k]);
        self.step_with(dt_secs, applied)?;
        self.end_step(torques, moments, motor_moment, shift);
        if !any_near {
            let end = self.gimbal_joint_rates();
            for k in 0..2 {
                if weight[k] >= 1.0 && end[k] * v[k] < 0.0 {
                    self.missed_reversals += 1;
                }
            }
        }
        Ok(())
    }

    fn true_state(&self) -> TrueState {
        let b = &self.world.bodies[self.shell];
        let c = b.translation();
        let v = b.linvel();
        let w = b.angvel();
        let (pend, pend_rate) = self.pendulum_angles();
        // The gimbal's pose and velocity (the step's own), for the rates, motor speeds and
        // energy.
        let (pose, u) = self.gimbal();
        let shell_rate = Self::shell_axis_rates(&pose, &u);
        // The positions half a step back along their rates (module docs).
        let steering_rate = joint_rates(&u)[1];
        let dt = self.world.integration_parameters.dt;
        let back = 0.5 * dt;
        // A step that moved a first moment into the next leaves its joint rates off by
        // `rho m` (`rho` the rate change per N m over the step, `m` the moment) until the next
        // step's end, where the positions are exact again; read half a step back along the
        // rates without it (the true trajectory's), the joint angles are exact at this step's
        // end too. The correction goes to the joint angles (the pendulum against the shell);
        // the shell's share of the rate's offset is left.
        let joint_fix: [f64; 2] = std::array::from_fn(|k| {
            back * dt * self.joint_inverse_inertia[k] * self.moment_pending_nm[k]
        });
        TrueState {
            t_secs: self.t_secs,
            position_m: [c.x - back * v.x, c.y - back * v.y, c.z - back * v.z],
            velocity_m_per_sec: [v.x, v.y, v.z],
            shell_angle_rad: [
                self.shell_angle_rad[0] - back * shell_rate[0],
                self.shell_angle_rad[1] - back * shell_rate[1],
            ],
            shell_rate_rad_per_sec: shell_rate,
            shell_yaw_rate_rad_per_sec: w.z,
            pendulum_rad: [
                pend[0] - back * pend_rate[0] - joint_fix[0],
                pend[1] - back * pend_rate[1] - joint_fix[1],
            ],
            steering_joint_rad: self.steering_joint_angle() - back * steering_rate + joint_fix[1],
            axle_heading_rad: {
                let (f, _) = self.heading_frame();
                f.y.atan2(f.x)
            },
            pendulum_rate_rad_per_sec: pend_rate,
            applied_torque_nm: self.torques_nm,
            motor_speed_rps: self.motor_speed_of(&u),
            world_from_shell_xyzw: quat_of(self.world.bodies[self.shell].rotation()),
            world_from_pendulum_xyzw: quat_of(self.world.bodies[self.pendulum].rotation()),
            contact_normal: [
                self.contact_normal.x,
                self.contact_normal.y,
                self.contact_normal.z,
            ],
            contact_normal_force_n: self.normal_force_n,
            slip_m_per_sec: {
                let [vx, vy, vz] = self.contact_point_velocity();
                (vx * vx + vy * vy + vz * vz).sqrt()
            },
            energy_j: self.kinetic_potential_energy(&pose, &u),
        }
    }
}

impl RapierPlant {
    /// The joints' rates (pitch, roll) in the gimbal's sign, the one of the joint torques.
    fn gimbal_joint_rates(&self) -> [f64; 2] {
        let (_, u) = self.gimbal();
        [u.pitch_rad_per_sec, u.roll_rad_per_sec]
    }

    /// The end of a step: the friction it applied, and the first moments it moves into the
    /// next one (`step`).
    fn end_step(
        &mut self,
        friction: [f64; 2],
        friction_moment: [f64; 2],
        motor_moment: [f64; 2],
        shift: [f64; 2],
    ) {
        self.coulomb_nm = friction;
        self.moment_pending_nm = std::array::from_fn(|k| motor_moment[k] + friction_moment[k]);
        if let Some((_, _, felt)) = &mut self.joint_rates_before {
            for k in 0..2 {
                felt[k] = self.torques_nm[k] - (shift[k] - friction_moment[k]);
            }
        }
    }

    /// The friction torques and their first moments (`step`) of a step in which the joints
    /// marked `near` (rates `v` at its start) may reverse or come to rest; the others have
    /// `base`.
    /// (Rapier's one solve per step would hold a Coulomb motor at one sign for the whole
    /// step, measured: 0.63 F dt against the final motion where the exact impulse was 0.5 F
    /// dt, a first-order error at every reversal, so the friction is a torque.) Where every
    /// `near` joint `stays` (expected to stay on its side of zero, and not blended with the
    /// hold), this plant takes the step with `against` (the friction against the start's
    /// motion) on them, a copy kept of its start, and if no rate crossed zero the exact
    /// placement below gives `against` too and that step stands: `None`, the step taken, one
    /// copy and one Rapier step. (The rate's path over the step is piecewise linear, so its
    /// end rate there is `v + slope` with the `slope` below: an end on the start's side of
    /// zero is `t >= 1` or a slope away from zero.) Otherwise (or if one crossed: the plant
    /// goes back to its start, `expected_wrongly`) copies take the step with `against` and
    /// with the `near` joints free. Their end rates give, per joint, the free change of its
    /// rate over the step and the change per N m (the contacts and the coupling included, as
    /// Rapier solves them; kept for the hold of a joint at rest). The rate's path over the
    /// step is then piecewise linear, from the start rate the joint would have without the
    /// last step's moved moment (`pending`) and driven without this step's `shift`: if it
    /// reaches zero at a fraction `t` of the step, it either slips on (the free change beats
    /// the friction's), with the friction reversed for the rest, a mean torque `-F s (2t -
    /// 1)`, or sticks, with the torque that ends the step at rest (within ±F); otherwise the
    /// friction stays against its motion (`coulomb_moments`, which gives the first moment
    /// too). Both are continuous in the robot's fields, so a fit's finite differences stay
    /// smooth. Cost: one copy where the step with `against` stands, else two copies and two
    /// more steps. (Before round 18 every such step took both copies and a third step; on
    /// the calibration's PRBS most of them place nothing. The plain try is on this plant,
    /// not on a copy, because a copy's lists hold no spare capacity: a copy put in the
    /// plant's place made the next steps allocate.)
    fn reversal_torques(
        &mut self,
        dt_secs: f64,
        how: &ReversalStep,
    ) -> Result<Option<[(f64, f64); 2]>, Diverged> {
        self.placed_reversals += 1;
        let ReversalStep {
            v,
            near,
            stays,
            base,
            against,
            switches,
            shift,
            start,
            rho_est,
            motor_moment,
        } = *how;
        let f = self.params.motor.coulomb_friction_nm;
        let free_torques: [f64; 2] =
            std::array::from_fn(|k| if near[k] { 0.0 } else { base[k] } + shift[k]);
        let pushed_torques: [f64; 2] =
            std::array::from_fn(|k| if near[k] { against[k] } else { base[k] } + shift[k]);
        let (va, vb) = if (0..2).all(|k| !near[k] || stays[k]) {
            // This plant takes the step with `against`, a copy kept of its start: where the
            // step stands the plant keeps its own storage (a copy's holds no spare capacity,
            // and the next steps would allocate to grow it again).
            let saved = self.clone();
            if let Err(e) = self.step_with(dt_secs, pushed_torques) {
                *self = saved;
                return Err(e);
            }
            let vb = self.gimbal_joint_rates();
            // The end without this step's motor moment against the start without the last
            // step's (`step`).
            if (0..2).all(|k| {
                !near[k] || (vb[k] + rho_est[k] * motor_moment[k]) * start[k].signum() >= 0.0
            }) {
                return Ok(None);
            }
            // Expected wrongly: back to the start (its lists are the copy's, and may grow;
            // the pipeline stays this plant's).
            let pipeline = std::mem::take(&mut self.world.physics_pipeline);
            *self = saved;
            self.world.physics_pipeline = pipeline;
            self.expected_wrongly += 1;
            let free = self.stepped_copy(dt_secs, free_torques)?;
            (free.gimbal_joint_rates(), vb)
        } else {
            let free = self.stepped_copy(dt_secs, free_torques)?;
            let pushed = self.stepped_copy(dt_secs, pushed_torques)?;
            (free.gimbal_joint_rates(), pushed.gimbal_joint_rates())
        };
        let mut torques: [(f64, f64); 2] =
            std::array::from_fn(|k| (if near[k] { against[k] } else { base[k] }, 0.0));
        for k in (0..2).filter(|k| near[*k]) {
            // Rate change per N m on this joint (positive).
            let rho = (vb[k] - va[k]) / against[k];
            if rho <= 0.0 {
                continue;
            }
            self.joint_inverse_inertia[k] = rho / dt_secs;
            // The start and the drive without the moved moments (converted as the plain
            // try's check converts them, so that both see a reversal at the same state).
            let start = start[k];
            let drive = (va[k] - v[k] - rho_est[k] * shift[k]) / rho;
            if let Some(w) = switches[k] {
                // The motor's change within the step: the rate's path has a kink there.
                let [d0, d1] = switch_drives(drive, w);
                torques[k] = coulomb_moments(start, rho, d0, d1, w.0, f);
                continue;
            }
            let s = start.signum();
            let slope = rho * drive - s * f * rho;
            if slope * s >= 0.0 {
                continue;
            }
            let t = -start / slope;
            if t >= 1.0 {
                continue;
            }
            let mean = if (rho * drive).abs() > f * rho {
                -f * s * (2.0 * t - 1.0)
            } else {
                // It sticks (and is at rest, so held, at the next step).
                ((-start - rho * drive) / rho).clamp(-f, f)
            };
            torques[k] = (mean, coulomb_moments(start, rho, drive, drive, 1.0, f).1);
        }
        Ok(Some(torques))
    }

    /// A copy of this plant after one [`Self::step_with`], taken with this plant's physics
    /// pipeline lent to it. The pipeline is Rapier's workspace only (a copy starts with a
    /// new one and continues bit for bit, `impl Clone`), and a new one allocates its buffers
    /// in its first step: lent, the copy's step allocates none of them.
    fn stepped_copy(&mut self, dt_secs: f64, extra: [f64; 2]) -> Result<RapierPlant, Diverged> {
        let mut copy = self.clone();
        std::mem::swap(
            &mut self.world.physics_pipeline,
            &mut copy.world.physics_pipeline,
        );
        let stepped = copy.step_with(dt_secs, extra);
        std::mem::swap(
            &mut self.world.physics_pipeline,
            &mut copy.world.physics_pipeline,
        );
        stepped.map(|()| copy)
    }

    /// One Rapier step of `dt_secs` with `extra` (pitch, roll) added to the joints' torques,
    /// N m.
    fn step_with(&mut self, dt_secs: f64, extra: [f64; 2]) -> Result<(), Diverged> {
        let (pose, u) = self.gimbal();
        // The motor torques, each on the shell with its reaction on the child (the gearbox's
        // friction: Rapier's joint damping and `extra` below).
        let [pitch, roll] = self.torques_nm;
        let (a_p, a_r) = (pose.pitch_axis, pose.roll_axis);
        let mut resistance = Vector::ZERO;
        let w = dvec(u.angular_rad_per_sec.x, u.angular_rad_per_sec.y, 0.0);
        if self.rolling_resistance_coefficient > 0.0 {
            let mag = self.rolling_resistance_coefficient
                * self.normal_force_n
                * self.params.shell.radius_m;
            let law =
                |w: Vector| -w * (mag / w.length().max(ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC));
            // The trapezoidal rule: the mean of the law at the step's start and at its end,
            // the end rate extrapolated from the last step (module docs).
            resistance = match self.shell_rate_before {
                Some((before, h_before)) if h_before > 0.0 => {
                    0.5 * (law(w) + law(w + (w - before) * (dt_secs / h_before)))
                }
                _ => law(w),
            };
        }
        self.shell_rate_before = Some((w, dt_secs));
        // The explicit half of the viscous friction, at the joints' start rates (its implicit
        // half is Rapier's joint damping): the trapezoidal rule.
        let half_viscous = 0.5 * self.params.motor.viscous_friction_nm_per_rad_per_sec;
        // (And `extra`, the Coulomb friction of a step across its reversal.)
        let viscous = [
            -half_viscous * u.pitch_rad_per_sec + extra[0],
            -half_viscous * u.roll_rad_per_sec + extra[1],
        ];
        // The momentum-form correction as a generalised force over this step.
        let mut g = Generalised::default();
        let mut applied = Generalised::default();
        if self.momentum_correction {
            let mi = self.gimbal_inertia();
            g = self.correction.force(&mi, &pose, &u, dt_secs);
            // Everything but the contacts, as generalised forces: weights, the motors (each
            // pair acts on its joint alone), rolling resistance and the correction.
            let gravity = dvec(0.0, 0.0, -self.params.environment.gravity_m_s2);
            let pendulum_weight = gravity * mi.pendulum_kg;
            let weight_moment = pose.arm_m.cross(pendulum_weight);
            let base = Generalised {
                linear: gravity * (mi.shell_kg + mi.yoke_kg) + pendulum_weight,
                angular: weight_moment + resistance,
                pitch: a_p.dot(weight_moment) - pitch + viscous[0],
                roll: a_r.dot(weight_moment) - roll + viscous[1],
            };
            let compensation = implicit_coriolis_compensation(
                &mi,
                &pose,
                &u,
                &(base + g),
                implicit_joint_damping(&self.params),
                dt_secs,
            );
            g = g + compensation;
            applied = base + g;
            self.last_compensation = compensation;
        }
        // Each joint's effort (the correction's minus the motor's torque on the child) as an
        // equal and opposite pair across that joint: shell/yoke about the axle, yoke/pendulum
        // about the roll axis.
        let pitch_effort = g.pitch - pitch + viscous[0];
        let roll_effort = g.roll - roll + viscous[1];
        {
            let b = &mut self.world.bodies[self.shell];
            b.reset_torques(false);
            b.reset_forces(false);
            b.add_torque(resistance + g.angular - a_p * pitch_effort, false);
            b.add_force(g.linear, false);
        }
        {
            let b = &mut self.world.bodies[self.yoke];
            b.reset_torques(false);
            b.add_torque(a_p * pitch_effort - a_r * roll_effort, false);
        }
        {
            let b = &mut self.world.bodies[self.pendulum];
            b.reset_torques(false);
            b.add_torque(a_r * roll_effort, false);
        }
        self.gimbal_now = None;
        self.world.step();
        if self.momentum_correction && self.check_implicit_term {
            self.check_implicit_coriolis(&pose, &u, &applied);
        }
        self.sync_body_velocities();
        self.t_secs += dt_secs;
        let (pose_after, u_after) = self.gimbal_state();
        self.gimbal_now = Some((pose_after, u_after));
        let rates = Self::shell_axis_rates(&pose_after, &u_after);
        self.shell_angle_rad[0] += rates[0] * dt_secs;
        self.shell_angle_rad[1] += rates[1] * dt_secs;
        let pair = self
            .world
            .narrow_phase
            .contact_pair(self.ground_collider, self.shell_collider);
        self.normal_force_n = pair.map_or(0.0, |pair| pair.total_impulse_magnitude() / dt_secs);
        if let Some(m) = pair.and_then(|p| p.manifolds().iter().find(|m| !m.points.is_empty())) {
            // The normal points from the first collider (the ground) to the second (the shell).
            let n = m.data.normal;
            if n.is_finite() && n.length() > 0.5 {
                self.contact_normal = n.normalize();
            }
        }
        let finite = [self.shell, self.yoke, self.pendulum].iter().all(|h| {
            let b = &self.world.bodies[*h];
            b.translation().is_finite() && b.linvel().is_finite() && b.angvel().is_finite()
        });
        if finite {
            Ok(())
        } else {
            Err(Diverged {
                t_secs: self.t_secs,
            })
        }
    }
}

/// What `RapierPlant::reversal_torques` takes of a step (`RapierPlant::step`), per joint
/// (pitch, roll; torques in the joint torques' sign, N m).
#[derive(Debug, Clone, Copy)]
struct ReversalStep {
    /// The rates at the step's start, rad/s.
    v: [f64; 2],
    /// Whether the joint may reverse or stop within the step.
    near: [bool; 2],
    /// Whether a near joint is expected to stay on its side of zero.
    stays: [bool; 2],
    /// The friction of the step without copies (against the motion, or the hold).
    base: [f64; 2],
    /// The friction against the start's motion.
    against: [f64; 2],
    /// The motors' changes within the step, delivered `(fraction, before, after)`.
    switches: [Option<(f64, f64, f64)>; 2],
    /// The moved moments the step takes with the friction (the last step's, less this
    /// one's known before the friction is placed).
    shift: [f64; 2],
    /// The rates without the last step's moved moment, rad/s.
    start: [f64; 2],
    /// The rate change per N m over the step that converts the moved moments, rad/s/(N m).
    rho_est: [f64; 2],
    /// This step's motor moment (`RapierPlant::step`).
    motor_moment: [f64; 2],
}

/// A joint's drive (every torque on it but the gearbox's Coulomb friction, in the joint
/// torques' sign, N m) before and after its motor's change `(fraction, before, after)`
/// (delivered torques), from its mean over the step `mean_drive`: the motor enters the
/// joint's torque with the opposite sign, and its mean over the step is the hold of the two
/// values over their shares.
fn switch_drives(mean_drive: f64, (fraction, before, after): (f64, f64, f64)) -> [f64; 2] {
    let mean_motor = fraction * before + (1.0 - fraction) * after;
    [
        mean_drive - (before - mean_motor),
        mean_drive - (after - mean_motor),
    ]
}

/// The mean over a step of the Coulomb friction (±`f`, N m) on one joint whose drive is
/// `d0` until `fraction` of the step and `d1` after it (N m, [`switch_drives`]), its rate
/// `v` at the start and `rho` its change per N m over the step, and the friction's first
/// moment about the step's middle, `∫ (s - 1/2) τ(s) ds` over the step's unit time (N m;
/// `RapierPlant::step` moves it into the next step): the rate's path integrated exactly,
/// piecewise linear, the friction against the motion, holding a joint at rest while the
/// drive is within ±`f` (the torque that cancels it) and letting it break away in the
/// drive's direction where it is not. With `d0 = d1` its mean is the placement of
/// `reversal_torques` (a reversal's `-F s (2t - 1)`, a stop's torque that ends at rest) and
/// the hold's clamp.
pub(crate) fn coulomb_moments(
    v: f64,
    rho: f64,
    d0: f64,
    d1: f64,
    fraction: f64,
    f: f64,
) -> (f64, f64) {
    let (mut t, mut r, mut sum, mut moment) = (0.0_f64, v, 0.0_f64, 0.0_f64);
    // A constant torque's share of the moment over `[a, b]`.
    let piece = |a: f64, b: f64| 0.5 * (b * b - a * a) - 0.5 * (b - a);
    // Each pass ends a piece at the change, at a stop or at the step's end: at most a stop
    // and a break-away on each side of the change.
    for _ in 0..6 {
        if t >= 1.0 {
            break;
        }
        let (d, end) = if t < fraction {
            (d0, fraction)
        } else {
            (d1, 1.0)
        };
        let span = end - t;
        if r == 0.0 {
            if d.abs() <= f {
                // Held: the friction cancels the drive.
                sum -= d * span;
                moment -= d * piece(t, end);
            } else {
                // Breaks away along the drive.
                let fr = -f * d.signum();
                sum += fr * span;
                moment += fr * piece(t, end);
                r = rho * (d + fr) * span;
            }
            t = end;
            continue;
        }
        let fr = -f * r.signum();
        let slope = rho * (d + fr);
        if slope * r < 0.0 {
            let to_rest = -r / slope;
            if to_rest < span {
                sum += fr * to_rest;
                moment += fr * piece(t, t + to_rest);
                t += to_rest;
                r = 0.0;
                continue;
            }
        }
        sum += fr * span;
        moment += fr * piece(t, end);
        r += slope * span;
        t = end;
    }
    (sum, moment)
}

#[cfg(test)]
mod tests {
    use super::coulomb_moments;

    /// The 1-DOF joint of `coulomb_moments` integrated by many small explicit steps (rate
    /// `r`, `dr/dt = rho (d(t) + friction)` over the step's unit time; at rest while
    /// `|d| <= f`, where a step that would cross zero stops at it): an independent
    /// computation of the friction's mean and of its first moment about the step's middle
    /// (each small piece's torque times its centre's offset from the middle).
    fn fine(v: f64, rho: f64, d0: f64, d1: f64, fraction: f64, f: f64) -> (f64, f64) {
        let n = 400_000;
        let h = 1.0 / f64::from(n);
        let (mut r, mut sum, mut moment) = (v, 0.0, 0.0);
        for i in 0..n {
            let t = (f64::from(i) + 0.5) * h;
            let d = if t < fraction { d0 } else { d1 };
            let fr = if r != 0.0 {
                -f * r.signum()
            } else if d.abs() <= f {
                -d
            } else {
                -f * d.signum()
            };
            let next = r + rho * (d + fr) * h;
            if r != 0.0 && next * r < 0.0 {
                // Stops within this small step: the friction's share up to the stop.
                let share = r.abs() / (rho * (d + fr)).abs() / h;
                let after = if d.abs() <= f { -d } else { -f * d.signum() };
                sum += (share * fr + (1.0 - share) * after) * h;
                let t0 = t - 0.5 * h;
                moment += share * h * fr * (t0 + 0.5 * share * h - 0.5)
                    + (1.0 - share) * h * after * (t0 + share * h + 0.5 * (1.0 - share) * h - 0.5);
                r = if d.abs() <= f {
                    0.0
                } else {
                    rho * (d + after) * (1.0 - share) * h
                };
                continue;
            }
            sum += fr * h;
            moment += fr * h * (t - 0.5);
            r = next;
        }
        (sum, moment)
    }

    /// Against the fine integration, over a slip that reverses before and after the
    /// change, a stop and a break-away at the change, a hold throughout, and a joint that
    /// never reaches zero (to 1e-11 N m; measured within 4.1e-13 of the fine steps, against a
    /// friction of 0.06 N m), the mean and the first moment; and with no change against
    /// `reversal_torques`' closed forms (`-F s (2t - 1)` and its moment `F s t (1 - t)`,
    /// the torque that ends the step at rest).
    #[test]
    fn coulomb_moments_place_the_friction_by_the_change() {
        let (rho, f) = (0.1, 0.06);
        let cases = [
            (0.004, -0.1, 0.1, 0.3),   // reverses before the change, then again
            (0.01, 0.05, -0.1, 0.25),  // slows, the change makes it reverse
            (0.002, 0.0, 0.02, 0.5),   // stops before the change, held after
            (0.0, 0.03, 0.1, 0.37),    // held, breaks away at the change
            (0.0, 0.03, -0.05, 0.6),   // held throughout
            (0.05, 0.1, -0.1, 0.5),    // never reaches zero
            (-0.003, 0.2, -0.02, 0.8), // reverses, then stops after the change
        ];
        for (v, d0, d1, fraction) in cases {
            let got = coulomb_moments(v, rho, d0, d1, fraction, f);
            let want = fine(v, rho, d0, d1, fraction, f);
            assert!(
                (got.0 - want.0).abs() < 1e-11 && (got.1 - want.1).abs() < 1e-11,
                "{v} {d0} {d1} {fraction}: {got:?} against {want:?}"
            );
        }
        // No change: a reversal at t slips on with -F s (2t - 1); a stop ends at rest.
        let (v, d) = (0.004, -0.1);
        let t = -v / (rho * (d - f));
        let (mean, moment) = coulomb_moments(v, rho, d, d, 1.0, f);
        assert!((mean - (-f * (2.0 * t - 1.0))).abs() < 1e-15, "{mean}");
        assert!((moment - f * t * (1.0 - t)).abs() < 1e-15, "{moment}");
        let (v, d) = (0.004, -0.02);
        let (mean, _) = coulomb_moments(v, rho, d, d, 1.0, f);
        assert!((v + rho * (d + mean)).abs() < 1e-15, "{mean}");
    }
}
