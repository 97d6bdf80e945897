//! Source syntax: the expression language (and, later, model files).

pub mod expr;

pub use expr::{parse_expr, ParseError};
