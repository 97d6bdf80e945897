//! Fuzzing the model loader: thousands of mutated model files (the bundled
//! models with characters, tokens and lines deleted, inserted, duplicated,
//! swapped or truncated, with binary junk, and a few absurd inputs) never
//! panic, and every diagnostic they produce has a message and points inside
//! its source. The bundled models are read at runtime from `../models`, and
//! `extends` resolves there.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::sample::Index;
use routh::model::load_str;

/// The most an absurd input may take: a guard against hangs, not a benchmark.
const ABSURD_LIMIT: Duration = Duration::from_secs(10);

fn models_dir() -> &'static Path {
    Path::new("../models")
}

/// The bundled models as `(file name, text)`, sorted by name.
fn seeds() -> &'static [(String, String)] {
    static SEEDS: OnceLock<Vec<(String, String)>> = OnceLock::new();
    SEEDS.get_or_init(|| {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(models_dir())
            .expect("the bundled models in ../models")
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "model"))
            .collect();
        paths.sort();
        let seeds: Vec<(String, String)> = paths
            .iter()
            .map(|p| {
                let name = p.file_name().unwrap().to_str().unwrap().to_string();
                (name, std::fs::read_to_string(p).unwrap())
            })
            .collect();
        assert!(seeds.len() >= 10, "only {} bundled models", seeds.len());
        seeds
    })
}

/// Loads `src`; it must not panic, and if it is refused every diagnostic has
/// a message and its spans (and its notes' spans) lie inside their sources.
/// Returns how long it took.
fn check(name: &str, src: &str) -> Duration {
    let start = Instant::now();
    let result = load_str(name, src, Some(models_dir()));
    let elapsed = start.elapsed();
    let Err(d) = result else {
        return elapsed;
    };
    let shown = || {
        let mut s: String = src.chars().take(300).collect();
        if s.len() < src.len() {
            s.push_str("...");
        }
        s
    };
    assert!(
        !d.items.is_empty(),
        "refused without a diagnostic: {:?}",
        shown()
    );
    for item in &d.items {
        assert!(
            !item.message.trim().is_empty(),
            "an empty message for {:?}",
            shown()
        );
        assert!(
            item.span.is_some(),
            "`{}` has no position, for {:?}",
            item.message,
            shown()
        );
        let spans = item.span.iter().chain(item.notes.iter().map(|n| &n.span));
        for span in spans {
            let text = &d.sources.get(span.file).text;
            let (s, e) = (span.start as usize, span.end as usize);
            assert!(
                s <= e && e <= text.len() && text.is_char_boundary(s) && text.is_char_boundary(e),
                "span {s}..{e} outside its source ({} bytes) in `{}` for {:?}",
                text.len(),
                item.message,
                shown()
            );
        }
    }
    // Rendering must not panic either (and shows something).
    assert!(!d.to_string().is_empty());
    elapsed
}

/// Checks an absurd input, on its own thread so that a hang fails the test
/// after [`ABSURD_LIMIT`] instead of blocking the run.
fn absurd(what: &str, src: &str) {
    use std::sync::mpsc::{channel, RecvTimeoutError};
    let (tx, rx) = channel();
    let src = src.to_string();
    let worker = std::thread::spawn(move || {
        let _ = tx.send(check("absurd.model", &src));
    });
    match rx.recv_timeout(ABSURD_LIMIT) {
        Ok(_) => worker.join().expect("the check finished"),
        Err(RecvTimeoutError::Timeout) => panic!("{what}: not done after {ABSURD_LIMIT:?}"),
        Err(RecvTimeoutError::Disconnected) => {
            if let Err(p) = worker.join() {
                eprintln!("{what}: the check failed");
                std::panic::resume_unwind(p);
            }
        }
    }
}

// ----- mutations ----------------------------------------------------------

