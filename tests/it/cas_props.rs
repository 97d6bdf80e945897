//! Property tests of the CAS core: normalisation is value-preserving and
//! canonical, identities vanish, derivatives agree with finite differences,
//! and printing round-trips.

use proptest::prelude::*;
use routh::cas::{Cas, CasError, ExprId, Symbol};
use routh::syntax::parse_expr;

use crate::ast::{angle, expr, expr_sized, Ast, SYMS};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 160,
        failure_persistence: None,
        rng_seed: crate::ast::seed(),
        ..ProptestConfig::default()
    }
}

fn point() -> impl Strategy<Value = [f64; 4]> {
    [-2.0f64..2.0, -2.0f64..2.0, -2.0f64..2.0, -2.0f64..2.0]
}

/// The value of `e` at `p`, if it is finite and moderate.
fn value(cas: &Cas, e: ExprId, p: &[f64; 4]) -> Option<f64> {
    let env = |s: &Symbol| SYMS.iter().position(|n| **n == *s.name).map(|i| p[i]);
    cas.eval(e, &env).ok().filter(|v| v.abs() < 1e6)
}

/// `a` and `b` agree to `tol`, absolutely or relatively.
fn close(a: f64, b: f64, tol: f64) -> bool {
    approx::relative_eq!(a, b, epsilon = tol, max_relative = tol)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn simplify_preserves_value(ast in expr(), p in point()) {
        let mut cas = Cas::new();
        let e = ast.build(&mut cas, false);
        let s = match cas.simplify(e) {
            Ok(s) => s,
            Err(CasError::DivisionByZero | CasError::NotReal(_) | CasError::TooLarge(_)) => return Ok(()),
            Err(err) => panic!("{err}"),
        };
        // The internal tan(a/2) variables never show in results.
        prop_assert!(!cas.to_text(s).contains("tan("), "{}", cas.to_text(s));
        let (Some(v), Some(w)) = (value(&cas, e, &p), value(&cas, s, &p)) else { return Ok(()) };
        prop_assert!(close(v, w, 1e-6), "{} = {v} but {} = {w}", cas.to_text(e), cas.to_text(s));
    }

    #[test]
    fn an_identically_zero_denominator_is_refused(ast in expr(), z in expr_sized(3, 8)) {
        // Whatever the numerator, and whatever form the zero takes: 0/0 is
        // not 0, and the undefined value survives products and sums.
        let mut cas = Cas::new();
        let e = ast.build(&mut cas, false);
        if cas.simplify(e).is_err() {
            return Ok(());
        }
        let z = z.source();
        for src in [
            format!("({e})/(({z}) - ({z}))", e = ast.source()),
            format!("0*({e})/(({z}) - ({z}))", e = ast.source()),
            format!("({e}) + 0/(({z}) - ({z}))", e = ast.source()),
            format!("(({z}) - ({z}))/(({z}) - ({z}))*({e})", e = ast.source()),
        ] {
            let q = parse_expr(&mut cas, &src).unwrap();
            match cas.simplify(q) {
                Err(CasError::DivisionByZero) => {}
                // The zero itself may be too large to build.
                Err(CasError::TooLarge(_)) => {}
                other => prop_assert!(false, "{src}: {other:?}"),
            }
        }
    }

    #[test]
    fn identities_normalise_to_zero(a in expr_sized(3, 12), b in expr_sized(3, 12), u in angle(), v in angle()) {
        let mut cas = Cas::new();
        let ids = [
            format!("({a})*(sin({u})^2 + cos({u})^2) - ({a})", a = a.source(), u = u.source()),
            format!("(({a}) + ({b})) - ({b}) - ({a})", a = a.source(), b = b.source()),
            format!("(({a})*(({b})^2 + 1))/(({b})^2 + 1) - ({a})", a = a.source(), b = b.source()),
            format!("sin(({u}) + ({v})) - sin({u})*cos({v}) - cos({u})*sin({v})", u = u.source(), v = v.source()),
            format!("cos(2*({u})) - 1 + 2*sin({u})^2", u = u.source()),
            format!("tan({u})*cos({u}) - sin({u})", u = u.source()),
            format!("(({a}) - ({b}))*(({a}) + ({b})) - ({a})^2 + ({b})^2", a = a.source(), b = b.source()),
        ];
        for id in ids {
            let e = parse_expr(&mut cas, &id).unwrap();
            match cas.simplify(e) {
                Ok(s) => prop_assert_eq!(cas.to_text(s), "0", "{}", id),
                Err(CasError::DivisionByZero | CasError::NotReal(_) | CasError::TooLarge(_)) => {}
                Err(err) => panic!("{err}"),
            }
        }
    }

    #[test]
    fn diff_matches_central_differences(ast in expr_sized(3, 16), p in point(), var in 0..SYMS.len()) {
        let mut cas = Cas::new();
        let e = ast.build(&mut cas, false);
        let x = Symbol::new(SYMS[var], 0);
        let d = cas.diff(e, &x);
        let Ok(ds) = cas.simplify(d) else { return Ok(()) };
        let h = 1e-5;
        let mut plus = p;
        plus[var] += h;
        let mut minus = p;
        minus[var] -= h;
        let (Some(fp), Some(fm), Some(dv), Some(dsv)) =
            (value(&cas, e, &plus), value(&cas, e, &minus), value(&cas, d, &p), value(&cas, ds, &p))
        else { return Ok(()) };
        // Skip points near a pole, where the difference quotient is meaningless.
        prop_assume!(dv.abs() < 1e3);
        let fd = (fp - fm) / (2.0 * h);
        prop_assert!(close(fd, dv, 1e-4), "d/d{} {}: fd {fd}, symbolic {dv}", SYMS[var], cas.to_text(e));
        prop_assert!(close(dv, dsv, 1e-6));
    }

    #[test]
    fn printing_then_parsing_gives_the_same_node(ast in expr()) {
        let mut cas = Cas::new();
        let e = ast.build(&mut cas, false);
        // An undefined expression parses to an undefined one (the parser
        // refuses a divisor that is identically zero where the constructors
        // may cancel it); a defined one to the very node.
        let undefined = matches!(cas.simplify(e), Err(CasError::DivisionByZero));
        let same = |cas: &mut Cas, parsed: ExprId| {
            if undefined {
                cas.simplify(parsed) == Err(CasError::DivisionByZero)
            } else {
                parsed == e
            }
        };
        // The parser agrees with the constructors …
        let from_source = parse_expr(&mut cas, &ast.source()).unwrap();
        prop_assert!(same(&mut cas, from_source), "{}", ast.source());
        // … and printed text parses back to the same node, simplified or not.
        let text = cas.to_text(e);
        let parsed = parse_expr(&mut cas, &text).unwrap();
        prop_assert!(same(&mut cas, parsed), "{}", text);
        if let Ok(s) = cas.simplify(e) {
            let text = cas.to_text(s);
            prop_assert_eq!(parse_expr(&mut cas, &text).unwrap(), s, "{}", text);
            // The canonical form is a fixed point.
            prop_assert_eq!(cas.simplify(s).unwrap(), s);
        }
    }

    #[test]
    fn canonical_form_does_not_depend_on_input_order(ast in expr(), other in expr()) {
        let mut one = Cas::new();
        let e1 = ast.build(&mut one, false);
        let r1 = one.simplify(e1).map(|s| one.to_text(s));
        // A second workspace that has seen other expressions first, so its
        // generators are numbered differently, builds the operands swapped.
        let mut two = Cas::new();
        let o = other.build(&mut two, true);
        let _ = two.simplify(o);
        let e2 = ast.build(&mut two, true);
        let r2 = two.simplify(e2).map(|s| two.to_text(s));
        prop_assert_eq!(r1, r2);
    }
}

