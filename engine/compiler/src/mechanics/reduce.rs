//! Lagrangian reduction of a checked model: every object of THEORY.md.

// Index loops read like the formulas of the mechanics.
#![allow(clippy::needless_range_loop)]

use std::collections::BTreeMap;

use routh_runtime::Connection;

use super::group::Group;
use super::implicit::{Form, Implicits};
use crate::cas::{Cas, CasError, ExprId, Matrix, Node, Symbol};
use crate::model::{DriveMode, Model};

/// Why a model cannot be reduced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReduceError {
    /// What is wrong.
    pub message: String,
    /// How to fix it, where a hint helps.
    pub hint: Option<String>,
    /// The statements of the model involved, most relevant first, each
    /// with what it is to the problem (see [`Model::diagnose`]); empty when
    /// the problem has no one place.
    pub at: Vec<(crate::diag::Span, String)>,
}

impl std::fmt::Display for ReduceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "error: {}", self.message)?;
        if let Some(h) = &self.hint {
            write!(f, "\n  = hint: {h}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ReduceError {}

impl From<CasError> for ReduceError {
    fn from(e: CasError) -> ReduceError {
        ReduceError {
            message: format!("the derivation failed: {e}"),
            hint: None,
            at: Vec::new(),
        }
    }
}

/// A reduction error at statements of the model.
fn fail_at<T>(
    message: impl Into<String>,
    at: Vec<(crate::diag::Span, String)>,
    hint: Option<&str>,
) -> Result<T, ReduceError> {
    Err(ReduceError {
        message: message.into(),
        hint: hint.map(String::from),
        at,
    })
}

/// A model whose bodies move through an ambient flow is not reduced: the
/// flow is fixed in space, so the terms it adds to the Lagrangian depend
/// on where the bodies are (not G-invariant, decided at pseudo-random
/// states against the group action), and even where they do not (a
/// uniform stream under translations alone) they are linear in the
/// velocities, which the reduction does not take. The error names the
/// `flow` statement and the way to simulate the model: unreduced.
fn refuse_flow(model: &Model) -> Result<(), ReduceError> {
    let Some(flow) = &model.flow else {
        return Ok(());
    };
    let mut cas = model.cas.clone();
    let group = Group::new(&mut cas, model.group, &model.group_coords)?;
    let map = group.action_map(&mut cas);
    // The parts the flow may enter, named as the invariance check names
    // them.
    let mut parts: Vec<(String, ExprId)> = Vec::new();
    if let Some(l) = model.lagrangian {
        parts.push(("the Lagrangian".into(), l));
    }
    if let Some(r) = model.rayleigh {
        parts.push(("the Rayleigh function".into(), r));
    }
    for (i, c) in model.constraints.iter().enumerate() {
        parts.push((format!("constraint {}", i + 1), c.expr));
    }
    let mut broken = None;
    'parts: for (what, e) in &parts {
        let moved = cas.subst(*e, &map);
        for k in 0..4 {
            let env = |s: &Symbol| Some(crate::cas::sample_value(s, k));
            if let (Ok(a), Ok(b)) = (cas.eval(*e, &env), cas.eval(moved, &env)) {
                if (a - b).abs() > 1e-9 * (1.0 + a.abs() + b.abs()) {
                    broken = Some(what.clone());
                    break 'parts;
                }
            }
        }
    }
    let at = flow
        .spans
        .iter()
        .map(|&s| (s, "the ambient flow".to_string()))
        .collect();
    let hint = Some(
        "`routh simulate` integrates such a model's unreduced equations; `routh check` shows what it declares",
    );
    let group = model.group.name();
    match broken {
        Some(what) => fail_at(
            format!(
                "{what} of model `{}` is not {group}-invariant: its bodies move through an ambient flow fixed in space, and the terms the flow brings (added mass acting on the velocity relative to the flow, its pressure on the fluid displaced, drag and constraints relative to the water) change under the group action",
                model.name
            ),
            at,
            hint,
        ),
        None => fail_at(
            format!(
                "model `{}` moves through an ambient flow: the terms the flow brings are {group}-invariant here but not homogeneous in the velocities (added mass acting on the velocity relative to the flow, drag and constraints relative to the water), which the reduction does not take",
                model.name
            ),
            at,
            hint,
        ),
    }
}

/// `spans` labelled as making up `what`: the first as `what`, the others as
/// parts of it (a model's name when there are none: its ancestor's parts
/// were combined into it).
fn parts_at(spans: &[crate::diag::Span], what: &str) -> Vec<(crate::diag::Span, String)> {
    spans
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            let label = match i {
                0 => what.to_string(),
                _ => format!("part of {what}"),
            };
            (s, label)
        })
        .collect()
}

/// The thesis's Table 1 classification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Case {
    /// No constraints.
    Unconstrained,
    /// The constraints determine `ξ` from the shape velocities.
    PurelyKinematic,
    /// The constraints leave the mechanical connection's horizontal motions
    /// alone (`ω_g A_mech = ω_r`): they act only through the momenta.
    HorizontalSymmetries,
    /// Everything else.
    GeneralPrincipalBundle,
}

impl Case {
    /// The name used in reports and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Case::Unconstrained => "unconstrained",
            Case::PurelyKinematic => "purely kinematic",
            Case::HorizontalSymmetries => "horizontal symmetries",
            Case::GeneralPrincipalBundle => "general principal bundle",
        }
    }
}

/// Eigenvalues of the Reynolds tensor.
#[derive(Debug, Clone, PartialEq)]
pub enum Eigenvalues {
    /// In closed form.
    Symbolic(Vec<ExprId>),
    /// At the parameters' defaults and the shape `at` (complex values come
    /// as `(re, im)`).
    Numeric {
        /// Shape coordinates and their values.
        at: Vec<(String, f64)>,
        /// The eigenvalues `(re, im)`, sorted.
        values: Vec<(f64, f64)>,
    },
}

/// A connection's curvature `DA(∂_i, ∂_j)` for every pair `i < j` of shape
/// coordinates (a Lie algebra element each).
pub type Curvature = Vec<((usize, usize), Vec<ExprId>)>;

/// The reduced equations of motion as a first-order system.
#[derive(Debug, Clone)]
pub struct Equations {
    /// The state: group coordinates, momenta, shape coordinates, then the
    /// velocities of shape coordinates driven by acceleration or torque.
    pub state: Vec<Symbol>,
    /// The free inputs: `u_r` (a shape velocity or acceleration) or `tau_r`.
    pub inputs: Vec<Symbol>,
    /// The time derivative of each state, in time, state, inputs and
    /// parameters.
    pub rhs: Vec<ExprId>,
    /// The body velocity `ξ` in the same terms.
    pub xi: Vec<ExprId>,
    /// The right-hand side again, with the body velocity left as the
    /// symbols `xi_<coord>` ([`Reduction::xi`]), each standing for its
    /// entry of [`Equations::xi`].
    pub staged: Vec<ExprId>,
}

/// Everything derived from one model.
#[derive(Clone)]
pub struct Reduction {
    /// The workspace holding every expression below.
    pub cas: Cas,
    /// The compact presentation of each expression of the objects and
    /// equations ([`Cas::present`]), for reports.
    pub shown: rustc_hash::FxHashMap<ExprId, ExprId>,
    /// The group, instantiated on the model's coordinates.
    pub group: Group,
    /// Body velocity symbols `xi_<coord>`.
    pub xi: Vec<Symbol>,
    /// Momentum symbols (`p_<coord>`, or `p_1 …` with constraints).
    pub momenta: Vec<Symbol>,
    /// G-invariance verdicts (`None`: the model has no such part).
    pub invariant_lagrangian: Option<bool>,
    /// See above.
    pub invariant_rayleigh: Option<bool>,
    /// See above.
    pub invariant_constraints: Option<bool>,
    /// Table 1.
    pub case: Case,
    /// `l(ξ, r, ṙ)`.
    pub reduced_lagrangian: Option<ExprId>,
    /// `I_loc`.
    pub locked_inertia: Option<Matrix>,
    /// `B = ∂²l/∂ξ∂ṙ`.
    pub coupling: Option<Matrix>,
    /// `m(r) = ∂²l/∂ṙ∂ṙ`.
    pub shape_metric: Option<Matrix>,
    /// `m − Bᵀ I_loc⁻¹ B`.
    pub reduced_shape_metric: Option<Matrix>,
    /// `V(r)` (`l = ½ vᵀ M v − V`).
    pub potential: Option<ExprId>,
    /// `A_mech = I_loc⁻¹ B`.
    pub mechanical_connection: Option<Matrix>,
    /// `p = ∂l/∂ξ` in `ξ, r, ṙ`.
    pub body_momentum: Option<Vec<ExprId>>,
    /// `J`, the spatial momentum, in `q, q'`.
    pub spatial_momentum: Option<Vec<ExprId>>,
    /// `R(ξ, r, ṙ)`.
    pub reduced_rayleigh: Option<ExprId>,
    /// `V_loc = −∂²R/∂ξ∂ξ` (the thesis's sign).
    pub viscosity_tensor: Option<Matrix>,
    /// `C = ∂²R/∂ξ∂ṙ`.
    pub viscous_coupling: Option<Matrix>,
    /// `A_Stokes = V_hess⁻¹ C`.
    pub stokes_connection: Option<Matrix>,
    /// `I_loc V_hess⁻¹`.
    pub reynolds_tensor: Option<Matrix>,
    /// Its eigenvalues.
    pub reynolds_eigenvalues: Option<Eigenvalues>,
    /// Body force `F = −∂R/∂ξ` in `ξ, r, ṙ`.
    pub body_force: Option<Vec<ExprId>>,
    /// `ω_g(r)` (`k × dim G`).
    pub constraint_group_form: Option<Matrix>,
    /// `ω_r(r)` (`k × dim M`).
    pub constraint_shape_form: Option<Matrix>,
    /// Basis `f_α` of `𝔤^S`, as columns.
    pub constraint_basis: Option<Matrix>,
    /// `A_nh` (or the kinematic connection when ξ is determined).
    pub nonholonomic_connection: Option<Matrix>,
    /// `Ĩ⁻¹`.
    pub momentum_inverse: Option<Matrix>,
    /// Where the constraints or the fiber basis lose rank (reports only:
    /// [`reduce`] finds it, [`reduce_unpresented`] does not).
    pub singularities: Option<super::singular::Singularities>,
    /// `DA` of each connection present (with two shape coordinates or
    /// more).
    pub curvature: BTreeMap<Connection, Curvature>,
    /// The shape metric along each connection present: `Jᵀ H J` with
    /// `J = [−A; I]` (`ξ = −A ṙ`), `H` the Hessian over `(ξ, ṙ)` of the
    /// Rayleigh function for the Stokes connection and for the nonholonomic
    /// one where the model has one (the dissipation metric: `ṙᵀ M ṙ` is the
    /// power a horizontal shape motion dissipates, `2R`), else of the
    /// Lagrangian (the kinetic metric: the mechanical connection's is the
    /// reduced shape metric).
    ///
    /// Filled by [`Reduction::complete_metrics`] (which [`reduce`] calls):
    /// the consumers that never use the metrics (simulation, curvature,
    /// gaits) skip them, a quarter of a ten-link centre-of-mass chain's
    /// reduction. Code generation takes them through
    /// [`Reduction::metrics_in`].
    pub metric: BTreeMap<Connection, Matrix>,
    /// Whether the metrics (and an implicit reduced shape metric) are still
    /// to be computed.
    metrics_pending: bool,
    /// The Hessians over `(ξ, ṙ)` of the reduced Lagrangian and of the
    /// reduced Rayleigh function, `[I_loc B; Bᵀ m]` and `[V_hess C; Cᵀ D]`
    /// (see [`Reduction::metric_hessian`]).
    pub hessians: [Option<Matrix>; 2],
    /// `ξ` in momenta, shape and shape velocities (before drives are
    /// substituted): `-A r' + Ĩ⁻¹ p`, `-A_Stokes r'` or `-A_kin r'`.
    pub xi_body: Vec<ExprId>,
    /// `ṗ` in the same terms (empty without momenta).
    pub momentum_rhs: Vec<ExprId>,
    /// `r''` of each shape coordinate driven by acceleration or torque (in
    /// the same terms, with inputs and laws), `None` for velocity drives.
    pub shape_accelerations: Vec<Option<ExprId>>,
    /// The first-order system.
    pub equations: Equations,
    /// The implicit objects whose unknowns the expressions above use
    /// (empty when every object is in closed form).
    pub implicits: Implicits,
    /// Entries of the Lagrangian's and the Rayleigh function's Hessians
    /// (`I_loc`, `B`, `m`, `V_hess`, `C`) as differentiated at the identity,
    /// before normalisation, by their normal forms: the same functions,
    /// sharing the model's structure (each body's velocity in its frame),
    /// which code generation evaluates in implicit objects' systems. Filled
    /// when invariance is shown by parts (sums, products and functions of
    /// invariant parts, each body's velocity in its frame).
    pub written: BTreeMap<ExprId, ExprId>,
}

