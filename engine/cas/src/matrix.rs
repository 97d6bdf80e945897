//! Small dense symbolic matrices.
//!
//! Entries are expressions; every operation works on their normal forms and
//! returns canonical entries.
//! The exact zero test chooses pivots, so elimination never divides by an
//! expression that is identically zero; among the non-zero candidates the
//! smallest is preferred to keep intermediate expressions small.

// Index loops read like the formulas of linear algebra.
#![allow(clippy::needless_range_loop)]

use super::error::CasError;
use super::expr::{ExprId, Symbol};
use super::normal::RatFunc;
use super::poly::{lcm, Poly};
use super::Cas;

/// A dense `rows × cols` matrix of expressions, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<ExprId>,
}

type RfMat = Vec<Vec<RatFunc>>;

/// A vector as a one-column matrix of fractions.
fn column(v: Vec<RatFunc>) -> RfMat {
    v.into_iter().map(|x| vec![x]).collect()
}

/// Largest size inverted through the adjugate rather than by elimination.
const ADJUGATE_MAX: usize = 6;

impl Matrix {
    /// A matrix from row-major entries.
    ///
    /// # Panics
    ///
    /// If `data` does not hold `rows * cols` entries.
    pub fn new(rows: usize, cols: usize, data: Vec<ExprId>) -> Matrix {
        assert_eq!(data.len(), rows * cols, "matrix data has the wrong length");
        Matrix { rows, cols, data }
    }

    /// A matrix from its rows.
    ///
    /// # Panics
    ///
    /// If the rows differ in length.
    pub fn from_rows(rows: Vec<Vec<ExprId>>) -> Matrix {
        let r = rows.len();
        let c = rows.first().map_or(0, Vec::len);
        assert!(rows.iter().all(|row| row.len() == c), "ragged matrix rows");
        Matrix::new(r, c, rows.into_iter().flatten().collect())
    }

    /// The zero matrix.
    pub fn zeros(cas: &mut Cas, rows: usize, cols: usize) -> Matrix {
        let z = cas.zero();
        Matrix::new(rows, cols, vec![z; rows * cols])
    }

    /// The identity matrix.
    pub fn identity(cas: &mut Cas, n: usize) -> Matrix {
        let mut m = Matrix::zeros(cas, n, n);
        let one = cas.one();
        for i in 0..n {
            m.set(i, i, one);
        }
        m
    }

    /// The Jacobian `∂fᵢ/∂xⱼ` of expressions with respect to symbols, in
    /// canonical form.
    pub fn jacobian(cas: &mut Cas, fs: &[ExprId], xs: &[Symbol]) -> Result<Matrix, CasError> {
        let mut data = Vec::with_capacity(fs.len() * xs.len());
        for &f in fs {
            for x in xs {
                let d = cas.diff(f, x);
                data.push(cas.simplify(d)?);
            }
        }
        Ok(Matrix::new(fs.len(), xs.len(), data))
    }

    /// The Hessian `∂²f/∂xᵢ∂xⱼ` (symmetric), in canonical form: the locked
    /// inertia is the Hessian of the reduced Lagrangian in the body velocities.
    pub fn hessian(cas: &mut Cas, f: ExprId, xs: &[Symbol]) -> Result<Matrix, CasError> {
        let n = xs.len();
        let grad: Vec<ExprId> = xs.iter().map(|x| cas.diff(f, x)).collect();
        let mut m = Matrix::zeros(cas, n, n);
        for i in 0..n {
            for j in i..n {
                let d = cas.diff(grad[i], &xs[j]);
                let s = cas.simplify(d)?;
                m.set(i, j, s);
                m.set(j, i, s);
            }
        }
        Ok(m)
    }

