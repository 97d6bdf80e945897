//! Geometric mechanics: groups as data ([`group`]) and the reduction of a
//! checked model to every object of THEORY.md ([`reduce`]).

pub mod group;
pub mod reduce;
pub mod report;
pub mod verify;

pub use reduce::{reduce, Case, Eigenvalues, Equations, ReduceError, Reduction};