/// Tokens worth inserting: punctuation, keywords, names the models use,
/// numbers (huge ones too) and other grammar-relevant pieces.
#[rustfmt::skip]
const TOKENS: &[&str] = &[
    "(", ")", "|", "'", "=", ",", "+=", "+", "-", "*", "/", "^", ".", ".x", ".y", "{", "}", "\"",
    "#", "\n", " ", "\t", "\r", "model", "extends", "group", "shape", "param", "let", "point",
    "vector", "form", "body", "lagrangian", "rayleigh", "damping", "on", "constraint", "drive",
    "output", "velocity", "acceleration", "torque", "at", "angle", "mass", "inertia", "added_mass",
    "0", "1", "2", "7", "0.5", ".5", "1.", "1e3", "1e99999", "1e-99999", "9e999",
    "99999999999999999999999999999999", "0/0", "1/0", "t", "pi", "dx", "dy", "dtheta", "dphi", "x",
    "y", "theta", "phi", "phi'", "x''", "theta'''", "m", "l", "T", "p_f", "p_f'", "sin(", "cos(",
    "dot(", "cross(", "rot(", "sqrt(", "log(", "abs(", "exp(", "sinh(", "|p_f'|", "(1, 0)",
    "(1, 2, 3)", "SE2", "SO2", "R1", "R0", "R10", "extends beanie", "extends stokes_car",
    "extends nowhere", "extends beanie_nh_a", "model beanie", "((((((((((", "))))))))))",
    "||||||||||", "''''''''''", "^2^2^2^2", "^99", "^-1", "é", "∞", "\u{0}", "\u{feff}",
    "\u{200b}", "\u{fffd}",
];

/// Characters for insertions and junk: grammar characters, controls, NUL,
/// non-ASCII letters, a surrogate-free astral character, the replacement
/// character.
#[rustfmt::skip]
const JUNK: &[char] = &[
    'x', '1', '_', '(', ')', '|', '\'', '=', ',', '.', '+', '-', '*', '/', '^', '{', '}', '"', '#',
    ' ', '\n', '\t', '\r', '\0', '\u{1}', '\u{7f}', '\u{80}', 'é', 'ß', 'π', '∂', '\u{fffd}',
    '\u{feff}', '\u{10ffff}', '😀', '\\', ';', ':', '@', '$', '~', '!', '?', '[', ']', '<', '>',
];

/// A deeply nested fragment near the nesting limit.
fn nesting() -> impl Strategy<Value = String> {
    (190usize..=210, 0usize..5).prop_map(|(n, kind)| match kind {
        0 => format!("{}theta{}", "(".repeat(n), ")".repeat(n)),
        1 => format!("{}p_f'{}", "|".repeat(n), "|".repeat(n)),
        2 => format!("{}x", "-".repeat(n)),
        3 => format!("{}2", "x^".repeat(n)),
        _ => format!("{}x'", "sin(".repeat(n / 2)) + &")".repeat(n / 2),
    })
}

fn token() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => prop::sample::select(TOKENS).prop_map(String::from),
        1 => nesting(),
        1 => prop::collection::vec(prop::sample::select(JUNK), 1..12)
            .prop_map(|cs| cs.into_iter().collect()),
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    DeleteChar(Index),
    DeleteRange(Index, usize),
    Insert(Index, String),
    /// Replaces the word (or character) at a position with a token.
    Replace(Index, String),
    /// Inserts random characters (control characters, NUL, non-ASCII).
    Junk(Index, Vec<char>),
    DuplicateLine(Index),
    DeleteLine(Index),
    SwapLines(Index, Index),
    /// Inserts a line of another bundled model.
    ForeignLine(Index, Index, Index),
    Truncate(Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => any::<Index>().prop_map(Mutation::DeleteChar),
        2 => (any::<Index>(), 1usize..40).prop_map(|(i, n)| Mutation::DeleteRange(i, n)),
        5 => (any::<Index>(), token()).prop_map(|(i, t)| Mutation::Insert(i, t)),
        3 => (any::<Index>(), token()).prop_map(|(i, t)| Mutation::Replace(i, t)),
        1 => (any::<Index>(), prop::collection::vec(prop::sample::select(JUNK), 1..30))
            .prop_map(|(i, cs)| Mutation::Junk(i, cs)),
        2 => any::<Index>().prop_map(Mutation::DuplicateLine),
        2 => any::<Index>().prop_map(Mutation::DeleteLine),
        2 => (any::<Index>(), any::<Index>()).prop_map(|(i, j)| Mutation::SwapLines(i, j)),
        2 => (any::<Index>(), any::<Index>(), any::<Index>())
            .prop_map(|(i, m, j)| Mutation::ForeignLine(i, m, j)),
        1 => any::<Index>().prop_map(Mutation::Truncate),
    ]
}

