//! Compact presentation of canonical expressions, for reports.
//!
//! The canonical form ([`Cas::simplify`]) writes trigonometric polynomials
//! in powers of `sin` and `cos` of single angles and keeps numerators
//! expanded: unique, but long for the expressions of mechanics. Papers
//! write them linearised instead — `a + b cos(2φ) + c sin(β + φ)` — and
//! with repeated factors as powers. [`Cas::present`] builds those forms
//! for the numerator and the denominator and keeps the shortest text; the
//! result is the same function, in the `routh simplify` syntax.
//!
//! Linearisation: with `z = e^{ia}`, `cos a = (z + z⁻¹)/2` and
//! `sin a = (z − z⁻¹)/(2i)`, every monomial `Π cos^p(aᵢ) sin^q(aᵢ)` is a
//! sum of `c_k e^{i k·a}` over integer frequency vectors `k`. The input is
//! real, so `c_{−k}` is the conjugate of `c_k`, and the pair is
//! `2 Re(c_k) cos(k·a) − 2 Im(c_k) sin(k·a)`; only `k` whose first non-zero
//! entry is positive are kept.

use std::collections::BTreeMap;

use num_traits::Zero;

use super::error::CasError;
use super::expr::{ExprId, Func, Node};
use super::normal::{GenKind, RatFunc};
use super::num::Q;
use super::poly::{Mono, Poly, Var};
use super::Cas;

/// A Gaussian integer `re + i·im`, scaled by a power of two kept beside it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Gauss(i128, i128);

/// A trigonometric monomial's expansion: frequency vector -> coefficient,
/// all coefficients over `2^shift`.
#[derive(Clone, Debug)]
struct Spectrum {
    terms: BTreeMap<Vec<i32>, Gauss>,
    shift: u32,
}

/// The powers `(p, q)` of `cos^p sin^q` of each angle in a monomial.
type Powers = Vec<(u32, u32)>;

/// Largest expansion (in frequencies) a monomial may have before the
/// linearised form is given up as not compact.
const MAX_SPECTRUM: usize = 4096;

/// The product of two expansions, or `None` on overflow.
fn convolve(a: &Spectrum, b: &Spectrum) -> Option<Spectrum> {
    let mut out: BTreeMap<Vec<i32>, Gauss> = BTreeMap::new();
    for (ka, ca) in &a.terms {
        for (kb, cb) in &b.terms {
            let k: Vec<i32> = ka.iter().zip(kb).map(|(x, y)| x + y).collect();
            let re =
                ca.0.checked_mul(cb.0)?
                    .checked_sub(ca.1.checked_mul(cb.1)?)?;
            let im =
                ca.0.checked_mul(cb.1)?
                    .checked_add(ca.1.checked_mul(cb.0)?)?;
            let e = out.entry(k).or_insert(Gauss(0, 0));
            e.0 = e.0.checked_add(re)?;
            e.1 = e.1.checked_add(im)?;
        }
    }
    out.retain(|_, c| c.0 != 0 || c.1 != 0);
    Some(Spectrum {
        terms: out,
        shift: a.shift + b.shift,
    })
}

/// `cos^p(a) sin^q(a)` for angle number `i` of `n`.
fn power_spectrum(i: usize, n: usize, p: u32, q: u32) -> Option<Spectrum> {
    let unit = |k: i32| {
        let mut v = vec![0; n];
        v[i] = k;
        v
    };
    // cos = (z + z⁻¹)/2, sin = (−i z + i z⁻¹)/2
    let cos = Spectrum {
        terms: [(unit(1), Gauss(1, 0)), (unit(-1), Gauss(1, 0))]
            .into_iter()
            .collect(),
        shift: 1,
    };
    let sin = Spectrum {
        terms: [(unit(1), Gauss(0, -1)), (unit(-1), Gauss(0, 1))]
            .into_iter()
            .collect(),
        shift: 1,
    };
    let mut acc = one_spectrum(n);
    for _ in 0..p {
        acc = convolve(&acc, &cos)?;
    }
    for _ in 0..q {
        acc = convolve(&acc, &sin)?;
    }
    Some(acc)
}

