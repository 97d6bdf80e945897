//! Simulation: the runtime's solvers and [`Simulation`] (re-exported), a
//! model file simulated as `routh simulate` does it ([`command`]), and the
//! unreduced equations in the original coordinates ([`unreduced`]).
//!
//! A model file simulated without compiling it:
//!
//! ```
//! use routh_analysis::simulate::Simulation;
//! use routh_compiler::Interpreted;
//! use nalgebra::DVector;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/chaplygin_beanie.model");
//! let beanie = Interpreted::load(path).unwrap();
//! // Coordinates (x, y, theta, phi) and their velocities: rolling forward.
//! let q = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0]);
//! let v = DVector::from_vec(vec![1.0, 0.0, 0.0, 0.0]);
//! let run = Simulation::new(&beanie)
//!     .input(|t| DVector::from_vec(vec![(2.0 * t).cos()])) // phi' = cos 2t
//!     .t_end(5.0)
//!     .run_from(&q, &v)
//!     .unwrap();
//! let x = run.column("x").unwrap();
//! assert!(x[x.len() - 1] > 0.5);
//! ```

pub use routh_runtime::simulate::*;

pub mod command;
pub mod unreduced;
