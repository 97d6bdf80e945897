//! Lowering: every function of the `Reduced` trait as a straight-line
//! [`Program`], one stage per function.
//!
//! Each expression is rewritten first (partial fractions over simple
//! denominators, `N/(m·d)` → `Q/d + R'/m`, and the content of sums taken
//! out), then lowered; for each output the sine- or cosine-reduced
//! trigonometric form ([`Cas::cosine_reduced_form`]) that makes the whole
//! function cheaper is chosen.

use std::collections::HashMap;

use num_traits::Zero;

use super::program::{self, LowerError, OpCount, Program};
use super::{
    sym_ident, Args, CodegenError, CurvatureFunction, Dynamics, Function, Geometry,
    MetricFunctions, Programs,
};
use crate::cas::{Cas, ExprId, Node, Symbol, Q};
use crate::mechanics::implicit::Implicits;
use crate::mechanics::Reduction;
use crate::model::Model;

/// Lowers every function of `model`'s `Reduced` implementation.
pub(super) fn programs(model: &Model, red: &Reduction) -> Result<Programs, CodegenError> {
    let mut g = Lowering::new(model, red)?;
    // One lowering, in this order: the generated code and the `--ops`
    // table are the same as ever.
    let head = g.dynamics_head()?;
    let geometry = g.geometry()?;
    let metric = g.metric()?;
    let dynamics = g.dynamics_tail(head)?;
    Ok(Programs::from_parts(dynamics, geometry, metric, g.ops))
}

/// The functions of the motion, lowered alone ([`Part`](super::Part)),
/// but for the Jacobian ([`jacobian`]), which is left empty.
pub(super) fn dynamics(model: &Model, red: &Reduction) -> Result<Dynamics, CodegenError> {
    let mut g = Lowering::new(model, red)?;
    g.without_jacobian = true;
    let head = g.dynamics_head()?;
    g.dynamics_tail(head)
}

/// The Jacobian of the right-hand side alone, and its entries' places:
/// the interpreter lowers it on first use (only implicit solvers evaluate
/// it, and it was a tenth of a ten-link chain's `routh curvature`).
pub(super) fn jacobian(
    model: &Model,
    red: &Reduction,
) -> Result<(Function, Vec<(usize, usize)>), CodegenError> {
    let mut g = Lowering::new(model, red)?;
    let xi = g.xi_intermediates();
    let rows = g.rows().to_vec();
    g.jacobian(&xi, &rows)
}

/// The locked inertia, the connections and their curvature, lowered alone,
/// the curvature blocks in one program ([`Lowering::shared_curvature`]).
pub(super) fn geometry(model: &Model, red: &Reduction) -> Result<Geometry, CodegenError> {
    let mut g = Lowering::new(model, red)?;
    g.shared_curvature = true;
    g.geometry()
}

/// The shape metrics and their derivatives, lowered alone.
pub(super) fn metrics(
    model: &Model,
    red: &Reduction,
) -> Result<Vec<MetricFunctions>, CodegenError> {
    Lowering::new(model, red)?.metric()
}

/// The first functions of the motion, with what the rest of them share.
struct Head {
    xi: Vec<(Symbol, ExprId)>,
    velocity_rows: Vec<ExprId>,
    rhs: Function,
    jacobian: Function,
    jacobian_entries: Vec<(usize, usize)>,
    body_velocity: Function,
    velocities: Function,
    state_from: Function,
}

struct Lowering<'a> {
    model: &'a Model,
    red: &'a Reduction,
    cas: Cas,
    params: Vec<Symbol>,
    ops: Vec<(&'static str, OpCount)>,
    /// The reduction's implicit objects, with the derivatives the Jacobian
    /// adds.
    implicits: Implicits,
    /// Lower outputs as written, without trying their cosine-reduced form
    /// (which expands them: the metric's derivatives, sums of products of
    /// unexpanded factors, where it was most of a long chain's lowering).
    as_written: bool,
    /// What [`rewrite`] made of each expression so far.
    rewritten: HashMap<ExprId, ExprId>,
    /// Leave the Jacobian empty ([`dynamics`]).
    without_jacobian: bool,
    /// Lower every curvature block in one program, each block's function
    /// that program cut down to its outputs ([`Program::finish`]): the
    /// locked inertia, the coupling and their derivatives are lowered once
    /// rather than once per block (a ten-link chain has 36 blocks, and
    /// lowering them apart was most of its geometry). The interpreter's
    /// choice; generated code keeps a program per block, as ever.
    shared_curvature: bool,
}

