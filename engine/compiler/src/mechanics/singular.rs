//! Where the constrained fiber degenerates: the shapes at which the
//! constraints lose rank, and those at which the chosen fiber basis does.
//!
//! A `k × n` matrix has rank `k` exactly where one of its `k × k` minors is
//! non-zero, so its rank drops on the common zeros of its minors. Those are
//! found in two parts:
//!
//! - **exactly**, their common factor: the gcd of the minors' numerators
//!   (through the half-angle tangents, like every normal form), a
//!   polynomial in the sines and cosines whose zeros are all singular;
//! - the minors divided by it have no common factor, so they vanish
//!   together on a set of lower dimension, if anywhere. With one shape
//!   variable they have no common zero at all (two coprime polynomials in
//!   `tan(a/2)`; `a = π` is checked apart), and neither do they when one of
//!   them is a non-zero constant; otherwise a dense sample of the shape
//!   space is searched, and the result says so.
//!
//! The shape is sampled on `[−π, π)` in every coordinate (a grid that
//! holds `0`, `±π/2` and `−π`; pseudo-random points beyond six shape
//! coordinates), the parameters at their defaults.

use crate::cas::{Cas, CasError, ExprId, Matrix, Symbol};
use crate::model::Model;

/// A set of shapes where a matrix loses rank.
#[derive(Debug, Clone, PartialEq)]
pub struct Locus {
    /// The minors' common factor: every zero of it is in the set.
    pub factor: Option<ExprId>,
    /// Further shapes of the sample where the minors vanish together (off
    /// the factor's zeros).
    pub points: Vec<Vec<f64>>,
    /// The entries' common denominator: the matrix has a pole wherever it
    /// vanishes (a declared basis may; routh's own never does).
    pub poles: Option<ExprId>,
    /// Whether the set is proved to be exactly the factor's zeros and the
    /// points (`false`: the sample found nothing more).
    pub exact: bool,
}

impl Locus {
    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.factor.is_none() && self.points.is_empty() && self.poles.is_none()
    }
}

/// The singular set of a constrained model.
#[derive(Debug, Clone, PartialEq)]
pub struct Singularities {
    /// Where the constraints `ω_g` lose rank (for a kinematic model, where
    /// `ω_g` is singular: the poles of the kinematic connection).
    pub constraints: Locus,
    /// Where the basis of the constrained fiber loses rank; `None` for a
    /// kinematic model (no fiber).
    pub basis: Option<Locus>,
    /// How many shapes were sampled where a sample was needed (0: none).
    pub samples: usize,
}

/// The most minors computed symbolically; beyond, only the sample speaks.
const MAX_MINORS: usize = 64;
/// The largest sample of the shape space.
const MAX_SAMPLES: usize = 4096;
/// Minors below this fraction of their largest value on the sample count
/// as vanishing.
const TOLERANCE: f64 = 1e-9;

/// The singular set of constraints `wg` (`k × n`, rank `k` generically)
/// and, if the fiber is not trivial, its basis `f` (`n × s`).
pub fn singularities(
    cas: &mut Cas,
    model: &Model,
    wg: &Matrix,
    f: Option<&Matrix>,
) -> Result<Singularities, CasError> {
    let mut samples = 0;
    let constraints = matrix_locus(cas, model, wg, &mut samples)?;
    let basis = match f {
        Some(f) => Some(matrix_locus(cas, model, &f.transpose(), &mut samples)?),
        None => None,
    };
    Ok(Singularities {
        constraints,
        basis,
        samples,
    })
}

/// A function of the shape that vanishes where the model's declared fiber
/// basis (its `fiber` statements) loses rank or has a pole: the product of
/// its minors' common factor and its entries' common denominator, whose
/// zeros a trajectory must not reach. `None` when the model declares none,
/// or its basis is regular wherever the minors' gcd shows.
pub fn declared_basis_guard(cas: &mut Cas, model: &Model) -> Result<Option<ExprId>, CasError> {
    let fibers = &model.fibers;
    let Some(n) = fibers.first().map(|f| f.components.len()) else {
        return Ok(None);
    };
    let data = fibers
        .iter()
        .flat_map(|f| f.components.iter().copied())
        .collect();
    let ft = Matrix::new(fibers.len(), n, data);
    let mut samples = 0;
    let l = matrix_locus(cas, model, &ft, &mut samples)?;
    Ok(match (l.factor, l.poles) {
        (Some(a), Some(b)) => Some(cas.mul2(a, b)),
        (a, b) => a.or(b),
    })
}