fn is_word(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

impl Mutation {
    fn apply(&self, text: &str) -> String {
        let mut chars: Vec<char> = text.chars().collect();
        let mut lines: Vec<String> = text.split('\n').map(String::from).collect();
        // A position in 0..=len.
        let at = |i: &Index, len: usize| i.index(len + 1);
        match self {
            Mutation::DeleteChar(i) => {
                if !chars.is_empty() {
                    let k = i.index(chars.len());
                    chars.remove(k);
                }
            }
            Mutation::DeleteRange(i, n) => {
                let k = at(i, chars.len());
                let end = (k + n).min(chars.len());
                chars.drain(k..end);
            }
            Mutation::Insert(i, t) => {
                let k = at(i, chars.len());
                chars.splice(k..k, t.chars());
            }
            Mutation::Replace(i, t) => {
                if !chars.is_empty() {
                    let k = i.index(chars.len());
                    let (mut s, mut e) = (k, k + 1);
                    if is_word(chars[k]) {
                        while s > 0 && is_word(chars[s - 1]) {
                            s -= 1;
                        }
                        while e < chars.len() && is_word(chars[e]) {
                            e += 1;
                        }
                    }
                    chars.splice(s..e, t.chars());
                }
            }
            Mutation::Junk(i, cs) => {
                let k = at(i, chars.len());
                chars.splice(k..k, cs.iter().copied());
            }
            Mutation::Truncate(i) => {
                let k = at(i, chars.len());
                chars.truncate(k);
            }
            Mutation::DuplicateLine(i) => {
                let k = i.index(lines.len());
                let l = lines[k].clone();
                lines.insert(k, l);
                return lines.join("\n");
            }
            Mutation::DeleteLine(i) => {
                if lines.len() > 1 {
                    lines.remove(i.index(lines.len()));
                }
                return lines.join("\n");
            }
            Mutation::SwapLines(i, j) => {
                let (a, b) = (i.index(lines.len()), j.index(lines.len()));
                lines.swap(a, b);
                return lines.join("\n");
            }
            Mutation::ForeignLine(i, m, j) => {
                let seeds = seeds();
                let other: Vec<&str> = seeds[m.index(seeds.len())].1.split('\n').collect();
                let line = other[j.index(other.len())].to_string();
                let k = at(i, lines.len());
                lines.insert(k, line);
                return lines.join("\n");
            }
        }
        chars.into_iter().collect()
    }
}

/// A bundled model with one to four mutations applied in turn.
fn mutated() -> impl Strategy<Value = (String, String)> {
    (any::<Index>(), prop::collection::vec(mutation(), 1..=4)).prop_map(|(s, ms)| {
        let seeds = seeds();
        let (name, text) = &seeds[s.index(seeds.len())];
        let mut text = text.clone();
        for m in &ms {
            text = m.apply(&text);
        }
        (name.clone(), text)
    })
}

// ----- generated statements -------------------------------------------------

/// Names the generated statements use: the bundled models' coordinates,
/// parameters and bindings, differentials, reserved and unknown names.
#[rustfmt::skip]
const NAMES: &[&str] = &[
    "x", "y", "theta", "phi", "nu", "beta", "m", "l", "J_B", "C_c", "a", "T", "p_f", "p_r", "p_1",
    "e_r", "n_f", "w_lat", "w_long", "slip_rear", "dx", "dy", "dtheta", "dphi", "dnu", "t", "pi",
    "q", "zz", "sin",
];

/// Names a generated statement declares (some clash on purpose).
const NEW_NAMES: &[&str] = &[
    "q", "q2", "dq", "dphi", "x", "phi", "m", "T", "w_lat", "t", "sin", "zz",
];

const NUMBERS: &[&str] = &[
    "0", "1", "2", "0.5", "3.25", "1e3", "1e-300", "1e300", "1e99999",
];

#[rustfmt::skip]
const FUNCS: &[&str] = &[
    "sin", "cos", "tan", "sec", "csc", "cot", "exp", "log", "sqrt", "abs", "dot", "cross", "rot",
    "sinh",
];

/// A random expression in the model language, syntactically valid.
fn expr_src() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        4 => (prop::sample::select(NAMES), 0usize..3)
            .prop_map(|(n, p)| format!("{n}{}", "'".repeat(p))),
        2 => prop::sample::select(NUMBERS).prop_map(String::from),
    ];
    leaf.prop_recursive(4, 24, 3, |inner| {
        prop_oneof![
            4 => (inner.clone(), prop::sample::select(&["+", "-", "*", "/", "^"][..]), inner.clone())
                .prop_map(|(a, op, b)| format!("{a} {op} {b}")),
            1 => inner.clone().prop_map(|a| format!("-{a}")),
            2 => inner.clone().prop_map(|a| format!("({a})")),
            2 => (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a}, {b})")),
            1 => (inner.clone(), inner.clone(), inner.clone())
                .prop_map(|(a, b, c)| format!("({a}, {b}, {c})")),
            1 => inner.clone().prop_map(|a| format!("|{a}|")),
            1 => (inner.clone(), any::<bool>())
                .prop_map(|(a, y)| format!("({a}).{}", if y { "y" } else { "x" })),
            3 => (prop::sample::select(FUNCS), prop::collection::vec(inner, 1..=3))
                .prop_map(|(f, args)| format!("{f}({})", args.join(", "))),
        ]
    })
}