impl<'a> Lowering<'a> {
    fn new(model: &'a Model, red: &'a Reduction) -> Result<Lowering<'a>, CodegenError> {
        for p in &model.params {
            super::ident(&p.name)?;
        }
        Ok(Lowering {
            model,
            red,
            cas: red.cas.clone(),
            params: model
                .params
                .iter()
                .map(|p| Symbol::new(&p.name, 0))
                .collect(),
            ops: Vec::new(),
            implicits: red.implicits.clone(),
            as_written: false,
            rewritten: HashMap::new(),
            without_jacobian: false,
            shared_curvature: false,
        })
    }

    fn dynamics_head(&mut self) -> Result<Head, CodegenError> {
        let xi = self.xi_intermediates();
        let rows = self.rows().to_vec();
        let rhs = self.function("rhs", Args::Tx, &xi, &rows)?;
        let (jacobian, jacobian_entries) = match self.without_jacobian {
            true => (self.function("jacobian", Args::Tx, &xi, &[])?, Vec::new()),
            false => self.jacobian(&xi, &rows)?,
        };
        let body_velocity =
            self.function("body_velocity", Args::Tx, &[], &self.red.equations.xi)?;
        let velocity_rows = self.velocity_rows();
        let velocities = self.function("velocities", Args::Tx, &xi, &velocity_rows)?;
        let state_from = self.state_from()?;
        Ok(Head {
            xi,
            velocity_rows,
            rhs,
            jacobian,
            jacobian_entries,
            body_velocity,
            velocities,
            state_from,
        })
    }

    fn dynamics_tail(&mut self, head: Head) -> Result<Dynamics, CodegenError> {
        let energy = self.energy()?;
        let spatial_momentum = match &self.red.spatial_momentum {
            Some(j) => Some(self.function("spatial_momentum", Args::Qv, &[], j)?),
            None => None,
        };
        let cons: Vec<ExprId> = self.model.constraints.iter().map(|c| c.expr).collect();
        let constraint_residuals = self.function("constraint_residuals", Args::Qv, &[], &cons)?;
        let outputs = self.outputs(&head.xi, &head.velocity_rows)?;
        Ok(Dynamics {
            rhs: head.rhs,
            jacobian: head.jacobian,
            jacobian_entries: head.jacobian_entries,
            body_velocity: head.body_velocity,
            velocities: head.velocities,
            state_from: head.state_from,
            energy,
            spatial_momentum,
            constraint_residuals,
            outputs,
        })
    }

    fn geometry(&mut self) -> Result<Geometry, CodegenError> {
        let red = self.red;
        let locked_inertia = self.shape_function("locked_inertia", red.locked_inertia.as_ref())?;
        let mechanical_connection =
            self.shape_function("mechanical_connection", red.mechanical_connection.as_ref())?;
        let stokes_connection =
            self.shape_function("stokes_connection", red.stokes_connection.as_ref())?;
        let nonholonomic_connection = self.shape_function(
            "nonholonomic_connection",
            red.nonholonomic_connection.as_ref(),
        )?;
        let curvature = self.curvature()?;
        Ok(Geometry {
            locked_inertia,
            mechanical_connection,
            stokes_connection,
            nonholonomic_connection,
            curvature,
        })
    }

    /// The symbols a function of `args` reads, in input order: its
    /// arguments, then the parameters.
    fn inputs(&self, args: Args) -> Result<Vec<Symbol>, CodegenError> {
        let mut out = Vec::new();
        match args {
            Args::Tx => {
                out.push(Symbol::new("t", 0));
                out.extend(self.red.equations.state.iter().cloned());
                out.extend(self.red.equations.inputs.iter().cloned());
            }
            Args::Qv => {
                let coords = self.model.coordinates();
                out.extend(coords.iter().map(|c| Symbol::new(c, 0)));
                out.extend(coords.iter().map(|c| Symbol::new(c, 1)));
            }
            Args::R => out.extend(self.model.shape_coords.iter().map(|c| Symbol::new(c, 0))),
        }
        // Every input becomes a local of the generated code.
        for s in &out {
            sym_ident(s)?;
        }
        out.extend(self.params.iter().cloned());
        Ok(out)
    }

    /// Lowers `outputs` (with `intermediates` computed first and bound to
    /// their symbols) into the program of `function`.
    fn function(
        &mut self,
        function: &'static str,
        args: Args,
        intermediates: &[(Symbol, ExprId)],
        outputs: &[ExprId],
    ) -> Result<Function, CodegenError> {
        let (p, outs, arity) = self.unfinished(function, args, intermediates, outputs)?;
        let program = p.finish(&outs);
        let count = program.count();
        match self.ops.iter_mut().find(|(n, _)| *n == function) {
            Some((_, c)) => {
                c.add += count.add;
                c.mul += count.mul;
                c.div += count.div;
                c.neg += count.neg;
                c.func += count.func;
            }
            None => self.ops.push((function, count)),
        }
        Ok(Function {
            program,
            args,
            arity,
        })
    }

    /// [`Lowering::function`]'s program before [`Program::finish`], the
    /// values of its outputs and the function's arity.
    fn unfinished(
        &mut self,
        function: &'static str,
        args: Args,
        intermediates: &[(Symbol, ExprId)],
        outputs: &[ExprId],
    ) -> Result<(Program, Vec<program::V>, usize), CodegenError> {
        let syms = self.inputs(args)?;
        let mut p = Program::new(&syms);
        p.set_invariant(&self.params);
        let err = |source| CodegenError::Lower { function, source };
        let used: Vec<ExprId> = intermediates
            .iter()
            .map(|(_, e)| *e)
            .chain(outputs.iter().copied())
            .collect();
        for (b, cols) in self.implicits.needed_columns(&self.cas, &used) {
            let blk = &self.implicits.blocks[b];
            // The system's entries as the model writes them
            // (`Reduction::written`) where their normal forms are more than
            // twice as large: those expand what the bodies share (a
            // ten-link centre-of-mass ellipse chain's right-hand side took
            // 14 638 operations, 2 391 so), but where they are not much
            // larger they evaluate faster (the ten-link inertial chain's
            // right-hand side took 191 ns, against 450 ns written).
            let entries: Vec<ExprId> = blk
                .matrix
                .entries()
                .iter()
                .copied()
                .chain((0..blk.rows()).flat_map(|i| cols.iter().map(move |&c| blk.rhs.get(i, c))))
                .collect();
            let as_written: Vec<ExprId> = entries
                .iter()
                .map(|e| self.red.written.get(e).copied().unwrap_or(*e))
                .collect();
            let written =
                2 * self.cas.arena().dag_size(&as_written) < self.cas.arena().dag_size(&entries);
            let (cas, rewritten, forms) = (&mut self.cas, &mut self.rewritten, &self.red.written);
            let mut value = |p: &mut Program, e: ExprId| -> Result<program::V, LowerError> {
                let e = match forms.get(&e).filter(|_| written) {
                    Some(&w) => w,
                    None => rewrite(cas, rewritten, e),
                };
                p.lower(cas, e)
            };
            let (n, k) = (blk.rows(), cols.len());
            let mut m = Vec::with_capacity(n * n);
            for &e in blk.matrix.entries() {
                m.push(value(&mut p, e).map_err(err)?);
            }
            // Only the columns needed: each is a solve of its own.
            let mut r = Vec::with_capacity(n * k);
            for i in 0..n {
                for &c in &cols {
                    r.push(value(&mut p, blk.rhs.get(i, c)).map_err(err)?);
                }
            }
            let x = p.solve(n, k, m, r);
            for i in 0..n {
                for (j, &c) in cols.iter().enumerate() {
                    p.bind(blk.unknowns[i * blk.cols() + c].clone(), x[i * k + j]);
                }
            }
        }
        let mut inter = Vec::with_capacity(intermediates.len());
        for (s, e) in intermediates {
            if syms.contains(s) {
                continue;
            }
            let e = rewrite(&mut self.cas, &mut self.rewritten, *e);
            p.prefer(&self.cas, e);
            inter.push((s, e));
        }
        for (s, e) in inter {
            let v = p.lower(&self.cas, e).map_err(err)?;
            let v = p.positive(v);
            p.bind(s.clone(), v);
        }
        let candidates = self.candidates(outputs);
        let (p, outs) = choose_forms(&self.cas, p, &candidates).map_err(err)?;
        Ok((p, outs, syms.len() - self.params.len()))
    }

    /// Each output in its canonical form (sines to the first power) and,
    /// where it differs, with cosines to the first power; both rewritten.
    fn candidates(&mut self, outputs: &[ExprId]) -> Vec<Vec<ExprId>> {
        let mut candidates = Vec::with_capacity(outputs.len());
        for &e in outputs {
            let mut cs = vec![e];
            // Large outputs (long chains' metrics, momenta and initial
            // states) keep one form: normalising them again was most of
            // their lowering, for a handful of operations.
            let small = || self.cas.arena().dag_size(&[e]) <= ALTERNATIVE_FORM_MAX;
            if let Some(alt) = (!self.as_written && small())
                .then(|| self.cas.cosine_reduced_form(e))
                .flatten()
            {
                cs.push(alt);
            }
            let cs = cs
                .into_iter()
                .map(|c| rewrite(&mut self.cas, &mut self.rewritten, c))
                .collect();
            candidates.push(cs);
        }
        candidates
    }

    fn xi_intermediates(&self) -> Vec<(Symbol, ExprId)> {
        self.red
            .xi
            .iter()
            .cloned()
            .zip(self.red.equations.xi.iter().copied())
            .collect()
    }

    /// Rows of the right-hand side, with ξ as intermediates.
    fn rows(&self) -> &[ExprId] {
        let eq = &self.red.equations;
        if eq.staged.len() == eq.rhs.len() {
            &eq.staged
        } else {
            &eq.rhs
        }
    }

    /// The velocity of every coordinate, in state terms (ξ intermediates).
    fn velocity_rows(&self) -> Vec<ExprId> {
        let eq = &self.red.equations;
        let rows = self.rows();
        self.model
            .coordinates()
            .iter()
            .map(|c| {
                let s = Symbol::new(c, 0);
                let i = eq
                    .state
                    .iter()
                    .position(|x| *x == s)
                    .expect("every coordinate is in the state");
                rows[i]
            })
            .collect()
    }

    /// The Jacobian of the right-hand side, by the chain rule through ξ:
    /// its program and the `(row, column)` of each output (the entries
    /// that are not identically zero).
    fn jacobian(
        &mut self,
        xi: &[(Symbol, ExprId)],
        rows: &[ExprId],
    ) -> Result<(Function, Vec<(usize, usize)>), CodegenError> {
        let state = self.red.equations.state.clone();
        let mut entries: Vec<(usize, usize, ExprId)> = Vec::new();
        let (cas, implicits) = (&mut self.cas, &mut self.implicits);
        let mut dxi: Vec<Vec<ExprId>> = Vec::with_capacity(xi.len());
        for (_, e) in xi {
            let mut d = Vec::with_capacity(state.len());
            for s in &state {
                d.push(implicits.diff(cas, *e, s).map_err(jacobian_error)?);
            }
            dxi.push(d);
        }
        for (r, &row) in rows.iter().enumerate() {
            let drow_xi: Vec<ExprId> = xi.iter().map(|(s, _)| cas.diff(row, s)).collect();
            for (c, s) in state.iter().enumerate() {
                let mut terms = vec![implicits.diff(cas, row, s).map_err(jacobian_error)?];
                for (i, &d) in drow_xi.iter().enumerate() {
                    if cas.arena().as_num(d).is_some_and(|q| q.is_zero()) {
                        continue;
                    }
                    terms.push(cas.mul2(d, dxi[i][c]));
                }
                let e = cas.add(&terms);
                if !cas.arena().as_num(e).is_some_and(|q| q.is_zero()) {
                    entries.push((r, c, e));
                }
            }
        }
        let exprs: Vec<ExprId> = entries.iter().map(|e| e.2).collect();
        let f = self.function("jacobian", Args::Tx, xi, &exprs)?;
        Ok((f, entries.iter().map(|&(r, c, _)| (r, c)).collect()))
    }

    /// The reduced state from coordinates and velocities: the coordinates
    /// themselves and the momenta, with the body velocity intermediate.
    fn state_from(&mut self) -> Result<Function, CodegenError> {
        let red = self.red;
        let body_xi: Vec<(Symbol, ExprId)> = red
            .xi
            .iter()
            .cloned()
            .zip(red.group.body_velocity.iter().copied())
            .collect();
        let momenta = self.momenta();
        let mut state = Vec::with_capacity(red.equations.state.len());
        for s in &red.equations.state {
            if let Some(i) = red.momenta.iter().position(|p| p == s) {
                state.push(momenta[i]);
            } else {
                state.push(self.cas.symbol(s.clone()));
            }
        }
        self.function("state_from", Args::Qv, &body_xi, &state)
    }

    /// The momenta of the state in coordinates and velocities, with the
    /// body velocity as the symbols `xi_…` (bound by the caller): the body
    /// momentum, projected on the constrained fiber's basis if there is one.
    fn momenta(&mut self) -> Vec<ExprId> {
        let red = self.red;
        if red.momenta.is_empty() {
            return Vec::new();
        }
        let mu = red
            .body_momentum
            .clone()
            .expect("momenta come with a Lagrangian");
        match (&red.constraint_basis, &red.momentum_inverse) {
            (Some(f), Some(_)) => {
                let cas = &mut self.cas;
                (0..f.cols())
                    .map(|a| {
                        let terms: Vec<ExprId> = (0..f.rows())
                            .map(|k| cas.mul2(mu[k], f.get(k, a)))
                            .collect();
                        cas.add(&terms)
                    })
                    .collect()
            }
            _ => mu,
        }
    }

    /// A matrix over shape space, row by row, if the model has it.
    fn shape_function(
        &mut self,
        function: &'static str,
        mat: Option<&crate::cas::Matrix>,
    ) -> Result<Option<Function>, CodegenError> {
        let Some(mat) = mat else {
            return Ok(None);
        };
        let es: Vec<ExprId> = (0..mat.rows())
            .flat_map(|i| (0..mat.cols()).map(move |j| (i, j)))
            .map(|(i, j)| mat.get(i, j))
            .collect();
        self.function(function, Args::R, &[], &es).map(Some)
    }

    /// The shape metric of every connection that has one, and its
    /// derivatives, exactly, from the Hessian `H` it pulls back
    /// ([`Reduction::metric_hessian`]): `∂M/∂r_k = Jᵀ (∂H/∂r_k) J + E + Eᵀ`
    /// with `J = [−A; I]` and `E = −(∂A/∂r_k)ᵀ (H J)_ξ`, which vanishes for
    /// the mechanical and Stokes connections. Differentiating the metric's
    /// own entries instead (closed forms or in unknowns) made a ten-link
    /// chain's code half as large again and outgrew the CAS's budget on the
    /// kinematic snake's. `∂H` is lowered as the chain rule writes it, as
    /// the Jacobian is (normalising its entries was a third of the
    /// metric's lowering on a ten-link chain), and so are the outputs.
    fn metric(&mut self) -> Result<Vec<MetricFunctions>, CodegenError> {
        let mut out = Vec::new();
        let metrics = self
            .red
            .metrics_in(&mut self.cas)
            .map_err(CodegenError::Reduce)?;
        for (&connection, mat) in &metrics {
            let (Some(a), Some((h, stationary))) = (
                self.red.connection(connection),
                self.red.metric_hessian(connection),
            ) else {
                continue;
            };
            let (n, m) = (a.rows(), a.cols());
            let metric = self.function("shape_metric", Args::R, &[], mat.entries())?;
            let cas = &mut self.cas;
            // J's entries: rows 0..n are −A, rows n.. the identity.
            let minus_a: Vec<ExprId> = a.entries().iter().map(|&e| cas.neg(e)).collect();
            let (one, zero) = (cas.int(1), cas.int(0));
            let jac = |cas: &mut Cas, b: usize, j: usize| -> Option<ExprId> {
                let _ = cas;
                match b < n {
                    true => Some(minus_a[b * m + j]),
                    false => (b - n == j).then_some(one),
                }
            };
            // (X J)_{bj} for a square X over (ξ, ṙ).
            let times_j = |cas: &mut Cas, x: &[ExprId], b: usize, j: usize| -> ExprId {
                let mut t = Vec::with_capacity(n + 1);
                for c in 0..n + m {
                    if let Some(jc) = jac(cas, c, j) {
                        t.push(cas.mul2(x[b * (n + m) + c], jc));
                    }
                }
                cas.add(&t)
            };
            let hj: Vec<ExprId> = match stationary {
                true => Vec::new(),
                false => (0..n)
                    .flat_map(|b| (0..m).map(move |j| (b, j)))
                    .map(|(b, j)| times_j(cas, h.entries(), b, j))
                    .collect(),
            };
            let mut derivatives = Vec::with_capacity(m * m * m);
            for rk in self.model.shape_symbols(0) {
                let cas = &mut self.cas;
                let dh: Vec<ExprId> = h.entries().iter().map(|&e| cas.diff(e, &rk)).collect();
                let g: Vec<ExprId> = (0..n + m)
                    .flat_map(|b| (0..m).map(move |j| (b, j)))
                    .map(|(b, j)| times_j(cas, &dh, b, j))
                    .collect();
                let mut e_mat = Vec::new();
                if !stationary {
                    let mut da = Vec::with_capacity(n * m);
                    for &e in a.entries() {
                        da.push(
                            self.implicits
                                .diff(&mut self.cas, e, &rk)
                                .map_err(metric_error)?,
                        );
                    }
                    let cas = &mut self.cas;
                    for i in 0..m {
                        for j in 0..m {
                            let t: Vec<ExprId> = (0..n)
                                .map(|b| cas.mul2(da[b * m + i], hj[b * m + j]))
                                .collect();
                            let s = cas.add(&t);
                            e_mat.push(cas.neg(s));
                        }
                    }
                }
                let cas = &mut self.cas;
                let mut es = vec![zero; m * m];
                for i in 0..m {
                    for j in i..m {
                        let mut t = Vec::with_capacity(n + 3);
                        for b in 0..n + m {
                            if let Some(jb) = jac(cas, b, i) {
                                t.push(cas.mul2(jb, g[b * m + j]));
                            }
                        }
                        if !stationary {
                            t.push(e_mat[i * m + j]);
                            t.push(e_mat[j * m + i]);
                        }
                        let e = cas.add(&t);
                        es[i * m + j] = e;
                        es[j * m + i] = e;
                    }
                }
                derivatives.extend(es);
            }
            // Row by row of the `m × m²` layout: block `k` is `∂M/∂r_k`.
            let laid: Vec<ExprId> = (0..m)
                .flat_map(|i| (0..m).flat_map(move |k| (0..m).map(move |j| (k, i, j))))
                .map(|(k, i, j)| derivatives[k * m * m + i * m + j])
                .collect();
            self.as_written = true;
            let derivatives = self.function("shape_metric_derivatives", Args::R, &[], &laid);
            self.as_written = false;
            let derivatives = derivatives?;
            out.push(MetricFunctions {
                connection,
                metric,
                derivatives,
            });
        }
        Ok(out)
    }

    /// `DA(∂_i, ∂_j)`, `i < j`, of every connection present.
    fn curvature(&mut self) -> Result<Vec<CurvatureFunction>, CodegenError> {
        if self.shared_curvature {
            return self.curvature_shared();
        }
        let mut out = Vec::new();
        for (&connection, curv) in &self.red.curvature {
            for ((i, j), v) in curv {
                let (i, j) = (*i, *j);
                let function = self.function("curvature", Args::R, &[], v)?;
                out.push(CurvatureFunction {
                    connection,
                    i,
                    j,
                    function,
                });
            }
        }
        Ok(out)
    }

    /// Every curvature block from one program ([`Lowering::shared_curvature`]).
    fn curvature_shared(&mut self) -> Result<Vec<CurvatureFunction>, CodegenError> {
        let mut blocks = Vec::new();
        let mut outputs = Vec::new();
        for (&connection, curv) in &self.red.curvature {
            for ((i, j), v) in curv {
                let (i, j) = (*i, *j);
                blocks.push((connection, i, j, outputs.len()..outputs.len() + v.len()));
                outputs.extend_from_slice(v);
            }
        }
        if outputs.is_empty() {
            return Ok(Vec::new());
        }
        let (p, outs, arity) = self.unfinished("curvature", Args::R, &[], &outputs)?;
        Ok(blocks
            .into_iter()
            .map(|(connection, i, j, range)| CurvatureFunction {
                connection,
                i,
                j,
                function: Function {
                    program: p.finish(&outs[range]),
                    args: Args::R,
                    arity,
                },
            })
            .collect())
    }

    /// `Σ v ∂L/∂v − L`, if the model has a Lagrangian.
    fn energy(&mut self) -> Result<Option<Function>, CodegenError> {
        // L = T − V with T quadratic in the velocities (the reduction
        // checked it): Σ v ∂L/∂v − L = L + 2V, without differentiating L.
        let energy = match (self.model.lagrangian, self.red.potential) {
            (Some(l), Some(v)) => {
                let two = self.cas.int(2);
                let v2 = self.cas.mul2(two, v);
                Some(self.cas.add2(l, v2))
            }
            _ => crate::mechanics::energy(&mut self.cas, self.model),
        };
        match energy {
            Some(e) => {
                // Normalised where that is cheap (every bundled model); a
                // chain's sum of squared body velocities is lowered as
                // written, which is also the shorter program.
                let e = if self.cas.arena().dag_size(&[e]) <= ENERGY_NORMALISE_MAX {
                    self.cas.simplify(e).unwrap_or(e)
                } else {
                    e
                };
                self.function("energy", Args::Qv, &[], &[e]).map(Some)
            }
            None => Ok(None),
        }
    }

    /// The named outputs, with ξ and the configuration velocities bound.
    fn outputs(
        &mut self,
        xi: &[(Symbol, ExprId)],
        velocity_rows: &[ExprId],
    ) -> Result<Function, CodegenError> {
        let mut inter = xi.to_vec();
        for (c, &row) in self.model.coordinates().iter().zip(velocity_rows) {
            inter.push((Symbol::new(c, 1), row));
        }
        let outs: Vec<ExprId> = self.model.outputs.iter().map(|o| o.expr).collect();
        self.function("outputs", Args::Tx, &inter, &outs)
    }
}