/// Where the `k × n` matrix `m` loses rank or has a pole.
fn matrix_locus(
    cas: &mut Cas,
    model: &Model,
    m: &Matrix,
    samples: &mut usize,
) -> Result<Locus, CasError> {
    let minors = row_minors(cas, m)?;
    let mut l = locus(cas, model, &minors, samples)?;
    let on_shape = |cas: &Cas, e: ExprId| {
        cas.free_symbols(e)
            .iter()
            .any(|s| s.primes == 0 && model.shape_coords.iter().any(|c| *c == *s.name))
    };
    l.poles = match cas.common_denominator(m.entries())? {
        Some(d) if on_shape(cas, d) => Some(shape_part(cas, d, &on_shape)),
        _ => None,
    };
    Ok(l)
}

/// The `k × k` minors of a `k × n` matrix (`k ≤ n`), at most
/// [`MAX_MINORS`] of them.
fn row_minors(cas: &mut Cas, m: &Matrix) -> Result<Vec<ExprId>, CasError> {
    let (k, n) = (m.rows(), m.cols());
    let mut out = Vec::new();
    let mut cols: Vec<usize> = (0..k).collect();
    loop {
        let data = (0..k)
            .flat_map(|i| cols.iter().map(move |&j| (i, j)))
            .map(|(i, j)| m.get(i, j))
            .collect();
        out.push(Matrix::new(k, k, data).det(cas)?);
        if out.len() >= MAX_MINORS {
            return Ok(out);
        }
        // The next k-subset of 0..n in lexicographic order.
        let Some(i) = (0..k).rev().find(|&i| cols[i] < n - k + i) else {
            return Ok(out);
        };
        cols[i] += 1;
        for j in i + 1..k {
            cols[j] = cols[j - 1] + 1;
        }
    }
}

/// The common zeros of `minors` over the shape space.
fn locus(
    cas: &mut Cas,
    model: &Model,
    minors: &[ExprId],
    samples: &mut usize,
) -> Result<Locus, CasError> {
    let shape: Vec<&str> = model.shape_coords.iter().map(String::as_str).collect();
    let on_shape = |cas: &Cas, e: ExprId| {
        cas.free_symbols(e)
            .iter()
            .any(|s| s.primes == 0 && shape.contains(&&*s.name))
    };
    let mut nonzero = Vec::new();
    for &m in minors {
        if !cas.is_zero(m)? {
            let s = cas.simplify(m)?;
            nonzero.push(s);
        }
    }
    // A minor free of the shape is a non-zero constant (for the
    // parameters at which it is non-zero): full rank everywhere.
    if nonzero.is_empty() {
        return Ok(Locus {
            factor: None,
            points: Vec::new(),
            poles: None,
            exact: false,
        });
    }
    if nonzero.iter().any(|&m| !on_shape(cas, m)) {
        return Ok(Locus {
            factor: None,
            points: Vec::new(),
            poles: None,
            exact: true,
        });
    }
    let factor = match cas.common_factor(&nonzero)? {
        Some(g) if on_shape(cas, g) => Some(shape_part(cas, g, &on_shape)),
        _ => None,
    };
    let quotients: Vec<ExprId> = match factor {
        Some(g) => {
            let mut q = Vec::with_capacity(nonzero.len());
            for &m in &nonzero {
                let d = cas.div(m, g);
                q.push(cas.simplify(d)?);
            }
            q
        }
        None => nonzero.clone(),
    };
    if quotients.iter().any(|&q| !on_shape(cas, q)) {
        return Ok(Locus {
            factor,
            points: Vec::new(),
            poles: None,
            exact: true,
        });
    }
    // Coprime in one variable: no common zero but perhaps at a = π, where
    // tan(a/2) is infinite.
    let mut used: Vec<usize> = Vec::new();
    for &q in &quotients {
        for v in cas.free_symbols(q) {
            if let Some(i) = shape.iter().position(|c| v.primes == 0 && *c == &*v.name) {
                if !used.contains(&i) {
                    used.push(i);
                }
            }
        }
    }
    let one_variable = used.len() == 1;
    let points = if one_variable {
        let mut at_pi = vec![0.0; shape.len()];
        at_pi[used[0]] = std::f64::consts::PI;
        common_zeros(cas, model, &quotients, &[at_pi])
    } else {
        let sample = sample_shapes(shape.len());
        *samples = (*samples).max(sample.len());
        common_zeros(cas, model, &quotients, &sample)
    };
    Ok(Locus {
        factor,
        points,
        poles: None,
        exact: one_variable,
    })
}

