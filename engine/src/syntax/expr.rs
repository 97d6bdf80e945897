//! The expression parser (pest grammar `expr.pest`, Pratt precedence).
//!
//! Syntax: numbers (`2`, `0.25`, `1.5e-3`, all exact), identifiers with
//! optional primes for time derivatives (`theta`, `x'`, `phi''`), `pi`,
//! `+ - * / ^` with the usual precedence (`^` binds tightest and is
//! right-associative; `-x^2` is `-(x^2)`), parentheses, and the functions
//! `sin cos tan sec csc cot exp log sqrt abs`.

use std::cell::RefCell;
use std::fmt;
use std::sync::OnceLock;

use crate::cas::{Cas, ExprId, Func, Symbol};
use pest::iterators::{Pair, Pairs};
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser;

mod grammar {
    #![allow(missing_docs)]
    use pest_derive::Parser;

    #[derive(Parser)]
    #[grammar = "syntax/expr.pest"]
    pub struct ExprParser;
}

use grammar::{ExprParser, Rule};

/// Deepest nesting of parentheses and unary operators accepted.
pub const MAX_DEPTH: usize = 200;
/// Longest expression accepted, in bytes.
pub const MAX_LEN: usize = 1 << 20;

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
}

impl ParseError {
    fn at(src: &str, byte: usize, message: String) -> ParseError {
        let byte = byte.min(src.len());
        let before = &src[..byte];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before[line_start..].chars().count() + 1;
        // Control characters would garble the caret line: show them as `?`.
        let source_line = src[line_start..]
            .lines()
            .next()
            .unwrap_or("")
            .chars()
            .map(|c| match c {
                '\t' => ' ',
                c if c.is_control() => '?',
                c => c,
            })
            .collect();
        ParseError {
            message,
            line,
            column,
            source_line,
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
        write!(f, "  {}^", " ".repeat(self.column - 1))
    }
}

impl std::error::Error for ParseError {}

fn pratt() -> &'static PrattParser<Rule> {
    static P: OnceLock<PrattParser<Rule>> = OnceLock::new();
    P.get_or_init(|| {
        PrattParser::new()
            .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
            .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
            .op(Op::prefix(Rule::neg) | Op::prefix(Rule::plus))
            .op(Op::infix(Rule::pow, Assoc::Right))
    })
}

/// Parses an expression into `cas`.
pub fn parse_expr(cas: &mut Cas, src: &str) -> Result<ExprId, ParseError> {
    check_limits(src)?;
    let pairs = ExprParser::parse(Rule::expr_input, src).map_err(|e| from_pest(src, e))?;
    let expr = pairs
        .into_iter()
        .next()
        .expect("grammar yields one expression");
    build(&RefCell::new(cas), src, expr.into_inner())
}

/// Refuses input that is too long or nested too deeply before pest sees it,
/// so no input can exhaust the stack.
fn check_limits(src: &str) -> Result<(), ParseError> {
    if src.len() > MAX_LEN {
        return Err(ParseError::at(
            src,
            0,
            format!("expression longer than {MAX_LEN} bytes"),
        ));
    }
    let (mut depth, mut unary, mut pows) = (0usize, 0usize, 0usize);
    let mut prev_operand = false;
    for (i, ch) in src.char_indices() {
        match ch {
            '(' => {
                depth += 1;
                prev_operand = false;
            }
            ')' => {
                depth = depth.saturating_sub(1);
                prev_operand = true;
            }
            '-' | '+' if !prev_operand => unary += 1,
            '+' | '-' | '*' | '/' => {
                // A binary operator ends a chain of right-associative powers.
                pows = 0;
                prev_operand = false;
            }
            '^' => {
                pows += 1;
                prev_operand = false;
            }
            c if c.is_whitespace() => continue,
            c if c.is_alphanumeric() || c == '_' || c == '.' || c == '\'' => {
                unary = 0;
                prev_operand = true;
            }
            _ => prev_operand = false,
        }
        if depth + unary > MAX_DEPTH || pows > MAX_DEPTH {
            return Err(ParseError::at(
                src,
                i,
                format!("expression nested more than {MAX_DEPTH} levels deep"),
            ));
        }
    }
    Ok(())
}

fn rule_name(r: &Rule) -> &'static str {
    match r {
        Rule::expr | Rule::number | Rule::ident | Rule::call | Rule::name => "an expression",
        Rule::add | Rule::sub | Rule::mul | Rule::div | Rule::pow => "an operator",
        Rule::neg | Rule::plus => "an expression",
        Rule::EOI => "end of input",
        _ => "something else",
    }
}