/// A failure to differentiate an implicit object for the Jacobian.
fn jacobian_error(e: crate::cas::CasError) -> CodegenError {
    CodegenError::Lower {
        function: "jacobian",
        source: LowerError::Implicit(e.to_string()),
    }
}

fn metric_error(e: crate::cas::CasError) -> CodegenError {
    CodegenError::Lower {
        function: "shape_metric_derivatives",
        source: LowerError::Implicit(e.to_string()),
    }
}

/// The program `base` extended by the `choice` of each output's candidate
/// forms, and the outputs' values.
fn build(
    cas: &Cas,
    base: &Program,
    candidates: &[Vec<ExprId>],
    choice: &[usize],
) -> Result<(Program, Vec<program::V>), LowerError> {
    let mut p = base.clone();
    let mut outs = Vec::with_capacity(choice.len());
    for (cs, &k) in candidates.iter().zip(choice) {
        let v = p.lower(cas, cs[k])?;
        outs.push(p.positive(v));
    }
    Ok((p, outs))
}

/// The largest output (distinct expression nodes) whose cosine-reduced form
/// is tried beside its canonical one. Every bundled model's outputs are
/// below it (at most 165 nodes, the three-link swimmer's shape metric);
/// a ten-link chain's shape metric has 854, and normalising each entry
/// again was a tenth of its whole `routh simulate`.
const ALTERNATIVE_FORM_MAX: usize = 400;