/// A random statement, syntactically valid (or nearly: some names clash
/// with keywords or declared names on purpose).
fn statement_src() -> impl Strategy<Value = String> {
    let new = || prop::sample::select(NEW_NAMES);
    let e = expr_src;
    prop_oneof![
        (
            prop::sample::select(&["let", "point", "vector", "form"][..]),
            new(),
            e()
        )
            .prop_map(|(k, n, v)| format!("{k} {n} = {v}")),
        (
            prop::sample::select(&["lagrangian", "rayleigh"][..]),
            any::<bool>(),
            e()
        )
            .prop_map(|(k, add, v)| format!("{k} {} {v}", if add { "+=" } else { "=" })),
        (e(), e()).prop_map(|(c, w)| format!("damping {c} on {w}")),
        (e(), proptest::option::of(e())).prop_map(|(l, r)| match r {
            Some(r) => format!("constraint {l} = {r}"),
            None => format!("constraint {l}"),
        }),
        (
            prop::sample::select(NAMES),
            prop::sample::select(&["velocity", "acceleration", "torque"][..]),
            proptest::option::of(e()),
        )
            .prop_map(|(n, m, law)| match law {
                Some(l) => format!("drive {n} {m} = {l}"),
                None => format!("drive {n} {m}"),
            }),
        (new(), e()).prop_map(|(n, v)| format!("output {n} = {v} \"generated\"")),
        (new(), proptest::option::of(e())).prop_map(|(n, v)| match v {
            Some(v) => format!("param {n} = {v}"),
            None => format!("param {n}"),
        }),
        prop::collection::vec(e(), 1..4).prop_map(|cs| format!("fiber ({})", cs.join(", "))),
        new().prop_map(|n| format!("shape {n}")),
        (
            prop::sample::select(&["SE2", "SO2", "R1", "R2", "R0", "R10", "SE3"][..]),
            prop::collection::vec(new(), 1..4),
        )
            .prop_map(|(g, cs)| format!("group {g}({})", cs.join(", "))),
        (
            new(),
            prop::collection::vec(
                (
                    prop::sample::select(
                        &["at", "angle", "mass", "inertia", "added_mass", "mas"][..]
                    ),
                    e(),
                ),
                0..5,
            ),
        )
            .prop_map(|(n, fs)| {
                let fields: Vec<String> = fs.iter().map(|(k, v)| format!("{k} = {v}")).collect();
                format!("body {n} {{ {} }}", fields.join(", "))
            }),
    ]
}

