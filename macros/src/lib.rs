//! `#[derive(Reduced)]`: a thin shim over `routh_engine::codegen`.
//!
//! ```text
//! #[derive(Reduced)]
//! #[model = "models/chaplygin_beanie.model"]
//! #[reduced(default)] // optional: `Default` from the model's defaults
//! pub struct ChaplyginBeanie { pub m: f64, pub l: f64, pub J_B: f64, pub J_J: f64 }
//! ```
//!
//! The model path is relative to the crate's `CARGO_MANIFEST_DIR`. The
//! macro reads, checks and reduces the model at compile time, checks the
//! struct's fields against the model's parameters, and emits the
//! implementation of `routh::Reduced`; the model file (and every file it
//! extends) is included with `include_str!`, so editing it rebuilds. Every
//! problem becomes one `compile_error!`; the macro never panics.

use std::path::{Path, PathBuf};

use proc_macro::TokenStream;
use proc_macro2::Span;
use quote::quote;
use syn::{spanned::Spanned, Data, DeriveInput, Expr, Fields, Lit, Meta};

/// Implements `routh::Reduced` for a parameter struct from a model file.
#[proc_macro_derive(Reduced, attributes(model, reduced))]
pub fn derive_reduced(input: TokenStream) -> TokenStream {
    let input = match syn::parse::<DeriveInput>(input) {
        Ok(i) => i,
        Err(e) => return e.to_compile_error().into(),
    };
    let out = std::panic::catch_unwind(|| expand(&input)).unwrap_or_else(|_| {
        Err(syn::Error::new(
            input.ident.span(),
            "internal error in routh's code generation (please report it with the model file)",
        ))
    });
    match out {
        Ok(t) => t.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

struct Attrs {
    model: Option<(String, Span)>,
    default: bool,
}

fn attrs(input: &DeriveInput) -> syn::Result<Attrs> {
    let mut out = Attrs {
        model: None,
        default: false,
    };
    for a in &input.attrs {
        if a.path().is_ident("model") {
            let Meta::NameValue(nv) = &a.meta else {
                return Err(syn::Error::new(
                    a.meta.span(),
                    "write the model file as `#[model = \"path/to/NAME.model\"]`",
                ));
            };
            let Expr::Lit(l) = &nv.value else {
                return Err(syn::Error::new(
                    nv.value.span(),
                    "the model file must be a string literal",
                ));
            };
            let Lit::Str(s) = &l.lit else {
                return Err(syn::Error::new(
                    l.span(),
                    "the model file must be a string literal",
                ));
            };
            if out.model.is_some() {
                return Err(syn::Error::new(
                    a.span(),
                    "only one `#[model = …]` is allowed",
                ));
            }
            out.model = Some((s.value(), s.span()));
        } else if a.path().is_ident("reduced") {
            a.parse_nested_meta(|m| {
                if m.path.is_ident("default") {
                    out.default = true;
                    Ok(())
                } else {
                    Err(m.error("unknown `reduced` option (the one option is `default`)"))
                }
            })?;
        }
    }
    Ok(out)
}

fn expand(input: &DeriveInput) -> syn::Result<proc_macro2::TokenStream> {
    let ident = &input.ident;
    let a = attrs(input)?;
    let Some((file, file_span)) = a.model else {
        return Err(syn::Error::new(
            ident.span(),
            "missing the model file: add `#[model = \"path/to/NAME.model\"]` (relative to the crate's directory)",
        ));
    };
    if !input.generics.params.is_empty() {
        return Err(syn::Error::new(
            input.generics.span(),
            "a `Reduced` struct cannot be generic: its fields are the model's parameters (f64)",
        ));
    }
    let fields = match &input.data {
        Data::Struct(s) => match &s.fields {
            Fields::Named(f) => f.named.iter().collect::<Vec<_>>(),
            Fields::Unit => Vec::new(),
            Fields::Unnamed(_) => {
                return Err(syn::Error::new(
                    ident.span(),
                    "`Reduced` needs named fields, one per model parameter",
                ))
            }
        },
        _ => return Err(syn::Error::new(
            ident.span(),
            "`Reduced` can only be derived for a struct whose fields are the model's parameters",
        )),
    };
    if Path::new(&file).is_absolute() {
        return Err(syn::Error::new(
            file_span,
            "the model path must be relative to the crate's directory (CARGO_MANIFEST_DIR), not absolute",
        ));
    }
    let dir = std::env::var("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .map_err(|_| {
            syn::Error::new(
                file_span,
                "CARGO_MANIFEST_DIR is not set (build with cargo)",
            )
        })?;
    let path = dir.join(&file);
    if !path.is_file() {
        return Err(syn::Error::new(
            file_span,
            format!("no model file `{file}` (looked for {})", path.display()),
        ));
    }
    let model = routh_engine::model::load(&path).map_err(|d| {
        let prefix = format!("{}/", dir.display());
        // rustc prefixes `error: ` itself; drop the rendered diagnostic's own.
        let msg = d.to_string().replace(&prefix, "");
        syn::Error::new(file_span, msg.strip_prefix("error: ").unwrap_or(&msg))
    })?;
    // Fields against parameters.
    let mut problems = Vec::new();
    let params: Vec<&str> = model.params.iter().map(|p| p.name.as_str()).collect();
    let names: Vec<String> = fields
        .iter()
        .filter_map(|f| f.ident.as_ref())
        .map(|i| i.to_string().trim_start_matches("r#").to_string())
        .collect();
    let missing: Vec<&str> = params
        .iter()
        .copied()
        .filter(|p| !names.iter().any(|n| n == p))
        .collect();
    let extra: Vec<&str> = names
        .iter()
        .map(String::as_str)
        .filter(|n| !params.contains(n))
        .collect();
    if !missing.is_empty() {
        problems.push(format!(
            "missing field{} for the model's parameter{}: {}",
            if missing.len() == 1 { "" } else { "s" },
            if missing.len() == 1 { "" } else { "s" },
            missing
                .iter()
                .map(|m| format!("`{m}: f64`"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if !extra.is_empty() {
        problems.push(format!(
            "field{} {} {} not a parameter of model `{}` (its parameters: {})",
            if extra.len() == 1 { "" } else { "s" },
            extra
                .iter()
                .map(|m| format!("`{m}`"))
                .collect::<Vec<_>>()
                .join(", "),
            if extra.len() == 1 { "is" } else { "are" },
            model.name,
            params.join(", ")
        ));
    }
    if !problems.is_empty() {
        return Err(syn::Error::new(ident.span(), problems.join("; ")));
    }
    for f in &fields {
        let is_f64 =
            matches!(&f.ty, syn::Type::Path(p) if p.qself.is_none() && p.path.is_ident("f64"));
        if !is_f64 {
            return Err(syn::Error::new(
                f.ty.span(),
                "a model parameter's field must be an `f64`",
            ));
        }
    }
    let opts = routh_engine::codegen::Options {
        type_name: ident.to_string(),
        krate: quote!(::routh),
        default: a.default,
    };
    let generated = routh_engine::codegen::generate_model(&model, &opts)
        .map_err(|e| syn::Error::new(file_span, format!("{file}: {e}")))?;
    // Rebuild when the model (or a model it extends) changes.
    let model_dir = path.parent().map(Path::to_path_buf).unwrap_or(dir);
    let mut files = vec![path.display().to_string()];
    for anc in &model.ancestors {
        files.push(model_dir.join(format!("{anc}.model")).display().to_string());
    }
    let tokens = generated.tokens;
    Ok(quote! {
        const _: () = {
            #( let _ = include_str!(#files); )*
        };
        #tokens
    })
}
