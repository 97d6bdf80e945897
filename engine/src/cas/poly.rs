//! Sparse multivariate polynomials over ℚ, with a real multivariate gcd.
//!
//! A [`Poly`] is a list of terms sorted in descending lexicographic order of
//! their monomials, with variables ordered by index (the highest index is the
//! most significant).
//! Because of that order, the terms of a polynomial are grouped by the degree
//! of its highest variable, which is what the recursive gcd needs.
//!
//! The gcd is the classical recursive one: contents are split off
//! recursively, and primitive parts go through the subresultant
//! pseudo-remainder sequence in the main variable (Collins; Brown).
//! It is exact and needs no factorisation.

use std::cmp::Ordering;

use num_traits::{One, Signed, Zero};

use super::error::CasError;
use super::num::{self, Q};

/// A variable of a polynomial ring: an index into a generator table.
pub type Var = u32;

/// Limits that keep expansions from exhausting memory.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    /// Most terms a single polynomial may hold. Default: 200 000.
    pub max_terms: usize,
    /// Most term-by-term products a single multiplication may form. Default: 20 000 000.
    pub max_products: usize,
    /// Highest degree in any variable. Default: 10 000.
    pub max_degree: u32,
}

impl Default for Budget {
    fn default() -> Budget {
        Budget {
            max_terms: 200_000,
            max_products: 20_000_000,
            max_degree: 10_000,
        }
    }
}

/// A monomial: `(variable, exponent)` pairs sorted by variable, descending,
/// with positive exponents.
#[derive(Clone, PartialEq, Eq, Hash, Debug, Default)]
pub struct Mono(pub Vec<(Var, u32)>);

impl Mono {
    /// The monomial 1.
    pub fn one() -> Mono {
        Mono(Vec::new())
    }

    /// `v ^ e`.
    pub fn var(v: Var, e: u32) -> Mono {
        if e == 0 {
            Mono::one()
        } else {
            Mono(vec![(v, e)])
        }
    }

    /// Whether this is the monomial 1.
    pub fn is_one(&self) -> bool {
        self.0.is_empty()
    }

    /// The exponent of `v`.
    pub fn degree(&self, v: Var) -> u32 {
        self.0
            .iter()
            .find(|&&(w, _)| w == v)
            .map(|&(_, e)| e)
            .unwrap_or(0)
    }

    /// The sum of all exponents.
    pub fn total_degree(&self) -> u64 {
        self.0.iter().map(|&(_, e)| e as u64).sum()
    }

    /// The product of two monomials.
    pub fn mul(&self, other: &Mono) -> Mono {
        let (a, b) = (&self.0, &other.0);
        let mut out = Vec::with_capacity(a.len() + b.len());
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            match a[i].0.cmp(&b[j].0) {
                Ordering::Greater => {
                    out.push(a[i]);
                    i += 1;
                }
                Ordering::Less => {
                    out.push(b[j]);
                    j += 1;
                }
                Ordering::Equal => {
                    out.push((a[i].0, a[i].1 + b[j].1));
                    i += 1;
                    j += 1;
                }
            }
        }
        out.extend_from_slice(&a[i..]);
        out.extend_from_slice(&b[j..]);
        Mono(out)
    }

    /// `self / other` if `other` divides `self`.
    pub fn div(&self, other: &Mono) -> Option<Mono> {
        let mut out = Vec::with_capacity(self.0.len());
        let mut j = 0;
        for &(v, e) in &self.0 {
            if j < other.0.len() && other.0[j].0 > v {
                return None;
            }
            if j < other.0.len() && other.0[j].0 == v {
                let f = other.0[j].1;
                if f > e {
                    return None;
                }
                if e > f {
                    out.push((v, e - f));
                }
                j += 1;
            } else {
                out.push((v, e));
            }
        }
        if j < other.0.len() {
            return None;
        }
        Some(Mono(out))
    }

    /// The greatest common divisor of two monomials.
    pub fn gcd(&self, other: &Mono) -> Mono {
        let mut out = Vec::new();
        for &(v, e) in &self.0 {
            let f = other.degree(v);
            if f > 0 {
                out.push((v, e.min(f)));
            }
        }
        Mono(out)
    }

    /// The monomial with `v` removed, and the exponent `v` had.
    pub fn split(&self, v: Var) -> (u32, Mono) {
        let mut e = 0;
        let rest = self
            .0
            .iter()
            .filter(|&&(w, f)| {
                if w == v {
                    e = f;
                    false
                } else {
                    true
                }
            })
            .copied()
            .collect();
        (e, Mono(rest))
    }
}