impl Reduction {
    /// The Hessian `H` over `(ξ, ṙ)` whose pull-back `Jᵀ H J`,
    /// `J = [−A; I]`, is the shape metric along connection `which`
    /// ([`Reduction::metric`]), and whether `ξ = −A ṙ` is where `H`'s
    /// quadratic form is stationary in `ξ` (`H_ξξ A = H_ξr`: the mechanical
    /// and Stokes connections). Then `∂M/∂r_k = Jᵀ (∂H/∂r_k) J`, since the
    /// terms in `∂A/∂r_k` are paired with `(H J)_ξ = 0`.
    pub fn metric_hessian(&self, which: Connection) -> Option<(&Matrix, bool)> {
        let [l, r] = &self.hessians;
        match which {
            Connection::Mechanical => l.as_ref().map(|h| (h, true)),
            Connection::Stokes => r.as_ref().map(|h| (h, true)),
            Connection::Nonholonomic => r.as_ref().or(l.as_ref()).map(|h| (h, false)),
        }
    }

    /// A connection's matrix, if the model has it.
    pub fn connection(&self, which: Connection) -> Option<&Matrix> {
        match which {
            Connection::Mechanical => self.mechanical_connection.as_ref(),
            Connection::Stokes => self.stokes_connection.as_ref(),
            Connection::Nonholonomic => self.nonholonomic_connection.as_ref(),
        }
    }

    /// The implicit object a connection is (its block in
    /// [`Reduction::implicits`]), or `None` for a closed-form one.
    pub fn implicit_connection(&self, which: Connection) -> Option<usize> {
        self.implicits.block_of(&self.cas, self.connection(which)?)
    }
}

/// A symbol's value at a sample point: a parameter's default, or
/// `shape(i)` for the `i`-th shape coordinate (velocities and other symbols
/// have none).
pub(super) fn sample(model: &Model, s: &Symbol, shape: impl Fn(usize) -> f64) -> Option<f64> {
    if s.primes != 0 {
        return None;
    }
    if let Some(p) = model.params.iter().find(|p| *p.name == *s.name) {
        return Some(p.default);
    }
    let i = model.shape_coords.iter().position(|c| *c == *s.name)?;
    Some(shape(i))
}

/// A prefix that starts no name of the model's.
fn fresh_prefix(model: &Model, base: &str) -> String {
    let taken = |p: &str| {
        let p = format!("{p}_");
        model.coordinates().iter().any(|c| c.starts_with(&p))
            || model.params.iter().any(|q| q.name.starts_with(&p))
    };
    let mut prefix = base.to_string();
    while taken(&prefix) {
        prefix.push('_');
    }
    prefix
}

/// Names that do not clash with the model's.
fn fresh(model: &Model, base: String) -> String {
    let taken = |n: &str| {
        model.coordinates().iter().any(|c| c == n) || model.params.iter().any(|p| p.name == n)
    };
    let mut name = base;
    while taken(&name) {
        name.push('_');
    }
    name
}

/// What [`Ctx::invariant_by_parts`] knows of a part, in increasing order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Part {
    /// Free of the group coordinates and velocities.
    Free,
    /// Shown invariant.
    Invariant,
    /// Not shown invariant (it may be).
    Unknown,
}

/// The largest part (in tree nodes) whose body form
/// [`Ctx::invariant_by_parts`] normalises: a body's velocity in its own
/// frame is a few hundred, a chain's Lagrangian many thousand.
const INVARIANT_PART_SIZE: usize = 4000;

struct Ctx<'m> {
    model: &'m Model,
    cas: Cas,
    group: Group,
    /// `g → e`, `ġ → ξ`.
    to_body: Vec<(ExprId, ExprId)>,
    xi: Vec<Symbol>,
    rdot: Vec<Symbol>,
    r: Vec<Symbol>,
    /// Invariant expressions in body form (see [`Ctx::invariance`]).
    body: rustc_hash::FxHashMap<ExprId, ExprId>,
    /// Invariant expressions that are quadratic in the velocities, by
    /// parts (see [`Ctx::decompose`]).
    quad: rustc_hash::FxHashMap<ExprId, Quadratic>,
    /// Closed or implicit connections.
    form: Form,
    /// The implicit objects defined so far.
    implicits: Implicits,
    /// See [`Reduction::written`].
    written: BTreeMap<ExprId, ExprId>,
    /// The Hessians over `(ξ, ṙ)` of the reduced Lagrangian and of the
    /// reduced Rayleigh function, once derived (for the shape metrics).
    hessians: [Option<Matrix>; 2],
}

impl Ctx<'_> {
    fn sym(&mut self, s: &Symbol) -> ExprId {
        self.cas.symbol(s.clone())
    }

    fn simp(&mut self, e: ExprId) -> Result<ExprId, ReduceError> {
        Ok(self.cas.simplify(e)?)
    }

    fn is_zero(&mut self, e: ExprId) -> Result<bool, ReduceError> {
        Ok(self.cas.is_zero(e)?)
    }

    /// `e` at the identity, with group velocities replaced by `ξ`.
    fn at_identity(&mut self, e: ExprId) -> Result<ExprId, ReduceError> {
        if let Some(&b) = self.body.get(&e) {
            return Ok(b);
        }
        let map = self.to_body.clone();
        let s = self.cas.subst(e, &map);
        self.simp(s)
    }

    /// `e` with the group velocities written through the body velocity,
    /// `ġ = T(g) ξ` (not normalised).
    fn body_velocities(&mut self, e: ExprId) -> ExprId {
        let xs: Vec<ExprId> = self.xi.iter().map(|x| self.cas.symbol(x.clone())).collect();
        let gdot = self.group.reconstruct(&mut self.cas, &xs);
        let map: Vec<(ExprId, ExprId)> = self
            .group
            .coords
            .iter()
            .zip(gdot)
            .map(|(c, g)| (self.cas.symbol(Symbol::new(c, 1)), g))
            .collect();
        self.cas.subst(e, &map)
    }

    /// `e`'s parts in the body and shape velocities
    /// ([`Matrix::quadratic_parts`]).
    fn decompose(&mut self, e: ExprId) -> Result<Option<Quadratic>, ReduceError> {
        let vars = self.vars();
        Ok(Matrix::quadratic_parts(&mut self.cas, e, &vars)?)
    }

    /// An invariant quadratic expression's parts at the identity
    /// ([`Ctx::decompose`]; kept by [`Ctx::invariance`]).
    fn parts_at_identity(&mut self, e: ExprId) -> Result<Option<Quadratic>, ReduceError> {
        if let Some(q) = self.quad.get(&e) {
            return Ok(Some(q.clone()));
        }
        let map = self.to_body.clone();
        let s = self.cas.subst(e, &map);
        self.decompose(s)
    }

    /// `½ vᵀ H v + gᵀ v + e₀` in canonical form: the body form of the
    /// expression `q` was taken from (equal functions, the same form).
    fn assemble(&mut self, q: &Quadratic) -> Result<ExprId, ReduceError> {
        let vars = self.vars();
        let vs: Vec<ExprId> = vars.iter().map(|v| self.sym(v)).collect();
        let half = self.cas.rational(1, 2);
        let mut terms = vec![q.rest];
        for i in 0..vs.len() {
            terms.push(self.cas.mul2(q.linear[i], vs[i]));
            for j in 0..vs.len() {
                terms.push(self.cas.mul(&[half, q.h.get(i, j), vs[i], vs[j]]));
            }
        }
        let s = self.cas.add(&terms);
        self.simp(s)
    }

    /// Whether `e(h·q, h·q') = e(q, q')`; if not, an error naming the part.
    ///
    /// The body velocity is left-invariant and the action is transitive, so
    /// `e` is invariant exactly when, written through `ξ`, it no longer
    /// depends on the group coordinates; that form is then the reduced one.
    /// A polynomial of degree two in the velocities (a Lagrangian, a
    /// Rayleigh function, a constraint) is judged by its parts
    /// ([`Ctx::decompose`]), which are then kept.
    fn invariance(
        &mut self,
        e: ExprId,
        what: &str,
        at: Vec<(crate::diag::Span, String)>,
    ) -> Result<(), ReduceError> {
        let group_free = |cas: &Cas, group: &Group, x: ExprId| {
            !cas.free_symbols(x)
                .iter()
                .any(|s| group.coords.iter().any(|c| **c == *s.name))
        };
        let mut memo = rustc_hash::FxHashMap::default();
        if self.invariant_by_parts(e, &mut memo)?.0 != Part::Unknown {
            // Invariant: its body form is its value at the identity, which
            // is cheaper to normalise (no group coordinate to cancel).
            let map = self.to_body.clone();
            let s = self.cas.subst(e, &map);
            match self.decompose(s)? {
                Some(q) => {
                    // The written forms free of the velocities and the group
                    // (no cancellation left for code to do).
                    for (&c, &w) in q.h.entries().iter().zip(q.written.entries()) {
                        let acted = |x: &Symbol| {
                            x.primes != 0
                                || self.xi.contains(x)
                                || self.group.coords.iter().any(|g| **g == *x.name)
                        };
                        if !self.cas.free_symbols(w).iter().any(acted) {
                            self.written.entry(c).or_insert(w);
                        }
                    }
                    self.quad.insert(e, q);
                }
                None => {
                    let b = self.simp(s)?;
                    self.body.insert(e, b);
                }
            }
            return Ok(());
        }
        let raw = self.body_velocities(e);
        if let Some(q) = self.decompose(raw)? {
            if q.parts().all(|x| group_free(&self.cas, &self.group, x)) {
                self.quad.insert(e, q);
                return Ok(());
            }
        } else {
            let b = self.simp(raw)?;
            if group_free(&self.cas, &self.group, b) {
                self.body.insert(e, b);
                return Ok(());
            }
        }
        let map = self.group.action_map(&mut self.cas);
        let moved = self.cas.subst(e, &map);
        let d = self.cas.sub(moved, e);
        if self.is_zero(d)? {
            return Ok(());
        }
        // Name the term: the one whose removal makes the rest invariant, or
        // failing that the first term that is not invariant on its own.
        let terms = additive_terms(&mut self.cas, e)?;
        let mut culprit = None;
        for &t in &terms {
            let rest = self.cas.sub(e, t);
            let mr = self.cas.subst(rest, &map);
            let dr = self.cas.sub(mr, rest);
            if self.is_zero(dr)? {
                culprit = Some(t);
                break;
            }
        }
        if culprit.is_none() {
            for &t in &terms {
                let mt = self.cas.subst(t, &map);
                let dt = self.cas.sub(mt, t);
                if !self.is_zero(dt)? {
                    culprit = Some(t);
                    break;
                }
            }
        }
        let term = culprit.map_or_else(|| self.cas.to_text(e), |t| self.cas.to_text(t));
        fail_at(
            format!(
                "{what} of model `{}` is not {}-invariant: the term `{term}` changes under the group action",
                self.model.name,
                self.model.group.name()
            ),
            at,
            Some("reduction needs a symmetric model: the group coordinates may enter only through the symmetry (e.g. body velocities); remove or rewrite the term"),
        )
    }

    /// Whether `e` is G-invariant by its structure, with a bound on its
    /// size (a tree count, so shared parts count once per use): a sum,
    /// product, power or function of invariant parts is invariant, a part
    /// free of the group coordinates and velocities is, and so is one
    /// whose body form ([`Ctx::body_velocities`]) normalises to an
    /// expression free of the group coordinates — the test
    /// [`Ctx::invariance`] otherwise applies to `e` whole. A sufficient
    /// condition, exact where it holds: a Lagrangian of bodies each
    /// carried by the group is invariant body by body (each one's velocity
    /// in its own frame is), and those small parts normalise without the
    /// whole Lagrangian's cancellations of the group angle. Returns what is
    /// known of `e` and its size.
    fn invariant_by_parts(
        &mut self,
        e: ExprId,
        memo: &mut rustc_hash::FxHashMap<ExprId, (Part, usize)>,
    ) -> Result<(Part, usize), ReduceError> {
        if let Some(&r) = memo.get(&e) {
            return Ok(r);
        }
        let children = match self.cas.arena().node(e) {
            Node::Num(_) | Node::Pi => Vec::new(),
            Node::Sym(s) => {
                let acted = self.group.coords.iter().any(|c| **c == *s.name);
                let r = (if acted { Part::Unknown } else { Part::Free }, 1);
                memo.insert(e, r);
                return Ok(r);
            }
            Node::Add(xs) | Node::Mul(xs) => xs.to_vec(),
            Node::Pow(b, k) => vec![*b, *k],
            Node::Func(_, a) => vec![*a],
        };
        let (mut part, mut size) = (Part::Free, 1usize);
        for c in children {
            let (p, n) = self.invariant_by_parts(c, memo)?;
            part = part.max(p);
            size = size.saturating_add(n);
        }
        if part == Part::Unknown && size <= INVARIANT_PART_SIZE {
            let raw = self.body_velocities(e);
            let b = self.simp(raw)?;
            let free = !self
                .cas
                .free_symbols(b)
                .iter()
                .any(|s| self.group.coords.iter().any(|c| **c == *s.name));
            if free {
                part = Part::Invariant;
            }
        }
        memo.insert(e, (part, size));
        Ok((part, size))
    }

    /// The Hessian `H` of the body form of `e` in the body and shape
    /// velocities, its part `e₀` free of them, and the body form itself,
    /// after checking that `e` is a quadratic form in them plus `e₀` (no
    /// linear part).
    fn quadratic(
        &mut self,
        e: ExprId,
        what: &str,
        at: Vec<(crate::diag::Span, String)>,
    ) -> Result<(Matrix, ExprId, ExprId), ReduceError> {
        let vars = self.vars();
        let Some(q) = self.parts_at_identity(e)? else {
            return self.quadratic_whole(e, &vars, what, at);
        };
        let zero = self.cas.zero();
        let linear = vars.iter().zip(&q.linear).filter(|&(_, &g)| g != zero);
        if let Some((v, _)) = linear.min_by(|a, b| a.0.cmp(b.0)) {
            return fail_at(
                format!("{what} has a term linear in the velocity `{v}`"),
                at,
                Some(LINEAR_HINT),
            );
        }
        let body = self.assemble(&q)?;
        Ok((q.h, q.rest, body))
    }

    /// [`Ctx::quadratic`] for an expression that is not, as written, a
    /// polynomial in the velocities: through its whole body form.
    fn quadratic_whole(
        &mut self,
        e: ExprId,
        vars: &[Symbol],
        what: &str,
        at: Vec<(crate::diag::Span, String)>,
    ) -> Result<(Matrix, ExprId, ExprId), ReduceError> {
        let body = self.at_identity(e)?;
        let h = Matrix::hessian(&mut self.cas, body, vars)?;
        for &x in h.entries() {
            let free = self.cas.free_symbols(x);
            if let Some(v) = free.iter().find(|s| vars.contains(s)) {
                return fail_at(
                    format!("{what} is not quadratic in the velocities (its second derivatives depend on `{v}`)"),
                    at,
                    Some("routh reduces kinetic energies ½ vᵀ M(r) v minus a shape potential, and quadratic Rayleigh functions"),
                );
            }
        }
        // e − ½ vᵀ H v must be free of the velocities.
        let vs: Vec<ExprId> = vars.iter().map(|v| self.sym(v)).collect();
        let mut terms = Vec::new();
        for i in 0..vars.len() {
            for j in 0..vars.len() {
                let t = self.cas.mul(&[h.get(i, j), vs[i], vs[j]]);
                terms.push(t);
            }
        }
        let q = self.cas.add(&terms);
        let half = self.cas.rational(1, 2);
        let hq = self.cas.mul2(half, q);
        let rest = self.cas.sub(body, hq);
        let rest = self.simp(rest)?;
        let free = self.cas.free_symbols(rest);
        if let Some(v) = free.iter().find(|s| vars.contains(s)) {
            return fail_at(
                format!("{what} has a term linear in the velocity `{v}`"),
                at,
                Some(LINEAR_HINT),
            );
        }
        Ok((h, rest, body))
    }
}