/// Programs longer than this (operations) keep the greedy choice of forms.
const REFINE_MAX: usize = 2000;

/// The largest energy `L + 2V` (distinct expression nodes) normalised
/// before lowering; a larger one, a long chain's sum of its bodies' squared
/// velocities (`Model::lagrangian`), is lowered as written. Every bundled
/// model is below it (the codegen snapshots pin their energies; the largest,
/// the three-link swimmer's, has 92 nodes). Chains are above it from four
/// links (130 nodes): normalised, a ten-link ellipse chain's energy grew
/// from 501 nodes to 5 677, and took a tenth of its `routh simulate`.
const ENERGY_NORMALISE_MAX: usize = 120;

/// Which candidate form of each output makes the program cheapest: greedily
/// first, then (for a handful of choices, in programs up to [`REFINE_MAX`]
/// operations) revisited with every other output in place. Returns the
/// program `base` extended by the chosen forms, and the outputs' values.
///
/// The greedy pass builds the program it measures, output by output, in
/// the order [`build`] would: it is the result unless revisiting changes a
/// choice. Outputs with one form are lowered without a trial (a trial
/// clones the program so far: quadratic in a long function's outputs).
fn choose_forms(
    cas: &Cas,
    base: Program,
    candidates: &[Vec<ExprId>],
) -> Result<(Program, Vec<program::V>), LowerError> {
    let mut choice = vec![0usize; candidates.len()];
    let mut outs = Vec::with_capacity(candidates.len());
    let mut greedy = base.clone();
    for (i, cs) in candidates.iter().enumerate() {
        if cs.len() == 1 {
            let v = greedy.lower(cas, cs[0])?;
            outs.push(greedy.positive(v));
            continue;
        }
        let mut best: Option<(usize, Program, program::V)> = None;
        for (k, &c) in cs.iter().enumerate() {
            let mut trial = greedy.clone();
            let v = trial.lower(cas, c)?;
            let cost = trial.len() - greedy.len();
            if best.as_ref().is_none_or(|b| cost < b.0) {
                best = Some((cost, trial, v));
                choice[i] = k;
            }
        }
        let (_, p, v) = best.expect("one candidate at least");
        greedy = p;
        outs.push(greedy.positive(v));
    }
    let total = |choice: &[usize]| -> Result<usize, LowerError> {
        let (p, outs) = build(cas, &base, candidates, choice)?;
        Ok(p.finish(&outs).count().total())
    };
    let open: Vec<usize> = (0..candidates.len())
        .filter(|&i| candidates[i].len() > 1)
        .collect();
    // Revisiting rebuilds the whole program per trial: worth it for the
    // small programs whose every operation counts, not for long ones.
    if open.is_empty() || open.len() > 12 || greedy.len() > REFINE_MAX {
        return Ok((greedy, outs));
    }
    let greedy_choice = choice.clone();
    let mut cost = total(&choice)?;
    for _round in 0..2 {
        let mut improved = false;
        for &i in &open {
            for k in 0..candidates[i].len() {
                if k == choice[i] {
                    continue;
                }
                let mut c2 = choice.clone();
                c2[i] = k;
                let t = total(&c2)?;
                if t < cost {
                    cost = t;
                    choice = c2;
                    improved = true;
                }
            }
        }
        if !improved {
            break;
        }
    }
    if choice == greedy_choice {
        return Ok((greedy, outs));
    }
    build(cas, &base, candidates, &choice)
}

