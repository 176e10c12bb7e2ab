//! pso
