//! Implicit objects: a matrix `X` defined by a linear system `M X = R`
//! rather than by its closed form `M⁻¹ R`.
//!
//! The closed form of `I_loc⁻¹ B` for an n-link chain in SE(2) has
//! thousands of operations, while `I_loc` and `B` stay small trigonometric
//! polynomials and a numeric solve of a 3×3 system costs a few dozen
//! flops. An implicit object keeps the small exact pieces: its entries are
//! *unknowns*, symbols that the reduction's expressions use like any other
//! (the body velocity `ξ = −A ṙ` is then a short sum in them), and every
//! consumer computes them from their defining system first — code
//! generation and the interpreter by straight-line Gaussian elimination
//! (`codegen`), numeric checks by an LU with pivoting ([`Implicits::solve`]).
//!
//! Derivatives stay exact: `∂X/∂s = M⁻¹ (∂R/∂s − (∂M/∂s) X)` is one more
//! implicit object, with the same matrix ([`Implicits::diff`]), so the
//! curvature `DA` and the Jacobian of the right-hand side need no finite
//! differences.
//!
//! Every matrix `M` defined here is symmetric positive definite (a locked
//! inertia tensor, the Hessian of a Rayleigh function), so elimination
//! without pivoting is stable.

use std::collections::BTreeMap;

use crate::cas::{Cas, CasError, ExprId, Matrix, Symbol};

/// One implicit matrix `X` with `M X = R`.
#[derive(Clone, Debug)]
pub struct Implicit {
    /// What it is, as a report names it (`A_mech`).
    pub name: String,
    /// Its defining equation, as a report prints it (`I_loc A_mech = B`).
    pub equation: String,
    /// The prefix of its unknowns' names.
    pub prefix: String,
    /// Names of its rows and columns (in its unknowns' names).
    pub row_names: Vec<String>,
    /// See above.
    pub col_names: Vec<String>,
    /// The unknowns, row-major, `rows × cols` of `R`.
    pub unknowns: Vec<Symbol>,
    /// `M`, square, explicit (no unknowns), symmetric positive definite.
    pub matrix: Matrix,
    /// `R`, which may use the unknowns of earlier objects.
    pub rhs: Matrix,
    /// The `(object, column)`s of earlier objects that each column of `R`
    /// uses, found once when the object is defined.
    deps: Vec<Vec<(usize, usize)>>,
}

impl Implicit {
    /// The number of rows of `X`.
    pub fn rows(&self) -> usize {
        self.rhs.rows()
    }

    /// The number of columns of `X`.
    pub fn cols(&self) -> usize {
        self.rhs.cols()
    }
}

/// The implicit objects of one reduction, in dependency order.
#[derive(Clone, Debug, Default)]
pub struct Implicits {
    /// The objects; an object's right-hand side uses only earlier ones.
    pub blocks: Vec<Implicit>,
    /// Each unknown's object and index in it.
    index: BTreeMap<Symbol, (usize, usize)>,
    /// The derivative of an object in a variable (`None`: zero).
    derivatives: BTreeMap<(usize, Symbol), Option<usize>>,
}

impl Implicits {
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    /// Defines `X = M⁻¹ R` and returns `X` as a matrix of its unknowns,
    /// named `<prefix>_<row>_<col>`; `names` are those of `X`, `M` and `R`
    /// for reports.
    #[allow(clippy::too_many_arguments)]
    pub fn define(
        &mut self,
        cas: &mut Cas,
        names: [&str; 3],
        prefix: &str,
        row_names: &[String],
        col_names: &[String],
        matrix: Matrix,
        rhs: Matrix,
    ) -> Matrix {
        debug_assert_eq!(matrix.rows(), rhs.rows());
        let b = self.blocks.len();
        let mut unknowns = Vec::with_capacity(rhs.rows() * rhs.cols());
        for r in row_names {
            for c in col_names {
                let s = Symbol::new(&format!("{prefix}_{r}_{c}"), 0);
                self.index.insert(s.clone(), (b, unknowns.len()));
                unknowns.push(s);
            }
        }
        let data = unknowns.iter().map(|s| cas.symbol(s.clone())).collect();
        let x = Matrix::new(rhs.rows(), rhs.cols(), data);
        let mut deps = vec![Vec::new(); rhs.cols()];
        for (c, d) in deps.iter_mut().enumerate() {
            for i in 0..rhs.rows() {
                for u in self.unknowns_in(cas, rhs.get(i, c)) {
                    let (ub, k) = self.index[&u];
                    d.push((ub, k % self.blocks[ub].cols()));
                }
            }
            d.sort_unstable();
            d.dedup();
        }
        let [name, m, r] = names;
        self.blocks.push(Implicit {
            name: name.to_string(),
            equation: format!("{m} {name} = {r}"),
            prefix: prefix.to_string(),
            row_names: row_names.to_vec(),
            col_names: col_names.to_vec(),
            unknowns,
            matrix,
            rhs,
            deps,
        });
        x
    }