fn one_spectrum(n: usize) -> Spectrum {
    Spectrum {
        terms: [(vec![0; n], Gauss(1, 0))].into_iter().collect(),
        shift: 0,
    }
}

fn canonical_positive(k: &[i32]) -> bool {
    k.iter().find(|&&x| x != 0).is_some_and(|&x| x > 0)
}

/// The terms of a polynomial.
type Terms = Vec<(Mono, Q)>;

/// `(variable, exponent)` pairs: part of a monomial.
type Factors = Vec<(Var, u32)>;

/// Polynomials with more terms than this are not homogenised
/// ([`Cas::homogenised`]) or collected ([`Cas::collected`]): reading aids
/// for the short ones, and each costs a pass over the terms.
const HOMOGENISE_TERMS: usize = 48;

/// The longest polynomial whose terms are grouped by common monomials
/// ([`Cas::grouped`]): the search is quadratic in the terms.
const GROUP_TERMS: usize = 24;

/// How deep grouping recurses into the groups.
const GROUP_DEPTH: usize = 3;

impl Cas {
    /// A compact form of `e` for reading (see the module docs): the same
    /// function, as an expression in the `routh simplify` syntax.
    pub fn present(&mut self, e: ExprId) -> Result<ExprId, CasError> {
        let canonical = self.simplify(e)?;
        // The sine-cosine form, as the canonical form was built from it.
        let (num, den) = match self.trig_cache.get(&canonical) {
            Some(t) => t.clone(),
            None => {
                let rf = (*self.normal_form(canonical)?).clone();
                self.untan(rf.num, rf.den)?
            }
        };
        let trig = self.has_trig(&num) || self.has_trig(&den);
        if num.is_zero() || (!trig && num.len() + den.len() <= 3) {
            // Nothing to gain on a monomial or two.
            return Ok(canonical);
        }
        let mut best = canonical;
        let mut best_len = self.text_len(canonical);
        let nums = self.forms(&num, false);
        let dens = if den.is_one() {
            vec![self.arena.one()]
        } else {
            self.forms(&den, true)
        };
        for &n in &nums {
            for &d in &dens {
                let cand = self.arena.div(n, d);
                let len = self.text_len(cand);
                if len < best_len {
                    best = cand;
                    best_len = len;
                }
            }
        }
        let _ = RatFunc::constant;
        Ok(best)
    }

    /// Whether a polynomial has sine or cosine generators.
    fn has_trig(&self, p: &Poly) -> bool {
        p.terms().iter().any(|(m, _)| {
            m.0.iter().any(|&(v, _)| {
                matches!(
                    self.gens[v as usize].kind,
                    GenKind::Cos | GenKind::Sin { .. }
                )
            })
        })
    }

    /// The length of [`Arena::to_text`](super::expr::Arena::to_text),
    /// remembering the texts of subexpressions: candidate forms share most
    /// of theirs.
    pub fn text_len(&mut self, e: ExprId) -> usize {
        let mut memo = Some(std::mem::take(&mut self.text_memo));
        let n = self.arena.text_len_memo(e, &mut memo);
        self.text_memo = memo.unwrap_or_default();
        n
    }

    /// Candidate presentations of a polynomial in sines and cosines: with
    /// repeated factors as powers, and linearised.
    fn forms(&mut self, p: &Poly, denominator: bool) -> Vec<ExprId> {
        let mut out = vec![self.factored_expr(p, true)];
        if !self.has_trig(p) {
            // Linearising changes nothing without sines and cosines.
            return out;
        }
        // Repeated factors as powers, each factor in its shorter form.
        let mut shorter = |cas: &mut Cas, f: &Poly| {
            let mut best = cas.poly_to_expr(f);
            if !cas.has_trig(f) || f.len() > HOMOGENISE_TERMS {
                return best;
            }
            let mut len = cas.text_len(best);
            let mut alternatives = vec![cas.collected(f)];
            alternatives.extend(cas.linearised(f));
            alternatives.extend(cas.grouped(f, 0));
            if let Some(h) = cas.homogenised(f) {
                alternatives.push(cas.collected(&h));
            }
            for a in alternatives {
                let l = cas.text_len(a);
                if l < len {
                    (best, len) = (a, l);
                }
            }
            best
        };
        out.push(self.factored_with(p, true, &mut shorter));
        if let Some((factors, rest)) = self.content_factors(p) {
            let mut fs: Vec<ExprId> = factors
                .iter()
                .map(|f| self.factored_expr(f, true))
                .collect();
            let grouped_rest = self.grouped(&rest, 0);
            fs.push(self.factored_with(&rest, true, &mut shorter));
            out.push(self.arena.mul(&fs));
            if let Some(g) = grouped_rest {
                fs.pop();
                fs.push(g);
                out.push(self.arena.mul(&fs));
            }
        }
        if let Some(g) = self.grouped(p, 0) {
            out.push(g);
        }
        if let Some(l) = self.linearised(p) {
            out.push(l);
        }
        if p.len() <= HOMOGENISE_TERMS {
            out.push(self.collected(p));
        }
        if let Some(h) = self.homogenised(p) {
            out.push(self.factored_expr(&h, true));
            out.push(self.collected(&h));
        }
        let _ = denominator;
        out
    }

