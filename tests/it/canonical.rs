//! Snapshot of the canonical forms of a table of inputs: identities reduce
//! to 0, non-identities keep a readable form.

use routh::cas::Cas;
use routh::syntax::parse_expr;

/// The canonical text of `src`, or its error.
fn check(src: &str) -> String {
    let mut cas = Cas::new();
    let e = match parse_expr(&mut cas, src) {
        Ok(e) => e,
        Err(err) => return err.to_string(),
    };
    match cas.simplify(e) {
        Ok(s) => cas.to_text(s),
        Err(err) => format!("error: {err}"),
    }
}

const INPUTS: &str = include_str!("canonical_inputs.txt");

#[test]
fn canonical_forms() {
    let mut out = String::new();
    for line in INPUTS
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
    {
        out.push_str(&format!("{line}\n  => {}\n", check(line)));
    }
    insta::assert_snapshot!(out);
}