impl Ord for Mono {
    fn cmp(&self, other: &Mono) -> Ordering {
        for (a, b) in self.0.iter().zip(other.0.iter()) {
            match a.0.cmp(&b.0) {
                Ordering::Equal => match a.1.cmp(&b.1) {
                    Ordering::Equal => continue,
                    o => return o,
                },
                o => return o,
            }
        }
        self.0.len().cmp(&other.0.len())
    }
}

impl PartialOrd for Mono {
    fn partial_cmp(&self, other: &Mono) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// A polynomial: non-zero terms in strictly descending monomial order.
#[derive(Clone, PartialEq, Eq, Hash, Debug, Default)]
pub struct Poly {
    terms: Vec<(Mono, Q)>,
}

impl Poly {
    /// The zero polynomial.
    pub fn zero() -> Poly {
        Poly { terms: Vec::new() }
    }

    /// A constant.
    pub fn constant(q: Q) -> Poly {
        if q.is_zero() {
            Poly::zero()
        } else {
            Poly {
                terms: vec![(Mono::one(), q)],
            }
        }
    }

    /// The constant 1.
    pub fn one() -> Poly {
        Poly::constant(Q::one())
    }

    /// The variable `v`.
    pub fn var(v: Var) -> Poly {
        Poly::monomial(Mono::var(v, 1), Q::one())
    }

    /// `c * m`.
    pub fn monomial(m: Mono, c: Q) -> Poly {
        if c.is_zero() {
            Poly::zero()
        } else {
            Poly {
                terms: vec![(m, c)],
            }
        }
    }

    /// Builds a polynomial from terms in any order, combining duplicates.
    pub fn from_terms(mut terms: Vec<(Mono, Q)>) -> Poly {
        terms.sort_by(|a, b| b.0.cmp(&a.0));
        let mut out: Vec<(Mono, Q)> = Vec::with_capacity(terms.len());
        for (m, c) in terms {
            match out.last_mut() {
                Some((lm, lc)) if *lm == m => *lc += c,
                _ => {
                    if let Some((_, lc)) = out.last() {
                        if lc.is_zero() {
                            out.pop();
                        }
                    }
                    out.push((m, c));
                }
            }
        }
        if let Some((_, lc)) = out.last() {
            if lc.is_zero() {
                out.pop();
            }
        }
        Poly { terms: out }
    }

    /// The terms, in descending monomial order.
    pub fn terms(&self) -> &[(Mono, Q)] {
        &self.terms
    }

    /// The number of terms.
    pub fn len(&self) -> usize {
        self.terms.len()
    }

    /// Whether this is the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    /// Whether this is the polynomial 1.
    pub fn is_one(&self) -> bool {
        self.terms.len() == 1 && self.terms[0].0.is_one() && self.terms[0].1.is_one()
    }

    /// The value, if the polynomial is a constant (zero included).
    pub fn as_constant(&self) -> Option<Q> {
        match self.terms.as_slice() {
            [] => Some(Q::zero()),
            [(m, c)] if m.is_one() => Some(c.clone()),
            _ => None,
        }
    }

    /// The leading term.
    pub fn lead(&self) -> Option<&(Mono, Q)> {
        self.terms.first()
    }

    /// The highest variable present.
    pub fn main_var(&self) -> Option<Var> {
        self.terms
            .first()
            .and_then(|(m, _)| m.0.first().map(|&(v, _)| v))
    }

    /// The degree in `v`.
    pub fn degree(&self, v: Var) -> u32 {
        self.terms
            .iter()
            .map(|(m, _)| m.degree(v))
            .max()
            .unwrap_or(0)
    }

