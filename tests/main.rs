//! The integration tests of sphere-twin, one module per invariant (one binary, one link).

mod bundled;
mod nist_strd;
mod care_lyapunov;
mod cli_design;
mod cli_model;
mod comparison;
mod controllers;
mod drivetrain;
mod energy;
mod equilibrium;
mod hsmc;
mod linearization;
mod loss_of_control;
mod mass_matrix;
mod momentum_step;
mod mrac_lyapunov;
mod pso_fuzzy;
mod rapier_twin;
mod reduction;
mod robot_file;
mod scenarios;
mod sweep;
mod terrain_contact;
mod turning;
mod viewer;
mod viz;