/// A bundled model with one to three generated statements added at line
/// boundaries: syntactically valid files that exercise the checker.
fn with_statements() -> impl Strategy<Value = (String, String)> {
    (
        any::<Index>(),
        prop::collection::vec((any::<Index>(), statement_src()), 1..=3),
    )
        .prop_map(|(s, stmts)| {
            let seeds = seeds();
            let (name, text) = &seeds[s.index(seeds.len())];
            let lines: Vec<&str> = text.split('\n').collect();
            // Statement boundaries: after the header (the first line that
            // starts with `model`), outside `body { ... }` blocks.
            let header = lines
                .iter()
                .position(|l| l.starts_with("model"))
                .unwrap_or(0);
            let mut depth = 0i32;
            let mut slots = Vec::new();
            for (k, l) in lines.iter().enumerate() {
                if k > header && depth == 0 {
                    slots.push(k);
                }
                let code = l.split('#').next().unwrap_or("");
                depth += code.matches('{').count() as i32 - code.matches('}').count() as i32;
            }
            slots.push(lines.len());
            let mut inserts: Vec<(usize, String)> = stmts
                .into_iter()
                .map(|(i, st)| (slots[i.index(slots.len())], st))
                .collect();
            inserts.sort_by_key(|(k, _)| *k);
            let mut out: Vec<String> = Vec::new();
            let mut next = inserts.into_iter().peekable();
            for (k, l) in lines.iter().enumerate() {
                while let Some((_, st)) = next.next_if(|(at, _)| *at == k) {
                    out.push(st);
                }
                out.push(l.to_string());
            }
            out.extend(next.map(|(_, st)| st));
            (name.clone(), out.join("\n"))
        })
}