    /// The object an unknown belongs to, and its index there.
    pub fn unknown(&self, s: &Symbol) -> Option<(usize, usize)> {
        self.index.get(s).copied()
    }

    /// The block whose unknowns are exactly `m`'s entries, in order (`m`
    /// is that implicit object).
    pub fn block_of(&self, cas: &Cas, m: &Matrix) -> Option<usize> {
        let first = cas.arena().as_symbol(*m.entries().first()?)?;
        let (b, _) = self.unknown(first)?;
        let blk = &self.blocks[b];
        let same = blk.unknowns.len() == m.entries().len()
            && m.entries()
                .iter()
                .zip(&blk.unknowns)
                .all(|(&e, u)| cas.arena().as_symbol(e) == Some(u));
        same.then_some(b)
    }

    /// The unknowns `e` uses, sorted.
    pub fn unknowns_in(&self, cas: &Cas, e: ExprId) -> Vec<Symbol> {
        if self.is_empty() {
            return Vec::new();
        }
        cas.free_symbols(e)
            .into_iter()
            .filter(|s| self.index.contains_key(s))
            .collect()
    }

    /// Whether `e` uses an unknown.
    pub fn uses(&self, cas: &Cas, e: ExprId) -> bool {
        !self.unknowns_in(cas, e).is_empty()
    }

    /// The objects that expressions `es` need, with those they need in
    /// turn, in dependency order.
    pub fn needed(&self, cas: &Cas, es: &[ExprId]) -> Vec<usize> {
        self.needed_columns(cas, es)
            .into_iter()
            .map(|(b, _)| b)
            .collect()
    }

    /// The columns of each object that expressions `es` need (each column
    /// of `X` is a solve of its own: `M X_c = R_c`), with those they need in
    /// turn, in dependency order; objects with no needed column are left
    /// out.
    pub fn needed_columns(&self, cas: &Cas, es: &[ExprId]) -> Vec<(usize, Vec<usize>)> {
        if self.is_empty() {
            return Vec::new();
        }
        let mut need: Vec<std::collections::BTreeSet<usize>> =
            vec![Default::default(); self.blocks.len()];
        for &e in es {
            for u in self.unknowns_in(cas, e) {
                let (b, k) = self.index[&u];
                need[b].insert(k % self.blocks[b].cols());
            }
        }
        // Right-hand sides use earlier objects only: one backward pass.
        for b in (0..self.blocks.len()).rev() {
            for c in need[b].clone() {
                for &(ub, uc) in &self.blocks[b].deps[c] {
                    need[ub].insert(uc);
                }
            }
        }
        need.into_iter()
            .enumerate()
            .filter(|(_, cs)| !cs.is_empty())
            .map(|(b, cs)| (b, cs.into_iter().collect()))
            .collect()
    }

    /// `de/dx`, the unknowns' dependence on `x` included.
    pub fn diff(&mut self, cas: &mut Cas, e: ExprId, x: &Symbol) -> Result<ExprId, CasError> {
        let mut terms = vec![cas.diff(e, x)];
        for u in self.unknowns_in(cas, e) {
            let (b, k) = self.index[&u];
            let Some(db) = self.derivative(cas, b, x)? else {
                continue;
            };
            let du = cas.symbol(self.blocks[db].unknowns[k].clone());
            let de = cas.diff(e, &u);
            terms.push(cas.mul2(de, du));
        }
        Ok(cas.add(&terms))
    }