/// `e` as it is lowered: [`split_fractions`], then [`take_out_content`],
/// remembered in `memo` (an implicit object's matrix is lowered again by
/// every function that solves it: each curvature block, the metric, the
/// velocities).
fn rewrite(cas: &mut Cas, memo: &mut HashMap<ExprId, ExprId>, e: ExprId) -> ExprId {
    if let Some(&r) = memo.get(&e) {
        return r;
    }
    let s = split_fractions(cas, e);
    let r = take_out_content(cas, s);
    memo.insert(e, r);
    r
}

/// Splits a fraction over a product of denominators into partial
/// fractions where that is cheaper: `N/(m·d)` with `N = m·Q + R` and `R`
/// divisible by `d` is `Q/d + (R/d)/m` (the body velocity `I⁻¹p` has this
/// shape: `p_y/m − l ξ_θ` rather than one fraction over `m (J_B + J_J)`).
/// Applied to each term of a sum.
fn split_fractions(cas: &mut Cas, e: ExprId) -> ExprId {
    let terms: Vec<ExprId> = match cas.arena().node(e) {
        Node::Add(xs) => xs.to_vec(),
        _ => return split_term(cas, e),
    };
    let split: Vec<ExprId> = terms.iter().map(|&t| split_term(cas, t)).collect();
    if split == terms {
        return e;
    }
    cas.add(&split)
}

