//! routh: a compiler for geometric mechanics.
//!
//! A planar robot written as a model file (group and shape coordinates, a
//! Lagrangian, dissipation, constraints) goes through a pipeline that derives
//! the objects of Lagrangian reduction symbolically and emits specialised
//! code for them.
//! This crate holds the whole pipeline; today it contains its foundation:
//!
//! - [`cas`]: the computer-algebra core (hash-consed expressions, the
//!   canonical normal form of rational trigonometric expressions, exact
//!   multivariate gcd, derivatives, symbolic matrices, printers and a numeric
//!   tape);
//! - [`syntax`]: the expression syntax shared by the command line and model
//!   files.
//!
//! ```
//! use routh_engine::cas::Cas;
//! use routh_engine::syntax::parse_expr;
//!
//! let mut cas = Cas::new();
//! let e = parse_expr(&mut cas, "(a*b + a*c)/(a*(b + c)) + sin(2*x) - 2*sin(x)*cos(x)").unwrap();
//! let s = cas.simplify(e).unwrap();
//! assert_eq!(cas.to_text(s), "1");
//! ```

#![warn(missing_docs, rust_2018_idioms, unused_qualifications)]

pub mod analysis;
pub mod cas;
pub mod codegen;
pub mod diag;
pub mod interpret;
pub mod mechanics;
pub mod model;
#[cfg(feature = "plot")]
pub mod plot;
pub mod reduced;
pub mod reproduce;
pub mod simulate;
pub mod syntax;

pub use interpret::Interpreted;
/// nalgebra, whose fixed-size types generated code uses.
pub use nalgebra;
pub use reduced::{Connection, Info, Matrix, Reduced, Vector};