    /// The object `∂X/∂x = M⁻¹ (∂R/∂x − (∂M/∂x) X)` of object `b`, defined
    /// on first use; `None` where it is zero.
    fn derivative(
        &mut self,
        cas: &mut Cas,
        b: usize,
        x: &Symbol,
    ) -> Result<Option<usize>, CasError> {
        if let Some(&d) = self.derivatives.get(&(b, x.clone())) {
            return Ok(d);
        }
        let blk = self.blocks[b].clone();
        let (n, k) = (blk.rows(), blk.cols());
        // ∂M and each ∂R entry in canonical form; the unknowns X of this
        // object appear in neither, so `∂R − (∂M) X` is zero exactly when
        // ∂R and the ∂M entries it multiplies are, and needs no further
        // normalisation (whose expansion was most of a long chain's cost).
        let is_zero =
            |cas: &Cas, e: ExprId| cas.arena().as_num(e).is_some_and(num_traits::Zero::is_zero);
        let mut dm = Vec::with_capacity(n * n);
        for &e in blk.matrix.entries() {
            dm.push(cas.diff_simplify(e, x)?);
        }
        let xs: Vec<ExprId> = blk.unknowns.iter().map(|s| cas.symbol(s.clone())).collect();
        let mut data = Vec::with_capacity(n * k);
        let mut zero = true;
        for i in 0..n {
            for j in 0..k {
                let r = blk.rhs.get(i, j);
                let dr = match self.uses(cas, r) {
                    false => cas.diff_simplify(r, x)?,
                    true => {
                        let dr = self.diff(cas, r, x)?;
                        cas.simplify(dr)?
                    }
                };
                let mut terms = vec![dr];
                zero &= is_zero(cas, dr);
                for l in 0..n {
                    if is_zero(cas, dm[i * n + l]) {
                        continue;
                    }
                    zero = false;
                    let p = cas.mul2(dm[i * n + l], xs[l * k + j]);
                    terms.push(cas.neg(p));
                }
                data.push(cas.add(&terms));
            }
        }
        let d = match zero {
            true => None,
            false => {
                let col_names: Vec<String> = blk
                    .col_names
                    .iter()
                    .map(|c| format!("{c}_d{}", x.name))
                    .collect();
                let m = blk.equation.split(' ').next().unwrap_or("M").to_string();
                let r = blk.equation.rsplit(" = ").next().unwrap_or("R").to_string();
                let name = format!("∂{}/∂{}", blk.name, x.name);
                let r = match r.contains(' ') {
                    true => format!("({r})"),
                    false => r,
                };
                let rhs = format!("∂{r}/∂{} − (∂{m}/∂{}) {}", x.name, x.name, blk.name);
                self.define(
                    cas,
                    [&name, &m, &rhs],
                    &blk.prefix,
                    &blk.row_names,
                    &col_names,
                    blk.matrix.clone(),
                    Matrix::new(n, k, data),
                );
                Some(self.blocks.len() - 1)
            }
        };
        self.derivatives.insert((b, x.clone()), d);
        Ok(d)
    }

    /// The values of every unknown of the objects `es` need, with symbol
    /// values from `env`, by LU with partial pivoting.
    pub fn solve(
        &self,
        cas: &Cas,
        es: &[ExprId],
        env: &dyn Fn(&Symbol) -> Option<f64>,
    ) -> Result<BTreeMap<Symbol, f64>, String> {
        self.solve_blocks(cas, self.needed(cas, es), env)
    }

    /// The values of every unknown (see [`Implicits::solve`]).
    pub fn solve_all(
        &self,
        cas: &Cas,
        env: &dyn Fn(&Symbol) -> Option<f64>,
    ) -> Result<BTreeMap<Symbol, f64>, String> {
        self.solve_blocks(cas, (0..self.blocks.len()).collect(), env)
    }