    /// Every variable that occurs, ascending.
    pub fn vars(&self) -> Vec<Var> {
        let mut vs: Vec<Var> = self
            .terms
            .iter()
            .flat_map(|(m, _)| m.0.iter().map(|&(v, _)| v))
            .collect();
        vs.sort_unstable();
        vs.dedup();
        vs
    }

    /// `-self`.
    pub fn neg(&self) -> Poly {
        Poly {
            terms: self.terms.iter().map(|(m, c)| (m.clone(), -c)).collect(),
        }
    }

    /// `c * self`.
    pub fn scale(&self, c: &Q) -> Poly {
        if c.is_zero() {
            return Poly::zero();
        }
        Poly {
            terms: self.terms.iter().map(|(m, d)| (m.clone(), d * c)).collect(),
        }
    }

    /// `c * m * self`.
    pub fn mul_term(&self, m: &Mono, c: &Q) -> Poly {
        if c.is_zero() {
            return Poly::zero();
        }
        Poly {
            terms: self.terms.iter().map(|(n, d)| (n.mul(m), d * c)).collect(),
        }
    }

    /// `self + other`.
    pub fn add(&self, other: &Poly) -> Poly {
        self.add_scaled(other, &Q::one())
    }

    /// `self - other`.
    pub fn sub(&self, other: &Poly) -> Poly {
        self.add_scaled(other, &-Q::one())
    }

    /// `self + k * other`.
    fn add_scaled(&self, other: &Poly, k: &Q) -> Poly {
        let (a, b) = (&self.terms, &other.terms);
        let mut out = Vec::with_capacity(a.len() + b.len());
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            match a[i].0.cmp(&b[j].0) {
                Ordering::Greater => {
                    out.push(a[i].clone());
                    i += 1;
                }
                Ordering::Less => {
                    out.push((b[j].0.clone(), &b[j].1 * k));
                    j += 1;
                }
                Ordering::Equal => {
                    let c = &a[i].1 + &b[j].1 * k;
                    if !c.is_zero() {
                        out.push((a[i].0.clone(), c));
                    }
                    i += 1;
                    j += 1;
                }
            }
        }
        out.extend_from_slice(&a[i..]);
        out.extend(b[j..].iter().map(|(m, c)| (m.clone(), c * k)));
        Poly { terms: out }
    }

    /// `self * other`, refused when it would exceed the budget.
    pub fn mul(&self, other: &Poly, budget: &Budget) -> Result<Poly, CasError> {
        if self.is_zero() || other.is_zero() {
            return Ok(Poly::zero());
        }
        if let Some(c) = other.as_constant() {
            return Ok(self.scale(&c));
        }
        if let Some(c) = self.as_constant() {
            return Ok(other.scale(&c));
        }
        let products = self.len().saturating_mul(other.len());
        if products > budget.max_products {
            return Err(CasError::TooLarge(format!(
                "a product of polynomials with {} and {} terms",
                self.len(),
                other.len()
            )));
        }
        check_degrees(self, other, budget)?;
        if other.len() == 1 {
            let (m, c) = &other.terms[0];
            return Ok(self.mul_term(m, c));
        }
        if self.len() == 1 {
            let (m, c) = &self.terms[0];
            return Ok(other.mul_term(m, c));
        }
        let mut terms = Vec::with_capacity(products);
        for (m, c) in &self.terms {
            for (n, d) in &other.terms {
                terms.push((m.mul(n), c * d));
            }
        }
        let p = Poly::from_terms(terms);
        if p.len() > budget.max_terms {
            return Err(CasError::TooLarge(format!(
                "a polynomial with {} terms",
                p.len()
            )));
        }
        Ok(p)
    }