const LINEAR_HINT: &str = "routh reduces kinetic energies ½ vᵀ M(r) v minus a shape potential; gyroscopic terms are not supported";

/// An expression quadratic in the velocities, by parts.
type Quadratic = crate::cas::QuadraticParts;

/// The additive terms of an expression, distributing one level of
/// products over sums.
fn additive_terms(cas: &mut Cas, e: ExprId) -> Result<Vec<ExprId>, CasError> {
    use crate::cas::Node;
    let e = cas.simplify(e)?;
    Ok(match cas.node(e).clone() {
        Node::Add(ts) => ts.to_vec(),
        Node::Mul(fs) => {
            let pos = fs.iter().position(|&f| matches!(cas.node(f), Node::Add(_)));
            match pos {
                Some(i) => {
                    let Node::Add(ts) = cas.node(fs[i]).clone() else {
                        unreachable!()
                    };
                    let others: Vec<ExprId> = fs
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != i)
                        .map(|(_, &f)| f)
                        .collect();
                    ts.iter()
                        .map(|&t| {
                            let mut f = others.clone();
                            f.push(t);
                            cas.mul(&f)
                        })
                        .collect()
                }
                None => vec![e],
            }
        }
        _ => vec![e],
    })
}

/// Sub-block of a matrix.
fn block(m: &Matrix, rows: std::ops::Range<usize>, cols: std::ops::Range<usize>) -> Matrix {
    let data: Vec<ExprId> = rows
        .clone()
        .flat_map(|i| cols.clone().map(move |j| (i, j)))
        .map(|(i, j)| m.get(i, j))
        .collect();
    Matrix::new(rows.len(), cols.len(), data)
}

fn mat_vec(cas: &mut Cas, m: &Matrix, v: &[ExprId]) -> Vec<ExprId> {
    (0..m.rows())
        .map(|i| {
            let t: Vec<ExprId> = (0..m.cols()).map(|j| cas.mul2(m.get(i, j), v[j])).collect();
            cas.add(&t)
        })
        .collect()
}

fn neg(cas: &mut Cas, m: &Matrix) -> Result<Matrix, CasError> {
    let minus = cas.int(-1);
    m.scale(cas, minus)
}

/// Reduces a model, with the compact presentation of every expression
/// for reports ([`Reduction::text`]).
pub fn reduce(model: &Model) -> Result<Reduction, ReduceError> {
    reduce_with(model, Form::Auto)
}

/// [`reduce`] with connections in the given form.
pub fn reduce_with(model: &Model, form: Form) -> Result<Reduction, ReduceError> {
    let mut red = reduce_unpresented_with(model, form)?;
    red.prepare_report(model, true)?;
    red.present()?;
    Ok(red)
}

/// Reduces a model without the presentation, for consumers that do not
/// print the objects (code generation, the interpreter); [`Reduction::text`]
/// then prints canonical forms.
pub fn reduce_unpresented(model: &Model) -> Result<Reduction, ReduceError> {
    reduce_unpresented_with(model, Form::Auto)
}

/// [`reduce_unpresented`] with connections in the given form.
pub fn reduce_unpresented_with(model: &Model, form: Form) -> Result<Reduction, ReduceError> {
    refuse_flow(model)?;
    let mut cx = Ctx::new(model)?;
    cx.form = form;
    let constraints: Vec<ExprId> = model.constraints.iter().map(|c| c.expr).collect();
    cx.check_invariance(&constraints)?;
    let mut red = Reduction::empty(&cx);
    let inertia_inv = match model.lagrangian {
        Some(l) => Some(kinetic(&mut cx, &mut red, l)?),
        None => None,
    };
    if let Some(rf) = model.rayleigh {
        dissipation(&mut cx, &mut red, rf)?;
    }
    let kinematic = match constraints.is_empty() {
        true => None,
        false => constrained(&mut cx, &mut red, &constraints)?,
    };
    curvatures(&mut cx, &mut red, inertia_inv.as_ref())?;
    red.equations = equations(&mut cx, &mut red, inertia_inv, kinematic)?;
    red.hessians = cx.hessians;
    red.group = cx.group;
    red.cas = cx.cas;
    red.implicits = cx.implicits;
    red.written = cx.written;
    Ok(red)
}

