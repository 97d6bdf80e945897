//! `#[derive(Reduced)]`: a thin shim over `routh_compiler::derive`.
//!
//! ```text
//! #[derive(Reduced)]
//! #[model = "models/chaplygin_beanie.model"]
//! #[reduced(default)] // optional: `Default` from the model's defaults
//! pub struct ChaplyginBeanie { pub m: f64, pub l: f64, pub J_B: f64, pub J_J: f64 }
//! ```
//!
//! The model path is relative to the crate's `CARGO_MANIFEST_DIR`. The
//! macro parses its attributes and the struct, and the compiler does the
//! rest: it reads, checks and reduces the model, checks the fields against
//! the model's parameters, and emits the implementation of
//! `routh::Reduced`. Each problem becomes a `compile_error!` at its own
//! span; the macro never panics.

use proc_macro::TokenStream;
use proc_macro2::Span;
use quote::ToTokens;
use routh_compiler::derive::{expand, At, Field, Request, Shape, INTERNAL_ERROR, UNKNOWN_OPTION};
use syn::{ext::IdentExt, spanned::Spanned, Data, DeriveInput, Error, Fields, LitStr, Meta};

/// Implements `routh::Reduced` for a parameter struct from a model file.
#[proc_macro_derive(Reduced, attributes(model, reduced))]
pub fn derive_reduced(input: TokenStream) -> TokenStream {
    let input = syn::parse_macro_input!(input as DeriveInput);
    std::panic::catch_unwind(|| derive(&input))
        .unwrap_or_else(|_| Err(Error::new(input.ident.span(), INTERNAL_ERROR)))
        .unwrap_or_else(Error::into_compile_error)
        .into()
}

/// `#[model = "…"]` (the path and its span) and `#[reduced(default)]`.
fn attrs(input: &DeriveInput) -> syn::Result<(Option<(String, Span)>, bool)> {
    let (mut model, mut default) = (None, false);
    for a in &input.attrs {
        if a.path().is_ident("model") {
            let Meta::NameValue(nv) = &a.meta else {
                let msg = "write the model file as `#[model = \"path/to/NAME.model\"]`";
                return Err(Error::new(a.meta.span(), msg));
            };
            let msg = "the model file must be a string literal";
            let s: LitStr = syn::parse2(nv.value.to_token_stream())
                .map_err(|_| Error::new(nv.value.span(), msg))?;
            if model.replace((s.value(), s.span())).is_some() {
                return Err(Error::new(a.span(), "only one `#[model = …]` is allowed"));
            }
        } else if a.path().is_ident("reduced") {
            a.parse_nested_meta(|m| {
                let ok = m.path.is_ident("default");
                ok.then(|| default = true)
                    .ok_or_else(|| m.error(UNKNOWN_OPTION))
            })?;
        }
    }
    Ok((model, default))
}

fn derive(input: &DeriveInput) -> syn::Result<proc_macro2::TokenStream> {
    let (model, default) = attrs(input)?;
    let (shape, fields): (_, Vec<&syn::Field>) = match &input.data {
        Data::Struct(s) if matches!(s.fields, Fields::Unnamed(_)) => (Shape::Tuple, vec![]),
        Data::Struct(s) => (Shape::Named, s.fields.iter().collect()),
        _ => (Shape::NotAStruct, vec![]),
    };
    let field = |f: &&syn::Field| Field {
        name: f
            .ident
            .as_ref()
            .map(|i| i.unraw().to_string())
            .unwrap_or_default(),
        is_f64: matches!(&f.ty, syn::Type::Path(p) if p.qself.is_none() && p.path.is_ident("f64")),
    };
    let request = Request {
        manifest_dir: std::env::var_os("CARGO_MANIFEST_DIR").map(Into::into),
        model: model.as_ref().map(|m| m.0.clone()),
        shape,
        generic: !input.generics.params.is_empty(),
        type_name: input.ident.to_string(),
        default,
        fields: fields.iter().map(field).collect(),
    };
    expand(&request).map_err(|problems| {
        let span = |at| match at {
            At::Model => model.as_ref().map_or(input.ident.span(), |m| m.1),
            At::Struct => input.ident.span(),
            At::Generics => input.generics.span(),
            At::Field(i) => fields[i].ident.span(),
            At::FieldType(i) => fields[i].ty.span(),
        };
        let errors = problems
            .into_iter()
            .map(|p| Error::new(span(p.at), p.message));
        errors
            .reduce(|mut all, e| {
                all.combine(e);
                all
            })
            .expect("a failure has a problem")
    })
}