    /// `self ^ n`.
    pub fn pow(&self, n: u32, budget: &Budget) -> Result<Poly, CasError> {
        if n == 0 {
            return Ok(Poly::one());
        }
        if self.len() == 1 {
            let (m, c) = &self.terms[0];
            let max_e = m.0.iter().map(|&(_, e)| e as u64).max().unwrap_or(0);
            if max_e * n as u64 > budget.max_degree as u64 {
                return Err(CasError::TooLarge(format!(
                    "a power of degree {}",
                    max_e * n as u64
                )));
            }
            let mono = Mono(m.0.iter().map(|&(v, e)| (v, e * n)).collect());
            let coeff = num::pow_q(c, &n.into());
            return Ok(Poly::monomial(mono, coeff));
        }
        let deg = self
            .terms
            .iter()
            .map(|(m, _)| m.total_degree())
            .max()
            .unwrap_or(0);
        if deg * n as u64 > budget.max_degree as u64 {
            return Err(CasError::TooLarge(format!(
                "the expansion of a {}-term polynomial to the power {n}",
                self.len()
            )));
        }
        let bound = expansion_bound(self, n);
        if bound > budget.max_terms as f64 {
            return Err(CasError::TooLarge(format!(
                "the expansion of a {}-term polynomial to the power {n} (up to {bound:.0} terms)",
                self.len()
            )));
        }
        let mut result = Poly::one();
        let mut base = self.clone();
        let mut k = n;
        loop {
            if k & 1 == 1 {
                result = result.mul(&base, budget)?;
            }
            k >>= 1;
            if k == 0 {
                break;
            }
            base = base.mul(&base, budget)?;
        }
        Ok(result)
    }

    /// The coefficients of `self` as a polynomial in `v`: entry `k` multiplies `v^k`.
    pub fn coeffs_in(&self, v: Var) -> Vec<Poly> {
        let d = self.degree(v) as usize;
        let mut parts: Vec<Vec<(Mono, Q)>> = vec![Vec::new(); d + 1];
        for (m, c) in &self.terms {
            let (e, rest) = m.split(v);
            parts[e as usize].push((rest, c.clone()));
        }
        parts.into_iter().map(Poly::from_terms).collect()
    }

    /// The leading coefficient in `v`.
    pub fn lead_coeff_in(&self, v: Var) -> Poly {
        let d = self.degree(v);
        let terms = self
            .terms
            .iter()
            .filter(|(m, _)| m.degree(v) == d)
            .map(|(m, c)| (m.split(v).1, c.clone()))
            .collect();
        Poly::from_terms(terms)
    }

    /// `Σ coeffs[k] v^k`.
    pub fn from_coeffs(v: Var, coeffs: &[Poly]) -> Poly {
        let mut terms = Vec::new();
        for (k, p) in coeffs.iter().enumerate() {
            let vk = Mono::var(v, k as u32);
            for (m, c) in &p.terms {
                terms.push((m.mul(&vk), c.clone()));
            }
        }
        Poly::from_terms(terms)
    }

    /// `self / d` when `d` divides `self` exactly, else `None`.
    pub fn div_exact(&self, d: &Poly, budget: &Budget) -> Result<Option<Poly>, CasError> {
        if d.is_zero() {
            return Err(CasError::DivisionByZero);
        }
        if let Some(c) = d.as_constant() {
            return Ok(Some(self.scale(&c.recip())));
        }
        if d.len() == 1 {
            let (dm, dc) = &d.terms[0];
            let inv = dc.recip();
            let mut terms = Vec::with_capacity(self.len());
            for (m, c) in &self.terms {
                match m.div(dm) {
                    Some(q) => terms.push((q, c * &inv)),
                    None => return Ok(None),
                }
            }
            return Ok(Some(Poly { terms }));
        }
        let (dm, dc) = &d.terms[0];
        let inv = dc.recip();
        let mut rem = self.clone();
        let mut quot: Vec<(Mono, Q)> = Vec::new();
        let mut steps = 0usize;
        while let Some((rm, rc)) = rem.terms.first() {
            let Some(qm) = rm.div(dm) else {
                return Ok(None);
            };
            let qc = rc * &inv;
            rem = rem.add_scaled(&d.mul_term(&qm, &qc), &-Q::one());
            quot.push((qm, qc));
            steps += 1;
            if steps.saturating_mul(d.len()) > budget.max_products {
                return Err(CasError::TooLarge("a polynomial division".into()));
            }
        }
        Ok(Some(Poly { terms: quot }))
    }