/// Random junk: arbitrary characters, optionally after a valid header.
fn junk() -> impl Strategy<Value = String> {
    (
        any::<bool>(),
        prop::collection::vec(
            prop_oneof![
                3 => prop::sample::select(JUNK),
                1 => any::<char>(),
            ],
            0..200,
        ),
    )
        .prop_map(|(header, cs)| {
            let body: String = cs.into_iter().collect();
            if header {
                format!("model beanie\n{body}")
            } else {
                body
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 1800,
        failure_persistence: None,
        rng_seed: crate::ast::seed(),
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_models_never_panic((name, src) in mutated()) {
        check(&name, &src);
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 700,
        failure_persistence: None,
        rng_seed: crate::ast::seed(),
        ..ProptestConfig::default()
    })]

    #[test]
    fn generated_statements_never_panic((name, src) in with_statements()) {
        check(&name, &src);
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 250,
        failure_persistence: None,
        rng_seed: crate::ast::seed(),
        ..ProptestConfig::default()
    })]

    /// Accepted models with generated statements: the reduction either
    /// refuses them with a message or agrees with the unreduced equations.
    #[test]
    fn accepted_models_reduce_correctly_or_are_refused((name, src) in with_statements()) {
        // The swimmer's reduction is heavy in the dev profile; its
        // bundled form is checked in the derive tests.
        if !name.starts_with("three_link") {
            if let Ok(m) = load_str(&name, &src, Some(models_dir())) {
                match routh::mechanics::reduce(&m) {
                    Ok(mut r) => {
                        if let Ok(v) = routh::mechanics::verify::verify(&m, &mut r, 5, 1) {
                            prop_assert!(v.max_relative_error < 1e-6, "{src}\n{v:?}");
                        }
                    }
                    Err(e) => {
                        prop_assert!(!e.message.is_empty());
                        // Every refusal points into the model's sources,
                        // but a derivation that outgrew its budget (no
                        // statement is to blame for that).
                        prop_assert!(
                            !e.at.is_empty() || e.message.starts_with("the derivation failed"),
                            "`{}` has no position\n{src}",
                            e.message
                        );
                        for (span, what) in &e.at {
                            let text = &m.sources.get(span.file).text;
                            prop_assert!(span.end as usize <= text.len() && !what.is_empty());
                        }
                    }
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 300,
        failure_persistence: None,
        rng_seed: crate::ast::seed(),
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_junk_never_panics(src in junk()) {
        check("junk.model", &src);
    }
}

/// What kind of character a position is next to, for truncation.
fn class(c: Option<char>) -> char {
    match c {
        None => '$',
        Some(c) if c.is_ascii_alphabetic() || c == '_' => 'a',
        Some(c) if c.is_ascii_digit() => '0',
        Some(' ' | '\t') => ' ',
        Some(c) if !c.is_ascii() => 'u',
        Some(c) => c,
    }
}

/// Every bundled model cut off at every kind of position: after and before
/// each kind of character (inside names, numbers, comments, strings, after an
/// operator, a parenthesis, a prime, a newline ...). For each kind, the first
/// and the last such position of each model.
#[test]
fn truncations_at_every_kind_of_position() {
    let mut total = 0;
    for (name, text) in seeds() {
        let bounds: Vec<usize> = text
            .char_indices()
            .map(|(i, _)| i)
            .chain([text.len()])
            .collect();
        let mut by_kind: std::collections::BTreeMap<(char, char), Vec<usize>> = Default::default();
        for &b in &bounds {
            let before = class(text[..b].chars().next_back());
            let after = class(text[b..].chars().next());
            by_kind.entry((before, after)).or_default().push(b);
        }
        for cuts in by_kind.values() {
            let mut picked = vec![cuts[0], cuts[cuts.len() - 1]];
            picked.dedup();
            for cut in picked {
                check(name, &text[..cut]);
                total += 1;
            }
        }
    }
    assert!(total > 500, "only {total} truncations");
}

// ----- absurd inputs --------------------------------------------------------

/// The free beanie, the base of most of the absurd inputs.
fn beanie() -> &'static str {
    &seeds()
        .iter()
        .find(|(n, _)| n == "beanie.model")
        .expect("beanie.model")
        .1
}

#[test]
fn a_mebibyte_of_open_parens() {
    let head = "model beanie\nlagrangian = ";
    // Exactly at the length limit, and one byte over it.
    let at_limit = format!("{head}{}", "(".repeat((1 << 20) - head.len()));
    assert_eq!(at_limit.len(), 1 << 20);
    absurd("1 MiB of `(`", &at_limit);
    absurd("1 MiB + 1 of `(`", &format!("{at_limit}("));
    absurd("1 MiB of `(` alone", &"(".repeat(1 << 20));
}

#[test]
fn a_hundred_thousand_terms() {
    let terms = vec!["x'^2"; 100_000].join("+");
    absurd(
        "10^5 `+` terms",
        &format!("{}\nlagrangian += {terms}\n", beanie()),
    );
    let ones = vec!["1"; 100_000].join("+");
    absurd(
        "10^5 `+` constants in a default",
        &format!("{}\nparam big = {ones}\n", beanie()),
    );
    absurd(
        "10^5 unary `+`",
        &format!("{}\nparam big = {}1\n", beanie(), "+".repeat(100_000)),
    );
    absurd(
        "10^5 `+` and nothing else",
        &format!("{}\nlagrangian += {}\n", beanie(), "+".repeat(100_000)),
    );
}

#[test]
fn three_hundred_nested_bars() {
    absurd(
        "300 nested `|`",
        &format!(
            "{}\noutput n = {}p_f'{}\n",
            beanie(),
            "|".repeat(300),
            "|".repeat(300)
        ),
    );
    absurd(
        "300 `|`",
        &format!("{}\noutput n = {}\n", beanie(), "|".repeat(300)),
    );
    // Just inside the limit: accepted or refused, but cleanly.
    absurd(
        "200 nested `|`",
        &format!(
            "{}\noutput n = {}theta{}\n",
            beanie(),
            "|".repeat(200),
            "|".repeat(200)
        ),
    );
    absurd(
        "200 nested `(`",
        &format!(
            "{}\noutput n = {}theta'{}\n",
            beanie(),
            "(".repeat(200),
            ")".repeat(200)
        ),
    );
}

#[test]
fn a_five_thousand_long_let_chain() {
    const N: usize = 5000;
    // Each defined by the previous one, in declaration order ...
    let mut forward = String::from(beanie());
    forward.push_str("let b0 = theta\n");
    for i in 1..N {
        forward.push_str(&format!("let b{i} = b{} + 1\n", i - 1));
    }
    forward.push_str(&format!("output last = b{}\n", N - 1));
    absurd("5000 `let`s in order", &forward);
    // ... and declared in the reverse order, so that checking the first one
    // goes through all the others.
    let mut backward = String::from(beanie());
    for i in (1..N).rev() {
        backward.push_str(&format!("let b{i} = b{} + 1\n", i - 1));
    }
    backward.push_str("let b0 = theta\n");
    absurd("5000 `let`s in reverse order", &backward);
    let mut reversed = String::from(beanie());
    reversed.push_str("output first = b0\n");
    for i in 0..N - 1 {
        reversed.push_str(&format!("let b{i} = b{} + 1\n", i + 1));
    }
    reversed.push_str(&format!("let b{} = theta\n", N - 1));
    absurd("5000 `let`s each using the next", &reversed);
}

#[test]
fn bindings_that_blow_up() {
    // Squaring 60 times: x^(2^60) if kept as a power.
    let mut squares = String::from(beanie());
    squares.push_str("let s0 = theta\n");
    for i in 1..60 {
        squares.push_str(&format!("let s{i} = s{}*s{}\n", i - 1, i - 1));
    }
    squares.push_str("output big = s59\n");
    absurd("60 squarings", &squares);
    // (s + 1)^2 nested 40 times: degree 2^40 when expanded.
    let mut nested = String::from(beanie());
    nested.push_str("let s0 = theta\n");
    for i in 1..40 {
        nested.push_str(&format!("let s{i} = (s{} + 1)^2\n", i - 1));
    }
    nested.push_str("lagrangian += s39*theta'^2\n");
    absurd("40 nested (s + 1)^2", &nested);
    // A sum that doubles at every level, in a constraint.
    let mut doubling = String::from(beanie());
    doubling.push_str("let s0 = sin(theta)*x' + cos(theta)*y'\n");
    for i in 1..60 {
        doubling.push_str(&format!("let s{i} = s{} + s{}*cos(theta)\n", i - 1, i - 1));
    }
    doubling.push_str("constraint s59 = 0\n");
    absurd("a doubling sum in a constraint", &doubling);
    // Derivatives of a deep binding.
    let mut primes = String::from(beanie());
    primes.push_str("let s0 = sin(theta)\n");
    for i in 1..90 {
        primes.push_str(&format!("let s{i} = sin(s{})\n", i - 1));
    }
    primes.push_str("output d = s89'\n");
    absurd("the derivative of sin nested 90 times", &primes);
}

#[test]
fn a_long_extends_chain() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("model_fuzz_extends");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("c0.model"),
        "model c0\ngroup SO2(theta)\nlagrangian = theta'^2\n",
    )
    .unwrap();
    for i in 1..40 {
        std::fs::write(
            dir.join(format!("c{i}.model")),
            format!("model c{i} extends c{}\nparam k{i} = {i}\n", i - 1),
        )
        .unwrap();
    }
    let t = Instant::now();
    let d = routh::model::load(dir.join("c39.model"))
        .err()
        .expect("a chain of 40 is refused");
    assert!(t.elapsed() < ABSURD_LIMIT);
    assert!(d.to_string().contains("chain deeper"), "{d}");
    assert!(routh::model::load(dir.join("c10.model")).is_ok());
}

