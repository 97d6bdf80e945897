//! Bad model files: every fixture in `tests/fixtures/fail/` is refused, each
//! diagnostic points inside its source, and the rendered message is
//! snapshot-tested (one snapshot per fixture, named after it).
//!
//! Conventions for `tests/fixtures/fail/`:
//!
//! - Every `NAME.model` is a case: it must fail to load, and its rendered
//!   diagnostics are the snapshot `it__fixtures__NAME.snap`. Its model is
//!   named `NAME` (unless the mismatch is the point), and its first line is a
//!   `#` comment saying what is wrong with it.
//! - A file whose name starts with `_` (e.g. `_parent.model`) is a helper,
//!   loaded only as the parent of other fixtures through `extends`. It is not
//!   a case: it must load cleanly on its own, so that the fixtures extending it
//!   fail for their own reason. A file that is both a parent and meant to fail
//!   (the `extends_cycle_a`/`extends_cycle_b` pair) is an ordinary case.
//! - Paths are relative to the `tests/` package directory (where cargo runs
//!   the tests), so snapshots show `fixtures/fail/NAME.model`, never a
//!   machine-specific absolute path.

use std::path::{Path, PathBuf};

use routh::diag::{Diagnostics, Span};
use routh::model::load;

/// The fixture directory, relative to the package directory.
const DIR: &str = "fixtures/fail";

/// Fixtures whose problem concerns the whole file, so their diagnostic has no
/// source location (the text is not UTF-8 and cannot be shown).
const WITHOUT_LOCATION: &[&str] = &["binary_not_utf8"];

/// Every `*.model` in the fixture directory, sorted, with its stem.
fn all_files() -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(DIR)
        .unwrap_or_else(|e| panic!("cannot list `{DIR}`: {e}"))
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "model"))
        .map(|p| {
            let stem = p.file_stem().unwrap().to_str().unwrap().to_string();
            // Rebuilt from DIR so the path is relative and uses `/`.
            (stem.clone(), Path::new(DIR).join(format!("{stem}.model")))
        })
        .collect();
    out.sort();
    out
}

/// The failing cases (helpers left out).
fn cases() -> Vec<(String, PathBuf)> {
    all_files()
        .into_iter()
        .filter(|(n, _)| !n.starts_with('_'))
        .collect()
}

/// Asserts that a span lies inside its source, on character boundaries.
fn assert_inside(name: &str, d: &Diagnostics, span: Span, what: &str) {
    let text = &d.sources.get(span.file).text;
    let (s, e) = (span.start as usize, span.end as usize);
    assert!(
        s <= e && e <= text.len(),
        "{name}: {what} span {s}..{e} outside its source of {} bytes:\n{d}",
        text.len()
    );
    assert!(
        text.is_char_boundary(s) && text.is_char_boundary(e),
        "{name}: {what} span {s}..{e} splits a character:\n{d}"
    );
}

/// Loads one case, checks its diagnostics and returns them rendered.
fn check(name: &str, path: &Path) -> String {
    let d = match load(path) {
        Ok(m) => panic!("{name}: the fixture is accepted (model `{}`)", m.name),
        Err(d) => d,
    };
    assert!(!d.items.is_empty(), "{name}: an error without diagnostics");
    for item in &d.items {
        assert!(!item.message.trim().is_empty(), "{name}: an empty message");
        if let Some(span) = item.span {
            assert_inside(name, &d, span, "the");
            let file = &d.sources.get(span.file).name;
            assert!(
                file.starts_with(DIR),
                "{name}: points into `{file}`, outside the fixtures"
            );
        }
        for n in &item.notes {
            assert_inside(name, &d, n.span, "a note's");
        }
    }
    let rendered = d.to_string();
    assert!(
        !rendered.contains(env!("CARGO_MANIFEST_DIR")),
        "{name}: the message shows an absolute path:\n{rendered}"
    );
    if WITHOUT_LOCATION.contains(&name) {
        assert!(
            d.items.iter().all(|i| i.span.is_none()),
            "{name}:\n{rendered}"
        );
    } else {
        assert!(
            d.items.iter().any(|i| i.span.is_some()),
            "{name}: no diagnostic has a location:\n{rendered}"
        );
        assert!(
            rendered.contains("-->") && rendered.contains('^'),
            "{name}: the message shows no location:\n{rendered}"
        );
    }
    rendered
}

/// The fixture's leading `#` comment, on one line.
fn description(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(
        text.starts_with("# "),
        "{}: the first line should be a `#` comment saying what is wrong",
        path.display()
    );
    text.lines()
        .map_while(|l| l.strip_prefix('#'))
        .map(str::trim)
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn every_fixture_is_refused_with_located_messages() {
    let cases = cases();
    assert!(cases.len() >= 25, "only {} fixtures", cases.len());
    for (name, path) in &cases {
        let rendered = check(name, path);
        insta::with_settings!({
            description => description(path),
            omit_expression => true,
        }, {
            insta::assert_snapshot!(name.as_str(), rendered);
        });
    }
}

#[test]
fn no_fixture_is_silently_accepted() {
    let accepted: Vec<String> = cases()
        .into_iter()
        .filter(|(_, p)| load(p).is_ok())
        .map(|(n, _)| n)
        .collect();
    assert!(accepted.is_empty(), "accepted: {accepted:?}");
}

#[test]
fn helpers_load_and_are_extended() {
    let files = all_files();
    let helpers: Vec<&(String, PathBuf)> =
        files.iter().filter(|(n, _)| n.starts_with('_')).collect();
    assert!(!helpers.is_empty());
    for (name, path) in helpers {
        if let Err(d) = load(path) {
            panic!("helper {name} does not load:\n{d}");
        }
        let used = files.iter().any(|(_, p)| {
            std::fs::read_to_string(p).is_ok_and(|t| t.contains(&format!("extends {name}")))
        });
        assert!(used, "helper {name} is extended by no fixture");
    }
}

#[test]
fn every_snapshot_has_its_fixture() {
    let names: Vec<String> = cases().into_iter().map(|(n, _)| n).collect();
    let dir = Path::new("it/snapshots");
    for e in std::fs::read_dir(dir).unwrap() {
        let file = e.unwrap().file_name().into_string().unwrap();
        let Some(stem) = file.strip_prefix("it__fixtures__") else {
            continue;
        };
        assert!(
            !stem.ends_with(".snap.new") && !stem.ends_with(".pending-snap"),
            "{file}: a snapshot left unreviewed"
        );
        let name = stem.trim_end_matches(".snap");
        assert!(
            names.iter().any(|n| n == name),
            "{file}: a snapshot without a fixture (remove it)"
        );
    }
}