    /// The positive rational content (gcd of numerators over lcm of denominators).
    pub fn rational_content(&self) -> Q {
        num::content(self.terms.iter().map(|(_, c)| c))
    }

    /// `self` scaled to integer, coprime coefficients with a positive leading
    /// coefficient; zero stays zero.
    pub fn primitive(&self) -> Poly {
        if self.is_zero() {
            return Poly::zero();
        }
        let mut c = self.rational_content();
        if self.terms[0].1.is_negative() {
            c = -c;
        }
        self.scale(&c.recip())
    }

    /// The monomial gcd of all terms.
    pub fn monomial_content(&self) -> Mono {
        let mut it = self.terms.iter();
        let Some((first, _)) = it.next() else {
            return Mono::one();
        };
        let mut g = first.clone();
        for (m, _) in it {
            if g.is_one() {
                break;
            }
            g = g.gcd(m);
        }
        g
    }

    /// Substitutes polynomials for variables (all at once).
    pub fn substitute(
        &self,
        subs: &dyn Fn(Var) -> Option<Poly>,
        budget: &Budget,
    ) -> Result<Poly, CasError> {
        let mut acc = Poly::zero();
        for (m, c) in &self.terms {
            let mut term = Poly::constant(c.clone());
            let mut keep = Vec::new();
            for &(v, e) in &m.0 {
                match subs(v) {
                    Some(p) => term = term.mul(&p.pow(e, budget)?, budget)?,
                    None => keep.push((v, e)),
                }
            }
            term = term.mul_term(&Mono(keep), &Q::one());
            acc = acc.add(&term);
        }
        Ok(acc)
    }
}

/// An upper bound on the number of terms of `p^n`: the smaller of the
/// multinomial count `C(t + n - 1, n)` and the dense count `Π (n·deg_v + 1)`.
fn expansion_bound(p: &Poly, n: u32) -> f64 {
    let t = p.len() as f64;
    let mut multinomial = 1.0f64;
    for i in 1..=n.min(10_000) {
        multinomial *= (t - 1.0 + i as f64) / i as f64;
        if multinomial > 1e18 {
            break;
        }
    }
    let dense: f64 = p
        .vars()
        .into_iter()
        .map(|v| n as f64 * p.degree(v) as f64 + 1.0)
        .product();
    multinomial.min(dense)
}

fn check_degrees(a: &Poly, b: &Poly, budget: &Budget) -> Result<(), CasError> {
    let da = a
        .terms
        .iter()
        .flat_map(|(m, _)| m.0.iter().map(|&(_, e)| e))
        .max();
    let db = b
        .terms
        .iter()
        .flat_map(|(m, _)| m.0.iter().map(|&(_, e)| e))
        .max();
    let d = da.unwrap_or(0) as u64 + db.unwrap_or(0) as u64;
    if d > budget.max_degree as u64 {
        return Err(CasError::TooLarge(format!("a polynomial of degree {d}")));
    }
    Ok(())
}

/// The greatest common divisor of two polynomials, primitive with positive
/// leading coefficient (`gcd(0, 0) = 0`).
pub fn gcd(a: &Poly, b: &Poly, budget: &Budget) -> Result<Poly, CasError> {
    if a.is_zero() {
        return Ok(b.primitive());
    }
    if b.is_zero() {
        return Ok(a.primitive());
    }
    if a.as_constant().is_some() || b.as_constant().is_some() {
        return Ok(Poly::one());
    }
    if a.len() == 1 || b.len() == 1 {
        // One side is a monomial: the gcd is a monomial too.
        let ma = a.monomial_content();
        let mb = b.monomial_content();
        return Ok(Poly::monomial(ma.gcd(&mb), Q::one()));
    }
    if a == b {
        return Ok(a.primitive());
    }
    // Cheap exact-division shortcut: a common case in cancellation.
    let (small, large) = if a.len() <= b.len() { (a, b) } else { (b, a) };
    if small
        .vars()
        .iter()
        .all(|&v| small.degree(v) <= large.degree(v))
    {
        if large.div_exact(small, budget)?.is_some() {
            return Ok(small.primitive());
        }
    }
    let v = a.main_var().max(b.main_var()).expect("non-constant");
    let (da, db) = (a.degree(v), b.degree(v));
    if da == 0 {
        let cb = content_in(b, v, budget)?;
        return gcd(a, &cb, budget);
    }
    if db == 0 {
        let ca = content_in(a, v, budget)?;
        return gcd(&ca, b, budget);
    }
    let ca = content_in(a, v, budget)?;
    let cb = content_in(b, v, budget)?;
    let c = gcd(&ca, &cb, budget)?;
    let pa = a.div_exact(&ca, budget)?.expect("content divides");
    let pb = b.div_exact(&cb, budget)?.expect("content divides");
    let g = subresultant_gcd(&pa, &pb, v, budget)?;
    Ok(c.mul(&g, budget)?.primitive())
}