    /// `e = ½ vᵀ H v + gᵀ v + e₀` in the variables `xs`, each part in
    /// canonical form, when `e` is, as written, a polynomial in them
    /// ([`Cas::is_polynomial_in`]) whose second derivatives are free of
    /// them; `None` otherwise.
    ///
    /// The parts are normalised one by one: normalising `e` as a whole
    /// expands every product of its sums (a centre-of-mass chain's Rayleigh
    /// function, `Σ c ⟨ω, q'⟩²` with the chain's lengths in every
    /// denominator, took most of its derivation so).
    pub fn quadratic_parts(
        cas: &mut Cas,
        e: ExprId,
        xs: &[Symbol],
    ) -> Result<Option<QuadraticParts>, CasError> {
        if !cas.is_polynomial_in(e, xs) {
            return Ok(None);
        }
        let n = xs.len();
        let grad: Vec<ExprId> = xs.iter().map(|x| cas.diff(e, x)).collect();
        let mut h = Matrix::zeros(cas, n, n);
        let mut written = Matrix::zeros(cas, n, n);
        for i in 0..n {
            for j in i..n {
                let d = cas.diff(grad[i], &xs[j]);
                let s = cas.simplify(d)?;
                if cas.free_symbols(s).iter().any(|x| xs.contains(x)) {
                    return Ok(None);
                }
                h.set(i, j, s);
                h.set(j, i, s);
                written.set(i, j, d);
                written.set(j, i, d);
            }
        }
        let zero = cas.zero();
        let at_rest: Vec<(ExprId, ExprId)> =
            xs.iter().map(|x| (cas.symbol(x.clone()), zero)).collect();
        let mut linear = Vec::with_capacity(n);
        for g in grad {
            let g0 = cas.subst(g, &at_rest);
            linear.push(cas.simplify(g0)?);
        }
        let e0 = cas.subst(e, &at_rest);
        let rest = cas.simplify(e0)?;
        Ok(Some(QuadraticParts {
            h,
            written,
            linear,
            rest,
        }))
    }