fn from_pest(src: &str, e: pest::error::Error<Rule>) -> ParseError {
    let pos = match e.location {
        pest::error::InputLocation::Pos(p) => p,
        pest::error::InputLocation::Span((s, _)) => s,
    };
    let expected = match &e.variant {
        pest::error::ErrorVariant::ParsingError { positives, .. } => {
            let mut names: Vec<&str> = positives.iter().map(rule_name).collect();
            names.sort_unstable();
            names.dedup();
            if names.is_empty() {
                "a valid expression".to_string()
            } else {
                names.join(" or ")
            }
        }
        pest::error::ErrorVariant::CustomError { message } => message.clone(),
    };
    let found = match src[pos..].chars().next() {
        Some('\n') => "end of line".to_string(),
        Some(c) => format!("`{}`", c.escape_debug()),
        None => "end of input".to_string(),
    };
    let message = if src.trim().is_empty() {
        "empty expression".to_string()
    } else if found == "`)`" && expected.contains("operator") {
        "unmatched `)`".to_string()
    } else if found == "end of input" && src.matches('(').count() > src.matches(')').count() {
        "unclosed `(`".to_string()
    } else {
        format!("expected {expected}, found {found}")
    };
    ParseError::at(src, pos, message)
}

type Ws<'a> = RefCell<&'a mut Cas>;

fn build(cas: &Ws<'_>, src: &str, pairs: Pairs<'_, Rule>) -> Result<ExprId, ParseError> {
    pratt()
        .map_primary(|p| primary(cas, src, p))
        .map_prefix(|op, rhs| {
            let rhs = rhs?;
            Ok(match op.as_rule() {
                Rule::neg => cas.borrow_mut().neg(rhs),
                _ => rhs,
            })
        })
        .map_infix(|lhs, op, rhs| {
            let (lhs, rhs) = (lhs?, rhs?);
            let mut c = cas.borrow_mut();
            Ok(match op.as_rule() {
                Rule::add => c.add2(lhs, rhs),
                Rule::sub => c.sub(lhs, rhs),
                Rule::mul => c.mul2(lhs, rhs),
                Rule::div => c.div(lhs, rhs),
                _ => c.pow(lhs, rhs),
            })
        })
        .parse(pairs)
}

fn primary(cas: &Ws<'_>, src: &str, p: Pair<'_, Rule>) -> Result<ExprId, ParseError> {
    let start = p.as_span().start();
    match p.as_rule() {
        Rule::number => {
            let q = crate::cas::num::parse_decimal(p.as_str()).ok_or_else(|| {
                ParseError::at(
                    src,
                    start,
                    format!("number `{}` is out of range", p.as_str()),
                )
            })?;
            Ok(cas.borrow_mut().num(q))
        }
        Rule::ident => {
            let text = p.as_str();
            let name = text.trim_end_matches('\'');
            let primes = text.len() - name.len();
            if name == "pi" {
                if primes > 0 {
                    return Err(ParseError::at(
                        src,
                        start,
                        "`pi` is a constant and has no time derivative".into(),
                    ));
                }
                return Ok(cas.borrow_mut().pi());
            }
            if Func::from_name(name).is_some() || name == "sqrt" {
                return Err(ParseError::at(
                    src,
                    start,
                    format!("`{name}` is a function; write `{name}(...)`"),
                ));
            }
            let primes = u8::try_from(primes)
                .ok()
                .filter(|&n| n <= 8)
                .ok_or_else(|| {
                    ParseError::at(src, start, "more than 8 primes on a symbol".into())
                })?;
            Ok(cas.borrow_mut().symbol(Symbol::new(name, primes)))
        }
        Rule::call => {
            let mut inner = p.into_inner();
            let name = inner.next().expect("call has a name");
            let arg = inner.next().expect("call has an argument");
            let a = build(cas, src, arg.into_inner())?;
            let fname = name.as_str();
            if fname == "sqrt" {
                return Ok(cas.borrow_mut().sqrt(a));
            }
            let f = Func::from_name(fname).ok_or_else(|| {
                ParseError::at(
                    src,
                    start,
                    format!(
                        "unknown function `{fname}` (known: sin, cos, tan, sec, csc, cot, exp, log, sqrt, abs)"
                    ),
                )
            })?;
            Ok(cas.borrow_mut().func(f, a))
        }
        Rule::expr => build(cas, src, p.into_inner()),
        r => unreachable!("unexpected primary {r:?}"),
    }
}
