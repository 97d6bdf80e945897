//! Simulation: numerical integration of reduced equations of motion,
//! driven by inputs, from initial coordinates and velocities.

pub mod ode;
mod run;

pub use ode::{Method, Options, SolveError, Stats};
pub use run::{csv_row, SimError, Simulation, Solved, Streamed, Trajectory};