    /// The number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The entry at `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> ExprId {
        self.data[i * self.cols + j]
    }

    /// Sets the entry at `(i, j)`.
    pub fn set(&mut self, i: usize, j: usize, e: ExprId) {
        self.data[i * self.cols + j] = e;
    }

    /// The entries, row-major.
    pub fn entries(&self) -> &[ExprId] {
        &self.data
    }

    /// The entries of column `j`, top to bottom.
    pub fn column_entries(&self, j: usize) -> Vec<ExprId> {
        (0..self.rows).map(|i| self.get(i, j)).collect()
    }

    /// Column `j` as a `rows × 1` matrix.
    pub fn column(&self, j: usize) -> Matrix {
        Matrix::new(
            self.rows,
            1,
            (0..self.rows).map(|i| self.get(i, j)).collect(),
        )
    }

    fn require_square(&self, what: &str) -> Result<(), CasError> {
        if self.rows == self.cols {
            Ok(())
        } else {
            Err(CasError::Shape(format!(
                "{what} of a non-square {}×{} matrix",
                self.rows, self.cols
            )))
        }
    }

    /// The transpose.
    pub fn transpose(&self) -> Matrix {
        let mut data = Vec::with_capacity(self.data.len());
        for j in 0..self.cols {
            for i in 0..self.rows {
                data.push(self.get(i, j));
            }
        }
        Matrix::new(self.cols, self.rows, data)
    }

    fn to_rf(&self, cas: &mut Cas) -> Result<RfMat, CasError> {
        let mut m = Vec::with_capacity(self.rows);
        for i in 0..self.rows {
            let mut row = Vec::with_capacity(self.cols);
            for j in 0..self.cols {
                row.push((*cas.normal_form(self.get(i, j))?).clone());
            }
            m.push(row);
        }
        Ok(m)
    }

    fn from_rf(cas: &mut Cas, m: &RfMat, cols: usize) -> Result<Matrix, CasError> {
        let rows = m.len();
        let data = m
            .iter()
            .flatten()
            .map(|r| cas.rf_to_expr(r))
            .collect::<Result<_, _>>()?;
        Ok(Matrix::new(rows, cols, data))
    }

    /// Every entry in canonical form.
    pub fn simplify(&self, cas: &mut Cas) -> Result<Matrix, CasError> {
        let data = self
            .data
            .iter()
            .map(|&e| cas.simplify(e))
            .collect::<Result<_, _>>()?;
        Ok(Matrix::new(self.rows, self.cols, data))
    }

    /// `self + other`.
    pub fn add(&self, cas: &mut Cas, other: &Matrix) -> Result<Matrix, CasError> {
        if (self.rows, self.cols) != (other.rows, other.cols) {
            return Err(CasError::Shape(format!(
                "cannot add {}×{} and {}×{}",
                self.rows, self.cols, other.rows, other.cols
            )));
        }
        let data: Vec<ExprId> = self
            .data
            .iter()
            .zip(&other.data)
            .map(|(&a, &b)| cas.add2(a, b))
            .collect();
        Matrix::new(self.rows, self.cols, data).simplify(cas)
    }

    /// `c * self` for a scalar expression `c`.
    pub fn scale(&self, cas: &mut Cas, c: ExprId) -> Result<Matrix, CasError> {
        let data: Vec<ExprId> = self.data.iter().map(|&a| cas.mul2(c, a)).collect();
        Matrix::new(self.rows, self.cols, data).simplify(cas)
    }

    /// The product `self * other`.
    pub fn mul(&self, cas: &mut Cas, other: &Matrix) -> Result<Matrix, CasError> {
        if self.cols != other.rows {
            return Err(CasError::Shape(format!(
                "cannot multiply {}×{} by {}×{}",
                self.rows, self.cols, other.rows, other.cols
            )));
        }
        let a = self.to_rf(cas)?;
        let b = other.to_rf(cas)?;
        let mut out = Vec::with_capacity(self.rows);
        for row in &a {
            let mut orow = Vec::with_capacity(other.cols);
            for j in 0..other.cols {
                let mut acc = RatFunc::constant(super::Q::from_integer(0.into()));
                for (k, x) in row.iter().enumerate() {
                    if x.is_zero() || b[k][j].is_zero() {
                        continue;
                    }
                    let p = cas.rf_mul(x, &b[k][j])?;
                    acc = cas.rf_add(&acc, &p)?;
                }
                orow.push(acc);
            }
            out.push(orow);
        }
        Matrix::from_rf(cas, &out, other.cols)
    }

    /// The determinant, by fraction-free (Bareiss) elimination.
    pub fn det(&self, cas: &mut Cas) -> Result<ExprId, CasError> {
        let d = self.det_rf(cas)?;
        cas.rf_to_expr(&d)
    }

    /// The determinant in normal form.
    ///
    /// Each row is brought to a common denominator, so elimination runs on
    /// polynomials: Bareiss's divisions are exact there and need no gcd,
    /// and one cancellation at the end gives the normal form.
    fn det_rf(&self, cas: &mut Cas) -> Result<RatFunc, CasError> {
        self.require_square("determinant")?;
        let n = self.rows;
        if n == 0 {
            return Ok(RatFunc::constant(super::Q::from_integer(1.into())));
        }
        // Trigonometric polynomial entries (mass matrices): eliminate in the
        // free ring of sines and cosines, then normalise the result once.
        let simplified = self.simplify(cas)?;
        let free: Option<Vec<Poly>> = simplified.data.iter().map(|&e| cas.free_poly(e)).collect();
        if let Some(free) = free {
            let bud = cas.budget.clone();
            let rows: Vec<Vec<Poly>> = free.chunks(n).map(<[Poly]>::to_vec).collect();
            let d = bareiss(rows, &bud)?;
            let e = cas.poly_to_expr(&d);
            return Ok((*cas.normal_form(e)?).clone());
        }
        let m = self.to_rf(cas)?;
        let bud = cas.budget.clone();
        // Clear denominators row by row.
        let mut scale = Poly::one();
        let mut p: Vec<Vec<Poly>> = Vec::with_capacity(n);
        for row in &m {
            let mut l = Poly::one();
            for x in row {
                l = lcm(&l, &x.den, &bud)?;
            }
            let mut prow = Vec::with_capacity(n);
            for x in row {
                let f = l.div_exact(&x.den, &bud)?.expect("lcm is a multiple");
                prow.push(x.num.mul(&f, &bud)?);
            }
            scale = scale.mul(&l, &bud)?;
            p.push(prow);
        }
        let d = bareiss(p, &bud)?;
        let (d, _) = cas.reduce(d)?;
        cas.cancel(d, scale)
    }

    /// Reduced row echelon form, in normal form, with the pivot columns.
    fn rref(&self, cas: &mut Cas) -> Result<(RfMat, Vec<usize>), CasError> {
        let mut m = self.to_rf(cas)?;
        let (rows, cols) = (self.rows, self.cols);
        let mut pivots = Vec::new();
        let mut r = 0;
        for c in 0..cols {
            if r == rows {
                break;
            }
            let Some(p) = pick_pivot(cas, &m, r, c) else {
                continue;
            };
            m.swap(p, r);
            let inv = cas.rf_inv(&m[r][c])?;
            for j in 0..cols {
                if !m[r][j].is_zero() {
                    m[r][j] = cas.rf_mul(&m[r][j], &inv)?;
                }
            }
            for i in 0..rows {
                if i == r || m[i][c].is_zero() {
                    continue;
                }
                let f = m[i][c].clone();
                for j in 0..cols {
                    if m[r][j].is_zero() {
                        continue;
                    }
                    let t = cas.rf_mul(&f, &m[r][j])?;
                    m[i][j] = cas.rf_add(&m[i][j], &cas.rf_neg(&t))?;
                }
            }
            pivots.push(c);
            r += 1;
        }
        Ok((m, pivots))
    }

    /// The rank.
    pub fn rank(&self, cas: &mut Cas) -> Result<usize, CasError> {
        Ok(self.rref(cas)?.1.len())
    }

    /// A basis of the right nullspace `{v : self v = 0}`, as column vectors:
    /// the row-reduced one, with a 1 in each free column.
    pub fn nullspace(&self, cas: &mut Cas) -> Result<Vec<Matrix>, CasError> {
        let mut basis = Vec::new();
        for (_, v) in self.null_vectors(cas)? {
            basis.push(Matrix::from_rf(cas, &column(v), 1)?);
        }
        Ok(basis)
    }

    /// A basis of the right nullspace that is regular wherever it can be.
    ///
    /// A row-reduced basis has poles where a pivot vanishes, even where the
    /// kernel keeps its dimension: the snakeboard's `(r cot φ, 0, 1)` at
    /// `φ = 0`. Here each row-reduced vector is multiplied by the lcm of its
    /// denominators and divided by the gcd of the results; then, for each
    /// angle `a`, divided by the least power of `1 + tan²(a/2)` that makes
    /// every entry a polynomial in `cos a` and `sin a` (so bounded, with no
    /// pole at `a = π` either); last, divided by its rational content, with
    /// the sign that keeps its free entry's leading coefficient positive.
    /// The snakeboard's vector becomes `(r cos φ, 0, sin φ)`. A vector whose
    /// entries are polynomials without a common factor (every constant
    /// basis) is kept as it is.
    pub fn regular_nullspace(&self, cas: &mut Cas) -> Result<Vec<Matrix>, CasError> {
        if let Some(basis) = self.unit_pair_nullspace(cas)? {
            return Ok(basis);
        }
        let mut basis = Vec::new();
        for (free, v) in self.null_vectors(cas)? {
            let v = cas.regular_vector(v, free)?;
            basis.push(Matrix::from_rf(cas, &column(v), 1)?);
        }
        Ok(basis)
    }

    /// For one row `w` whose first nonzero entry is not constant (the
    /// row-reduced basis, `w_p e_f − w_f e_p`, then loses rank where `w_p`
    /// vanishes: a knife edge away from the body frame's origin, `(−sin a,
    /// cos a, c(a))`, at `sin a = 0`), a basis regular everywhere when two
    /// entries `w_i, w_j` have `N = w_i² + w_j²` a nonzero constant (a unit
    /// vector, `sin² + cos² = 1`): `w_j e_i − w_i e_j`, and for every other
    /// column `k`, `N e_k − w_k (w_i e_i + w_j e_j)`; `None` otherwise.
    fn unit_pair_nullspace(&self, cas: &mut Cas) -> Result<Option<Vec<Matrix>>, CasError> {
        if self.rows != 1 || self.cols < 2 {
            return Ok(None);
        }
        let w: Vec<ExprId> = (0..self.cols).map(|j| self.get(0, j)).collect();
        let zero = cas.zero();
        match w.iter().find(|&&e| e != zero) {
            Some(&p) if cas.arena().as_num(p).is_none() => {}
            _ => return Ok(None),
        }
        let mut pair = None;
        'search: for i in 0..self.cols {
            for j in i + 1..self.cols {
                let (a, b) = (cas.powi(w[i], 2), cas.powi(w[j], 2));
                let n = cas.add2(a, b);
                let n = cas.simplify(n)?;
                if n != zero && cas.arena().as_num(n).is_some() {
                    pair = Some((i, j, n));
                    break 'search;
                }
            }
        }
        let Some((i, j, n)) = pair else {
            return Ok(None);
        };
        let mut basis = Vec::with_capacity(self.cols - 1);
        let mut perp = vec![zero; self.cols];
        perp[i] = w[j];
        perp[j] = cas.neg(w[i]);
        basis.push(perp);
        for k in (0..self.cols).filter(|&k| k != i && k != j) {
            let mut v = vec![zero; self.cols];
            v[k] = n;
            let (a, b) = (cas.mul2(w[k], w[i]), cas.mul2(w[k], w[j]));
            v[i] = cas.neg(a);
            v[j] = cas.neg(b);
            basis.push(v);
        }
        let mut out = Vec::with_capacity(basis.len());
        for v in basis {
            let v: Vec<ExprId> = v
                .into_iter()
                .map(|e| cas.simplify(e))
                .collect::<Result<_, _>>()?;
            out.push(Matrix::new(self.cols, 1, v));
        }
        Ok(Some(out))
    }

    /// The row-reduced nullspace vectors, each with its free column.
    fn null_vectors(&self, cas: &mut Cas) -> Result<Vec<(usize, Vec<RatFunc>)>, CasError> {
        let (m, pivots) = self.rref(cas)?;
        let mut out = Vec::new();
        for f in (0..self.cols).filter(|c| !pivots.contains(c)) {
            let mut v = vec![RatFunc::constant(super::Q::from_integer(0.into())); self.cols];
            v[f] = RatFunc::constant(super::Q::from_integer(1.into()));
            for (r, &pc) in pivots.iter().enumerate() {
                v[pc] = cas.rf_neg(&m[r][f]);
            }
            out.push((f, v));
        }
        Ok(out)
    }

    /// The inverse: through the adjugate up to 6×6, by Gauss–Jordan
    /// elimination beyond; [`CasError::Singular`] if the matrix is not
    /// invertible.
    pub fn inverse(&self, cas: &mut Cas) -> Result<Matrix, CasError> {
        self.require_square("inverse")?;
        let n = self.rows;
        if n <= ADJUGATE_MAX {
            return self.adjugate_inverse(cas);
        }
        let id = Matrix::identity(cas, n);
        self.solve(cas, &id)
    }

    /// The inverse as `adj(M) / det(M)`: for small matrices of rational
    /// functions this keeps intermediate expressions far smaller than
    /// elimination, which fills every entry with nested fractions.
    fn adjugate_inverse(&self, cas: &mut Cas) -> Result<Matrix, CasError> {
        let n = self.rows;
        let rdet = self.det_rf(cas)?;
        if rdet.is_zero() || (!cas.rf_is_exact(&rdet) && cas.rf_numerically_zero(&rdet)) {
            return Err(CasError::Singular);
        }
        let inv_det = cas.rf_inv(&rdet)?;
        let mut out: RfMat = vec![Vec::with_capacity(n); n];
        for (i, row) in out.iter_mut().enumerate() {
            for j in 0..n {
                // inv[i][j] = (-1)^(i+j) det(minor without row j, column i) / det
                let rm = self.minor(j, i).det_rf(cas)?;
                let mut e = cas.rf_mul(&rm, &inv_det)?;
                if (i + j) % 2 == 1 {
                    e = cas.rf_neg(&e);
                }
                row.push(e);
            }
        }
        Matrix::from_rf(cas, &out, n)
    }

    /// The matrix without row `r` and column `c`.
    pub fn minor(&self, r: usize, c: usize) -> Matrix {
        let mut data = Vec::with_capacity((self.rows - 1) * (self.cols - 1));
        for i in (0..self.rows).filter(|&i| i != r) {
            for j in (0..self.cols).filter(|&j| j != c) {
                data.push(self.get(i, j));
            }
        }
        Matrix::new(self.rows - 1, self.cols - 1, data)
    }

    /// The solution `X` of `self X = b` for a square invertible `self`.
    pub fn solve(&self, cas: &mut Cas, b: &Matrix) -> Result<Matrix, CasError> {
        if self.rows != self.cols || b.rows != self.rows {
            return Err(CasError::Shape(format!(
                "cannot solve a {}×{} system for a {}×{} right-hand side",
                self.rows, self.cols, b.rows, b.cols
            )));
        }
        let n = self.rows;
        if n <= ADJUGATE_MAX {
            let inv = self.inverse(cas)?;
            return inv.mul(cas, b);
        }
        let mut data = Vec::with_capacity(n * (n + b.cols));
        for i in 0..n {
            for j in 0..n {
                data.push(self.get(i, j));
            }
            for j in 0..b.cols {
                data.push(b.get(i, j));
            }
        }
        let aug = Matrix::new(n, n + b.cols, data);
        let (m, pivots) = aug.rref(cas)?;
        if pivots.len() < n || pivots[n - 1] != n - 1 {
            return Err(CasError::Singular);
        }
        let out: RfMat = m.into_iter().map(|row| row[n..].to_vec()).collect();
        Matrix::from_rf(cas, &out, b.cols)
    }

    /// `[[a, b], [c, d]]` in human text.
    pub fn to_text(&self, cas: &Cas) -> String {
        let rows: Vec<String> = (0..self.rows)
            .map(|i| {
                let es: Vec<String> = (0..self.cols)
                    .map(|j| cas.to_text(self.get(i, j)))
                    .collect();
                format!("[{}]", es.join(", "))
            })
            .collect();
        format!("[{}]", rows.join(", "))
    }
}

