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

#[test]
fn gcd_with_half_angle_denominators() {
    let b = Budget::default();
    let u = p(&[(1, &[(0, 2)]), (1, &[])]); // 1 + x²
    let w = p(&[(1, &[(1, 2)]), (1, &[])]); // 1 + y²
    let f = p(&[(1, &[(0, 1)]), (1, &[(1, 1)])]); // x + y
    let pow = |a: &Poly, k| a.pow(k, &b).unwrap();
    // Recognised only in exactly the form c · Π (1 + v²)^k.
    assert_eq!(unit_square_powers(&pow(&u, 2)), Some(vec![(0, 2)]));
    let uw = pow(&u, 3).mul(&pow(&w, 2), &b).unwrap().scale(&q(-3));
    assert_eq!(unit_square_powers(&uw), Some(vec![(0, 3), (1, 2)]));
    assert_eq!(
        unit_square_powers(&p(&[(1, &[(0, 2)]), (1, &[(1, 2)]), (1, &[])])),
        None
    );
    assert_eq!(unit_square_powers(&p(&[(1, &[(0, 2)]), (2, &[])])), None);
    assert_eq!(unit_square_powers(&f), None);
    // The gcd is the part of the product that divides the other side, as
    // the general algorithm finds it.
    let a = pow(&u, 2).mul(&f, &b).unwrap().mul(&w, &b).unwrap();
    let expected = pow(&u, 2).mul(&w, &b).unwrap();
    assert_eq!(gcd(&a, &uw, &b).unwrap(), expected);
    assert_eq!(gcd(&uw, &a, &b).unwrap(), expected);
    assert_eq!(gcd(&f.mul(&f, &b).unwrap(), &uw, &b).unwrap(), Poly::one());
    assert_eq!(gcd(&pow(&u, 2), &u, &b).unwrap(), u);
}

#[test]
fn images_at_a_point_are_evaluations() {
    // 3 x² y z + x y² - 5 z³ + 7/2 in each variable in turn.
    let mut a = p(&[
        (3, &[(0, 2), (1, 1), (2, 1)]),
        (1, &[(0, 1), (1, 2)]),
        (-5, &[(2, 3)]),
        (1, &[]),
    ]);
    a = a.add(&Poly::constant(Q::new(5.into(), 2.into())));
    let res: Vec<u64> = a.terms().iter().map(|(_, c)| q_mod(c).unwrap()).collect();
    let pts = PointImages::new(&a, &res, 0).unwrap();
    for v in 0..4 {
        let mut naive = vec![0u64; a.degree(v) as usize + 1];
        for ((m, _), &c) in a.terms().iter().zip(&res) {
            let mut t = c;
            for &(w, e) in &m.0 {
                if w != v {
                    t = mulmod(t, powmod(point_value(w, 0), e as u64));
                }
            }
            let d = m.degree(v) as usize;
            naive[d] = addmod(naive[d], t);
        }
        assert_eq!(pts.image(v), naive, "image in variable {v}");
    }
}

#[test]
fn half_angle_rewrite_matches_the_product_formula() {
    let b = Budget::default();
    let (t, y, c, s) = (3, 0, 1, 2);
    // Σ p_j t^j with p_j polynomials in y, of degree 5 in t.
    let a = p(&[
        (2, &[(t, 5), (y, 1)]),
        (-1, &[(t, 4)]),
        (3, &[(t, 3), (y, 2)]),
        (1, &[(t, 2), (y, 1)]),
        (-4, &[(t, 1)]),
        (7, &[(y, 3)]),
        (1, &[]),
    ]);
    let half = Q::new(1.into(), 2.into());
    let cos_sq = Poly::from_terms(vec![
        (Mono::one(), half.clone()),
        (Mono::var(c, 1), half.clone()),
    ]);
    let sin_sq = Poly::from_terms(vec![
        (Mono::one(), half.clone()),
        (Mono::var(c, 1), -half.clone()),
    ]);
    let sin_cos = Poly::monomial(Mono::var(s, 1), half);
    for deg in [3u32, 4] {
        let mut expected = Poly::zero();
        for (j, pj) in a.coeffs_in(t).into_iter().enumerate() {
            let j = j as u32;
            let h = if j.is_multiple_of(2) {
                sin_sq
                    .pow(j / 2, &b)
                    .unwrap()
                    .mul(&cos_sq.pow(deg - j / 2, &b).unwrap(), &b)
                    .unwrap()
            } else {
                sin_cos
                    .mul(&sin_sq.pow((j - 1) / 2, &b).unwrap(), &b)
                    .unwrap()
                    .mul(&cos_sq.pow(deg - j.div_ceil(2), &b).unwrap(), &b)
                    .unwrap()
            };
            expected = expected.add(&pj.mul(&h, &b).unwrap());
        }
        assert_eq!(
            a.half_angle(t, deg, c, s, &b).unwrap(),
            expected,
            "over (1 + t²)^{deg}"
        );
    }
    assert!(a.half_angle(t, 2, c, s, &b).is_err());
}
