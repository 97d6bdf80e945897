//! Source syntax: the expression language shared by the command line and
//! model files ([`expr`]), the syntax tree ([`ast`]), and the lowering of
//! expressions to the CAS with planar vectors and one-forms ([`lower`]).

pub mod ast;
pub mod expr;
pub mod lower;

pub use expr::{parse_expr, ParseError};

use pest::Parser;

use crate::diag::{Diagnostic, SourceId, Span};
use ast::{Expr, ModelFile};

pub(crate) mod grammar {
    #![allow(missing_docs)]
    use pest_derive::Parser;

    #[derive(Parser)]
    #[grammar = "syntax/expr.pest"]
    #[grammar = "syntax/model.pest"]
    pub struct Grammar;
}

use grammar::{Grammar, Rule};

/// Parses a model file's text.
pub fn parse_model(file: SourceId, src: &str) -> Result<ModelFile, Diagnostic> {
    if src.contains('\0') {
        let at = src.find('\0').unwrap_or(0);
        return Err(Diagnostic::error(
            Span::new(file, at, at + 1),
            "this is not a text file (it contains a NUL byte)",
        ));
    }
    ast::check_nesting(file, src)?;
    let mut pairs =
        Grammar::parse(Rule::model_file, src).map_err(|e| from_pest(file, src, e, true))?;
    Ok(ast::build_model(
        file,
        pairs.next().expect("one model file"),
    ))
}

/// Parses a lone expression (the `routh simplify` syntax).
pub fn parse_expr_ast(file: SourceId, src: &str) -> Result<Expr, Diagnostic> {
    ast::check_nesting(file, src)?;
    let mut pairs =
        Grammar::parse(Rule::expr_input, src).map_err(|e| from_pest(file, src, e, false))?;
    Ok(ast::build_expr(file, pairs.next().expect("one expression")))
}

const STATEMENTS: &str = "group, shape, param, let, point, vector, form, body, lagrangian, rayleigh, damping, constraint, drive or output";

fn rule_name(r: &Rule) -> &'static str {
    match r {
        Rule::expr | Rule::number | Rule::ident | Rule::call | Rule::paren | Rule::norm => {
            "an expression"
        }
        Rule::neg | Rule::plus => "an expression",
        Rule::add | Rule::sub | Rule::mul | Rule::div | Rule::pow | Rule::component => {
            "an operator"
        }
        Rule::name | Rule::name_list => "a name",
        Rule::header | Rule::kw_model => "`model NAME` (every model file starts with it)",
        Rule::kw_extends => "`extends`",
        Rule::kw_group
        | Rule::kw_shape
        | Rule::kw_param
        | Rule::kw_let
        | Rule::kw_point
        | Rule::kw_vector
        | Rule::kw_form
        | Rule::kw_body
        | Rule::kw_lagrangian
        | Rule::kw_rayleigh
        | Rule::kw_damping
        | Rule::kw_constraint
        | Rule::kw_drive
        | Rule::kw_output => "a statement",
        Rule::kw_on => "`on`",
        Rule::assign => "`=` or `+=`",
        Rule::drive_mode => "a drive mode (`velocity`, `acceleration` or `torque`)",
        Rule::string => "a \"description\"",
        Rule::body_field => "a body field (`at = p`, `angle`, `mass`, `inertia`, `added_mass`)",
        Rule::param_decl => "a parameter",
        Rule::EOI => "end of input",
        _ => "something else",
    }
}

fn from_pest(file: SourceId, src: &str, e: pest::error::Error<Rule>, model: bool) -> Diagnostic {
    let pos = match e.location {
        pest::error::InputLocation::Pos(p) => p,
        pest::error::InputLocation::Span((s, _)) => s,
    };
    let mut names: Vec<&str> = match &e.variant {
        pest::error::ErrorVariant::ParsingError { positives, .. } => {
            positives.iter().map(rule_name).collect()
        }
        pest::error::ErrorVariant::CustomError { .. } => Vec::new(),
    };
    names.sort_unstable();
    names.dedup();
    // A call starts with a name: when an expression is expected, say so only.
    if names.contains(&"an expression") {
        names.retain(|n| *n != "a name");
    }
    let statement = names.contains(&"a statement");
    let expected = if names.is_empty() {
        "valid syntax".to_string()
    } else {
        names
            .iter()
            .map(|n| {
                if *n == "a statement" && model {
                    "a statement"
                } else {
                    n
                }
            })
            .collect::<Vec<_>>()
            .join(" or ")
    };
    let rest = &src[pos..];
    let word: String = rest
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    let found = match rest.chars().next() {
        Some('\n') | Some('\r') => "end of line".to_string(),
        Some(_) if !word.is_empty() => format!("`{word}`"),
        Some(c) => format!("`{}`", c.escape_debug()),
        None => "end of input".to_string(),
    };
    let len = if word.is_empty() {
        rest.chars().next().map_or(0, char::len_utf8)
    } else {
        word.len()
    };
    let span = Span::new(file, pos, pos + len);
    let opens = src.matches('(').count();
    let closes = src.matches(')').count();
    let mut d = if !model && src.trim().is_empty() {
        Diagnostic::error(span, "empty expression")
    } else if found == "`)`" && expected.contains("operator") {
        Diagnostic::error(span, "unmatched `)`")
    } else if found == "end of input" && opens > closes {
        Diagnostic::error(span, "unclosed `(`")
    } else {
        Diagnostic::error(span, format!("expected {expected}, found {found}"))
    };
    if is_keyword(&word) && expected.contains("an expression") {
        d = d.hint(format!(
            "`{word}` is a keyword and starts a new statement; is the expression before it complete?"
        ));
    } else if model && statement {
        d = d.hint(format!("a statement starts with one of: {STATEMENTS}"));
    }
    d
}

/// Whether a word is a reserved statement keyword.
pub fn is_keyword(word: &str) -> bool {
    matches!(
        word,
        "model"
            | "extends"
            | "group"
            | "shape"
            | "param"
            | "let"
            | "point"
            | "vector"
            | "form"
            | "body"
            | "lagrangian"
            | "rayleigh"
            | "damping"
            | "constraint"
            | "drive"
            | "output"
    )
}