/// The determinant of a polynomial matrix by Bareiss's fraction-free
/// elimination (every division exact).
fn bareiss(mut p: Vec<Vec<Poly>>, bud: &super::poly::Budget) -> Result<Poly, CasError> {
    let n = p.len();
    let mut negate = false;
    let mut prev = Poly::one();
    for k in 0..n - 1 {
        // The smallest non-zero pivot keeps the products small.
        let Some(piv) = (k..n)
            .filter(|&i| !p[i][k].is_zero())
            .min_by_key(|&i| p[i][k].len())
        else {
            return Ok(Poly::zero());
        };
        if piv != k {
            p.swap(piv, k);
            negate = !negate;
        }
        for i in k + 1..n {
            for j in k + 1..n {
                let a = p[i][j].mul(&p[k][k], bud)?;
                let b = p[i][k].mul(&p[k][j], bud)?;
                p[i][j] = a
                    .sub(&b)
                    .div_exact(&prev, bud)?
                    .expect("Bareiss divisions are exact");
            }
            p[i][k] = Poly::zero();
        }
        prev = p[k][k].clone();
    }
    let d = p[n - 1][n - 1].clone();
    Ok(if negate { d.neg() } else { d })
}

/// The row (from `from` on) with the smallest non-zero entry in column `c`.
fn pick_pivot(cas: &mut Cas, m: &RfMat, from: usize, c: usize) -> Option<usize> {
    let mut best: Option<(usize, usize)> = None;
    for (i, row) in m.iter().enumerate().skip(from) {
        let x = &row[c];
        if x.is_zero() {
            continue;
        }
        if !cas.rf_is_exact(x) && cas.rf_numerically_zero(x) {
            continue;
        }
        let size = x.num.len() + x.den.len();
        if best.is_none_or(|(_, s)| size < s) {
            best = Some((i, size));
        }
    }
    best.map(|(i, _)| i)
}

/// An expression of degree two in some variables `v`, by parts:
/// `½ vᵀ h v + linearᵀ v + rest` ([`Matrix::quadratic_parts`]).
#[derive(Clone, Debug)]
pub struct QuadraticParts {
    /// The Hessian.
    pub h: Matrix,
    /// The Hessian as differentiated, not normalised: the same functions,
    /// with the structure of the expression as written (each body's
    /// velocity, say) — shorter to evaluate than the expanded normal form
    /// where that structure is shared.
    pub written: Matrix,
    /// The gradient at `v = 0`.
    pub linear: Vec<ExprId>,
    /// The value at `v = 0`.
    pub rest: ExprId,
}

impl QuadraticParts {
    /// Every part: the Hessian's entries, the gradient, the rest.
    pub fn parts(&self) -> impl Iterator<Item = ExprId> + '_ {
        self.h
            .entries()
            .iter()
            .chain(&self.linear)
            .copied()
            .chain(std::iter::once(self.rest))
    }
}
