//! Fixed-step integrators for the ODE plants.

use nalgebra::SVector;

/// Which fixed-step scheme an ODE plant uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical 4th-order Runge-Kutta (the default).
    #[default]
    Rk4,
    /// Semi-implicit (symplectic) Euler on `(q, q̇)` pairs: cheap, energy-stable, 1st order.
    SemiImplicitEuler,
}

/// One classical RK4 step of `ẋ = f(x)` with step `dt`.
pub fn rk4<const N: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    x: &SVector<f64, N>,
    dt: f64,
) -> SVector<f64, N> {
    let k1 = f(x);
    let k2 = f(&(x + k1 * (0.5 * dt)));
    let k3 = f(&(x + k2 * (0.5 * dt)));
    let k4 = f(&(x + k3 * dt));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

/// One semi-implicit Euler step for a state laid out as `[q0, q̇0, q1, q̇1, ...]`: rates are
/// updated first from `f(x)`, then positions from the new rates.
pub fn semi_implicit_euler<const N: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    x: &SVector<f64, N>,
    dt: f64,
) -> SVector<f64, N> {
    let d = f(x);
    let mut out = *x;
    for i in (0..N).step_by(2) {
        out[i + 1] += d[i + 1] * dt;
        out[i] += out[i + 1] * dt;
    }
    out
}

impl Integrator {
    /// One step of `ẋ = f(x)` with this scheme.
    pub fn step<const N: usize>(
        self,
        f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
        x: &SVector<f64, N>,
        dt: f64,
    ) -> SVector<f64, N> {
        match self {
            Integrator::Rk4 => rk4(f, x, dt),
            Integrator::SemiImplicitEuler => semi_implicit_euler(f, x, dt),
        }
    }
}
