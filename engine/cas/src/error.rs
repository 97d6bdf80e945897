//! Errors of the symbolic core.

use thiserror::Error;

/// What can go wrong in symbolic work.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum CasError {
    /// An expansion or product would exceed the size budget; the message
    /// names what was refused.
    #[error("expression too large: {0} exceeds the size budget")]
    TooLarge(String),
    /// A division by an expression that is identically zero.
    #[error("division by zero")]
    DivisionByZero,
    /// A value that is not a real number: the logarithm of zero or of a
    /// negative number, an even root of a negative number.
    #[error("{0} is not a real number")]
    NotReal(String),
    /// A matrix operation was given matrices of incompatible shapes.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A matrix that must be invertible is singular.
    #[error("the matrix is singular")]
    Singular,
}
