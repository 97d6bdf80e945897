//! The expression parser (pest grammar `expr.pest`, Pratt precedence).
//!
//! Syntax: numbers (`2`, `0.25`, `1.5e-3`, all exact), identifiers with
//! optional primes for time derivatives (`theta`, `x'`, `phi''`), `pi`,
//! `+ - * / ^` with the usual precedence (`^` binds tightest and is
//! right-associative; `-x^2` is `-(x^2)`), parentheses, and the functions
//! `sin cos tan sec csc cot exp log sqrt abs`; planar vectors `(a, b)` with
//! `dot`, `cross`, `rot(angle, v)`, components `v.x`, `v.y` and lengths `|v|`.

use std::fmt;

use crate::cas::{Cas, ExprId};
use crate::diag::{Diagnostic, SourceId, Sources};

use super::lower::{lower, FreeScope, Value};

pub use super::ast::{MAX_DEPTH, MAX_LEN};

/// A syntax error, with its 1-based line and column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// What is wrong.
    pub message: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// The offending source line.
    pub source_line: String,
    /// How to fix it, where a hint helps.
    pub hint: Option<String>,
}

impl ParseError {
    fn from_diagnostic(src: &str, d: Diagnostic) -> ParseError {
        let mut sources = Sources::new();
        let file = sources.add("<expression>", src);
        let byte = d.span.map_or(0, |s| s.start as usize);
        let (line, column) = sources.line_col(file, byte);
        ParseError {
            message: d.message,
            line,
            column,
            source_line: sources.line_text(file, line),
            hint: d.hint,
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "syntax error at line {}, column {}: {}",
            self.line, self.column, self.message
        )?;
        writeln!(f, "  {}", self.source_line)?;
        write!(f, "  {}^", " ".repeat(self.column - 1))?;
        if let Some(h) = &self.hint {
            write!(f, "\n  hint: {h}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ParseError {}

/// Parses an expression into `cas`; every name is a free symbol, and the
/// result must be a scalar.
pub fn parse_expr(cas: &mut Cas, src: &str) -> Result<ExprId, ParseError> {
    let file = SourceId(0);
    let ast = super::parse_expr_ast(file, src).map_err(|d| ParseError::from_diagnostic(src, d))?;
    match lower(cas, &mut FreeScope, &ast).map_err(|d| ParseError::from_diagnostic(src, d))? {
        Value::Scalar(e) => Ok(e),
        v => Err(ParseError::from_diagnostic(
            src,
            Diagnostic::error(
                ast.span,
                format!("the expression is {}, not a scalar", v.describe()),
            ),
        )),
    }
}