/// `e` with the factors common to all terms of its sums taken out
/// (`a·x + a·y` as `a·(x + y)`), in every factor of every term: a sum
/// divided by a denominator then shares its quotient with other values.
fn take_out_content(cas: &mut Cas, e: ExprId) -> ExprId {
    let terms: Vec<ExprId> = match cas.arena().node(e) {
        Node::Add(xs) => xs.to_vec(),
        _ => vec![e],
    };
    let mut out = Vec::with_capacity(terms.len());
    for t in &terms {
        let fs: Vec<ExprId> = match cas.arena().node(*t) {
            Node::Mul(xs) => xs.to_vec(),
            _ => vec![*t],
        };
        let fs2: Vec<ExprId> = fs.iter().map(|&f| content_form(cas, f)).collect();
        out.push(if fs2 == fs { *t } else { cas.mul(&fs2) });
    }
    if out == terms {
        return e;
    }
    if terms.len() == 1 {
        return out[0];
    }
    cas.add(&out)
}

/// A sum with its common monomial factor outside: `content · (sum/content)`.
fn content_form(cas: &mut Cas, s: ExprId) -> ExprId {
    let Node::Add(xs) = cas.arena().node(s) else {
        return s;
    };
    let xs = xs.to_vec();
    let a = cas.arena();
    // (base, exponent) of the positive integer powers of a term.
    let powers = |t: ExprId| -> Vec<(ExprId, i64)> {
        let fs: Vec<ExprId> = match a.node(t) {
            Node::Mul(ys) => ys.to_vec(),
            _ => vec![t],
        };
        fs.into_iter()
            .filter_map(|f| match a.node(f) {
                Node::Num(_) => None,
                Node::Pow(b, k) => a
                    .as_num(*k)
                    .filter(|q| q.is_integer() && q.is_positive())
                    .and_then(|q| q.small())
                    .map(|(n, _)| (*b, n)),
                _ => Some((f, 1)),
            })
            .collect()
    };
    let mut common = powers(xs[0]);
    for &t in &xs[1..] {
        let p = powers(t);
        common = common
            .into_iter()
            .filter_map(|(b, k)| p.iter().find(|x| x.0 == b).map(|x| (b, k.min(x.1))))
            .collect();
        if common.is_empty() {
            return s;
        }
    }
    let content: Vec<ExprId> = common.iter().map(|&(b, k)| cas.powi(b, k)).collect();
    let content = cas.mul(&content);
    let m1 = cas.int(-1);
    let inv = cas.pow(content, m1);
    let inner: Vec<ExprId> = xs.iter().map(|&t| cas.mul2(t, inv)).collect();
    let inner = cas.add(&inner);
    cas.mul2(content, inner)
}