    /// The values of the unknowns of every object whose system evaluates
    /// with `env` (objects in momenta are left out without them).
    pub fn solve_where_defined(
        &self,
        cas: &Cas,
        env: &dyn Fn(&Symbol) -> Option<f64>,
    ) -> BTreeMap<Symbol, f64> {
        let mut values: BTreeMap<Symbol, f64> = BTreeMap::new();
        for b in 0..self.blocks.len() {
            let lookup = |s: &Symbol| values.get(s).copied().or_else(|| env(s));
            if let Ok(v) = self.solve_blocks(cas, vec![b], &lookup) {
                values.extend(v);
            }
        }
        values
    }

    fn solve_blocks(
        &self,
        cas: &Cas,
        blocks: Vec<usize>,
        env: &dyn Fn(&Symbol) -> Option<f64>,
    ) -> Result<BTreeMap<Symbol, f64>, String> {
        let mut values: BTreeMap<Symbol, f64> = BTreeMap::new();
        for b in blocks {
            let blk = &self.blocks[b];
            let (n, k) = (blk.rows(), blk.cols());
            let lookup = |s: &Symbol| values.get(s).copied().or_else(|| env(s));
            let mut m = nalgebra::DMatrix::<f64>::zeros(n, n);
            for i in 0..n {
                for j in 0..n {
                    m[(i, j)] = cas
                        .eval(blk.matrix.get(i, j), &lookup)
                        .map_err(|e| format!("evaluating {}: {e:?}", blk.name))?;
                }
            }
            let mut r = nalgebra::DMatrix::<f64>::zeros(n, k);
            for i in 0..n {
                for j in 0..k {
                    r[(i, j)] = cas
                        .eval(blk.rhs.get(i, j), &lookup)
                        .map_err(|e| format!("evaluating {}: {e:?}", blk.name))?;
                }
            }
            let x = m
                .lu()
                .solve(&r)
                .ok_or_else(|| format!("{} is singular here", blk.name))?;
            for i in 0..n {
                for j in 0..k {
                    values.insert(blk.unknowns[i * k + j].clone(), x[(i, j)]);
                }
            }
        }
        Ok(values)
    }
}

/// Whether a connection `M⁻¹ R` is derived in closed form or implicitly.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Form {
    /// Closed form where it is small ([`Form::prefers_implicit`]).
    #[default]
    Auto,
    /// Closed form always (`routh derive --full`).
    Closed,
    /// Implicit always (where the matrix is at least 2×2).
    Implicit,
}

/// Above this many expression nodes in `M` and `R` together, `Form::Auto` keeps a
/// connection implicit (see ARCHITECTURE.md for the measurements).
pub const IMPLICIT_SIZE: usize = 60;

/// Above this many expression nodes in what a shape metric along an
/// implicit connection is built from (`m` and `B`, or the Hessian), a
/// text or LaTeX report shows the metric by its definition, unless asked
/// for its entries (JSON, SymPy, `--at`): its entries are expressions in
/// the connection's unknowns as long as the objects they come from.
/// Chains of up to four links are below it (41–477 nodes), those of ten
/// links above (610–14 498); the ten-link centre-of-mass ellipse chain's
/// metric printed 2.6 MB and took a third of its `derive`.
pub const READABLE_METRIC_SIZE: usize = 500;

impl Form {
    /// Whether `M⁻¹ R` should be implicit: never for a scalar `M`; with
    /// `Auto`, when the entries of `M` and `R` have more than
    /// [`IMPLICIT_SIZE`] expression nodes together.
    pub fn prefers_implicit(self, cas: &Cas, m: &Matrix, r: &Matrix) -> bool {
        if m.rows() < 2 {
            return false;
        }
        match self {
            Form::Closed => false,
            Form::Implicit => true,
            Form::Auto => size(cas, m) + size(cas, r) > IMPLICIT_SIZE,
        }
    }
}

/// The size of a matrix's entries: the number of distinct nodes of their
/// expression graph.
pub fn size(cas: &Cas, m: &Matrix) -> usize {
    let mut seen = rustc_hash::FxHashSet::default();
    let mut stack: Vec<ExprId> = m.entries().to_vec();
    while let Some(e) = stack.pop() {
        if seen.insert(e) {
            stack.extend(cas.arena().children(e));
        }
    }
    seen.len()
}
