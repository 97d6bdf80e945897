//! Reading model files and following `extends` to the root of the chain.

use std::path::{Path, PathBuf};

use crate::diag::{did_you_mean, Diagnostic, Diagnostics, Sources};
use crate::syntax::ast::{ModelFile, MAX_LEN};
use crate::syntax::parse_model;

/// Longest `extends` chain followed.
pub const MAX_EXTENDS: usize = 16;

/// A model and its ancestors, parsed: `files[0]` is the root ancestor, the
/// last is the model itself.
pub struct Chain {
    /// The source texts.
    pub sources: Sources,
    /// The parsed files, ancestors first.
    pub files: Vec<ModelFile>,
    /// The path each file was read from, in the same order (`None` for a
    /// model given as text).
    pub paths: Vec<Option<PathBuf>>,
}

/// Reads a model file from disk with its ancestors (looked up as
/// `NAME.model` beside it).
pub fn read_chain(path: &Path) -> Result<Chain, Diagnostics> {
    let mut sources = Sources::new();
    let text = match read_text(path) {
        Ok(t) => t,
        Err(msg) => {
            return Err(Diagnostics {
                sources,
                items: vec![Diagnostic::global(msg)],
            })
        }
    };
    let dir = path.parent().map(Path::to_path_buf);
    let name = path.display().to_string();
    chain_from(
        sources_add(&mut sources, &name, text),
        sources,
        dir,
        Some(path),
    )
}

/// Parses a model from text; `extends` is looked up in `dir` (none: a model
/// that extends another is an error).
pub fn chain_from_str(name: &str, text: &str, dir: Option<&Path>) -> Result<Chain, Diagnostics> {
    let mut sources = Sources::new();
    let id = sources.add(name, text);
    chain_from(id, sources, dir.map(Path::to_path_buf), None)
}

fn sources_add(sources: &mut Sources, name: &str, text: String) -> crate::diag::SourceId {
    sources.add(name, text)
}

/// An I/O error in words that do not depend on the platform.
fn io_words(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        k => k.to_string(),
    }
}

fn read_text(path: &Path) -> Result<String, String> {
    let meta = std::fs::metadata(path)
        .map_err(|e| format!("cannot read `{}`: {}", path.display(), io_words(&e)))?;
    if meta.is_dir() {
        return Err(format!(
            "`{}` is a directory, not a model file",
            path.display()
        ));
    }
    if meta.len() > MAX_LEN as u64 {
        return Err(format!(
            "`{}` is {} bytes; model files are limited to {MAX_LEN} bytes",
            path.display(),
            meta.len()
        ));
    }
    let bytes = std::fs::read(path)
        .map_err(|e| format!("cannot read `{}`: {}", path.display(), io_words(&e)))?;
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "`{}` is not UTF-8 text (invalid byte at offset {})",
            path.display(),
            e.utf8_error().valid_up_to()
        )
    })
}

fn chain_from(
    first: crate::diag::SourceId,
    mut sources: Sources,
    dir: Option<PathBuf>,
    first_path: Option<&Path>,
) -> Result<Chain, Diagnostics> {
    let mut files: Vec<ModelFile> = Vec::new();
    let mut paths: Vec<Option<PathBuf>> = Vec::new();
    let mut id = first;
    // The path each file was read from (the first may be text only).
    let mut path: Option<PathBuf> = first_path.map(Path::to_path_buf);
    loop {
        let text = sources.get(id).text.clone();
        let file = match parse_model(id, &text) {
            Ok(f) => f,
            Err(d) => {
                return Err(Diagnostics {
                    sources,
                    items: vec![d],
                })
            }
        };
        {
            if let Some(stem) = path
                .as_deref()
                .and_then(Path::file_stem)
                .and_then(|s| s.to_str())
            {
                if stem != file.name.text {
                    let d = Diagnostic::error(
                        file.name.span,
                        format!("model `{}` is in a file named `{stem}.model`", file.name.text),
                    )
                    .hint(format!(
                        "name the model after its file (`model {stem}`): `extends` finds models by file name"
                    ));
                    return Err(Diagnostics {
                        sources,
                        items: vec![d],
                    });
                }
            }
        }
        let parent = file.extends.clone();
        files.push(file);
        paths.push(path.clone());
        let Some(parent) = parent else { break };
        let fail = |sources: Sources, d: Diagnostic| {
            Err(Diagnostics {
                sources,
                items: vec![d],
            })
        };
        if let Some(prev) = files.iter().find(|f| f.name.text == parent.text) {
            let mut d = Diagnostic::error(
                parent.span,
                if files.len() == 1 {
                    format!("`extends` cycle: `{}` extends itself", parent.text)
                } else {
                    let names: Vec<&str> = files.iter().map(|f| f.name.text.as_str()).collect();
                    format!("`extends` cycle: {} -> {}", names.join(" -> "), parent.text)
                },
            )
            .label("extended here")
            .note(
                prev.name.span,
                format!("`{}` is declared here", prev.name.text),
            );
            let names: Vec<&str> = files.iter().map(|f| f.name.text.as_str()).collect();
            d = d.hint(format!(
                "the chain is {} -> {}",
                names.join(" -> "),
                parent.text
            ));
            return fail(sources, d);
        }
        if files.len() > MAX_EXTENDS {
            // `files` holds the model and its ancestors so far.
            let d = Diagnostic::error(
                parent.span,
                format!("`extends` chain deeper than {MAX_EXTENDS} ancestors"),
            );
            return fail(sources, d);
        }
        let Some(dir) = &dir else {
            let d = Diagnostic::error(
                parent.span,
                format!(
                    "cannot find model `{}`: this source has no directory to look in",
                    parent.text
                ),
            );
            return fail(sources, d);
        };
        let parent_path = dir.join(format!("{}.model", parent.text));
        let text = match read_text(&parent_path) {
            Ok(t) => t,
            Err(msg) => {
                let mut d = Diagnostic::error(
                    parent.span,
                    format!("cannot extend `{}`: {msg}", parent.text),
                )
                .label("no such model");
                let known = models_in(dir);
                if let Some(s) = did_you_mean(&parent.text, known.iter().map(String::as_str)) {
                    d = d.hint(format!("did you mean `{s}`?"));
                } else if !known.is_empty() {
                    d = d.hint(format!(
                        "models in `{}`: {}",
                        dir.display(),
                        known.join(", ")
                    ));
                }
                return fail(sources, d);
            }
        };
        id = sources.add(parent_path.display().to_string(), text);
        path = Some(parent_path);
    }
    files.reverse();
    paths.reverse();
    Ok(Chain {
        sources,
        files,
        paths,
    })
}

/// The model names (`*.model` stems) in a directory, sorted.
pub fn models_in(dir: &Path) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            (p.extension()? == "model").then(|| p.file_stem()?.to_str().map(String::from))?
        })
        .collect();
    out.sort();
    out
}
