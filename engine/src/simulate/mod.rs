//! Simulation of reduced models: numerical integration of their equations of motion.

pub mod ode;