/// Rebuilding an [`Ast`] twice in one workspace gives the same node.
#[test]
fn hash_consing_shares_equal_subtrees() {
    let mut cas = Cas::new();
    let ast = Ast::Add(
        Box::new(Ast::Sym(0)),
        Box::new(Ast::Sin(Box::new(Ast::Sym(1)))),
    );
    let a = ast.build(&mut cas, false);
    let n = cas.len();
    let b = ast.build(&mut cas, true);
    assert_eq!(a, b);
    assert_eq!(cas.len(), n);
}

#[test]
fn an_angle_basis_keeps_the_normal_form_canonical() {
    let s = |n: &str| Symbol::new(n, 0);
    let mut cas = Cas::new();
    // The angles of a three-joint chain's links: a + b + c, b + c, c.
    let basis = vec![
        vec![(s("a"), 1), (s("b"), 1), (s("c"), 1)],
        vec![(s("b"), 1), (s("c"), 1)],
        vec![(s("c"), 1)],
    ];
    assert!(cas.set_angle_basis(&basis));
    let same = [
        ("cos(a + b + c)", "cos(a)*cos(b + c) - sin(a)*sin(b + c)"),
        (
            "sin(a)",
            "sin(a + b + c)*cos(b + c) - cos(a + b + c)*sin(b + c)",
        ),
        ("cos(b)^2 + sin(b)^2", "1"),
        (
            "sin(2*a + b)",
            "2*sin(a)*cos(a)*cos(b) + (cos(a)^2 - sin(a)^2)*sin(b)",
        ),
        (
            "cos(theta + c)*cos(b)",
            "cos(theta)*cos(c)*cos(b) - sin(theta)*sin(c)*cos(b)",
        ),
        (
            "1/(2 + cos(a + b))",
            "1/(2 + cos(a)*cos(b) - sin(a)*sin(b))",
        ),
    ];
    for (l, r) in same {
        let (x, y) = (
            parse_expr(&mut cas, l).unwrap(),
            parse_expr(&mut cas, r).unwrap(),
        );
        let (cx, cy) = (cas.simplify(x).unwrap(), cas.simplify(y).unwrap());
        assert_eq!(
            cx,
            cy,
            "{l} = {r}: {} vs {}",
            cas.to_text(cx),
            cas.to_text(cy)
        );
    }
    let differ = [
        ("cos(a + b)", "cos(a - b)"),
        ("sin(b + c)", "sin(b)*cos(c)"),
    ];
    for (l, r) in differ {
        let (x, y) = (
            parse_expr(&mut cas, l).unwrap(),
            parse_expr(&mut cas, r).unwrap(),
        );
        assert!(!cas.equal(x, y).unwrap(), "{l} ≠ {r}");
    }
    // A basis that is not unimodular (a ± b: determinant −2) is refused.
    let mut cas = Cas::new();
    assert!(!cas.set_angle_basis(&[
        vec![(s("a"), 1), (s("b"), 1)],
        vec![(s("a"), 1), (s("b"), -1)]
    ]));
}