#[test]
fn a_runaway_power() {
    absurd(
        "(x+y)^100000 in a lagrangian",
        &format!("{}\nlagrangian += (x+y)^100000\n", beanie()),
    );
    absurd(
        "(x'+y')^100000 in a lagrangian",
        &format!("{}\nlagrangian += (x' + y')^100000\n", beanie()),
    );
    absurd(
        "a 1e99999 exponent",
        &format!("{}\nlagrangian += (x+y)^1e99999\n", beanie()),
    );
}

/// A high power of a sine used to run for minutes (the half-angle
/// representation doubles degrees and grows huge binomial coefficients);
/// trigonometric degrees now have their own limit, so it is refused at once.
#[test]
fn a_high_power_of_sin() {
    absurd(
        "sin(theta)^1000 in a lagrangian",
        &format!("{}\nlagrangian += sin(theta)^1000\n", beanie()),
    );
    absurd(
        "a product of high trigonometric powers",
        &format!(
            "{}\nlagrangian += sin(theta)^40*sin(theta)^40*cos(theta)^40\n",
            beanie()
        ),
    );
}

#[test]
fn ten_thousand_statements() {
    const N: usize = 10_000;
    let mut params = String::from(beanie());
    for i in 0..N {
        params.push_str(&format!("param k{i} = {i}\n"));
    }
    absurd("10^4 `param`s", &params);
    let mut outputs = String::from(beanie());
    for i in 0..N {
        outputs.push_str(&format!("output o{i} = {i}*theta'\n"));
    }
    absurd("10^4 `output`s", &outputs);
    let mut terms = String::from(beanie());
    for i in 0..N {
        terms.push_str(&format!("lagrangian += {i}*theta'^2\n"));
    }
    absurd("10^4 `lagrangian +=`", &terms);
    let mut constraints = String::from(beanie());
    for _ in 0..N {
        constraints.push_str("constraint w_lat\n");
    }
    absurd("10^4 `constraint`s", &constraints);
    let mut bad = String::from(beanie());
    for i in 0..N {
        bad.push_str(&format!("output bad{i} = nope{i}\n"));
    }
    absurd("10^4 unknown names", &bad);
}