/// The gcd of the coefficients of `p` seen as a polynomial in `v`.
pub fn content_in(p: &Poly, v: Var, budget: &Budget) -> Result<Poly, CasError> {
    let mut g = Poly::zero();
    for c in p.coeffs_in(v).into_iter().rev() {
        if c.is_zero() {
            continue;
        }
        g = gcd(&g, &c, budget)?;
        if g.as_constant().is_some() {
            return Ok(Poly::one());
        }
    }
    Ok(g)
}

/// The primitive part of `p` in `v`.
fn primitive_part_in(p: &Poly, v: Var, budget: &Budget) -> Result<Poly, CasError> {
    let c = content_in(p, v, budget)?;
    Ok(p.div_exact(&c, budget)?
        .expect("content divides")
        .primitive())
}

/// The pseudo-remainder of `a` by `b` in `v`: `lc(b)^(deg a - deg b + 1) a mod b`.
fn pseudo_rem(a: &Poly, b: &Poly, v: Var, budget: &Budget) -> Result<Poly, CasError> {
    let db = b.degree(v);
    let lcb = b.lead_coeff_in(v);
    let mut r = a.clone();
    let mut e = a.degree(v) as i64 - db as i64 + 1;
    while !r.is_zero() && r.degree(v) >= db {
        let dr = r.degree(v);
        let lcr = r.lead_coeff_in(v);
        let shift = Poly::monomial(Mono::var(v, dr - db), Q::one());
        let t = lcr.mul(&shift, budget)?.mul(b, budget)?;
        r = r.mul(&lcb, budget)?.sub(&t);
        e -= 1;
        if r.len() > budget.max_terms {
            return Err(CasError::TooLarge("a pseudo-remainder".into()));
        }
    }
    if e > 0 {
        r = r.mul(&lcb.pow(e as u32, budget)?, budget)?;
    }
    Ok(r)
}

/// The gcd of two primitive polynomials in `v` via the subresultant PRS.
fn subresultant_gcd(a: &Poly, b: &Poly, v: Var, budget: &Budget) -> Result<Poly, CasError> {
    let (mut a, mut b) = if a.degree(v) >= b.degree(v) {
        (a.clone(), b.clone())
    } else {
        (b.clone(), a.clone())
    };
    let mut g = Poly::one();
    let mut h = Poly::one();
    loop {
        let delta = a.degree(v) - b.degree(v);
        let r = pseudo_rem(&a, &b, v, budget)?;
        if r.is_zero() {
            return primitive_part_in(&b, v, budget);
        }
        if r.degree(v) == 0 {
            return Ok(Poly::one());
        }
        let divisor = g.mul(&h.pow(delta, budget)?, budget)?;
        let next = r
            .div_exact(&divisor, budget)?
            .expect("subresultant division is exact");
        a = b;
        b = next;
        g = a.lead_coeff_in(v);
        let num = g.pow(delta, budget)?;
        // h = h^(1 - delta) * g^delta, which is h itself when delta = 0.
        h = if delta == 0 {
            h
        } else {
            let den = h.pow(delta - 1, budget)?;
            num.div_exact(&den, budget)?
                .expect("subresultant division is exact")
        };
    }
}

#[cfg(test)]
#[path = "poly_tests.rs"]
mod tests;