/// `e` without its factors free of the shape (numbers and parameters,
/// non-zero for the parameters where the set is meaningful), with a
/// positive leading term.
fn shape_part(cas: &mut Cas, e: ExprId, on_shape: &dyn Fn(&Cas, ExprId) -> bool) -> ExprId {
    let e = match cas.node(e) {
        crate::cas::Node::Mul(fs) => {
            let fs: Vec<ExprId> = fs.to_vec();
            let kept: Vec<ExprId> = fs.into_iter().filter(|&f| on_shape(cas, f)).collect();
            cas.mul(&kept)
        }
        _ => e,
    };
    if cas.to_text(e).starts_with('-') {
        cas.neg(e)
    } else {
        e
    }
}

/// The shapes of `sample` where every one of `es` vanishes, relative to
/// their largest values there.
fn common_zeros(cas: &Cas, model: &Model, es: &[ExprId], sample: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let values: Vec<Option<Vec<f64>>> = sample
        .iter()
        .map(|r| {
            let env = |s: &Symbol| super::reduce::sample(model, s, |i| r[i]);
            es.iter().map(|&e| cas.eval(e, &env).ok()).collect()
        })
        .collect();
    let scale = values
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1.0);
    sample
        .iter()
        .zip(&values)
        .filter(|(_, v)| {
            v.as_ref()
                .is_some_and(|v| v.iter().all(|x| x.abs() <= TOLERANCE * scale))
        })
        .map(|(r, _)| r.clone())
        .collect()
}

/// Shapes covering `[−π, π)^m`: a grid of a multiple of four points per
/// coordinate while it fits [`MAX_SAMPLES`], pseudo-random points (a fixed
/// sequence) beyond.
fn sample_shapes(m: usize) -> Vec<Vec<f64>> {
    use std::f64::consts::PI;
    let per = (1..)
        .map(|j| 4 * j)
        .take_while(|&n: &usize| n.checked_pow(m as u32).is_some_and(|t| t <= MAX_SAMPLES))
        .last();
    match per {
        Some(n) => (0..n.pow(m as u32))
            .map(|mut i| {
                (0..m)
                    .map(|_| {
                        let k = i % n;
                        i /= n;
                        -PI + 2.0 * PI * k as f64 / n as f64
                    })
                    .collect()
            })
            .collect(),
        None => {
            // A 64-bit linear congruential sequence (Knuth's MMIX).
            let mut x: u64 = 0x2545_f491_4f6c_dd1d;
            let mut next = move || {
                x = x
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (x >> 11) as f64 / (1u64 << 53) as f64
            };
            let mut out = vec![vec![0.0; m]];
            while out.len() < MAX_SAMPLES {
                out.push((0..m).map(|_| -PI + 2.0 * PI * next()).collect());
            }
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_hold_the_right_angles_and_fit() {
        for m in 1..=9 {
            let s = sample_shapes(m);
            assert!(s.len() <= MAX_SAMPLES && s.len() >= 256, "{m}: {}", s.len());
            assert!(s.iter().all(|r| r.len() == m));
            assert!(s.iter().any(|r| r.iter().all(|&x| x == 0.0)));
        }
        let two = sample_shapes(2);
        let half = std::f64::consts::FRAC_PI_2;
        assert!(two
            .iter()
            .any(|r| (r[0] - half).abs() < 1e-15 && r[1] == 0.0));
    }
}
