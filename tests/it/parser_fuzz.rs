//! Fuzzing the expression parser: no input panics, and every error points
//! at a column inside (or just after) the input.

use proptest::prelude::*;
use routh::cas::Cas;
use routh::syntax::parse_expr;

/// Characters that make up expressions, plus a few that never do.
const ALPHABET: &[char] = &[
    'x', 'y', '1', '2', '.', 'e', '+', '-', '*', '/', '^', '(', ')', ' ', '\'', 's', 'i', 'n', 'p',
    '_', '#', '\n', 'é', '\0',
];

fn fragments() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(ALPHABET), 0..60)
        .prop_map(|cs| cs.into_iter().collect())
}

fn mutated() -> impl Strategy<Value = String> {
    let seeds = prop::sample::select(vec![
        "sin(x)^2 + cos(x)^2",
        "1/2*m*(x'^2 + y'^2) - l*cos(theta)",
        "(a*b + a*c)/(a*(b + c))",
        "exp(-x^2/2)*sqrt(2*pi)",
    ]);
    (seeds, 0usize..40, prop::sample::select(ALPHABET), 0usize..3).prop_map(|(s, at, c, mode)| {
        let mut chars: Vec<char> = s.chars().collect();
        let at = at.min(chars.len());
        match mode {
            0 => chars.insert(at, c),
            1 if at < chars.len() => {
                chars.remove(at);
            }
            _ => chars.truncate(at),
        }
        chars.into_iter().collect()
    })
}

fn check(src: &str) {
    let mut cas = Cas::new();
    if let Err(e) = parse_expr(&mut cas, src) {
        let line = src.lines().nth(e.line - 1).unwrap_or("");
        assert!(e.column <= line.chars().count() + 1, "{src:?}: {e}");
        assert!(!e.message.is_empty());
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000,
        failure_persistence: None,
        rng_seed: crate::ast::seed(),
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_fragments_never_panic(src in fragments()) {
        check(&src);
    }

    #[test]
    fn mutated_expressions_never_panic(src in mutated()) {
        check(&src);
    }
}

#[test]
fn absurd_inputs_are_refused_cleanly() {
    check(&"(".repeat(100_000));
    check(&"-".repeat(100_000));
    check(&format!("{}x{}", "(".repeat(150), ")".repeat(150)));
    check(&"x^".repeat(10_000));
    check(&"1+".repeat(200_000));
    let mut cas = Cas::new();
    let deep = parse_expr(&mut cas, &"(".repeat(1000)).unwrap_err();
    assert!(deep.message.contains("nested"), "{}", deep.message);
    assert!(parse_expr(
        &mut cas,
        &format!("{}x{}", "(".repeat(150), ")".repeat(150))
    )
    .is_ok());
}
