//! routh's compiler: from a model file to the reduced mechanics of that
//! model and the code that evaluates it.
//!
//! - [`syntax`]: the expression syntax shared by the command line and model
//!   files, and the model-file grammar;
//! - [`model`]: loading (`extends` chains) and checking model files into a
//!   [`model::Model`], with [`diag`]nostics that point at the source;
//! - [`mechanics`]: groups as data, the reduction to every object of
//!   Lagrangian reduction, the reports, and the cross-check against the
//!   unreduced equations;
//! - [`codegen`]: straight-line programs and the Rust tokens of
//!   `#[derive(Reduced)]`;
//! - [`interpret`]: the same programs on a numeric tape ([`Interpreted`]);
//! - [`compile`](mod@compile): the pipeline that joins them.
//!
//! Expressions live in routh's computer-algebra core, re-exported as
//! [`cas`].
//!
//! ```
//! use routh_compiler::cas::Cas;
//! use routh_compiler::syntax::parse_expr;
//!
//! let mut cas = Cas::new();
//! let e = parse_expr(&mut cas, "(a*b + a*c)/(a*(b + c)) + sin(2*x) - 2*sin(x)*cos(x)").unwrap();
//! let s = cas.simplify(e).unwrap();
//! assert_eq!(cas.to_text(s), "1");
//! ```

#![warn(missing_docs, rust_2018_idioms, unused_qualifications)]

/// routh's computer-algebra core (the `routh-cas` crate).
pub use routh_cas as cas;

pub mod codegen;
pub mod compile;
pub mod derive;
pub mod diag;
pub mod interpret;
pub mod mechanics;
pub mod model;
pub mod syntax;

#[cfg(test)]
mod cas_tests;

pub use compile::{compile, CompileError, Compiled, Goal, Source};
pub use interpret::Interpreted;
