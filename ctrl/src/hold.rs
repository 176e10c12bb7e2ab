//! Holding an idle motor: when a run drives only one axis, the other motor group is not a free
//! hinge (a 100:1 geared motor never is) but holds its joint where it started, with a PD loop
//! on the joint angle that the encoder reads.
//!
//! With `x = [shell angle, shell rate, pendulum angle, pendulum rate]` as the controllers
//! see it, the joint angle is `x[0] - x[2]` (the encoder) and its rate `x[1] - x[3]`. A motor
//! torque τ on the shell (its reaction on the pendulum) raises the joint angle, so the hold is
//! `τ = -kp (e - e0 - δ(t)) - kd ė`: a torsion spring and damper across the joint, with an
//! optional schedule of offsets δ(t) from the starting angle (a held lean of the pendulum,
//! which is how the robot steers).

use crate::types::SubsystemController;
use nalgebra::Vector4;

/// Default stiffness of the hold, N m/rad: the pendulum (about 0.008 kg m² about its pivot,
/// armature included) then swings against the joint at about 35 rad/s, 5.6 Hz.
pub const DEFAULT_KP_NM_PER_RAD: f64 = 10.0;
/// Default damping of the hold, N m s/rad (about 0.7 of critical for that swing).
pub const DEFAULT_KD_NM_S_PER_RAD: f64 = 0.4;

/// A PD hold of one joint at its starting angle.
#[derive(Debug, Clone, PartialEq)]
pub struct JointHold {
    kp_nm_per_rad: f64,
    kd_nm_s_per_rad: f64,
    target_rad: Option<f64>,
    /// Piecewise-constant offsets `(t_secs, rad)` from the starting angle.
    offsets: Vec<(f64, f64)>,
}

impl JointHold {
    /// A hold with stiffness `kp_nm_per_rad` and damping `kd_nm_s_per_rad`; the joint is held
    /// at the angle of the first update.
    pub fn new(kp_nm_per_rad: f64, kd_nm_s_per_rad: f64) -> Self {
        Self {
            kp_nm_per_rad,
            kd_nm_s_per_rad,
            target_rad: None,
            offsets: Vec::new(),
        }
    }

    /// Holding the joint at its starting angle plus `offsets` `(t_secs, rad)`: the value of
    /// the last entry whose time has passed (zero before the first).
    pub fn with_offsets(mut self, offsets: Vec<(f64, f64)>) -> Self {
        self.offsets = offsets;
        self
    }

    fn offset_at(&self, t_secs: f64) -> f64 {
        self.offsets
            .iter()
            .rev()
            .find(|(t, _)| *t <= t_secs + 1e-12)
            .map_or(0.0, |(_, v)| *v)
    }
}

impl Default for JointHold {
    fn default() -> Self {
        Self::new(DEFAULT_KP_NM_PER_RAD, DEFAULT_KD_NM_S_PER_RAD)
    }
}

impl SubsystemController for JointHold {
    fn update(
        &mut self,
        t_secs: f64,
        _dt_secs: f64,
        x: &Vector4<f64>,
        _x_ref: &Vector4<f64>,
    ) -> f64 {
        let joint = x[0] - x[2];
        let rate = x[1] - x[3];
        let target = *self.target_rad.get_or_insert(joint) + self.offset_at(t_secs);
        -self.kp_nm_per_rad * (joint - target) - self.kd_nm_s_per_rad * rate
    }

    fn reset(&mut self) {
        self.target_rad = None;
    }
}