impl<'m> Ctx<'m> {
    /// The context of `model`'s reduction, in a copy of the model's
    /// workspace (the model's expressions keep their ids and their normal
    /// forms are already known).
    fn new(model: &'m Model) -> Result<Ctx<'m>, ReduceError> {
        let mut cas = model.cas.clone();
        let group = Group::new(&mut cas, model.group, &model.group_coords)?;
        let xi: Vec<Symbol> = model
            .group_coords
            .iter()
            .map(|c| Symbol::new(&fresh(model, format!("xi_{c}")), 0))
            .collect();
        let mut to_body = Vec::new();
        for (c, x) in model.group_coords.iter().zip(&xi) {
            let q = cas.symbol(Symbol::new(c, 0));
            let v = cas.symbol(Symbol::new(c, 1));
            let z = cas.zero();
            let xs = cas.symbol(x.clone());
            to_body.push((q, z));
            to_body.push((v, xs));
        }
        Ok(Ctx {
            model,
            cas,
            group,
            to_body,
            xi,
            rdot: model.shape_symbols(1),
            r: model.shape_symbols(0),
            body: Default::default(),
            quad: Default::default(),
            form: Form::Auto,
            implicits: Implicits::default(),
            written: BTreeMap::new(),
            hessians: [None, None],
        })
    }

    /// Whether a symmetric matrix in the shape and the parameters is
    /// positive definite at one of a few sample shapes (parameters at their
    /// defaults): an implicit connection's matrix that fails everywhere is
    /// singular identically.
    fn definite_somewhere(&mut self, m: &Matrix) -> Result<bool, ReduceError> {
        let n = m.rows();
        let model = self.model;
        for k in 0..4 {
            let env = |s: &Symbol| sample(model, s, |i| 0.3 + 0.7 * k as f64 + 0.37 * i as f64);
            let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
            let mut ok = true;
            for i in 0..n {
                for j in 0..n {
                    match self.cas.eval(m.get(i, j), &env) {
                        Ok(v) => a[(i, j)] = v,
                        Err(_) => ok = false,
                    }
                }
            }
            if ok && a.cholesky().is_some() {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Whether expressions in the shape, the parameters and implicit
    /// unknowns vanish at six sample shapes (parameters at their defaults),
    /// to a relative 1e-9.
    fn vanishes_at_samples(&self, es: &[ExprId]) -> bool {
        let model = self.model;
        for k in 0..6 {
            let env = |s: &Symbol| sample(model, s, |i| 0.41 + 0.83 * k as f64 - 0.29 * i as f64);
            let Ok(unknowns) = self.implicits.solve(&self.cas, es, &env) else {
                return false;
            };
            let env = |s: &Symbol| unknowns.get(s).copied().or_else(|| env(s));
            for &e in es {
                match self.cas.eval(e, &env) {
                    Ok(v)
                        if v.abs()
                            <= 1e-9
                                * (1.0 + unknowns.values().fold(0.0, |m, x| x.abs().max(m))) => {}
                    _ => return false,
                }
            }
        }
        true
    }

    /// Defines the implicit object `M⁻¹ R` (rows: the group's coordinates;
    /// columns: the shape's, or the group's with `square`), its unknowns
    /// prefixed by `prefix` made unique; `names` are those of `X`, `M`, `R`.
    fn implicit(
        &mut self,
        names: [&str; 3],
        prefix: &str,
        square: bool,
        m: &Matrix,
        r: &Matrix,
    ) -> Matrix {
        let model = self.model;
        let cols = match square {
            true => &model.group_coords,
            false => &model.shape_coords,
        };
        let prefix = fresh_prefix(model, prefix);
        self.implicits.define(
            &mut self.cas,
            names,
            &prefix,
            &model.group_coords,
            cols,
            m.clone(),
            r.clone(),
        )
    }

    /// The body and shape velocities, the variables of the quadratic forms.
    fn vars(&self) -> Vec<Symbol> {
        self.xi.iter().chain(&self.rdot).cloned().collect()
    }

    /// G-invariance of the Lagrangian, the Rayleigh function and each
    /// constraint (a model that breaks the symmetry is refused).
    fn check_invariance(&mut self, constraints: &[ExprId]) -> Result<(), ReduceError> {
        if let Some(l) = self.model.lagrangian {
            self.invariance(l, "the Lagrangian", self.lagrangian_at())?;
        }
        if let Some(rf) = self.model.rayleigh {
            self.invariance(rf, "the Rayleigh function", self.rayleigh_at())?;
        }
        for (i, &c) in constraints.iter().enumerate() {
            let at = vec![(
                self.model.constraints[i].span,
                "this constraint".to_string(),
            )];
            self.invariance(c, &format!("constraint {}", i + 1), at)?;
        }
        Ok(())
    }

    /// The statements that make up the Lagrangian, for errors.
    fn lagrangian_at(&self) -> Vec<(crate::diag::Span, String)> {
        parts_at(&self.model.places.lagrangian, "the Lagrangian")
    }

    /// The statements that make up the Rayleigh function, for errors.
    fn rayleigh_at(&self) -> Vec<(crate::diag::Span, String)> {
        parts_at(&self.model.places.rayleigh, "the Rayleigh function")
    }
}

impl Reduction {
    /// The reduction of `cx`'s model before any object is derived: the
    /// invariance verdicts (the checks passed) and nothing else.
    fn empty(cx: &Ctx<'_>) -> Reduction {
        let model = cx.model;
        Reduction {
            cas: Cas::new(),
            shown: Default::default(),
            group: cx.group.clone(),
            xi: cx.xi.clone(),
            momenta: Vec::new(),
            invariant_lagrangian: model.lagrangian.map(|_| true),
            invariant_rayleigh: model.rayleigh.map(|_| true),
            invariant_constraints: (!model.constraints.is_empty()).then_some(true),
            case: Case::Unconstrained,
            reduced_lagrangian: None,
            locked_inertia: None,
            coupling: None,
            shape_metric: None,
            reduced_shape_metric: None,
            metrics_pending: true,
            potential: None,
            mechanical_connection: None,
            body_momentum: None,
            spatial_momentum: None,
            reduced_rayleigh: None,
            viscosity_tensor: None,
            viscous_coupling: None,
            stokes_connection: None,
            reynolds_tensor: None,
            reynolds_eigenvalues: None,
            body_force: None,
            constraint_group_form: None,
            constraint_shape_form: None,
            constraint_basis: None,
            nonholonomic_connection: None,
            momentum_inverse: None,
            singularities: None,
            curvature: BTreeMap::new(),
            metric: BTreeMap::new(),
            hessians: [None, None],
            xi_body: Vec::new(),
            momentum_rhs: Vec::new(),
            shape_accelerations: Vec::new(),
            equations: Equations {
                state: Vec::new(),
                inputs: Vec::new(),
                rhs: Vec::new(),
                xi: Vec::new(),
                staged: Vec::new(),
            },
            implicits: Implicits::default(),
            written: BTreeMap::new(),
        }
    }
}

/// The kinetic objects of a Lagrangian `l`: the reduced Lagrangian, `I_loc`,
/// `B`, the shape metrics, `A_mech`, the potential and the momenta; returns
/// `I_loc⁻¹` (or that it is implicit).
fn kinetic(
    cx: &mut Ctx<'_>,
    red: &mut Reduction,
    l: ExprId,
) -> Result<InertiaInverse, ReduceError> {
    let (model, n, m_dim) = (cx.model, cx.group.dim(), cx.r.len());
    let (xi, rdot) = (cx.xi.clone(), cx.rdot.clone());
    let (h, rest, lr) = cx.quadratic(l, "the Lagrangian", cx.lagrangian_at())?;
    cx.hessians[0] = Some(h.clone());
    let i_loc = block(&h, 0..n, 0..n);
    let b = block(&h, 0..n, n..n + m_dim);
    let ms = block(&h, n..n + m_dim, n..n + m_dim);
    let at = cx.lagrangian_at();
    let singular = || {
        fail_at(
            "the locked inertia tensor is singular: some group direction carries no inertia",
            at.clone(),
            Some("every group coordinate must move some mass or inertia in the Lagrangian"),
        )
    };
    let (a, rsm, inverse) = if cx.form.prefers_implicit(&cx.cas, &i_loc, &b) {
        if !cx.definite_somewhere(&i_loc)? {
            return singular();
        }
        let a = cx.implicit(["A_mech", "I_loc", "B"], "A", false, &i_loc, &b);
        // The reduced shape metric `m − Bᵀ A` waits for
        // `Reduction::complete_metrics`.
        (a, None, InertiaInverse::Implicit)
    } else {
        let inv = match i_loc.inverse(&mut cx.cas) {
            Ok(i) => i,
            Err(CasError::Singular) => return singular(),
            Err(e) => return Err(e.into()),
        };
        let a = inv.mul(&mut cx.cas, &b)?;
        // m − Bᵀ A = (d m − Bᵀ adj B) / d with d = det I and adj = d I⁻¹:
        // the numerator is a trigonometric polynomial (a cheap canonical
        // form), and each entry is cancelled once.
        let d = i_loc.det(&mut cx.cas)?;
        let adj = inv.scale(&mut cx.cas, d)?;
        let mut rsm_data = Vec::with_capacity(m_dim * m_dim);
        for i in 0..m_dim {
            for j in 0..m_dim {
                let mut terms = vec![cx.cas.mul2(d, ms.get(i, j))];
                for k in 0..n {
                    for l in 0..n {
                        let p = cx.cas.mul(&[b.get(k, i), adj.get(k, l), b.get(l, j)]);
                        terms.push(cx.cas.neg(p));
                    }
                }
                let num = cx.cas.add(&terms);
                let num = cx.simp(num)?;
                let e = cx.cas.div(num, d);
                rsm_data.push(cx.simp(e)?);
            }
        }
        (
            a,
            Some(Matrix::new(m_dim, m_dim, rsm_data)),
            InertiaInverse::Closed(inv),
        )
    };
    let xs: Vec<ExprId> = xi.iter().map(|s| cx.cas.symbol(s.clone())).collect();
    let rds: Vec<ExprId> = rdot.iter().map(|s| cx.cas.symbol(s.clone())).collect();
    let ix = mat_vec(&mut cx.cas, &i_loc, &xs);
    let br = mat_vec(&mut cx.cas, &b, &rds);
    let mut p = Vec::with_capacity(n);
    for (a1, b1) in ix.iter().zip(&br) {
        let s = cx.cas.add2(*a1, *b1);
        p.push(cx.simp(s)?);
    }
    // Spatial momentum J_a = Σ_i ∂L/∂q̇_i (e_a)_Q^i, through the body
    // momentum: L = l(ξ(g, ġ), r, ṙ), so ∂L/∂ġ_i = Σ_b p_b ∂ξ_b/∂ġ_i (the
    // Lagrangian as written is not canonical, and normalising its
    // derivatives expanded a centre-of-mass chain's every body velocity).
    let to_xi: Vec<(ExprId, ExprId)> = xs
        .iter()
        .zip(cx.group.body_velocity.clone())
        .map(|(&x, v)| (x, v))
        .collect();
    let p_q: Vec<ExprId> = p.iter().map(|&pb| cx.cas.subst(pb, &to_xi)).collect();
    let mut j = Vec::with_capacity(n);
    for a_idx in 0..n {
        let mut t = Vec::new();
        for (i, c) in model.group_coords.iter().enumerate() {
            let gen = cx.group.generator.get(i, a_idx);
            for (b, &pb) in p_q.iter().enumerate() {
                let dxi = cx.cas.diff(cx.group.body_velocity[b], &Symbol::new(c, 1));
                t.push(cx.cas.mul(&[pb, dxi, gen]));
            }
        }
        let s = cx.cas.add(&t);
        j.push(cx.simp(s)?);
    }
    let minus = cx.cas.int(-1);
    let v = cx.cas.mul2(minus, rest);
    red.potential = Some(cx.simp(v)?);
    red.reduced_lagrangian = Some(lr);
    red.locked_inertia = Some(i_loc);
    red.coupling = Some(b);
    red.shape_metric = Some(ms);
    red.reduced_shape_metric = rsm;
    red.mechanical_connection = Some(a);
    red.body_momentum = Some(p);
    red.spatial_momentum = Some(j);
    Ok(inverse)
}

/// `I_loc⁻¹`, in closed form or implicit (`I_loc⁻¹ p` is then one more
/// implicit object).
enum InertiaInverse {
    Closed(Matrix),
    Implicit,
}

/// The dissipative objects of a Rayleigh function `rf`: the reduced
/// Rayleigh function, `V_loc`, `C`, `A_Stokes`, the Reynolds tensor and the
/// body force (`A_Stokes` where `V_hess` is invertible).
fn dissipation(cx: &mut Ctx<'_>, red: &mut Reduction, rf: ExprId) -> Result<(), ReduceError> {
    let (n, m_dim, vars) = (cx.group.dim(), cx.r.len(), cx.vars());
    let (h, rest, rr) = cx.quadratic(rf, "the Rayleigh function", cx.rayleigh_at())?;
    cx.hessians[1] = Some(h.clone());
    if !cx.is_zero(rest)? {
        let t = cx.cas.to_text(rest);
        return fail_at(
            format!("the Rayleigh function has a part without velocities: `{t}`"),
            cx.rayleigh_at(),
            Some("a Rayleigh function is a quadratic form in the velocities"),
        );
    }
    let vh = block(&h, 0..n, 0..n);
    let c = block(&h, 0..n, n..n + m_dim);
    // F = −∂R/∂ξ = −(V_hess ξ + C ṙ): the Hessian's first rows.
    let vs: Vec<ExprId> = vars.iter().map(|v| cx.cas.symbol(v.clone())).collect();
    let hv = mat_vec(&mut cx.cas, &block(&h, 0..n, 0..vars.len()), &vs);
    let mut f = Vec::with_capacity(n);
    for x in hv {
        let nx = cx.cas.neg(x);
        f.push(cx.simp(nx)?);
    }
    if cx.form.prefers_implicit(&cx.cas, &vh, &c) {
        if cx.definite_somewhere(&vh)? {
            let a = cx.implicit(["A_Stokes", "V_hess", "C"], "As", false, &vh, &c);
            red.stokes_connection = Some(a);
            if let Some(i_loc) = red.locked_inertia.clone() {
                // I_loc V_hess⁻¹ = (V_hess⁻¹ I_loc)ᵀ, both being symmetric.
                let x = cx.implicit(
                    ["(I_loc V_hess⁻¹)ᵀ", "V_hess", "I_loc"],
                    "Re",
                    true,
                    &vh,
                    &i_loc,
                );
                let rt = x.transpose();
                red.reynolds_eigenvalues = Some(eigenvalues(cx, &rt)?);
                red.reynolds_tensor = Some(rt);
            }
        }
    } else {
        let det = vh.det(&mut cx.cas)?;
        if !cx.is_zero(det)? {
            let inv = vh.inverse(&mut cx.cas)?;
            red.stokes_connection = Some(inv.mul(&mut cx.cas, &c)?);
            if let Some(i_loc) = &red.locked_inertia {
                let rt = i_loc.mul(&mut cx.cas, &inv)?;
                red.reynolds_eigenvalues = Some(eigenvalues(cx, &rt)?);
                red.reynolds_tensor = Some(rt);
            }
        }
    }
    red.viscosity_tensor = Some(neg(&mut cx.cas, &vh)?);
    red.viscous_coupling = Some(c);
    red.reduced_rayleigh = Some(rr);
    red.body_force = Some(f);
    Ok(())
}

/// The constrained objects of non-empty `constraints`: the body one-forms,
/// the case of Table 1, and the kinematic connection (returned) or the
/// constrained fiber's basis, `A_nh` and `Ĩ⁻¹`.
fn constrained(
    cx: &mut Ctx<'_>,
    red: &mut Reduction,
    constraints: &[ExprId],
) -> Result<Option<Matrix>, ReduceError> {
    let (wg, wr) = body_one_forms(cx, constraints)?;
    let (k, n) = (constraints.len(), cx.group.dim());
    let rank = wg.rank(&mut cx.cas)?;
    if rank < k {
        return fail_at(
            "the constraints are dependent at the identity (or restrict the shape velocities alone)",
            dependent(cx, &wg)?,
            Some("drop the redundant constraint; shape velocities are inputs and cannot be constrained"),
        );
    }
    let mut kinematic: Option<Matrix> = None;
    if rank == n {
        let inv = wg.inverse(&mut cx.cas)?;
        kinematic = Some(inv.mul(&mut cx.cas, &wr)?);
        red.case = Case::PurelyKinematic;
    } else {
        constrained_fiber(cx, red, &wg, &wr)?;
    }
    red.constraint_group_form = Some(wg);
    red.constraint_shape_form = Some(wr);
    if let Some(kin) = &kinematic {
        red.nonholonomic_connection = Some(kin.clone());
    }
    Ok(kinematic)
}

/// The statements of dependent constraints: the first whose row of `ω_g`
/// adds nothing to the rows before it, then those before it.
fn dependent(
    cx: &mut Ctx<'_>,
    wg: &Matrix,
) -> Result<Vec<(crate::diag::Span, String)>, ReduceError> {
    let (k, n) = (wg.rows(), wg.cols());
    let mut later = k - 1;
    for i in 0..k {
        let rows: Vec<Vec<ExprId>> = (0..=i)
            .map(|r| (0..n).map(|j| wg.get(r, j)).collect())
            .collect();
        if Matrix::from_rows(rows).rank(&mut cx.cas)? <= i {
            later = i;
            break;
        }
    }
    let spans: Vec<_> = cx.model.constraints.iter().map(|c| c.span).collect();
    let mut at = vec![(
        spans[later],
        "this constraint adds nothing to those before it".to_string(),
    )];
    at.extend(
        spans[..later]
            .iter()
            .map(|&s| (s, "it depends on this one".to_string())),
    );
    Ok(at)
}

/// The constraints at the identity as body one-forms `ω_g ξ + ω_r ṙ`:
/// `(ω_g, ω_r)`, one row per constraint.
fn body_one_forms(
    cx: &mut Ctx<'_>,
    constraints: &[ExprId],
) -> Result<(Matrix, Matrix), ReduceError> {
    let (n, m_dim, vars) = (cx.group.dim(), cx.r.len(), cx.vars());
    let k = constraints.len();
    let mut wg = Vec::with_capacity(k * n);
    let mut wr = Vec::with_capacity(k * m_dim);
    for (i, &c) in constraints.iter().enumerate() {
        let at = || vec![(cx.model.constraints[i].span, "this constraint".to_string())];
        let zero = cx.cas.zero();
        let parts = cx.parts_at_identity(c)?;
        let split = match parts {
            Some(q) if q.h.entries().iter().all(|&x| x == zero) => Some((q.linear, q.rest)),
            Some(_) => None,
            None => {
                let cb = cx.at_identity(c)?;
                cx.cas.linear_coefficients(cb, &vars)?
            }
        };
        let Some((coef, rest)) = split else {
            return fail_at(
                "a constraint is not linear in the body velocities",
                at(),
                None,
            );
        };
        if !cx.is_zero(rest)? {
            return fail_at(
                "a constraint is not homogeneous in the body velocities",
                at(),
                None,
            );
        }
        wg.extend_from_slice(&coef[..n]);
        wr.extend_from_slice(&coef[n..]);
    }
    Ok((Matrix::new(k, n, wg), Matrix::new(k, m_dim, wr)))
}

/// Constraints that leave part of the group motion free: the basis `F` of
/// the constrained fiber (the nullspace of `ω_g`), `A_nh` and `Ĩ⁻¹` from
/// `ξ = M⁻¹([−ω_r; −Fᵀ B] ṙ + [0; 1] p)` with `M = [ω_g; Fᵀ I]`, and the
/// case of Table 1.
fn constrained_fiber(
    cx: &mut Ctx<'_>,
    red: &mut Reduction,
    wg: &Matrix,
    wr: &Matrix,
) -> Result<(), ReduceError> {
    let (k, n, m_dim) = (wg.rows(), cx.group.dim(), cx.r.len());
    let Some(i_loc) = red.locked_inertia.clone() else {
        let mut at: Vec<_> = cx
            .model
            .constraints
            .iter()
            .map(|c| (c.span, "and this one".to_string()))
            .collect();
        let (plural, verb) = if k == 1 { ("", "s") } else { ("s", "") };
        at[0].1 =
            format!("{k} constraint{plural} for {n} group velocities leave{verb} the motion free");
        return fail_at(
            "constraints that leave the group motion free need a Lagrangian",
            at,
            Some("add a `lagrangian = …`; without inertia only constraints that determine ξ (purely kinematic) are supported"),
        );
    };
    let basis = wg.regular_nullspace(&mut cx.cas)?;
    let s = basis.len();
    let mut fdata = vec![cx.cas.zero(); n * s];
    for (a, v) in basis.iter().enumerate() {
        for i in 0..n {
            fdata[i * s + a] = v.get(i, 0);
        }
    }
    let fmat = match cx.model.fibers.is_empty() {
        true => Matrix::new(n, s, fdata),
        false => declared_fiber(cx, wg, s)?,
    };
    let ft_i = fmat.transpose().mul(&mut cx.cas, &i_loc)?;
    let b = red.coupling.clone().expect("a Lagrangian gives B");
    let ft_b = fmat.transpose().mul(&mut cx.cas, &b)?;
    // M = [ω_g; Fᵀ I], ξ = M⁻¹([−ω_r; −Fᵀ B] ṙ + [0; 1] p).
    let mut mrows = Vec::new();
    for i in 0..k {
        mrows.push((0..n).map(|j| wg.get(i, j)).collect::<Vec<_>>());
    }
    for i in 0..s {
        mrows.push((0..n).map(|j| ft_i.get(i, j)).collect::<Vec<_>>());
    }
    let mm = Matrix::from_rows(mrows);
    let minv = mm.inverse(&mut cx.cas)?;
    let mut rrows = Vec::new();
    for i in 0..k {
        rrows.push((0..m_dim).map(|j| wr.get(i, j)).collect::<Vec<_>>());
    }
    for i in 0..s {
        rrows.push((0..m_dim).map(|j| ft_b.get(i, j)).collect::<Vec<_>>());
    }
    let a_nh = minv.mul(&mut cx.cas, &Matrix::from_rows(rrows))?;
    let mut prow = vec![vec![cx.cas.zero(); s]; n];
    let one = cx.cas.one();
    for a in 0..s {
        prow[k + a][a] = one;
    }
    let inv_t = minv.mul(&mut cx.cas, &Matrix::from_rows(prow))?;
    // Table 1: horizontal symmetries when ω_g A_mech = ω_r.
    let a_mech = red
        .mechanical_connection
        .clone()
        .expect("a Lagrangian gives A");
    let wa = wg.mul(&mut cx.cas, &a_mech)?;
    let mut diffs = Vec::with_capacity(wa.entries().len());
    for (x, y) in wa.entries().to_vec().iter().zip(wr.entries().to_vec()) {
        diffs.push(cx.cas.sub(*x, y));
    }
    let horizontal = match a_mech
        .entries()
        .iter()
        .any(|&e| cx.implicits.uses(&cx.cas, e))
    {
        // An implicit A_mech: the identity is tested at sample shapes.
        true => cx.vanishes_at_samples(&diffs),
        false => {
            let mut all = true;
            for d in diffs {
                if !cx.is_zero(d)? {
                    all = false;
                    break;
                }
            }
            all
        }
    };
    red.case = if horizontal {
        Case::HorizontalSymmetries
    } else {
        Case::GeneralPrincipalBundle
    };
    red.constraint_basis = Some(fmat);
    red.nonholonomic_connection = Some(a_nh);
    red.momentum_inverse = Some(inv_t);
    Ok(())
}

/// The model's declared fiber basis (columns), checked: `s` vectors, each
/// in the kernel of `ω_g`, independent.
fn declared_fiber(cx: &mut Ctx<'_>, wg: &Matrix, s: usize) -> Result<Matrix, ReduceError> {
    let fibers = &cx.model.fibers;
    let (k, n) = (wg.rows(), wg.cols());
    let all = |what: &str| -> Vec<(crate::diag::Span, String)> {
        fibers.iter().map(|f| (f.span, what.to_string())).collect()
    };
    if fibers.len() != s {
        return fail_at(
            format!(
                "the constraints leave a fiber of dimension {s} ({n} group velocities, {k} constraints), and {} fiber vector{} declared",
                fibers.len(),
                if fibers.len() == 1 { " is" } else { "s are" }
            ),
            all("a declared fiber vector"),
            Some("declare one `fiber` vector per dimension of the kernel of the constraints, or none"),
        );
    }
    for f in fibers {
        for i in 0..k {
            let terms: Vec<ExprId> = (0..n)
                .map(|j| cx.cas.mul2(wg.get(i, j), f.components[j]))
                .collect();
            let r = cx.cas.add(&terms);
            if !cx.is_zero(r)? {
                let r = cx.simp(r)?;
                return fail_at(
                    format!(
                        "a declared fiber vector is not in the kernel of constraint {}: ω_g f = {} there",
                        i + 1,
                        cx.cas.to_text(r)
                    ),
                    vec![
                        (f.span, "this vector".to_string()),
                        (cx.model.constraints[i].span, "this constraint".to_string()),
                    ],
                    Some("a fiber vector is a body velocity that satisfies every constraint"),
                );
            }
        }
    }
    let data = (0..n)
        .flat_map(|i| fibers.iter().map(move |f| f.components[i]))
        .collect();
    let fmat = Matrix::new(n, s, data);
    if fmat.rank(&mut cx.cas)? < s {
        return fail_at(
            "the declared fiber vectors are dependent",
            all("a declared fiber vector"),
            Some("declare independent vectors: a basis of the kernel of the constraints"),
        );
    }
    Ok(fmat)
}

/// `DA` of every connection present, with two shape coordinates or more.
fn curvatures(
    cx: &mut Ctx<'_>,
    red: &mut Reduction,
    inertia_inv: Option<&InertiaInverse>,
) -> Result<(), ReduceError> {
    let m_dim = cx.r.len();
    let conns = [
        (Connection::Mechanical, red.mechanical_connection.clone()),
        (Connection::Stokes, red.stokes_connection.clone()),
        (
            Connection::Nonholonomic,
            red.nonholonomic_connection.clone(),
        ),
    ];
    for (name, conn) in conns {
        if let Some(a) = conn {
            if m_dim >= 2 {
                let c = match (name, &red.locked_inertia, inertia_inv, &red.coupling) {
                    (
                        Connection::Mechanical,
                        Some(i),
                        Some(InertiaInverse::Closed(inv)),
                        Some(b),
                    ) => mechanical_curvature(cx, i, inv, b, &a)?,
                    _ => curvature(cx, &a)?,
                };
                red.curvature.insert(name, c);
            }
        }
    }
    Ok(())
}

impl Reduction {
    /// Every expression a report shows.
    pub fn expressions(&self) -> Vec<ExprId> {
        let mut out = Vec::new();
        let mats = [
            &self.locked_inertia,
            &self.coupling,
            &self.shape_metric,
            &self.reduced_shape_metric,
            &self.mechanical_connection,
            &self.viscosity_tensor,
            &self.viscous_coupling,
            &self.stokes_connection,
            &self.reynolds_tensor,
            &self.constraint_group_form,
            &self.constraint_shape_form,
            &self.constraint_basis,
            &self.nonholonomic_connection,
            &self.momentum_inverse,
        ];
        for m in mats.into_iter().flatten().chain(self.metric.values()) {
            out.extend_from_slice(m.entries());
        }
        for v in [
            &self.body_momentum,
            &self.spatial_momentum,
            &self.body_force,
        ]
        .into_iter()
        .flatten()
        {
            out.extend_from_slice(v);
        }
        out.extend(self.reduced_lagrangian);
        out.extend(self.reduced_rayleigh);
        out.extend(self.potential);
        if let Some(Eigenvalues::Symbolic(v)) = &self.reynolds_eigenvalues {
            out.extend_from_slice(v);
        }
        for c in self.curvature.values() {
            for (_, v) in c {
                out.extend_from_slice(v);
            }
        }
        out.extend_from_slice(&self.equations.rhs);
        out.extend_from_slice(&self.equations.xi);
        out
    }

    /// Derives what a report shows beyond the reduction itself: the shape
    /// metrics ([`Reduction::complete_metrics_with`]; those along an
    /// implicit connection only with `implicit_metrics`) and the
    /// constrained fiber's singular set. [`reduce_with`] is
    /// [`reduce_unpresented_with`], this, then [`Reduction::present`];
    /// `routh derive` evaluates at its `--at` point between the last two,
    /// so what prints as a number is never presented.
    pub fn prepare_report(
        &mut self,
        model: &Model,
        implicit_metrics: bool,
    ) -> Result<(), ReduceError> {
        self.complete_metrics_with(implicit_metrics)?;
        if let Some(wg) = self.constraint_group_form.clone() {
            // A search that outgrows its budget leaves the set unreported.
            let f = self.constraint_basis.clone();
            self.singularities =
                super::singular::singularities(&mut self.cas, model, &wg, f.as_ref()).ok();
        }
        Ok(())
    }

    /// Computes the compact form ([`Cas::present`]) of every expression a
    /// report shows that is not shown yet (as a number, say).
    pub fn present(&mut self) -> Result<(), ReduceError> {
        for e in self.expressions() {
            if !self.shown.contains_key(&e) {
                // A form too large to rework is shown canonical.
                let p = match self.cas.present(e) {
                    Err(CasError::TooLarge(_)) => e,
                    p => p?,
                };
                self.shown.insert(e, p);
            }
        }
        Ok(())
    }

    /// Evaluates every object at a point of shape space: each expression
    /// that depends on the shape and the parameters alone is shown as its
    /// number (implicit objects solved there); the others (in velocities,
    /// momenta, inputs) keep their form. `point` sets shape coordinates
    /// (unset ones are 0) and parameters (unset ones keep their defaults);
    /// returns every shape coordinate's and parameter's value, in the
    /// model's order.
    pub fn evaluate_at(
        &mut self,
        model: &Model,
        point: &[(String, f64)],
    ) -> Result<Vec<(String, f64)>, String> {
        for (name, v) in point {
            let known = model.shape_coords.iter().any(|c| c == name)
                || model.params.iter().any(|p| p.name == *name);
            if !known {
                return Err(format!(
                    "`{name}` is neither a shape coordinate nor a parameter of {}",
                    model.name
                ));
            }
            if !v.is_finite() {
                return Err(format!("`{name}` = {v} is not a finite number"));
            }
        }
        let given = |n: &str| point.iter().rev().find(|(k, _)| k == n).map(|(_, v)| *v);
        let mut values: Vec<(String, f64)> = Vec::new();
        for c in &model.shape_coords {
            values.push((c.clone(), given(c).unwrap_or(0.0)));
        }
        for p in &model.params {
            values.push((p.name.clone(), given(&p.name).unwrap_or(p.default)));
        }
        let env = |s: &Symbol| {
            (s.primes == 0)
                .then(|| values.iter().find(|(n, _)| **n == *s.name).map(|(_, v)| *v))
                .flatten()
        };
        let unknowns = self.implicits.solve_where_defined(&self.cas, &env);
        let env = |s: &Symbol| unknowns.get(s).copied().or_else(|| env(s));
        for e in self.expressions() {
            if let Ok(v) = self.cas.eval(e, &env) {
                let shown = self.cas.symbol(Symbol::new(&number_text(v), 0));
                self.shown.insert(e, shown);
            }
        }
        Ok(values)
    }

    /// Whether an expression is shown as a number ([`Reduction::evaluate_at`]).
    pub fn shown_number(&self, e: ExprId) -> Option<f64> {
        let shown = *self.shown.get(&e)?;
        self.cas.arena().as_symbol(shown)?.name.parse().ok()
    }

    /// The compact text of an expression.
    pub fn text(&self, e: ExprId) -> String {
        self.cas.to_text(self.shown.get(&e).copied().unwrap_or(e))
    }

    /// The compact LaTeX of an expression.
    pub fn latex(&self, e: ExprId) -> String {
        self.cas.to_latex(self.shown.get(&e).copied().unwrap_or(e))
    }
}

/// A number with ten significant digits, as short as it prints.
fn number_text(v: f64) -> String {
    let rounded: f64 = format!("{v:.9e}").parse().unwrap_or(v);
    match rounded.abs() {
        0.0 => "0".to_string(),
        a if (1e-4..1e10).contains(&a) => format!("{rounded}"),
        _ => format!("{rounded:e}"),
    }
}

/// Eigenvalues in closed form for triangular and 2×2 matrices, numerically
/// at the defaults and `r = 0` otherwise.
fn eigenvalues(cx: &mut Ctx<'_>, m: &Matrix) -> Result<Eigenvalues, ReduceError> {
    let n = m.rows();
    let zero = cx.cas.zero();
    let implicit = m.entries().iter().any(|&e| cx.implicits.uses(&cx.cas, e));
    let upper = !implicit && (0..n).all(|i| (0..i).all(|j| m.get(i, j) == zero));
    let lower = (0..n).all(|i| (i + 1..n).all(|j| m.get(i, j) == zero));
    if upper || lower {
        return Ok(Eigenvalues::Symbolic((0..n).map(|i| m.get(i, i)).collect()));
    }
    if n == 2 && !implicit {
        // (tr ± sqrt(tr² − 4 det)) / 2
        let tr = cx.cas.add2(m.get(0, 0), m.get(1, 1));
        let det = m.det(&mut cx.cas)?;
        let tr2 = cx.cas.powi(tr, 2);
        let four = cx.cas.int(4);
        let fd = cx.cas.mul2(four, det);
        let disc = cx.cas.sub(tr2, fd);
        let disc = cx.simp(disc)?;
        let root = cx.cas.sqrt(disc);
        let half = cx.cas.rational(1, 2);
        let mut out = Vec::new();
        for sign in [-1, 1] {
            let sg = cx.cas.int(sign);
            let sr = cx.cas.mul2(sg, root);
            let s = cx.cas.add2(tr, sr);
            let e = cx.cas.mul2(half, s);
            out.push(cx.simp(e)?);
        }
        return Ok(Eigenvalues::Symbolic(out));
    }
    let model = cx.model;
    let at: Vec<(String, f64)> = model
        .shape_coords
        .iter()
        .map(|c| (c.clone(), 0.0))
        .collect();
    let env = |s: &Symbol| {
        model
            .params
            .iter()
            .find(|p| *p.name == *s.name && s.primes == 0)
            .map(|p| p.default)
            .or_else(|| {
                at.iter()
                    .find(|(c, _)| **c == *s.name && s.primes == 0)
                    .map(|(_, v)| *v)
            })
    };
    let unknowns = cx
        .implicits
        .solve(&cx.cas, m.entries(), &env)
        .map_err(|e| ReduceError {
            message: format!("cannot evaluate the Reynolds tensor at the defaults: {e}"),
            hint: None,
            at: Vec::new(),
        })?;
    let env = |s: &Symbol| unknowns.get(s).copied().or_else(|| env(s));
    let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            a[(i, j)] = cx.cas.eval(m.get(i, j), &env).map_err(|e| ReduceError {
                message: format!("cannot evaluate the Reynolds tensor at the defaults: {e:?}"),
                hint: None,
                at: Vec::new(),
            })?;
        }
    }
    let mut values: Vec<(f64, f64)> = a
        .complex_eigenvalues()
        .iter()
        .map(|z| (z.re, z.im))
        .collect();
    values.sort_by(|x, y| x.partial_cmp(y).unwrap_or(std::cmp::Ordering::Equal));
    Ok(Eigenvalues::Numeric { at, values })
}

/// The curvature of `A = I⁻¹ B` without differentiating the quotient:
/// `∂_i A_j = I⁻¹ (∂_i B_j − (∂_i I) A_j)`, so
/// `DA(∂_i, ∂_j) = I⁻¹ (∂_i B_j − ∂_j B_i − (∂_i I) A_j + (∂_j I) A_i) − [A_i, A_j]`;
/// `I` and `B` are polynomial in sines and cosines, so their derivatives
/// are cheap, and each entry is normalised once.
fn mechanical_curvature(
    cx: &mut Ctx<'_>,
    i_loc: &Matrix,
    inv: &Matrix,
    b: &Matrix,
    a: &Matrix,
) -> Result<Curvature, ReduceError> {
    // With d = det I, adj = d I⁻¹ and P = adj B (polynomial), A = P / d and
    // DA(∂_i, ∂_j) = (adj w − [P_i, P_j]) / d², where
    // w = d (∂_i B_j − ∂_j B_i) − (∂_i I) P_j + (∂_j I) P_i:
    // every numerator is a trigonometric polynomial.
    let n = a.rows();
    let m = a.cols();
    let d = i_loc.det(&mut cx.cas)?;
    let adj = inv.scale(&mut cx.cas, d)?;
    let mut pm = Vec::with_capacity(n * m);
    for k in 0..n {
        for j in 0..m {
            let t: Vec<ExprId> = (0..n)
                .map(|l| cx.cas.mul2(adj.get(k, l), b.get(l, j)))
                .collect();
            let e = cx.cas.add(&t);
            pm.push(cx.simp(e)?);
        }
    }
    let p = Matrix::new(n, m, pm);
    let d_i: Vec<Matrix> = (0..m)
        .map(|k| {
            let rk = cx.r[k].clone();
            let data = i_loc
                .entries()
                .iter()
                .map(|&e| cx.cas.diff(e, &rk))
                .collect();
            Matrix::new(n, n, data)
        })
        .collect();
    let d2 = cx.cas.powi(d, 2);
    let mut out = Vec::new();
    for i in 0..m {
        for j in i + 1..m {
            let (ri, rj) = (cx.r[i].clone(), cx.r[j].clone());
            let mut w = Vec::with_capacity(n);
            for k in 0..n {
                let db = cx.cas.diff(b.get(k, j), &ri);
                let db2 = cx.cas.diff(b.get(k, i), &rj);
                let curl = cx.cas.sub(db, db2);
                let mut t = vec![cx.cas.mul2(d, curl)];
                for l in 0..n {
                    let x = cx.cas.mul2(d_i[i].get(k, l), p.get(l, j));
                    t.push(cx.cas.neg(x));
                    t.push(cx.cas.mul2(d_i[j].get(k, l), p.get(l, i)));
                }
                let e = cx.cas.add(&t);
                w.push(cx.simp(e)?);
            }
            let pi = p.column_entries(i);
            let pj = p.column_entries(j);
            let br = cx.group.bracket(&mut cx.cas, &pi, &pj);
            let mut da = Vec::with_capacity(n);
            for k in 0..n {
                let mut t: Vec<ExprId> = (0..n).map(|l| cx.cas.mul2(adj.get(k, l), w[l])).collect();
                t.push(cx.cas.neg(br[k]));
                let num = cx.cas.add(&t);
                let num = cx.simp(num)?;
                let e = cx.cas.div(num, d2);
                da.push(cx.simp(e)?);
            }
            out.push(((i, j), da));
        }
    }
    Ok(out)
}

impl Reduction {
    /// Computes the shape metrics ([`Reduction::metric`]) and an implicit
    /// connection's reduced shape metric, once.
    pub fn complete_metrics(&mut self) -> Result<(), ReduceError> {
        self.complete_metrics_with(true)
    }

    /// [`Reduction::complete_metrics`], with the metrics along implicit
    /// connections built from large objects only if `implicit`: their
    /// entries are expressions in the connection's unknowns as long as
    /// those objects ([`super::implicit::READABLE_METRIC_SIZE`]), which
    /// the text and LaTeX reports then show by their definition.
    pub fn complete_metrics_with(&mut self, implicit: bool) -> Result<(), ReduceError> {
        if !self.metrics_pending {
            return Ok(());
        }
        let mut cas = std::mem::take(&mut self.cas);
        let metrics = self.metrics_where(&mut cas, implicit);
        self.cas = cas;
        for (which, m) in metrics? {
            self.metric.insert(which, m);
        }
        if self.reduced_shape_metric.is_none() {
            self.reduced_shape_metric = self.metric.get(&Connection::Mechanical).cloned();
        }
        let missing = |which: Connection| match which {
            Connection::Mechanical => {
                self.mechanical_connection.is_some() && self.reduced_shape_metric.is_none()
            }
            _ => {
                self.connection(which).is_some()
                    && self.metric_hessian(which).is_some()
                    && !self.metric.contains_key(&which)
            }
        };
        self.metrics_pending = [
            Connection::Mechanical,
            Connection::Stokes,
            Connection::Nonholonomic,
        ]
        .into_iter()
        .any(missing);
        Ok(())
    }

    /// The shape metric along each connection, in `cas` (this reduction's
    /// workspace or a copy of it): [`Reduction::metric`] once completed,
    /// else computed there.
    pub fn metrics_in(&self, cas: &mut Cas) -> Result<BTreeMap<Connection, Matrix>, ReduceError> {
        self.metrics_where(cas, true)
    }

    /// The expression nodes of what the shape metric along `which` is
    /// built from: `m` and `B` for the mechanical connection, the Hessian
    /// for the others.
    fn metric_inputs_size(&self, cas: &Cas, which: Connection) -> usize {
        use super::implicit::size;
        match which {
            Connection::Mechanical => {
                self.shape_metric.as_ref().map_or(0, |m| size(cas, m))
                    + self.coupling.as_ref().map_or(0, |b| size(cas, b))
            }
            _ => self.metric_hessian(which).map_or(0, |(h, _)| size(cas, h)),
        }
    }

    /// [`Reduction::metrics_in`], along implicit connections only if
    /// `implicit` or built from small objects
    /// ([`super::implicit::READABLE_METRIC_SIZE`]).
    fn metrics_where(
        &self,
        cas: &mut Cas,
        implicit: bool,
    ) -> Result<BTreeMap<Connection, Matrix>, ReduceError> {
        if !self.metrics_pending {
            return Ok(self.metric.clone());
        }
        // (`cas` may be this reduction's own workspace, taken out of it.)
        let wanted_of = |which: Connection| {
            implicit
                || self
                    .connection(which)
                    .and_then(|a| self.implicits.block_of(cas, a))
                    .is_none()
                || self.metric_inputs_size(cas, which) <= super::implicit::READABLE_METRIC_SIZE
        };
        let wanted: std::collections::BTreeSet<Connection> = [
            Connection::Mechanical,
            Connection::Stokes,
            Connection::Nonholonomic,
        ]
        .into_iter()
        .filter(|&w| wanted_of(w))
        .collect();
        let mut out = BTreeMap::new();
        let rsm = match (&self.reduced_shape_metric, &self.mechanical_connection) {
            (Some(rsm), _) => Some(rsm.clone()),
            (None, Some(_)) if !wanted.contains(&Connection::Mechanical) => None,
            (None, Some(a)) => {
                // m − Bᵀ A, in A's unknowns: the upper triangle, mirrored
                // (the matrix is symmetric once A solves I_loc A = B, so
                // entry (i, j)'s expression is entry (j, i)'s value too).
                let (ms, b) = (
                    self.shape_metric.as_ref().expect("with the connection"),
                    self.coupling.as_ref().expect("with the connection"),
                );
                let (n, m) = (a.rows(), a.cols());
                let zero = cas.int(0);
                let mut data = vec![zero; m * m];
                for i in 0..m {
                    for j in i..m {
                        let mut terms = vec![ms.get(i, j)];
                        for k in 0..n {
                            let p = cas.mul2(b.get(k, i), a.get(k, j));
                            terms.push(cas.neg(p));
                        }
                        let e = cas.add(&terms);
                        let e = cas.simplify(e)?;
                        data[i * m + j] = e;
                        data[j * m + i] = e;
                    }
                }
                Some(Matrix::new(m, m, data))
            }
            (None, None) => None,
        };
        if let Some(rsm) = rsm {
            out.insert(Connection::Mechanical, rsm);
        }
        for which in [Connection::Stokes, Connection::Nonholonomic] {
            if let Some(m) = self.metric.get(&which) {
                out.insert(which, m.clone());
                continue;
            }
            if !wanted.contains(&which) {
                continue;
            }
            if let (Some(a), Some((h, stationary))) =
                (self.connection(which), self.metric_hessian(which))
            {
                out.insert(which, pulled_back(cas, h, a, stationary)?);
            }
        }
        Ok(out)
    }
}

/// `Jᵀ H J` with `J = [−A; I]`, for the Hessian `H` over `(ξ, ṙ)`: the
/// upper triangle computed, the lower mirrored. With `stationary`, `A`
/// solves `H_ξξ A = H_ξr` (the Stokes connection), and `Jᵀ H J` is the
/// Schur complement `H_rr − H_ξrᵀ A`, shorter when `A` is implicit.
fn pulled_back(
    cas: &mut Cas,
    h: &Matrix,
    a: &Matrix,
    stationary: bool,
) -> Result<Matrix, ReduceError> {
    let (n, m) = (a.rows(), a.cols());
    let zero = cas.int(0);
    let mut data = vec![zero; m * m];
    for i in 0..m {
        for j in i..m {
            let mut t = vec![h.get(n + i, n + j)];
            for k in 0..n {
                let p = cas.mul2(h.get(k, n + i), a.get(k, j));
                t.push(cas.neg(p));
                if !stationary {
                    let p = cas.mul2(a.get(k, i), h.get(k, n + j));
                    t.push(cas.neg(p));
                    for l in 0..n {
                        t.push(cas.mul(&[a.get(k, i), h.get(k, l), a.get(l, j)]));
                    }
                }
            }
            let e = cas.add(&t);
            let e = cas.simplify(e)?;
            data[i * m + j] = e;
            data[j * m + i] = e;
        }
    }
    Ok(Matrix::new(m, m, data))
}

/// `DA(∂_i, ∂_j) = ∂A_j/∂r^i − ∂A_i/∂r^j − [A_i, A_j]` (an implicit
/// connection's derivatives are implicit too).
fn curvature(cx: &mut Ctx<'_>, a: &Matrix) -> Result<Curvature, ReduceError> {
    let m = a.cols();
    let mut out = Vec::new();
    for i in 0..m {
        for j in i + 1..m {
            let ai = a.column_entries(i);
            let aj = a.column_entries(j);
            let br = cx.group.bracket(&mut cx.cas, &ai, &aj);
            let ri = cx.r[i].clone();
            let rj = cx.r[j].clone();
            let mut v = Vec::with_capacity(a.rows());
            for k in 0..a.rows() {
                let d1 = cx.implicits.diff(&mut cx.cas, aj[k], &ri)?;
                let d2 = cx.implicits.diff(&mut cx.cas, ai[k], &rj)?;
                let s = cx.cas.sub(d1, d2);
                let s = cx.cas.sub(s, br[k]);
                v.push(cx.simp(s)?);
            }
            out.push(((i, j), v));
        }
    }
    Ok(out)
}

/// Copies an expression from one workspace into another.
pub fn copy_expr(from: &Cas, to: &mut Cas, e: ExprId) -> ExprId {
    use crate::cas::Node;
    let mut memo: rustc_hash::FxHashMap<ExprId, ExprId> = rustc_hash::FxHashMap::default();
    let mut stack = vec![e];
    while let Some(&top) = stack.last() {
        if memo.contains_key(&top) {
            stack.pop();
            continue;
        }
        let kids = from.children(top);
        let pending: Vec<ExprId> = kids
            .iter()
            .copied()
            .filter(|k| !memo.contains_key(k))
            .collect();
        if !pending.is_empty() {
            stack.extend(pending);
            continue;
        }
        let out = match from.node(top).clone() {
            Node::Num(q) => to.num(q),
            Node::Pi => to.pi(),
            Node::Sym(s) => to.symbol(s),
            Node::Add(ts) => {
                let ys: Vec<ExprId> = ts.iter().map(|t| memo[t]).collect();
                to.add(&ys)
            }
            Node::Mul(fs) => {
                let ys: Vec<ExprId> = fs.iter().map(|t| memo[t]).collect();
                to.mul(&ys)
            }
            Node::Pow(b, x) => to.pow(memo[&b], memo[&x]),
            Node::Func(f, a) => to.func(f, memo[&a]),
        };
        memo.insert(top, out);
        stack.pop();
    }
    memo[&e]
}

/// `r''` of the torque-driven shape coordinates (unconstrained models with
/// inertia; acceleration-driven coordinates may be mixed in).
fn torque_accelerations(
    cx: &mut Ctx<'_>,
    red: &mut Reduction,
    momenta: &[Symbol],
    xi_map: &[(ExprId, ExprId)],
    pdot: &[ExprId],
    second: &[(usize, Symbol, Option<ExprId>)],
    torque: &[(usize, ExprId)],
) -> Result<Vec<(usize, ExprId)>, ReduceError> {
    let model = cx.model;
    // The torque drives' statements, where these errors point.
    let torque_at: Vec<(crate::diag::Span, String)> = model
        .drives
        .iter()
        .filter(|d| d.mode == DriveMode::Torque)
        .filter_map(|d| d.span)
        .map(|s| (s, "a torque drive".to_string()))
        .collect();
    let Some(l) = red.reduced_lagrangian else {
        return fail_at(
            "a torque drive needs inertia: the model has no Lagrangian",
            torque_at,
            Some("drive the shape by velocity"),
        );
    };
    if red.constraint_group_form.is_some() {
        let mut at = torque_at;
        at.extend(
            model
                .constraints
                .iter()
                .map(|c| (c.span, "a constraint".to_string())),
        );
        return fail_at(
            "torque drives of constrained models are not supported: their shape equations carry the constraint multipliers",
            at,
            Some("drive the shape by velocity or acceleration"),
        );
    }
    if xi_map.iter().any(|&(_, e)| cx.implicits.uses(&cx.cas, e)) {
        return fail_at(
            "torque drives need the connection in closed form, and this model's is implicit (its closed form would be too large)",
            torque_at,
            Some("drive the shape by velocity or acceleration"),
        );
    }
    let m_dim = cx.r.len();
    let known: Vec<usize> = second
        .iter()
        .filter(|s| s.2.is_some())
        .map(|s| s.0)
        .collect();
    if let Some(d) = model.drives.iter().find(|d| d.mode == DriveMode::Velocity) {
        let mut at: Vec<_> = d
            .span
            .map(|s| (s, "driven by velocity".to_string()))
            .into_iter()
            .collect();
        at.extend(torque_at);
        return fail_at(
            format!(
                "`{}` is driven by velocity while another shape coordinate is driven by torque; the torque equation needs its acceleration",
                d.coordinate
            ),
            at,
            Some("drive it by acceleration instead"),
        );
    }
    // π_j = ∂l/∂r'_j at ξ(p, r, r').
    let mut pi = Vec::with_capacity(m_dim);
    let mut dl_dr = Vec::with_capacity(m_dim);
    let mut dr_drd = Vec::with_capacity(m_dim);
    for j in 0..m_dim {
        let d = cx.cas.diff(l, &cx.rdot[j].clone());
        pi.push(cx.cas.subst(d, xi_map));
        let dr = cx.cas.diff(l, &cx.r[j].clone());
        dl_dr.push(cx.cas.subst(dr, xi_map));
        let f = match red.reduced_rayleigh {
            Some(rr) => {
                let d = cx.cas.diff(rr, &cx.rdot[j].clone());
                cx.cas.subst(d, xi_map)
            }
            None => cx.cas.zero(),
        };
        dr_drd.push(f);
    }
    let rds: Vec<ExprId> = cx.rdot.clone().iter().map(|s| cx.sym(s)).collect();
    // Rows of the torque-driven coordinates: M r''_T = b.
    let tidx: Vec<usize> = torque.iter().map(|t| t.0).collect();
    let mut mrows = Vec::new();
    let mut b = Vec::new();
    for &(j, tau) in torque {
        let mut known_terms = Vec::new();
        for k in 0..m_dim {
            let d = cx.cas.diff(pi[j], &cx.r[k].clone());
            known_terms.push(cx.cas.mul2(d, rds[k]));
        }
        for (a, p) in momenta.iter().enumerate() {
            let d = cx.cas.diff(pi[j], p);
            known_terms.push(cx.cas.mul2(d, pdot[a]));
        }
        let mut row = Vec::new();
        for k in 0..m_dim {
            let c = cx.cas.diff(pi[j], &cx.rdot[k].clone());
            let c = cx.simp(c)?;
            if tidx.contains(&k) {
                row.push(c);
            } else if known.contains(&k) {
                let acc = second
                    .iter()
                    .find(|s| s.0 == k)
                    .and_then(|s| s.2)
                    .expect("known");
                known_terms.push(cx.cas.mul2(c, acc));
            }
        }
        mrows.push(row);
        let known_sum = cx.cas.add(&known_terms);
        let rhs = cx.cas.add(&[tau, dl_dr[j]]);
        let rhs = cx.cas.sub(rhs, dr_drd[j]);
        b.push(cx.cas.sub(rhs, known_sum));
    }
    let mm = Matrix::from_rows(mrows);
    let inv =
        match mm.inverse(&mut cx.cas) {
            Ok(i) => i,
            Err(CasError::Singular) => return fail_at(
                "the shape's inertia is singular: a torque-driven coordinate carries no inertia",
                torque_at,
                None,
            ),
            Err(e) => return Err(e.into()),
        };
    let acc = mat_vec(&mut cx.cas, &inv, &b);
    Ok(tidx.into_iter().zip(acc).collect())
}

/// What the drives make of the shape: the free inputs, the value of each
/// velocity-driven `r'`, the rate of each shape coordinate, the shape
/// velocities in the state (with their rates where known), and the torques.
struct Drives {
    inputs: Vec<Symbol>,
    /// `r' → value` for velocity drives.
    rdot_value: Vec<(ExprId, ExprId)>,
    /// `ṙ` of each shape coordinate.
    shape_rhs: Vec<ExprId>,
    /// Shape velocities in the state, with their rates (torque-driven ones
    /// are filled in from the shape equation).
    second: Vec<(usize, Symbol, Option<ExprId>)>,
    /// The torque of each torque-driven coordinate.
    torque: Vec<(usize, ExprId)>,
}

/// Inputs and shape velocity expressions of `cx`'s model's drives.
fn drives(cx: &mut Ctx<'_>) -> Drives {
    let model = cx.model;
    let mut inputs = Vec::new();
    let mut rdot_value: Vec<(ExprId, ExprId)> = Vec::new();
    let mut shape_rhs: Vec<ExprId> = Vec::new();
    let mut second: Vec<(usize, Symbol, Option<ExprId>)> = Vec::new();
    let mut torque: Vec<(usize, ExprId)> = Vec::new();
    for (i, d) in model.drives.iter().enumerate() {
        let law = d.law;
        let input = |name: String| Symbol::new(&fresh(model, name), 0);
        let rd = cx.sym(&cx.rdot[i].clone());
        match d.mode {
            DriveMode::Velocity => {
                let v = match law {
                    Some(l) => l,
                    None => {
                        let u = input(format!("u_{}", d.coordinate));
                        inputs.push(u.clone());
                        cx.cas.symbol(u)
                    }
                };
                rdot_value.push((rd, v));
                shape_rhs.push(v);
            }
            DriveMode::Acceleration => {
                let v = match law {
                    Some(l) => l,
                    None => {
                        let u = input(format!("u_{}", d.coordinate));
                        inputs.push(u.clone());
                        cx.cas.symbol(u)
                    }
                };
                shape_rhs.push(rd);
                second.push((i, cx.rdot[i].clone(), Some(v)));
            }
            DriveMode::Torque => {
                let v = match law {
                    Some(l) => l,
                    None => {
                        let u = input(format!("tau_{}", d.coordinate));
                        inputs.push(u.clone());
                        cx.cas.symbol(u)
                    }
                };
                shape_rhs.push(rd);
                second.push((i, cx.rdot[i].clone(), None));
                torque.push((i, v));
            }
        }
    }
    Drives {
        inputs,
        rdot_value,
        shape_rhs,
        second,
        torque,
    }
}

/// `ξ = −A ṙ + M p`: the horizontal part through a connection `A` and the
/// part the momenta `p` carry through `M`.
fn connection_and_momentum(
    cx: &mut Ctx<'_>,
    a: &Matrix,
    m: &Matrix,
    rds: &[ExprId],
    ps: &[ExprId],
) -> Vec<ExprId> {
    let ar = mat_vec(&mut cx.cas, a, rds);
    let mp = mat_vec(&mut cx.cas, m, ps);
    ar.iter()
        .zip(&mp)
        .map(|(&a, &b)| {
            let na = cx.cas.neg(a);
            cx.cas.add2(na, b)
        })
        .collect()
}

/// The nonholonomic momentum equation (thesis Eq. 126): one momentum per
/// direction of the constrained fiber, `ξ = −A_nh ṙ + Ĩ⁻¹ p`, and
/// `ṗ_α = ⟨μ, [ξ, f_α] + (∂f_α/∂r) ṙ⟩ + ⟨F, f_α⟩` with `μ = ∂l/∂ξ`.
fn nonholonomic_motion(
    cx: &mut Ctx<'_>,
    red: &Reduction,
    a_nh: &Matrix,
    inv_t: &Matrix,
    xs: &[ExprId],
    rds: &[ExprId],
) -> Motion {
    let (model, n) = (cx.model, cx.group.dim());
    let s = inv_t.cols();
    let momenta: Vec<Symbol> = (1..=s)
        .map(|a| Symbol::new(&fresh(model, format!("p_{a}")), 0))
        .collect();
    let ps: Vec<ExprId> = momenta.iter().map(|p| cx.cas.symbol(p.clone())).collect();
    let xi_e = connection_and_momentum(cx, a_nh, inv_t, rds, &ps);
    // ṗ_α = ⟨μ, [ξ, f_α] + (∂f_α/∂r) ṙ⟩ + ⟨F, f_α⟩ with μ = ∂l/∂ξ.
    let mu = red
        .body_momentum
        .clone()
        .expect("constraints with a Lagrangian");
    let fmat = red.constraint_basis.clone().expect("a basis");
    let mut pd = Vec::with_capacity(s);
    for a in 0..s {
        let f = fmat.column_entries(a);
        let br = cx.group.bracket(&mut cx.cas, xs, &f);
        let mut terms = Vec::new();
        for k in 0..n {
            let mut dfk = Vec::new();
            for (j, rj) in cx.r.clone().iter().enumerate() {
                let d = cx.cas.diff(f[k], rj);
                dfk.push(cx.cas.mul2(d, rds[j]));
            }
            let dsum = cx.cas.add(&dfk);
            let w = cx.cas.add2(br[k], dsum);
            terms.push(cx.cas.mul2(mu[k], w));
            if let Some(force) = &red.body_force {
                terms.push(cx.cas.mul2(force[k], f[k]));
            }
        }
        pd.push(cx.cas.add(&terms));
    }
    (momenta, xi_e, pd)
}

/// Unconstrained motion with a Lagrangian: `ξ = −A_mech ṙ + I_loc⁻¹ p` and
/// `ṗ = ad*_ξ p + F` (`I_loc⁻¹ p` implicit where `A_mech` is).
fn mechanical_motion(
    cx: &mut Ctx<'_>,
    red: &Reduction,
    a: &Matrix,
    inv: &InertiaInverse,
    xs: &[ExprId],
    rds: &[ExprId],
) -> Motion {
    let model = cx.model;
    let momenta: Vec<Symbol> = model
        .group_coords
        .iter()
        .map(|c| Symbol::new(&fresh(model, format!("p_{c}")), 0))
        .collect();
    let ps: Vec<ExprId> = momenta.iter().map(|p| cx.cas.symbol(p.clone())).collect();
    let ar = mat_vec(&mut cx.cas, a, rds);
    let mp = match inv {
        InertiaInverse::Closed(inv) => mat_vec(&mut cx.cas, inv, &ps),
        InertiaInverse::Implicit => {
            let (i_loc, n) = (red.locked_inertia.clone().expect("a Lagrangian"), ps.len());
            let prefix = fresh_prefix(model, "W");
            let w = cx.implicits.define(
                &mut cx.cas,
                ["w", "I_loc", "p"],
                &prefix,
                &model.group_coords,
                &["p".to_string()],
                i_loc,
                Matrix::new(n, 1, ps.clone()),
            );
            w.entries().to_vec()
        }
    };
    let xi_e: Vec<ExprId> = ar
        .iter()
        .zip(&mp)
        .map(|(&a, &b)| {
            let na = cx.cas.neg(a);
            cx.cas.add2(na, b)
        })
        .collect();
    let ad = cx.group.ad_star(&mut cx.cas, xs, &ps);
    let pd: Vec<ExprId> = match &red.body_force {
        Some(f) => ad.iter().zip(f).map(|(&a, &b)| cx.cas.add2(a, b)).collect(),
        None => ad,
    };
    (momenta, xi_e, pd)
}

/// The momenta, `ξ` and `ṗ` (in momenta, shape and shape velocities).
type Motion = (Vec<Symbol>, Vec<ExprId>, Vec<ExprId>);

/// `ξ` and `ṗ` in terms of `(p, r, ṙ)`: through the kinematic connection,
/// the nonholonomic momentum equation, the mechanical connection and the
/// momentum, or the Stokes connection, whichever governs the model.
fn body_motion(
    cx: &mut Ctx<'_>,
    red: &Reduction,
    inertia_inv: Option<&InertiaInverse>,
    kinematic: Option<&Matrix>,
    xs: &[ExprId],
    rds: &[ExprId],
) -> Result<Motion, ReduceError> {
    if let Some(kin) = kinematic {
        let v = mat_vec(&mut cx.cas, kin, rds);
        return Ok((
            Vec::new(),
            v.into_iter().map(|e| cx.cas.neg(e)).collect(),
            Vec::new(),
        ));
    }
    if let (Some(a_nh), Some(inv_t)) = (&red.nonholonomic_connection, &red.momentum_inverse) {
        return Ok(nonholonomic_motion(cx, red, a_nh, inv_t, xs, rds));
    }
    if let (Some(a), Some(inv)) = (&red.mechanical_connection, inertia_inv) {
        return Ok(mechanical_motion(cx, red, a, inv, xs, rds));
    }
    if let Some(a_st) = &red.stokes_connection {
        let v = mat_vec(&mut cx.cas, a_st, rds);
        return Ok((
            Vec::new(),
            v.into_iter().map(|e| cx.cas.neg(e)).collect(),
            Vec::new(),
        ));
    }
    let mut at = cx.rayleigh_at();
    if at.is_empty() {
        at.push((cx.model.places.name, "this model".into()));
    }
    fail_at(
        "the model's group motion is not determined: it has no Lagrangian and its viscosity tensor is singular",
        at,
        Some("add a Lagrangian, or dissipation in every group direction"),
    )
}

fn equations(
    cx: &mut Ctx<'_>,
    red: &mut Reduction,
    inertia_inv: Option<InertiaInverse>,
    kinematic: Option<Matrix>,
) -> Result<Equations, ReduceError> {
    let model = cx.model;
    let m_dim = cx.r.len();
    let mut state: Vec<Symbol> = model
        .group_coords
        .iter()
        .map(|c| Symbol::new(c, 0))
        .collect();
    let Drives {
        inputs,
        rdot_value,
        shape_rhs,
        mut second,
        torque,
    } = drives(cx);
    let xs: Vec<ExprId> = cx.xi.clone().iter().map(|s| cx.sym(s)).collect();
    let rds: Vec<ExprId> = cx.rdot.clone().iter().map(|s| cx.sym(s)).collect();
    let (momenta, xi_expr, pdot) =
        body_motion(cx, red, inertia_inv.as_ref(), kinematic.as_ref(), &xs, &rds)?;
    // Substitute ξ into ṗ.
    let xi_map: Vec<(ExprId, ExprId)> = xs.iter().copied().zip(xi_expr.iter().copied()).collect();
    let pdot_xi = pdot.clone();
    let pdot: Vec<ExprId> = pdot.iter().map(|&e| cx.cas.subst(e, &xi_map)).collect();
    red.xi_body = xi_expr.clone();
    red.momentum_rhs = pdot.clone();
    // Torque-driven shape accelerations, from the shape equation
    // d/dt ∂l/∂r' − ∂l/∂r = τ − ∂R/∂r' with ∂l/∂r' = π(r, r', p).
    if !torque.is_empty() {
        let accel = torque_accelerations(cx, red, &momenta, &xi_map, &pdot, &second, &torque)?;
        for (i, e) in accel {
            if let Some(slot) = second.iter_mut().find(|s| s.0 == i) {
                slot.2 = Some(e);
            }
        }
    }
    red.shape_accelerations = (0..m_dim)
        .map(|i| second.iter().find(|s| s.0 == i).and_then(|s| s.2))
        .collect();
    // ġ = T(g) ξ.
    let gdot = cx.group.reconstruct(&mut cx.cas, &xi_expr);
    // Group velocities in laws (acceleration laws may use θ', …).
    let mut gvel_map: Vec<(ExprId, ExprId)> = Vec::new();
    for (c, &gd) in model.group_coords.iter().zip(&gdot) {
        let v = cx.cas.symbol(Symbol::new(c, 1));
        gvel_map.push((v, gd));
    }
    state.extend(momenta.iter().cloned());
    state.extend(cx.r.iter().cloned());
    for (_, s, _) in &second {
        state.push(s.clone());
    }
    // The same rows with ξ kept as its symbols, for code that computes ξ
    // once and the rates from it.
    let gdot_xi = cx.group.reconstruct(&mut cx.cas, &xs);
    let gvel_xi: Vec<(ExprId, ExprId)> = gvel_map
        .iter()
        .zip(&gdot_xi)
        .map(|(&(v, _), &g)| (v, g))
        .collect();
    let rates: Vec<ExprId> = second
        .iter()
        .map(|(_, _, v)| v.expect("every shape rate is known"))
        .collect();
    let mut staged: Vec<ExprId> = gdot_xi;
    staged.extend(pdot_xi);
    staged.extend(shape_rhs.iter().copied());
    staged.extend(rates.iter().copied());
    for e in staged.iter_mut() {
        let s = cx.cas.subst(*e, &rdot_value);
        let s = cx.cas.subst(s, &gvel_xi);
        *e = cx.cas.subst(s, &rdot_value);
    }
    let mut rhs: Vec<ExprId> = gdot;
    rhs.extend(pdot);
    rhs.extend(shape_rhs);
    rhs.extend(rates);
    let mut xi_out = xi_expr;
    let mut out = Vec::with_capacity(rhs.len());
    for e in rhs {
        let e = cx.cas.subst(e, &rdot_value);
        let e = cx.cas.subst(e, &gvel_map);
        // A law may mention a velocity-driven shape velocity.
        let e = cx.cas.subst(e, &rdot_value);
        out.push(cx.simp(e)?);
    }
    for e in xi_out.iter_mut() {
        let s = cx.cas.subst(*e, &rdot_value);
        *e = cx.simp(s)?;
    }
    red.momenta = momenta;
    Ok(Equations {
        state,
        inputs,
        rhs: out,
        xi: xi_out,
        staged,
    })
}
