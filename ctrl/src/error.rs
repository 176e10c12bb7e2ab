//! Errors of controller design and configuration.

/// A controller could not be designed or configured; the message says which input is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DesignError {
    /// A gain or weight is NaN or infinite.
    #[error("`{name}` must be finite, got {value}")]
    NotFinite {
        /// Which parameter.
        name: String,
        /// Its value.
        value: f64,
    },
    /// A gain or weight that must be positive is not.
    #[error("`{name}` must be positive, got {value}")]
    NotPositive {
        /// Which parameter.
        name: String,
        /// Its value.
        value: f64,
    },
    /// A weight matrix is not (semi)definite as required.
    #[error(
        "`{name}` must be symmetric positive {kind}definite (smallest eigenvalue {min_eigenvalue:e})"
    )]
    NotDefinite {
        /// Which matrix.
        name: String,
        /// "" or "semi-".
        kind: &'static str,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
    /// `(A, B)` has an uncontrollable mode that is not stable.
    #[error(
        "(A, B) is not stabilisable: mode {eigenvalue_re:+.4}{eigenvalue_im:+.4}i cannot be moved by the input"
    )]
    NotStabilisable {
        /// Real part of the offending eigenvalue.
        eigenvalue_re: f64,
        /// Imaginary part.
        eigenvalue_im: f64,
    },
    /// A matrix equation solver did not converge.
    #[error("{solver} did not converge: {detail}")]
    NoConvergence {
        /// Which solver.
        solver: &'static str,
        /// What happened.
        detail: String,
    },
    /// The closed loop of a design is not stable.
    #[error("closed loop is not stable: eigenvalue with real part {max_real_part:+.4}")]
    Unstable {
        /// Largest real part of the closed-loop eigenvalues.
        max_real_part: f64,
    },
    /// An observer's own error dynamics are not stable (continuous or at the control period).
    #[error("the extended state observer is not stable: {0}")]
    ObserverUnstable(String),
    /// Dimensions of the inputs do not agree.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
}

/// Checks a scalar is finite (and positive when `positive`).
pub fn check_scalar(name: &str, value: f64, positive: bool) -> Result<(), DesignError> {
    if !value.is_finite() {
        return Err(DesignError::NotFinite {
            name: name.to_string(),
            value,
        });
    }
    if positive && value <= 0.0 {
        return Err(DesignError::NotPositive {
            name: name.to_string(),
            value,
        });
    }
    Ok(())
}
