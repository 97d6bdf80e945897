//! Simulation: numerical integration of reduced (and unreduced) equations
//! of motion, driven by inputs, from initial coordinates and velocities.

pub mod ode;
mod run;
pub mod unreduced;

pub use ode::{Method, Options, SolveError, Stats};
pub use run::{SimError, Simulation, Trajectory};
pub mod command;
