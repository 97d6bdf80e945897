//! Property tests of the symbolic linear algebra on small random matrices
//! of trigonometric rational entries.

use proptest::prelude::*;
use routh::cas::{Cas, CasError, ExprId, Matrix};

use crate::ast::{seed, Ast};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 64,
        failure_persistence: None,
        rng_seed: seed(),
        ..ProptestConfig::default()
    }
}

/// An entry shaped like those of inertia matrices: a sum of one or two
/// terms `c · p · f(θ)` with a parameter `p`, `f` one of 1, sin, cos and `θ`
/// one of two angles.
fn entry() -> impl Strategy<Value = Ast> {
    let term = (
        -3i64..=3,
        proptest::option::of(2usize..4),
        0u8..3,
        0usize..2,
    )
        .prop_map(|(c, p, f, th)| {
            let c = if c == 0 { 1 } else { c };
            let mut t = Ast::Int(c);
            if let Some(p) = p {
                t = Ast::Mul(Box::new(t), Box::new(Ast::Sym(p)));
            }
            let angle = Box::new(Ast::Sym(th));
            match f {
                1 => Ast::Mul(Box::new(t), Box::new(Ast::Sin(angle))),
                2 => Ast::Mul(Box::new(t), Box::new(Ast::Cos(angle))),
                _ => t,
            }
        });
    prop::collection::vec(term, 1..=2).prop_map(|ts| {
        ts.into_iter()
            .reduce(|a, b| Ast::Add(Box::new(a), Box::new(b)))
            .expect("at least one term")
    })
}

fn entries(n: usize) -> impl Strategy<Value = Vec<Ast>> {
    prop::collection::vec(entry(), n * n)
}

fn build(cas: &mut Cas, n: usize, es: &[Ast]) -> Matrix {
    let data: Vec<ExprId> = es.iter().map(|a| a.build(cas, false)).collect();
    Matrix::new(n, n, data)
}

/// Skips cases that divide by zero or exceed the budget: they are refused,
/// correctly, before any linear algebra happens.
fn skip(e: &CasError) -> bool {
    matches!(
        e,
        CasError::DivisionByZero | CasError::NotReal(_) | CasError::TooLarge(_)
    )
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn inverse_times_matrix_is_identity(n in 2usize..=3, es in entries(3)) {
        let mut cas = Cas::new();
        let m = build(&mut cas, n, &es[..n * n]);
        match m.inverse(&mut cas) {
            Ok(inv) => {
                let id = Matrix::identity(&mut cas, n);
                prop_assert_eq!(m.mul(&mut cas, &inv).unwrap(), id.clone());
                prop_assert_eq!(inv.mul(&mut cas, &m).unwrap(), id);
            }
            Err(CasError::Singular) => prop_assert_eq!(m.rank(&mut cas).unwrap() < n, true),
            Err(e) if skip(&e) => {}
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn determinant_is_multiplicative(a in entries(2), b in entries(2)) {
        let mut cas = Cas::new();
        let ma = build(&mut cas, 2, &a);
        let mb = build(&mut cas, 2, &b);
        let r = (|| -> Result<bool, CasError> {
            let ab = ma.mul(&mut cas, &mb)?;
            let lhs = ab.det(&mut cas)?;
            let da = ma.det(&mut cas)?;
            let db = mb.det(&mut cas)?;
            let rhs = cas.mul2(da, db);
            cas.equal(lhs, rhs)
        })();
        match r {
            Ok(eq) => prop_assert!(eq),
            Err(e) if skip(&e) => {}
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn nullspace_of_a_dependent_matrix(es in entries(2), k in -2i64..=2) {
        // Rows r1, r2 and r1 + k r2 of a 3×2 system, transposed to 2×3 so
        // that its nullspace is non-trivial.
        let mut cas = Cas::new();
        let e: Vec<ExprId> = es.iter().map(|a| a.build(&mut cas, false)).collect();
        let kk = cas.int(k);
        let t1 = cas.mul2(kk, e[2]);
        let c1 = cas.add2(e[0], t1);
        let t2 = cas.mul2(kk, e[3]);
        let c2 = cas.add2(e[1], t2);
        let m = Matrix::new(2, 3, vec![e[0], e[2], c1, e[1], e[3], c2]);
        let r = (|| -> Result<(usize, Vec<Matrix>), CasError> {
            Ok((m.rank(&mut cas)?, m.nullspace(&mut cas)?))
        })();
        match r {
            Ok((rank, basis)) => {
                prop_assert_eq!(rank + basis.len(), 3);
                prop_assert!(!basis.is_empty());
                for v in basis {
                    let mv = m.mul(&mut cas, &v).unwrap();
                    let z = cas.zero();
                    prop_assert_eq!(mv.entries(), &[z, z]);
                }
            }
            Err(e) if skip(&e) => {}
            Err(e) => panic!("{e}"),
        }
    }
}
