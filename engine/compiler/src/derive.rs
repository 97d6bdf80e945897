//! What `#[derive(Reduced)]` does, without the proc-macro API: the macro
//! parses its attributes, hands them over as a [`Request`], and turns each
//! [`Problem`] into a compile error at the span it names.
//!
//! [`expand`] resolves the model file against the crate's directory, checks
//! it, checks the struct's fields against the model's parameters, compiles
//! the model and emits its items, with an `include_str!` of the model and of
//! every model it extends, so that editing them rebuilds the crate.

use std::path::{Path, PathBuf};

use proc_macro2::TokenStream;
use quote::quote;

use crate::codegen;
use crate::compile::Source;
use crate::compile::{check, compile_model, CompileError, Options};
use crate::diag::Diagnostics;

/// The message of a panic caught in the macro (none is expected).
pub const INTERNAL_ERROR: &str =
    "internal error in routh's code generation (please report it with the model file)";

/// The message of a `#[reduced(…)]` option other than `default`.
pub const UNKNOWN_OPTION: &str = "unknown `reduced` option (the one option is `default`)";

/// One field of the struct the macro is applied to.
#[derive(Clone, Debug)]
pub struct Field {
    /// Its name (without `r#`).
    pub name: String,
    /// Whether its type is written `f64`.
    pub is_f64: bool,
}

/// What the macro is applied to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// A struct with named fields (or none).
    Named,
    /// A tuple struct.
    Tuple,
    /// An enum or a union.
    NotAStruct,
}

/// The macro's input.
#[derive(Clone, Debug)]
pub struct Request {
    /// The crate's directory (`CARGO_MANIFEST_DIR`), if set.
    pub manifest_dir: Option<PathBuf>,
    /// The model file as written in `#[model = "…"]`, if given.
    pub model: Option<String>,
    /// What the derive is applied to.
    pub shape: Shape,
    /// Whether the item has generic parameters.
    pub generic: bool,
    /// The struct's name.
    pub type_name: String,
    /// `#[reduced(default)]`: implement `Default` from the parameters'
    /// defaults.
    pub default: bool,
    /// The struct's named fields, in order.
    pub fields: Vec<Field>,
}

/// Where a problem is reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum At {
    /// The model file's path in `#[model = "…"]`.
    Model,
    /// The struct's name.
    Struct,
    /// The struct's generic parameters.
    Generics,
    /// Field `i`'s name.
    Field(usize),
    /// Field `i`'s type.
    FieldType(usize),
}

/// One problem, reported as one compile error.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// Where.
    pub at: At,
    /// What (without rustc's own `error: ` prefix).
    pub message: String,
}

fn problem(at: At, message: impl Into<String>) -> Vec<Problem> {
    vec![Problem {
        at,
        message: message.into(),
    }]
}

/// The items `#[derive(Reduced)]` expands to, or every problem found.
pub fn expand(req: &Request) -> Result<TokenStream, Vec<Problem>> {
    let Some(file) = &req.model else {
        return Err(problem(
            At::Struct,
            "missing the model file: add `#[model = \"path/to/NAME.model\"]` (relative to the crate's directory)",
        ));
    };
    if req.generic {
        return Err(problem(
            At::Generics,
            "a `Reduced` struct cannot be generic: its fields are the model's parameters (f64)",
        ));
    }
    match req.shape {
        Shape::Named => {}
        Shape::Tuple => {
            return Err(problem(
                At::Struct,
                "`Reduced` needs named fields, one per model parameter",
            ))
        }
        Shape::NotAStruct => return Err(problem(
            At::Struct,
            "`Reduced` can only be derived for a struct whose fields are the model's parameters",
        )),
    }
    if Path::new(file).is_absolute() {
        return Err(problem(
            At::Model,
            "the model path must be relative to the crate's directory (CARGO_MANIFEST_DIR), not absolute",
        ));
    }
    let Some(dir) = &req.manifest_dir else {
        return Err(problem(
            At::Model,
            "CARGO_MANIFEST_DIR is not set (build with cargo)",
        ));
    };
    let path = dir.join(file);
    if !path.is_file() {
        return Err(problem(
            At::Model,
            format!("no model file `{file}` (looked for {})", path.display()),
        ));
    }
    let model = match check(Source::File(&path)) {
        Ok(m) => m,
        Err(CompileError::Model(d)) => return Err(diagnostics(&d, dir)),
        Err(e) => return Err(problem(At::Model, format!("{file}: {e}"))),
    };
    let params: Vec<&str> = model.params.iter().map(|p| p.name.as_str()).collect();
    let mut problems = Vec::new();
    for p in &params {
        if !req.fields.iter().any(|f| f.name == *p) {
            problems.push(Problem {
                at: At::Struct,
                message: format!("missing field `{p}: f64` for the model's parameter `{p}`"),
            });
        }
    }
    for (i, f) in req.fields.iter().enumerate() {
        if !params.contains(&f.name.as_str()) {
            problems.push(Problem {
                at: At::Field(i),
                message: format!(
                    "field `{}` is not a parameter of model `{}` (its parameters: {})",
                    f.name,
                    model.name,
                    params.join(", ")
                ),
            });
        } else if !f.is_f64 {
            problems.push(Problem {
                at: At::FieldType(i),
                message: "a model parameter's field must be an `f64`".into(),
            });
        }
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    let opts = codegen::Options {
        type_name: req.type_name.clone(),
        krate: quote!(::routh),
        default: req.default,
    };
    let compiled = compile_model(model, &Options::default())
        .map_err(|e| problem(At::Model, format!("{file}: {e}")))?;
    let tokens = compiled
        .emit(&opts)
        .map_err(|e| problem(At::Model, format!("{file}: {e}")))?;
    // Rebuild when the model (or a model it extends) changes.
    let files: Vec<String> = compiled
        .model
        .paths
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    Ok(quote! {
        const _: () = {
            #( let _ = include_str!(#files); )*
        };
        #tokens
    })
}

/// One problem per diagnostic, rendered with paths relative to the crate's
/// directory and without the `error: ` rustc adds itself.
fn diagnostics(d: &Diagnostics, dir: &Path) -> Vec<Problem> {
    let prefix = format!("{}/", dir.display());
    d.items
        .iter()
        .map(|item| {
            let one = Diagnostics {
                sources: d.sources.clone(),
                items: vec![item.clone()],
            };
            let text = one.to_string().replace(&prefix, "");
            Problem {
                at: At::Model,
                message: text.strip_prefix("error: ").unwrap_or(&text).to_string(),
            }
        })
        .collect()
}
