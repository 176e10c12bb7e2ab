//! The integration tests of sphere-twin, one module per invariant (one binary, one link).

mod cli_model;
mod energy;
mod equilibrium;
mod linearization;
mod mass_matrix;
mod reduction;
mod robot_file;
