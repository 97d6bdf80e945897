use super::*;

fn q(n: i64) -> Q {
    Q::from_integer(n.into())
}

/// x = var 0, y = var 1, z = var 2.
fn p(terms: &[(i64, &[(Var, u32)])]) -> Poly {
    Poly::from_terms(
        terms
            .iter()
            .map(|(c, m)| {
                let mut m = m.to_vec();
                m.sort_by_key(|&(v, _)| std::cmp::Reverse(v));
                (Mono(m.into()), q(*c))
            })
            .collect(),
    )
}

#[test]
fn from_terms_combines_and_drops_zeros() {
    let a = p(&[(1, &[(0, 1)]), (-1, &[(0, 1)]), (2, &[])]);
    assert_eq!(a, Poly::constant(q(2)));
}

#[test]
fn mul_and_exact_division_round_trip() {
    let b = Budget::default();
    let a = p(&[(1, &[(0, 1)]), (1, &[(1, 1)])]); // x + y
    let c = p(&[(1, &[(0, 1)]), (-1, &[(1, 1)]), (3, &[(2, 2)])]); // x - y + 3z²
    let prod = a.mul(&c, &b).unwrap();
    assert_eq!(prod.div_exact(&a, &b).unwrap(), Some(c.clone()));
    assert_eq!(prod.div_exact(&c, &b).unwrap(), Some(a.clone()));
    let x = Poly::var(0);
    let y = Poly::var(1);
    assert_eq!(x.add(&Poly::one()).div_exact(&y, &b).unwrap(), None);
}

#[test]
fn gcd_finds_common_factor() {
    let b = Budget::default();
    let f = p(&[(1, &[(0, 1)]), (1, &[(1, 1)])]); // x + y
    let g = p(&[(2, &[(0, 2)]), (-1, &[(2, 1)])]); // 2x² - z
    let h = p(&[(1, &[(1, 3)]), (5, &[])]); // y³ + 5
    let a = f.mul(&g, &b).unwrap();
    let c = f.mul(&h, &b).unwrap();
    assert_eq!(gcd(&a, &c, &b).unwrap(), f.primitive());
    assert_eq!(gcd(&g, &h, &b).unwrap(), Poly::one());
    // Contents in the main variable are found too: gcd(x y + x, x z + x) = x.
    let a = p(&[(1, &[(0, 1), (1, 1)]), (1, &[(0, 1)])]);
    let c = p(&[(1, &[(0, 1), (2, 1)]), (1, &[(0, 1)])]);
    assert_eq!(gcd(&a, &c, &b).unwrap(), Poly::var(0));
}

#[test]
fn gcd_of_squares_and_higher_degree() {
    let b = Budget::default();
    let f = p(&[(1, &[(0, 2)]), (-3, &[(0, 1), (1, 1)]), (1, &[(2, 1)])]);
    let g = p(&[(1, &[(1, 2)]), (1, &[(0, 1)])]);
    let h = p(&[(1, &[(0, 1)]), (-2, &[(2, 1)])]);
    let f2 = f.mul(&f, &b).unwrap();
    let a = f2.mul(&g, &b).unwrap();
    let c = f.mul(&h, &b).unwrap().mul(&g, &b).unwrap();
    let fg = f.mul(&g, &b).unwrap().primitive();
    assert_eq!(gcd(&a, &c, &b).unwrap(), fg);
}

#[test]
fn budget_refuses_huge_powers() {
    let b = Budget::default();
    let a = p(&[(1, &[(0, 1)]), (1, &[(1, 1)])]);
    assert!(matches!(a.pow(100_000, &b), Err(CasError::TooLarge(_))));
    assert_eq!(a.pow(3, &b).unwrap().len(), 4);
}

#[test]
fn square_free_certificate_and_decomposition() {
    let b = Budget::default();
    let a = p(&[(1, &[(0, 1)]), (1, &[(1, 1)])]); // x + y
    let c = p(&[(1, &[(0, 1)]), (-1, &[(1, 1)]), (3, &[(2, 2)])]); // x - y + 3z²
    let z = Poly::var(2);
    let ac = a.mul(&c, &b).unwrap();
    // A product of distinct irreducibles is proved square-free by its images.
    assert!(certified_square_free(&ac));
    assert_eq!(square_free(&ac, &b).unwrap(), vec![(ac.primitive(), 1)]);
    // A repeated factor in any variable is never certified away: (x + y)² (x - y + 3z²),
    // and z² (x + y), whose square sits in the content.
    let a2c = ac.mul(&a, &b).unwrap();
    assert!(!certified_square_free(&a2c));
    let sf = square_free(&a2c, &b).unwrap();
    assert_eq!(sf.len(), 2);
    assert_eq!(sf[1].1, 2);
    assert!(sf[1].0 == a.primitive() || sf[1].0 == a.primitive().neg());
    let z2a = z.mul(&z, &b).unwrap().mul(&a, &b).unwrap();
    assert!(!certified_square_free(&z2a));
    assert!(square_free(&z2a, &b)
        .unwrap()
        .iter()
        .any(|(f, k)| *k == 2 && (f == &z || f == &z.neg())));
}
