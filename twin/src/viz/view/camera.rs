//! The 3D view's camera (an orbit about the robot or the start) and its resolution scale
//! (fixed, or adapted to keep frames within 1/30 s on a software rasterizer).

use super::*;

/// The 3D view's resolution scale: fixed, or adapted so frames keep within 1/30 s (the
/// scene is most of what a software rasterizer draws; the panels stay at full resolution).
#[derive(Debug, Clone, Copy)]
pub(super) struct SceneScale {
    pub(super) scale: f64,
    pub(super) adaptive: bool,
    pub(super) frame_ema_ms: f64,
    /// The last step (or the end of the warm-up).
    pub(super) last_change: Option<Instant>,
}

/// Frame time above which the adaptive scale steps down, and below which it steps up, ms.
pub(super) const SCALE_DOWN_ABOVE_MS: f64 = 1000.0 / 30.0;
pub(super) const SCALE_UP_BELOW_MS: f64 = 1000.0 / 40.0;
/// Smallest adaptive scale.
pub(super) const SCALE_MIN: f64 = 0.5;

impl SceneScale {
    pub(super) fn new(arg: SceneScaleArg) -> Self {
        let (scale, adaptive) = match arg {
            SceneScaleArg::Auto => (1.0, true),
            SceneScaleArg::Fixed(v) => (v, false),
        };
        Self {
            scale,
            adaptive,
            frame_ema_ms: 0.0,
            // Not in the first seconds, while the shaders compile.
            last_change: Some(Instant::now() + std::time::Duration::from_secs(2)),
        }
    }

    /// After a frame of `dt_wall` s: at most one step (0.1 down, 0.05 up) every 0.5 s.
    pub(super) fn update(&mut self, now: Instant, dt_wall: f64) {
        self.frame_ema_ms = 0.9 * self.frame_ema_ms + 0.1 * dt_wall * 1e3;
        if !self.adaptive
            || self
                .last_change
                .is_some_and(|t| now.saturating_duration_since(t).as_secs_f64() < 0.5)
        {
            return;
        }
        let next = if self.frame_ema_ms > SCALE_DOWN_ABOVE_MS {
            (self.scale - 0.1).max(SCALE_MIN)
        } else if self.frame_ema_ms < SCALE_UP_BELOW_MS {
            (self.scale + 0.05).min(1.0)
        } else {
            self.scale
        };
        if next != self.scale {
            self.scale = next;
            self.last_change = Some(now);
        }
    }
}

/// The camera: orbit about the robot (follow) or about the start (fixed).
#[derive(Debug, Clone, Copy)]
pub(super) struct Orbit {
    pub(super) yaw_rad: f64,
    pub(super) pitch_rad: f64,
    pub(super) distance_m: f64,
    pub(super) follow: bool,
}

impl Orbit {
    pub(super) fn camera(&self, robot: [f64; 3]) -> Camera {
        let target = if self.follow { robot } else { [0.0, 0.0, 0.15] };
        let (cy, sy, cp, sp) = (
            self.yaw_rad.cos(),
            self.yaw_rad.sin(),
            self.pitch_rad.cos(),
            self.pitch_rad.sin(),
        );
        Camera {
            eye: [
                target[0] - self.distance_m * cp * cy,
                target[1] - self.distance_m * cp * sy,
                target[2] + self.distance_m * sp,
            ],
            target,
            fov_y_rad: 50f64.to_radians(),
            near_m: 0.05,
            far_m: 200.0,
        }
    }
}