    /// The contents of `p` with respect to its variables, taken out one
    /// after the other, and what remains: `(m₁ + m₂)²(I₁ + I₂) + …` shows
    /// its factor `m₁ + m₂`. `None` when no content is a polynomial of two
    /// terms or more, or `p` is long.
    fn content_factors(&mut self, p: &Poly) -> Option<(Vec<Poly>, Poly)> {
        if p.len() > HOMOGENISE_TERMS {
            return None;
        }
        let bud = self.budget.clone();
        let mut rest = p.clone();
        let mut factors = Vec::new();
        // Variables in the order of their texts, and each factor's sign by
        // its text: the result must not depend on the order in which the
        // generators were met (the presentation is canonical).
        let mut vars: Vec<(String, Var)> = p
            .vars()
            .into_iter()
            .map(|v| (self.to_text(self.gens[v as usize].expr), v))
            .collect();
        vars.sort();
        'outer: loop {
            for &(_, v) in &vars {
                let mut c = super::poly::content_in(&rest, v, &bud).ok()?;
                if c.len() >= 2 {
                    let e = self.poly_to_expr(&c);
                    if self.to_text(e).starts_with('-') {
                        c = c.neg();
                    }
                    rest = rest.div_exact(&c, &bud).ok()??;
                    factors.push(c);
                    continue 'outer;
                }
            }
            break;
        }
        (!factors.is_empty()).then_some((factors, rest))
    }

    /// `p` with its terms grouped by common monomial factors, greedily: the
    /// monomial that divides the most terms (times its degree; ties by
    /// text) is taken out of them, and each part is shown in its shortest
    /// form, grouped again or with its contents taken out:
    /// `(I1 + I2)*(m1 + m2) + m1*m2*(d1^2 + 2*d1*d2*cos(psi) + d2^2)`.
    /// `None` when no monomial divides two terms and not all of them, or
    /// `p` is long.
    fn grouped(&mut self, p: &Poly, depth: usize) -> Option<ExprId> {
        let terms = p.terms();
        let n = terms.len();
        if !(3..=GROUP_TERMS).contains(&n) || depth > GROUP_DEPTH {
            return None;
        }
        let mut best: Option<(usize, usize, String, Mono)> = None;
        for i in 0..n {
            for j in i + 1..n {
                let g = terms[i].0.gcd(&terms[j].0);
                if g.0.is_empty() {
                    continue;
                }
                let count = terms.iter().filter(|t| t.0.div(&g).is_some()).count();
                if count == n {
                    continue;
                }
                let degree: usize = g.0.iter().map(|&(_, e)| e as usize).sum();
                let e = self.mono_to_expr(&g);
                let text = self.to_text(e);
                let key = (count * degree, count);
                let better = match &best {
                    None => true,
                    Some((s, c, t, _)) => key > (*s, *c) || (key == (*s, *c) && text < *t),
                };
                if better {
                    best = Some((key.0, key.1, text, g));
                }
            }
        }
        let (_, _, _, g) = best?;
        let (mut inner, mut rest) = (Vec::new(), Vec::new());
        for (m, q) in terms {
            match m.div(&g) {
                Some(d) => inner.push((d, q.clone())),
                None => rest.push((m.clone(), q.clone())),
            }
        }
        let q = self.shortest_part(&Poly::from_terms(inner), depth + 1);
        let r = self.shortest_part(&Poly::from_terms(rest), depth + 1);
        let ge = self.mono_to_expr(&g);
        let gq = self.arena.mul(&[ge, q]);
        Some(self.arena.add(&[gq, r]))
    }

    /// The shortest of a part's factored form, its contents taken out, its
    /// grouped form ([`Cas::grouped`]) and, with sines and cosines, its
    /// collected and homogenised forms.
    fn shortest_part(&mut self, p: &Poly, depth: usize) -> ExprId {
        let mut cands = vec![self.factored_expr(p, true)];
        if let Some((factors, rest)) = self.content_factors(p) {
            let mut fs: Vec<ExprId> = factors
                .iter()
                .map(|f| self.factored_expr(f, true))
                .collect();
            fs.push(self.factored_expr(&rest, true));
            cands.push(self.arena.mul(&fs));
        }
        cands.extend(self.grouped(p, depth));
        if self.has_trig(p) && p.len() <= HOMOGENISE_TERMS {
            // `1 - cos(a)^2` reads `sin(a)^2`.
            cands.push(self.collected(p));
            if let Some(h) = self.homogenised(p) {
                cands.push(self.collected(&h));
            }
        }
        let mut best = cands[0];
        let mut len = self.text_len(best);
        for c in cands.into_iter().skip(1) {
            let l = self.text_len(c);
            if l < len {
                (best, len) = (c, l);
            }
        }
        best
    }

    /// `p` as a sum over its products of sines and cosines, each with its
    /// coefficient (a polynomial in the other generators) in factored form:
    /// `(J + J_r + 2 J_w) sin²φ + m r² cos²φ`.
    fn collected(&mut self, p: &Poly) -> ExprId {
        let trig = |cas: &Cas, v: Var| {
            matches!(
                cas.gens[v as usize].kind,
                GenKind::Cos | GenKind::Sin { .. }
            )
        };
        let mut groups: BTreeMap<Factors, Terms> = BTreeMap::new();
        for (m, q) in p.terms() {
            let (t, rest): (Factors, Factors) = m.0.iter().partition(|&&(v, _)| trig(self, v));
            groups
                .entry(t)
                .or_default()
                .push((Mono(rest.into_iter().collect()), q.clone()));
        }
        let mut terms = Vec::with_capacity(groups.len());
        for (t, coeff) in groups {
            let c = self.factored_expr(&Poly::from_terms(coeff), true);
            let m = self.mono_to_expr(&Mono(t.into_iter().collect()));
            terms.push(self.arena.mul(&[c, m]));
        }
        self.arena.add(&terms)
    }

    /// `p` with, for each angle whose sine and cosine appear in terms of
    /// one parity of total degree (at most 4), the lower-degree terms
    /// multiplied by powers of `cos² + sin²` (= 1) to the highest degree:
    /// `a + b cos²` becomes `(a + b) cos² + a sin²`, which is short when `a + b`
    /// cancels (`m r² cos²φ + J sin²φ` rather than `J + (m r² − J) cos²φ`).
    /// `None` if no angle qualifies.
    fn homogenised(&self, p: &Poly) -> Option<Poly> {
        // A reading aid for small polynomials: each angle can multiply the
        // terms, so long ones (a long chain's) are left alone.
        if p.len() > HOMOGENISE_TERMS {
            return None;
        }
        let bud = self.budget.clone();
        let mut pairs: Vec<(Var, Var)> = Vec::new();
        for (v, g) in self.gens.iter().enumerate() {
            if let GenKind::Sin { cos } = g.kind {
                pairs.push((v as Var, cos));
            }
        }
        let mut out = p.clone();
        let mut changed = false;
        for (sv, cv) in pairs {
            let degree = |m: &Mono| m.degree(sv) + m.degree(cv);
            let degrees: Vec<u32> = out.terms().iter().map(|(m, _)| degree(m)).collect();
            let (Some(&lo), Some(&hi)) = (degrees.iter().min(), degrees.iter().max()) else {
                continue;
            };
            if hi == lo || hi > 4 || degrees.iter().any(|d| (hi - d) % 2 != 0) {
                continue;
            }
            let unit = Poly::var(cv)
                .pow(2, &bud)
                .ok()?
                .add(&Poly::var(sv).pow(2, &bud).ok()?);
            let mut h = Poly::zero();
            for (m, q) in out.terms() {
                let k = (hi - degree(m)) / 2;
                let t = Poly::from_terms(vec![(m.clone(), q.clone())]);
                h = h.add(&t.mul(&unit.pow(k, &bud).ok()?, &bud).ok()?);
            }
            if h.len() > 2 * p.len() {
                return None;
            }
            out = h;
            changed = true;
        }
        changed.then_some(out)
    }

    /// `Σ kᵢ angleᵢ` written over the symbols (angles being integer
    /// combinations of them), with its first coefficient (in the arena's
    /// order) positive; and whether the sign was flipped to make it so.
    fn symbol_combination(&mut self, pairs: &[(i64, ExprId)]) -> Option<(ExprId, bool)> {
        let mut coeffs: Vec<(ExprId, i64)> = Vec::new();
        for &(k, angle) in pairs {
            if k == 0 {
                continue;
            }
            let combo = match self.arena.as_symbol(angle) {
                Some(_) => vec![(angle, 1)],
                None => self.integer_combination(angle)?,
            };
            for (sym, c) in combo {
                match coeffs.iter_mut().find(|x| x.0 == sym) {
                    Some(x) => x.1 += k * c,
                    None => coeffs.push((sym, k * c)),
                }
            }
        }
        coeffs.retain(|x| x.1 != 0);
        coeffs.sort_by(|a, b| self.arena.cmp(a.0, b.0));
        let flip = coeffs.first().is_some_and(|x| x.1 < 0);
        let terms: Vec<ExprId> = coeffs
            .iter()
            .map(|&(sym, c)| {
                let c = self.arena.int(if flip { -c } else { c });
                self.arena.mul(&[c, sym])
            })
            .collect();
        Some((self.arena.add(&terms), flip))
    }

    /// The linearised form, or `None` when `p` has no trigonometric part or
    /// the expansion is too large.
    fn linearised(&mut self, p: &Poly) -> Option<ExprId> {
        if let Some(l) = self.linearised_cache.get(p) {
            return *l;
        }
        let l = self.linearised_uncached(p);
        self.linearised_cache.insert(p.clone(), l);
        l
    }

    fn linearised_uncached(&mut self, p: &Poly) -> Option<ExprId> {
        // The angles: each Cos generator with its Sin partner.
        let mut angles: Vec<(Var, Option<Var>, ExprId)> = Vec::new();
        for v in p.vars() {
            match self.gens[v as usize].kind {
                GenKind::Cos if !angles.iter().any(|a| a.0 == v) => {
                    angles.push((v, None, self.angle_of(v)?));
                }
                GenKind::Sin { cos } => match angles.iter_mut().find(|a| a.0 == cos) {
                    Some(a) => a.1 = Some(v),
                    None => angles.push((cos, Some(v), self.angle_of(cos)?)),
                },
                _ => {}
            }
        }
        if angles.is_empty() {
            return None;
        }
        // Sin generators whose cosine is not in p.
        for v in p.vars() {
            if let GenKind::Sin { cos } = self.gens[v as usize].kind {
                if let Some(a) = angles.iter_mut().find(|a| a.0 == cos) {
                    a.1 = Some(v);
                }
            }
        }
        // Angles in canonical order, so the form does not depend on how
        // generators happen to be numbered.
        angles.sort_by(|a, b| self.arena.cmp(a.2, b.2));
        let n = angles.len();
        // Σ over canonical frequencies: (coefficient of cos, of sin) as
        // polynomials in the other generators.
        let mut cos_part: BTreeMap<Vec<i32>, Vec<(Mono, Q)>> = BTreeMap::new();
        let mut sin_part: BTreeMap<Vec<i32>, Vec<(Mono, Q)>> = BTreeMap::new();
        // Terms grouped by their trigonometric monomial: each group's
        // expansion is computed once, for all its coefficients.
        let mut groups: BTreeMap<Powers, Vec<(Mono, &Q)>> = BTreeMap::new();
        for (m, c) in p.terms() {
            let mut rest = super::poly::Exponents::new();
            let mut powers = vec![(0u32, 0u32); n];
            for &(v, e) in &m.0 {
                if let Some(i) = angles.iter().position(|a| a.0 == v) {
                    powers[i].0 = e;
                } else if let Some(i) = angles.iter().position(|a| a.1 == Some(v)) {
                    powers[i].1 = e;
                } else {
                    rest.push((v, e));
                }
            }
            groups.entry(powers).or_default().push((Mono(rest), c));
        }
        let mut cache: BTreeMap<(usize, u32, u32), Option<Spectrum>> = BTreeMap::new();
        let two = Q::from_integer(2.into());
        for (powers, members) in groups {
            let mut spec = one_spectrum(n);
            for (i, &(pc, ps)) in powers.iter().enumerate() {
                if pc == 0 && ps == 0 {
                    continue;
                }
                let s = cache
                    .entry((i, pc, ps))
                    .or_insert_with(|| power_spectrum(i, n, pc, ps))
                    .clone()?;
                spec = convolve(&spec, &s)?;
                if spec.terms.len() > MAX_SPECTRUM {
                    return None;
                }
            }
            let scale = Q::new(1.into(), num_bigint::BigInt::from(1) << spec.shift);
            for (k, g) in spec.terms {
                let zero = k.iter().all(|&x| x == 0);
                if !zero && !canonical_positive(&k) {
                    continue;
                }
                // The coefficients of cos(k·a) and of sin(k·a) per unit of c.
                let (re, im) = if zero {
                    (&scale * Q::from_integer(g.0.into()), Q::zero())
                } else {
                    (
                        &scale * Q::from_integer(g.0.into()) * &two,
                        -(&scale * Q::from_integer(g.1.into()) * &two),
                    )
                };
                if zero || g.0 != 0 {
                    let part = cos_part.entry(k.clone()).or_default();
                    part.extend(members.iter().map(|(r, c)| (r.clone(), *c * &re)));
                }
                if !zero && g.1 != 0 {
                    let part = sin_part.entry(k).or_default();
                    part.extend(members.iter().map(|(r, c)| (r.clone(), *c * &im)));
                }
            }
        }
        let mut terms = Vec::new();
        for (is_sin, part) in [(false, cos_part), (true, sin_part)] {
            for (k, ts) in part {
                let coef = Poly::from_terms(ts);
                if coef.is_zero() {
                    continue;
                }
                let ce = self.factored_expr(&coef, false);
                if k.iter().all(|&x| x == 0) {
                    terms.push(ce);
                    continue;
                }
                let (arg, flip) = match self.angles.is_some() {
                    false => {
                        let mut arg_terms = Vec::new();
                        for (i, &ki) in k.iter().enumerate() {
                            if ki != 0 {
                                let kk = self.arena.int(ki as i64);
                                arg_terms.push(self.arena.mul(&[kk, angles[i].2]));
                            }
                        }
                        (self.arena.add(&arg_terms), false)
                    }
                    // Basis angles are sums: the argument is written over the
                    // symbols, its first coefficient positive.
                    true => {
                        let pairs: Vec<(i64, ExprId)> = k
                            .iter()
                            .zip(&angles)
                            .map(|(&ki, a)| (ki as i64, a.2))
                            .collect();
                        self.symbol_combination(&pairs)?
                    }
                };
                let f = self
                    .arena
                    .intern_func(if is_sin { Func::Sin } else { Func::Cos }, arg);
                let term = self.arena.mul(&[ce, f]);
                terms.push(match flip && is_sin {
                    true => self.arena.neg(term),
                    false => term,
                });
            }
        }
        Some(self.arena.add(&terms))
    }

    /// The angle of a `cos` generator.
    fn angle_of(&self, cos: Var) -> Option<ExprId> {
        match self.arena.node(self.gens[cos as usize].expr) {
            Node::Func(Func::Cos, a) => Some(*a),
            _ => None,
        }
    }
}