fn split_term(cas: &mut Cas, t: ExprId) -> ExprId {
    let Node::Mul(fs) = cas.arena().node(t) else {
        return t;
    };
    let fs = fs.to_vec();
    let a = cas.arena();
    let is_inv = |f: ExprId| match a.node(f) {
        Node::Pow(_, k) => a.as_num(*k).is_some_and(|q| q.is_negative()),
        _ => false,
    };
    let sums: Vec<ExprId> = fs
        .iter()
        .copied()
        .filter(|&f| matches!(a.node(f), Node::Add(_)))
        .collect();
    let invs: Vec<ExprId> = fs.iter().copied().filter(|&f| is_inv(f)).collect();
    if sums.len() != 1 || invs.len() < 2 {
        return t;
    }
    let n = sums[0];
    let Node::Add(nterms) = a.node(n) else {
        return t;
    };
    let nterms = nterms.to_vec();
    let others: Vec<ExprId> = fs
        .iter()
        .copied()
        .filter(|&f| f != n && !is_inv(f))
        .collect();
    for (i, &inv) in invs.iter().enumerate() {
        let a = cas.arena();
        let Node::Pow(b, k) = *a.node(inv) else {
            continue;
        };
        let minus_one = Q::from_integer((-1).into());
        if !matches!(a.node(b), Node::Sym(_)) || a.as_num(k) != Some(&minus_one) {
            continue;
        }
        let has_b = |t: ExprId| {
            match a.node(t) {
            Node::Mul(xs) => xs.contains(&b) || xs.iter().any(|&x| matches!(a.node(x), Node::Pow(bb, kk) if *bb == b && a.as_num(*kk).is_some_and(|q| q.is_positive()))),
            _ => t == b,
        }
        };
        let (div, rest): (Vec<ExprId>, Vec<ExprId>) = nterms.iter().partition(|&&t| has_b(t));
        if div.is_empty() || rest.is_empty() {
            continue;
        }
        let other_den: Vec<ExprId> = invs
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, &d)| d)
            .collect();
        let r = cas.add(&rest);
        let mut rd = vec![r];
        rd.extend(&other_den);
        let rq = cas.mul(&rd);
        let Ok(rq) = cas.simplify(rq) else {
            continue;
        };
        if has_denominator(cas, rq) {
            continue;
        }
        let q: Vec<ExprId> = div.iter().map(|&t| cas.mul2(t, inv)).collect();
        let q = cas.add(&q);
        let mut p1 = others.clone();
        p1.push(q);
        p1.extend(&other_den);
        let p1 = cas.mul(&p1);
        let mut p2 = others.clone();
        p2.push(rq);
        p2.push(inv);
        let p2 = cas.mul(&p2);
        return cas.add2(p1, p2);
    }
    t
}

/// Whether `e` divides by anything.
fn has_denominator(cas: &Cas, e: ExprId) -> bool {
    let a = cas.arena();
    match a.node(e) {
        Node::Pow(b, k) => {
            a.as_num(*k).is_some_and(|q| q.is_negative()) || has_denominator(cas, *b)
        }
        Node::Add(xs) | Node::Mul(xs) => xs.iter().any(|&x| has_denominator(cas, x)),
        Node::Func(_, x) => has_denominator(cas, *x),
        _ => false,
    }
}
