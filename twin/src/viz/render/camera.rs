//! The camera: its modes (follow the ball, fixed) and where it stands for a run.

use super::*;

/// Camera mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraMode {
    /// Behind and beside the ball, looking at it.
    Follow,
    /// One view of the whole path.
    Fixed,
}

/// A pinhole camera: eye, target, vertical field of view; z up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position, m.
    pub eye: [f64; 3],
    /// Point looked at, m.
    pub target: [f64; 3],
    /// Vertical field of view, rad.
    pub fov_y_rad: f64,
    /// Near plane, m.
    pub near_m: f64,
    /// Far plane, m.
    pub far_m: f64,
}

impl Camera {
    /// `clip_from_world` for an image of aspect `width / height`, with wgpu's depth range
    /// [0, 1] (right-handed view, camera looking down its -z).
    pub fn clip_from_world(&self, aspect: f64) -> Matrix4<f64> {
        let eye = Point3::from(self.eye);
        let target = Point3::from(self.target);
        let view = Matrix4::look_at_rh(&eye, &target, &Vector3::z());
        let f = 1.0 / (0.5 * self.fov_y_rad).tan();
        let (n, fa) = (self.near_m, self.far_m);
        #[rustfmt::skip]
        let proj = Matrix4::new(
            f / aspect, 0.0, 0.0, 0.0,
            0.0, f, 0.0, 0.0,
            0.0, 0.0, fa / (n - fa), n * fa / (n - fa),
            0.0, 0.0, -1.0, 0.0,
        );
        proj * view
    }
}

/// The camera for a frame: following the ball, or fixed on the whole path.
pub fn camera_for(mode: CameraMode, position_m: [f64; 3], path: &[[f64; 3]]) -> Camera {
    match mode {
        CameraMode::Follow => Camera {
            eye: [
                position_m[0] - 1.1,
                position_m[1] - 0.9,
                position_m[2] + 0.55,
            ],
            target: position_m,
            fov_y_rad: 50f64.to_radians(),
            near_m: 0.05,
            far_m: 200.0,
        },
        CameraMode::Fixed => {
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for p in path {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            let c = [
                (lo[0] + hi[0]) / 2.0,
                (lo[1] + hi[1]) / 2.0,
                (lo[2] + hi[2]) / 2.0,
            ];
            let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
            Camera {
                eye: [c[0] - 0.6 * span, c[1] - 1.1 * span, c[2] + 0.7 * span],
                target: c,
                fov_y_rad: 45f64.to_radians(),
                near_m: 0.05,
                far_m: 500.0,
            }
        }
    }
}
