//! Controllability of reduced models (thesis Chapter 4, §4.2).
//!
//! Two analyses, both symbolic, with numeric ranks:
//!
//! - **Horizontal (driftless) motion** `ξ = −A(r) ṙ` through one of the
//!   model's connections — the kinematic connection of a purely kinematic
//!   model, the nonholonomic connection at zero momentum, the Stokes
//!   connection (the purely viscous limit), the mechanical connection
//!   (zero-momentum dynamics). The Lie algebra subspaces of thesis
//!   Definition 4.2.11,
//!
//!   ```text
//!   𝔥₁ = span{A(Xᵢ)},   𝔥₂ = span{DA(Xᵢ, Xⱼ)},
//!   𝔥_k = span{Xᵢ ξ − [A(Xᵢ), ξ], [ξ, η] : ξ ∈ 𝔥_{k−1}, η ∈ 𝔥₂ + … + 𝔥_{k−1}}   (k ≥ 3),
//!   ```
//!
//!   with `Xᵢ = ∂/∂rⁱ` and `DA(∂ᵢ, ∂ⱼ) = ∂ᵢAⱼ − ∂ⱼAᵢ − [Aᵢ, Aⱼ]` (THEORY.md),
//!   give the verdicts of Theorem 4.2.2: fiber controllable iff
//!   `𝔤 = 𝔥₁ + 𝔥₂ + …`, totally controllable iff `𝔤 = 𝔥₂ + 𝔥₃ + …`.
//!   The thesis prints `𝔥₃ = span{X_k DA(Xᵢ, Xⱼ) − [A(X_k), DA(Xᵢ, Xⱼ)]}`
//!   and the general rule separately; the printed `𝔥₃` lacks the
//!   brackets `[DA, DA]` that the general rule gives at `k = 3` and that no
//!   later `𝔥_k` generates (the general rule pairs `𝔥_{k−1}` with
//!   `𝔥₂ + … + 𝔥_{k−1}`, so `[𝔥₂, 𝔥₂]` appears only at `k = 3`), while the
//!   Lie bracket `[[X̃ᵢ, X̃ⱼ], [X̃_k, X̃_l]]` of horizontal lifts has exactly
//!   that vertical part. The general rule is used from `k = 3` on.
//!
//!   The same motion as vector fields on `Q = G × M`: the horizontal lifts
//!   `X̃ⱼ = (T(g)(−Aⱼ(r)), ∂/∂rʲ)` of the coordinate fields, with the
//!   reconstruction `ġ = T(g) ξ` of the group table, and their Jacobi–Lie
//!   bracket tower `[X, Y] = (∂Y/∂z) X − (∂X/∂z) Y` with the rank at each
//!   level (LARC / Chow). With the table's conventions the vertical part of
//!   `[X̃ᵢ, X̃ⱼ]` is `−T(g) DA(∂ᵢ, ∂ⱼ)` and `[X̃ᵢ, T(g)ξ(r)] = T(g)(∂ᵢξ − [Aᵢ, ξ])`:
//!   the two computations agree level by level (a test checks it).
//!
//! - **Drift** `x' = f(x) + Σ hᵢ(x) uᵢ`: the first-order reduced equations,
//!   with `f` the right-hand side at `u = 0` and `hᵢ = ∂rhs/∂uᵢ` when the
//!   right-hand side is affine in the inputs. A velocity-driven shape often
//!   enters the momentum equation quadratically (the Chaplygin beanie's
//!   `ṗ₁ ∝ (J_B u − p₂)²`); such an input is then made a state and its
//!   derivative the input (`u_phi` becomes a state, `u_phi'` the input:
//!   the system driven by shape acceleration), which is always affine —
//!   see [`Extension`]. Non-affine systems that cannot be extended are
//!   refused with a reason. The accessibility distribution
//!   `Δ₀ = span{f, hᵢ}`, `Δ_k = Δ_{k−1} + [Δ_{k−1}, Δ_{k−1}]` (Definition
//!   4.2.5) is computed to a chosen depth, with the "bad bracket" test of
//!   Lemma 4.2.1: accessible and `[hᵢ, [hᵢ, f]] = 0` for every input ⇒
//!   small-time locally controllable from equilibria.
//!
//! **Levels.** Level `k` of a bracket tower holds the brackets of `k`
//! generators. Only right-nested brackets `[g₁, [g₂, […, g_k]]]` with
//! generators `gᵢ` are formed: they span every bracket of `k` generators
//! (a standard fact of free Lie algebras), so the rank of level `≤ k` is the
//! rank of `Δ_{k−1}` in the thesis's numbering. Brackets that vanish
//! identically or repeat (up to sign) an earlier one are dropped; a level
//! keeps at most [`Options::max_per_level`] brackets (and says so when it
//! had to stop).
//!
//! **Ranks.** Every bracket is evaluated at the parameters' defaults (or
//! [`Options::params`]) and
//! - at [`Options::samples`] deterministic pseudo-random points (each
//!   coordinate of magnitude in `[0.2, 1.2]`, random sign): the **generic
//!   rank** is the largest rank found (the rank on an open dense set, with
//!   probability one);
//! - at [`Options::point`] (unnamed coordinates are 0): the rank **at the
//!   point**, where it may drop (singular shapes).
//!
//! A rank is that of the matrix of evaluated columns: columns shorter than
//! [`ZERO_COLUMN`] times the longest are dropped (they are zero up to
//! rounding), the others scaled to unit length, and the singular values
//! (nalgebra's SVD) above [`Options::tolerance`] times the largest counted.
//! A point where some field evaluates to a non-finite value or to a
//! magnitude above [`SINGULAR_MAGNITUDE`] is reported as singular (a pole of
//! the model, such as the car's `tan φ` at `cos φ = 0`), with no rank.
//!
//! **Verdicts.** A rank equal to the dimension is a definite yes. A tower
//! whose generic rank stops growing from one level to the next (or whose
//! level has no new bracket) has closed: its distribution is involutive on
//! an open dense set and deeper brackets add nothing there, a definite no.
//! Otherwise the verdict is undecided at the depth computed.
//!
//! **Lemma 4.2.1** is used as the thesis states it: only the bad brackets
//! `[hᵢ, [hᵢ, f]]` are checked. Sussmann's sufficient condition asks that
//! every bad bracket (drift an odd number of times, each input an even
//! number) be neutralised by good ones; for one input `[h, [h, f]]` is the
//! first of them. A non-zero `[hᵢ, [hᵢ, f]]` leaves STLC undecided.
//!
//! **Findings** on the bundled models (parameter defaults, drives freed;
//! the tests pin the first five):
//!
//! - `kinematic_car` (and `stokes_car` through its Stokes connection, the
//!   same connection): the input fields `X_phi = ∂_φ`,
//!   `X_nu = (cos θ, sin θ, tan φ/l, 0, 1)` on `(x, y, θ, φ, ν)` reach rank
//!   5 = dim Q at level 4 generically (ranks 2, 3, 4, 5), not at level ≤ 3:
//!   the rolled distance `ν` is a fifth coordinate, and the fifth direction
//!   comes from `[X_nu, [X_nu, [X_phi, X_nu]]] = tan φ sec²φ/l² (cos θ, sin θ, 0, 0, 0)`,
//!   which vanishes at `φ = 0`: there level 4 has rank 4 and level 5 is
//!   needed (`[X_nu, [X_phi, [X_nu, [X_phi, X_nu]]]]`). At `cos φ = 0` the
//!   fields have a pole (the point is reported singular). LARC holds.
//!   Theorem 4.2.2: `𝔥₁ + 𝔥₂ + 𝔥₃ = 𝔤` (fiber controllable) and
//!   `𝔥₂ + 𝔥₃ + 𝔥₄ = 𝔤` (totally controllable), at `φ = 0` too, where
//!   `[D_ν DA, DA] = (−sec⁴φ/l², 0, 0)` (a bracket of five fields) supplies
//!   `e_x`. The thesis's Eqs. 252–253 print `𝔥₁` as the input field itself
//!   and `[h₁, h₂] = (−sin θ tan φ/l, cos θ tan φ/l, −sin θ, 0)`; the bracket
//!   of its own fields is `[∂_φ, X_nu] = (0, 0, sec²φ/l, 0, 0)`, and
//!   `𝔥₁ + 𝔥₂` has dimension 2 only: `𝔥₃` is needed.
//! - `beanie_nh_a` is not purely kinematic: its two constraints fix
//!   `ξ_x = ξ_y = 0` and leave `ξ_θ` to a conserved momentum `p_1` (Table 1's
//!   general case). Nothing moves `(x, y)`: neither fiber nor totally
//!   controllable, one lifted direction of four, and with drift two of five.
//! - `chaplygin_beanie`: `ṗ₁ = l m (J_B u − p₂)²/I²` is quadratic in the
//!   velocity input, which is extended; accessible (rank 7 of 7 at level
//!   4), `[h, [h, f]] = (0, 0, 0, 2 J_B² l m/I², 0, 0, 0) ≠ 0` — rightly, since
//!   `ṗ₁ ≥ 0`: the forward momentum never decreases, so the beanie is not
//!   STLC. `chaplygin_beanie_heading_control` (acceleration drive): the same,
//!   rank 7 at level 4. The horizontal analysis (one shape, `𝔥₂ = 0`) is
//!   not controllable: the knife edge moves only by momentum.
//! - `car_on_ice` (φ'' and ν' inputs): accessible, rank 9 of 9 at level 4,
//!   every `[hᵢ, [hᵢ, f]] = 0`: STLC from equilibria by Lemma 4.2.1; its
//!   Stokes limit is the kinematic car (Theorem 4.2.3 applies).
//! - `beanie`: the locked inertia (a point mass at `p_f` plus rotational
//!   inertias) is symmetric about `p_f`, about which `A_mech` turns the body,
//!   so `[f, h] ∈ span{f, h}`: the accessibility distribution closes at rank
//!   2 of 7. The damped beanies: rank 5 (Case A, closed), 7 (Case B, full at
//!   level 4), 6 (Case C, closed) of 7; `beanie_nh_c`: 4 of 6 (closed).
//! - `three_link_swimmer` (ℝ × (φ, β)): `𝔥₁ = 𝔤`, `𝔥₂ = 𝔤` where
//!   `DA ≠ 0`; the lifts reach rank 3 at level 2; with drift, `p_x` is
//!   conserved (`ṗ_x = 0`) and the distribution closes at rank 3 of 4.
//!   Its level-3 brackets exceed the CAS budget (reported, not an error).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use rustc_hash::FxHashMap as HashMap;

use routh_compiler::cas::{Cas, CasError, ExprId, Matrix, Symbol};
use routh_compiler::mechanics::group::Group;
use routh_compiler::mechanics::reduce::{Case, Curvature, ReduceError, Reduction};
use routh_compiler::model::{Drive, DriveMode, Model};
use routh_runtime::Connection;

/// Columns shorter than this fraction of the longest are zero for the
/// numeric rank (rounding residue, e.g. `cos(π/2)` in floating point).
pub const ZERO_COLUMN: f64 = 1e-12;

/// Field values beyond this magnitude mark a point as singular (a pole).
pub const SINGULAR_MAGNITUDE: f64 = 1e12;

/// Why an analysis could not run.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlError {
    /// What went wrong.
    pub message: String,
}

impl std::fmt::Display for ControlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ControlError {}

impl From<CasError> for ControlError {
    fn from(e: CasError) -> ControlError {
        ControlError {
            message: format!("symbolic computation failed: {e}"),
        }
    }
}

impl From<ReduceError> for ControlError {
    fn from(e: ReduceError) -> ControlError {
        ControlError {
            message: format!("reduction failed: {e}"),
        }
    }
}

fn err<T>(message: impl Into<String>) -> Result<T, ControlError> {
    Err(ControlError {
        message: message.into(),
    })
}

/// The name of a connection in reports: `kinematic` for the nonholonomic
/// connection of a model whose constraints determine ξ.
fn label(which: Connection, kinematic: bool) -> &'static str {
    match which {
        Connection::Nonholonomic if kinematic => "kinematic",
        Connection::Nonholonomic => "nonholonomic",
        Connection::Stokes => "Stokes",
        Connection::Mechanical => "mechanical",
    }
}

/// Which connections to analyse.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Connections {
    /// The one that governs the model's motion: kinematic, else
    /// nonholonomic, else Stokes, else mechanical (the first present).
    Auto,
    /// Every connection the model has.
    All,
    /// Only this one (none if the model lacks it).
    Only(Connection),
}

/// What to do with velocity inputs when the equations are not affine in
/// their inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extension {
    /// Extend the velocity inputs (make each a state, its derivative the
    /// input) only when the equations are not affine in the inputs.
    Auto,
    /// Always extend velocity inputs.
    Always,
    /// Never: refuse non-affine equations.
    Never,
}

/// Settings of [`analyze`].
#[derive(Debug, Clone)]
pub struct Options {
    /// Deepest level of the bracket towers (brackets of this many fields).
    pub depth: usize,
    /// Deepest `𝔥_k` of the Lie algebra subspaces.
    pub algebra_depth: usize,
    /// The point for the rank "at the point": values of coordinates (and,
    /// for the drift analysis, of momenta and other states, named as in the
    /// equations, e.g. `p_1`, `phi'`, `u_phi`); unnamed ones are 0.
    pub point: Vec<(String, f64)>,
    /// Parameter values replacing the defaults.
    pub params: Vec<(String, f64)>,
    /// Number of pseudo-random points for the generic rank.
    pub samples: usize,
    /// Seed of the pseudo-random points.
    pub seed: u64,
    /// Relative tolerance on singular values.
    pub tolerance: f64,
    /// Most brackets kept per level.
    pub max_per_level: usize,
    /// Also compute the exact symbolic rank of each level (slower).
    pub symbolic_rank: bool,
    /// Which connections the horizontal analysis uses.
    pub connections: Connections,
    /// Treat every drive as a free input, ignoring the model's default laws
    /// (a feedback law leaves nothing to control).
    pub free_drives: bool,
    /// Extension of velocity inputs for the drift analysis.
    pub extension: Extension,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            depth: 5,
            algebra_depth: 5,
            point: Vec::new(),
            params: Vec::new(),
            samples: 4,
            seed: 1,
            tolerance: 1e-8,
            max_per_level: 24,
            symbolic_rank: false,
            connections: Connections::Auto,
            free_drives: true,
            extension: Extension::Auto,
        }
    }
}

/// One vector field or Lie algebra element, with how it was made.
#[derive(Debug, Clone)]
pub struct Bracket {
    /// How it was formed, e.g. `[X_phi, X_nu]` or `DA(∂_phi, ∂_nu)`.
    pub label: String,
    /// Its components, canonical ([`Cas::simplify`]).
    pub value: Vec<ExprId>,
    /// The same components in compact form ([`Cas::present`]), for reading.
    pub shown: Vec<ExprId>,
}

/// A rank at the chosen point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointRank {
    /// The rank there.
    Rank(usize),
    /// Some field is not finite there (a pole of the model).
    Singular,
}

impl PointRank {
    /// The rank, if the point is regular.
    pub fn rank(self) -> Option<usize> {
        match self {
            PointRank::Rank(r) => Some(r),
            PointRank::Singular => None,
        }
    }

    fn text(self) -> String {
        match self {
            PointRank::Rank(r) => r.to_string(),
            PointRank::Singular => "singular".into(),
        }
    }
}

/// One level of a bracket tower.
#[derive(Debug, Clone)]
pub struct Level {
    /// The number of generators in each bracket (1: the fields).
    pub order: usize,
    /// The new, non-zero brackets of this level.
    pub brackets: Vec<Bracket>,
    /// Generic rank of every bracket up to this level.
    pub generic_rank: usize,
    /// Rank of every bracket up to this level at the point.
    pub point_rank: PointRank,
    /// Exact rank of every bracket up to this level, when asked for.
    pub symbolic_rank: Option<usize>,
    /// Whether brackets were left out ([`Options::max_per_level`]).
    pub truncated: bool,
    /// Set when a bracket exceeded the CAS size budget: the level is
    /// incomplete and the tower stops here.
    pub too_large: Option<String>,
}

/// A verdict reached within the depth computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Full rank, first reached at this level.
    Yes {
        /// The level.
        depth: usize,
    },
    /// The tower closed below full rank at this level.
    No {
        /// The last level that added something.
        closed_at: usize,
        /// The rank it closed at.
        rank: usize,
    },
    /// Neither within the depth computed.
    Undecided {
        /// The deepest level computed.
        depth: usize,
        /// The rank there.
        rank: usize,
    },
}

impl Verdict {
    /// Whether the verdict is a definite yes.
    pub fn holds(self) -> bool {
        matches!(self, Verdict::Yes { .. })
    }

    fn text(self, dim: usize) -> String {
        match self {
            Verdict::Yes { depth } => format!("yes (rank {dim} at level {depth})"),
            Verdict::No { closed_at, rank } => {
                format!("no (the tower closes at level {closed_at} with rank {rank} < {dim})")
            }
            Verdict::Undecided { depth, rank } => {
                format!("undecided (rank {rank} < {dim} at level {depth}, the deepest computed)")
            }
        }
    }
}

/// A Jacobi–Lie bracket tower of vector fields.
#[derive(Debug, Clone)]
pub struct Tower {
    /// The coordinates the fields are written in.
    pub coords: Vec<Symbol>,
    /// The levels, from 1.
    pub levels: Vec<Level>,
    /// The generic verdict (full rank = LARC / Chow).
    pub verdict: Verdict,
    /// At the point: the first level of full rank there, if any.
    pub full_at_point: Option<usize>,
}

impl Tower {
    /// The dimension of the space.
    pub fn dim(&self) -> usize {
        self.coords.len()
    }

    /// The generic rank of each level, cumulative.
    pub fn generic_ranks(&self) -> Vec<usize> {
        self.levels.iter().map(|l| l.generic_rank).collect()
    }

    /// The rank at the point of each level, cumulative.
    pub fn point_ranks(&self) -> Vec<PointRank> {
        self.levels.iter().map(|l| l.point_rank).collect()
    }

    /// Every bracket of every level, in order.
    pub fn brackets(&self) -> impl Iterator<Item = &Bracket> {
        self.levels.iter().flat_map(|l| &l.brackets)
    }
}

/// One level `𝔥_k` of the Lie algebra subspaces.
#[derive(Debug, Clone)]
pub struct AlgebraLevel {
    /// `k`.
    pub k: usize,
    /// The new, non-zero generators of `𝔥_k`.
    pub elements: Vec<Bracket>,
    /// Generic rank of `𝔥_k` alone.
    pub rank: usize,
    /// Generic rank of `𝔥₁ + … + 𝔥_k`.
    pub fiber_rank: usize,
    /// Generic rank of `𝔥₂ + … + 𝔥_k` (0 for `k = 1`).
    pub total_rank: usize,
    /// Rank of `𝔥₁ + … + 𝔥_k` at the point.
    pub fiber_rank_at_point: PointRank,
    /// Rank of `𝔥₂ + … + 𝔥_k` at the point.
    pub total_rank_at_point: PointRank,
    /// Whether generators were left out ([`Options::max_per_level`]).
    pub truncated: bool,
    /// Set when an element exceeded the CAS size budget: the level is
    /// incomplete and the subspaces stop here.
    pub too_large: Option<String>,
}

impl Horizontal {
    /// The connection's name in reports (`kinematic`, `nonholonomic`,
    /// `Stokes`, `mechanical`).
    pub fn name(&self) -> &'static str {
        label(self.connection, self.kinematic)
    }
}

/// The horizontal (driftless) analysis through one connection.
#[derive(Debug, Clone)]
pub struct Horizontal {
    /// The connection (its horizontal motion `ξ = −A(r) ṙ`).
    pub connection: Connection,
    /// Whether it is the kinematic connection: the constraints determine ξ.
    pub kinematic: bool,
    /// `A(r)` (`dim 𝔤 × dim M`), column `j` is `A(∂_j)`; `ξ = −A ṙ`.
    pub a: Matrix,
    /// The columns `A(∂_j)`, labelled and in compact form.
    pub columns: Vec<Bracket>,
    /// The Lie algebra subspaces `𝔥₁ … 𝔥_K`.
    pub algebra: Vec<AlgebraLevel>,
    /// Theorem 4.2.2, generically: `𝔤 = 𝔥₁ + 𝔥₂ + …`.
    pub fiber: Verdict,
    /// Theorem 4.2.2, generically: `𝔤 = 𝔥₂ + 𝔥₃ + …`.
    pub total: Verdict,
    /// At the point: the first `k` with `𝔤 = 𝔥₁ + … + 𝔥_k` there.
    pub fiber_at_point: Option<usize>,
    /// At the point: the first `k` with `𝔤 = 𝔥₂ + … + 𝔥_k` there.
    pub total_at_point: Option<usize>,
    /// The horizontal lifts' bracket tower on `Q = G × M`.
    pub tower: Tower,
}

/// A "bad" bracket `[hᵢ, [hᵢ, f]]` (Lemma 4.2.1).
#[derive(Debug, Clone)]
pub struct BadBracket {
    /// The input.
    pub input: Symbol,
    /// The bracket.
    pub bracket: Bracket,
    /// Whether it vanishes identically.
    pub zero: bool,
    /// Whether it vanishes at the point (`None`: singular there).
    pub zero_at_point: Option<bool>,
}

/// The analysis of the system with drift.
#[derive(Debug, Clone)]
pub struct Drift {
    /// The state.
    pub state: Vec<Symbol>,
    /// The inputs.
    pub inputs: Vec<Symbol>,
    /// The velocity inputs made states ([`Extension`]).
    pub extended: Vec<Symbol>,
    /// The drift `f` (rhs at `u = 0`).
    pub f: Vec<ExprId>,
    /// The input fields `hᵢ`.
    pub h: Vec<Vec<ExprId>>,
    /// The accessibility tower of `{f, hᵢ}`.
    pub tower: Tower,
    /// Whether the point is an equilibrium (`f = 0` there).
    pub equilibrium_at_point: Option<bool>,
    /// `[hᵢ, [hᵢ, f]]` for each input.
    pub bad_brackets: Vec<BadBracket>,
}

impl Drift {
    /// Lemma 4.2.1: accessible (generically) and every `[hᵢ, [hᵢ, f]]`
    /// zero, so STLC from every equilibrium.
    pub fn stlc_from_equilibria(&self) -> bool {
        self.tower.verdict.holds()
            && !self.inputs.is_empty()
            && self.bad_brackets.len() == self.inputs.len()
            && self.bad_brackets.iter().all(|b| b.zero)
    }
}

/// Everything [`analyze`] computes.
pub struct Controllability {
    /// The model's name.
    pub model: String,
    /// Its Table 1 case.
    pub case: Case,
    /// The group's name and coordinates, e.g. `SE2(x, y, theta)`.
    pub group: String,
    /// The shape coordinates.
    pub shape: Vec<String>,
    /// The parameter values used.
    pub params: Vec<(String, f64)>,
    /// The point, as given.
    pub point: Vec<(String, f64)>,
    /// The settings.
    pub options: Options,
    /// One horizontal analysis per connection analysed.
    pub horizontal: Vec<Horizontal>,
    /// The drift analysis: `None` when the reduced equations are driftless
    /// (the horizontal analysis is then the whole story), `Err` with the
    /// reason when it was refused.
    pub drift: Option<Result<Drift, String>>,
    /// Remarks gathered on the way.
    pub notes: Vec<String>,
    /// The workspace of every expression above.
    pub cas: Cas,
}

/// The Jacobi–Lie bracket `[X, Y] = (∂Y/∂z) X − (∂X/∂z) Y` of two vector
/// fields in coordinates `z`, in canonical form.
pub fn lie_bracket(
    cas: &mut Cas,
    x: &[ExprId],
    y: &[ExprId],
    z: &[Symbol],
) -> Result<Vec<ExprId>, CasError> {
    let n = z.len();
    assert!(x.len() == n && y.len() == n, "fields match the coordinates");
    let zero = cas.zero();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let mut terms = Vec::new();
        for l in 0..n {
            if x[l] != zero {
                let d = cas.diff(y[k], &z[l]);
                if d != zero {
                    terms.push(cas.mul2(d, x[l]));
                }
            }
            if y[l] != zero {
                let d = cas.diff(x[k], &z[l]);
                if d != zero {
                    let t = cas.mul2(d, y[l]);
                    terms.push(cas.neg(t));
                }
            }
        }
        let s = cas.add(&terms);
        out.push(cas.simplify(s)?);
    }
    Ok(out)
}

/// The numeric rank of a set of columns (see the module docs): columns
/// below [`ZERO_COLUMN`] of the longest dropped, the rest normalised, and
/// singular values above `rtol` times the largest counted.
pub fn numeric_rank(columns: &[Vec<f64>], rtol: f64) -> usize {
    let rows = columns.first().map_or(0, Vec::len);
    let norms: Vec<f64> = columns
        .iter()
        .map(|c| c.iter().map(|x| x * x).sum::<f64>().sqrt())
        .collect();
    let longest = norms.iter().copied().fold(0.0, f64::max);
    if rows == 0 || longest == 0.0 {
        return 0;
    }
    let kept: Vec<(&Vec<f64>, f64)> = columns
        .iter()
        .zip(norms)
        .filter(|(_, n)| *n > ZERO_COLUMN * longest)
        .collect();
    let m = nalgebra::DMatrix::from_fn(rows, kept.len(), |i, j| kept[j].0[i] / kept[j].1);
    let sv = m.singular_values();
    let top = sv.iter().copied().fold(0.0, f64::max);
    sv.iter().filter(|&&s| s > rtol * top).count()
}

/// A deterministic value of magnitude in `[0.2, 1.2]` and random sign for a
/// symbol at sample `k` (FNV-1a of the name and primes, then splitmix).
fn sample_value(s: &Symbol, k: u64, seed: u64) -> f64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.name.bytes().chain(std::iter::once(s.primes)) {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let mut z =
        h ^ k.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ seed.wrapping_mul(0xd1b5_4a32_d192_ed03);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    let mag = 0.2 + ((z >> 11) as f64 / (1u64 << 53) as f64);
    if z & 1 == 1 {
        -mag
    } else {
        mag
    }
}

/// Where brackets are evaluated.
struct Numeric {
    params: HashMap<Symbol, f64>,
    point: HashMap<Symbol, f64>,
    samples: usize,
    seed: u64,
    rtol: f64,
}

/// Values of a vector of expressions at one assignment, `None` if singular.
fn eval_vec(
    cas: &Cas,
    v: &[ExprId],
    env: &dyn Fn(&Symbol) -> Option<f64>,
) -> Result<Option<Vec<f64>>, ControlError> {
    let mut out = Vec::with_capacity(v.len());
    for &e in v {
        match cas.eval(e, env) {
            Ok(x) if x.abs() <= SINGULAR_MAGNITUDE => out.push(x),
            Ok(_) | Err(routh_compiler::cas::EvalError::NonFinite(_)) => return Ok(None),
            Err(routh_compiler::cas::EvalError::Unbound(s)) => {
                return err(format!(
                "cannot evaluate a field: the symbol `{s}` is neither a coordinate nor a parameter"
            ))
            }
        }
    }
    Ok(Some(out))
}

impl Numeric {
    /// The values of `v` at sample `k` (`None`: the point is singular).
    fn at_sample(&self, cas: &Cas, v: &[ExprId], k: u64) -> Result<Option<Vec<f64>>, ControlError> {
        let seed = self.seed;
        let env = |s: &Symbol| {
            self.params
                .get(s)
                .copied()
                .or_else(|| Some(sample_value(s, k, seed)))
        };
        eval_vec(cas, v, &env)
    }

    fn at_point(&self, cas: &Cas, v: &[ExprId]) -> Result<Option<Vec<f64>>, ControlError> {
        let env = |s: &Symbol| {
            self.params
                .get(s)
                .copied()
                .or_else(|| Some(self.point.get(s).copied().unwrap_or(0.0)))
        };
        eval_vec(cas, v, &env)
    }
}

/// Accumulates columns and their values for ranks.
struct Ranker {
    /// Per sample: the columns so far, or `None` once singular there.
    samples: Vec<Option<Vec<Vec<f64>>>>,
    point: Option<Vec<Vec<f64>>>,
}

impl Ranker {
    fn new(num: &Numeric) -> Ranker {
        Ranker {
            samples: vec![Some(Vec::new()); num.samples.max(1)],
            point: Some(Vec::new()),
        }
    }

    fn push(&mut self, cas: &Cas, num: &Numeric, v: &[ExprId]) -> Result<(), ControlError> {
        for (k, slot) in self.samples.iter_mut().enumerate() {
            if let Some(cols) = slot {
                match num.at_sample(cas, v, k as u64)? {
                    Some(x) => cols.push(x),
                    None => *slot = None,
                }
            }
        }
        if let Some(cols) = &mut self.point {
            match num.at_point(cas, v)? {
                Some(x) => cols.push(x),
                None => self.point = None,
            }
        }
        Ok(())
    }

    fn generic(&self, rtol: f64) -> usize {
        self.samples
            .iter()
            .flatten()
            .map(|c| numeric_rank(c, rtol))
            .max()
            .unwrap_or(0)
    }

    fn at_point(&self, rtol: f64) -> PointRank {
        match &self.point {
            Some(c) => PointRank::Rank(numeric_rank(c, rtol)),
            None => PointRank::Singular,
        }
    }
}

/// Size above which an expression is not given a compact form.
const PRESENT_MAX: u64 = 4000;

fn make_bracket(cas: &mut Cas, label: String, value: Vec<ExprId>) -> Result<Bracket, ControlError> {
    let mut shown = Vec::with_capacity(value.len());
    for &e in &value {
        let p = if cas.tree_size(e) <= PRESENT_MAX {
            cas.present(e).unwrap_or(e)
        } else {
            e
        };
        shown.push(p);
    }
    Ok(Bracket {
        label,
        value,
        shown,
    })
}

fn simplify_all(cas: &mut Cas, v: &[ExprId]) -> Result<Vec<ExprId>, ControlError> {
    v.iter()
        .map(|&e| cas.simplify(e).map_err(ControlError::from))
        .collect()
}

fn negated(cas: &mut Cas, v: &[ExprId]) -> Result<Vec<ExprId>, ControlError> {
    let mut out = Vec::with_capacity(v.len());
    for &e in v {
        let n = cas.neg(e);
        out.push(cas.simplify(n)?);
    }
    Ok(out)
}

fn is_zero_vec(cas: &mut Cas, v: &[ExprId]) -> bool {
    let zero = cas.zero();
    v.iter().all(|&e| e == zero)
}

/// Tracks the values already produced, up to sign.
#[derive(Default)]
struct Seen(Vec<Vec<ExprId>>);

impl Seen {
    /// Whether `v` (canonical) or its negation was seen; records it if not.
    fn check(&mut self, cas: &mut Cas, v: &[ExprId]) -> Result<bool, ControlError> {
        if self.0.iter().any(|w| w.as_slice() == v) {
            return Ok(true);
        }
        let n = negated(cas, v)?;
        if self.0.contains(&n) {
            return Ok(true);
        }
        self.0.push(v.to_vec());
        Ok(false)
    }
}

fn symbolic_rank(cas: &mut Cas, cols: &[Vec<ExprId>], dim: usize) -> Result<usize, CasError> {
    if cols.is_empty() {
        return Ok(0);
    }
    let m = Matrix::new(
        dim,
        cols.len(),
        (0..dim)
            .flat_map(|i| cols.iter().map(move |c| c[i]))
            .collect(),
    );
    m.rank(cas)
}

/// `Ok(None)` for a computation refused by the CAS size budget.
fn budgeted<T>(
    r: Result<T, CasError>,
    what: &mut Option<String>,
) -> Result<Option<T>, ControlError> {
    match r {
        Ok(x) => Ok(Some(x)),
        Err(CasError::TooLarge(m)) => {
            *what = Some(m);
            Ok(None)
        }
        Err(e) => Err(e.into()),
    }
}

/// The right-nested bracket tower of `gens` in coordinates `z`.
fn tower(
    cas: &mut Cas,
    z: &[Symbol],
    gens: Vec<(String, Vec<ExprId>)>,
    opts: &Options,
    num: &Numeric,
) -> Result<Tower, ControlError> {
    let dim = z.len();
    let depth = opts.depth.max(1);
    let mut ranker = Ranker::new(num);
    let mut seen = Seen::default();
    let mut all_cols: Vec<Vec<ExprId>> = Vec::new();
    let mut levels: Vec<Level> = Vec::new();
    let mut gens_nz: Vec<(String, Vec<ExprId>)> = Vec::new();
    let mut first = Vec::new();
    for (label, v) in gens {
        let v = simplify_all(cas, &v)?;
        if !is_zero_vec(cas, &v) {
            gens_nz.push((label.clone(), v.clone()));
            seen.check(cas, &v)?;
        }
        ranker.push(cas, num, &v)?;
        all_cols.push(v.clone());
        first.push(make_bracket(cas, label, v)?);
    }
    let level = |cas: &mut Cas,
                 order: usize,
                 brackets: Vec<Bracket>,
                 truncated: bool,
                 too_large: Option<String>,
                 ranker: &Ranker,
                 all_cols: &[Vec<ExprId>]|
     -> Result<Level, ControlError> {
        let symbolic_rank = if opts.symbolic_rank && too_large.is_none() {
            let mut what = None;
            budgeted(symbolic_rank(cas, all_cols, dim), &mut what)?
        } else {
            None
        };
        Ok(Level {
            order,
            brackets,
            generic_rank: ranker.generic(num.rtol),
            point_rank: ranker.at_point(num.rtol),
            symbolic_rank,
            truncated,
            too_large,
        })
    };
    levels.push(level(cas, 1, first, false, None, &ranker, &all_cols)?);
    let mut previous: Vec<(String, Vec<ExprId>)> = gens_nz.clone();
    let mut closed: Option<usize> = None;
    let mut stopped = false;
    for order in 2..=depth {
        // Nothing more to learn once the generic rank is final (full, or
        // closed) and the point has reached it: the rank at any point is
        // at most the generic rank of the whole Lie algebra.
        let done = levels.last().is_some_and(|l| {
            (l.generic_rank == dim || closed.is_some())
                && l.point_rank.rank().is_none_or(|r| r >= l.generic_rank)
        });
        if done || previous.is_empty() {
            break;
        }
        let mut next: Vec<(String, Vec<ExprId>)> = Vec::new();
        let mut brackets = Vec::new();
        let mut truncated = false;
        let mut too_large = None;
        'outer: for (gl, gv) in &gens_nz {
            for (yl, yv) in &previous {
                if gv == yv {
                    continue;
                }
                if next.len() >= opts.max_per_level {
                    truncated = true;
                    break 'outer;
                }
                let Some(b) = budgeted(lie_bracket(cas, gv, yv, z), &mut too_large)? else {
                    break 'outer;
                };
                if is_zero_vec(cas, &b) || seen.check(cas, &b)? {
                    continue;
                }
                let label = format!("[{gl}, {yl}]");
                ranker.push(cas, num, &b)?;
                all_cols.push(b.clone());
                brackets.push(make_bracket(cas, label.clone(), b.clone())?);
                next.push((label, b));
            }
        }
        let before = levels.last().map_or(0, |l| l.generic_rank);
        let incomplete = truncated || too_large.is_some();
        stopped = too_large.is_some();
        levels.push(level(
            cas, order, brackets, truncated, too_large, &ranker, &all_cols,
        )?);
        let after = levels.last().map_or(0, |l| l.generic_rank);
        if closed.is_none() && after == before && after < dim && !incomplete {
            closed = Some(order - 1);
        }
        previous = next;
        if stopped {
            break;
        }
    }
    let last = levels.last().expect("level 1");
    let verdict = if let Some(l) = levels.iter().find(|l| l.generic_rank == dim) {
        Verdict::Yes { depth: l.order }
    } else if let Some(c) =
        closed.or_else(|| (previous.is_empty() && !stopped).then_some(last.order))
    {
        Verdict::No {
            closed_at: c,
            rank: last.generic_rank,
        }
    } else {
        Verdict::Undecided {
            depth: last.order,
            rank: last.generic_rank,
        }
    };
    let full_at_point = levels
        .iter()
        .find(|l| l.point_rank == PointRank::Rank(dim))
        .map(|l| l.order);
    Ok(Tower {
        coords: z.to_vec(),
        levels,
        verdict,
        full_at_point,
    })
}

fn sym_name(s: &Symbol) -> String {
    s.to_string()
}

/// The Lie algebra subspaces and the horizontal lifts' tower.
fn horizontal(
    cas: &mut Cas,
    red: &Reduction,
    model: &Model,
    kind: Connection,
    a: &Matrix,
    opts: &Options,
    num: &Numeric,
) -> Result<Horizontal, ControlError> {
    let n = red.group.dim();
    let m = a.cols();
    let r = model.shape_symbols(0);
    let names: Vec<String> = model.shape_coords.clone();
    let a = a.simplify(cas)?;
    let cols: Vec<Vec<ExprId>> = (0..m).map(|j| a.column_entries(j)).collect();
    let mut h = Subspaces {
        group: &red.group,
        r: &r,
        names: &names,
        cols: &cols,
        num,
        seen: Seen::default(),
        fiber: Ranker::new(num),
        total: Ranker::new(num),
        levels: Vec::new(),
    };
    let closed = h.build(cas, red.curvature.get(&kind), opts)?;
    let algebra = h.levels;
    let verdict = |rank_of: &dyn Fn(&AlgebraLevel) -> usize| -> Verdict {
        let last = algebra.last().expect("𝔥₁");
        if let Some(l) = algebra.iter().find(|l| rank_of(l) == n) {
            Verdict::Yes { depth: l.k }
        } else if let Some(c) = closed {
            Verdict::No {
                closed_at: c,
                rank: rank_of(last),
            }
        } else {
            Verdict::Undecided {
                depth: last.k,
                rank: rank_of(last),
            }
        }
    };
    let fiber = verdict(&|l| l.fiber_rank);
    let total = verdict(&|l| l.total_rank);
    let at_point = |rank_of: &dyn Fn(&AlgebraLevel) -> PointRank| {
        algebra
            .iter()
            .find(|l| rank_of(l) == PointRank::Rank(n))
            .map(|l| l.k)
    };
    let fiber_at_point = at_point(&|l| l.fiber_rank_at_point);
    let total_at_point = at_point(&|l| l.total_rank_at_point);
    let lifts = horizontal_lifts(cas, red, &names, &cols);
    let tower = tower(cas, &lift_coordinates(model), lifts, opts, num)?;
    let mut columns = Vec::with_capacity(m);
    for (j, c) in cols.iter().enumerate() {
        columns.push(make_bracket(cas, format!("A(∂_{})", names[j]), c.clone())?);
    }
    Ok(Horizontal {
        connection: kind,
        kinematic: red.case == Case::PurelyKinematic,
        a,
        columns,
        algebra,
        fiber,
        total,
        fiber_at_point,
        total_at_point,
        tower,
    })
}

/// The coordinates of `Q = G × M`: group, then shape.
fn lift_coordinates(model: &Model) -> Vec<Symbol> {
    let mut z: Vec<Symbol> = model
        .group_coords
        .iter()
        .map(|c| Symbol::new(c, 0))
        .collect();
    z.extend(model.shape_symbols(0));
    z
}

/// The horizontal lifts `X_j = (T(g)(−A(∂_j)), ∂_j)` of the shape
/// directions to `Q = G × M`.
fn horizontal_lifts(
    cas: &mut Cas,
    red: &Reduction,
    names: &[String],
    cols: &[Vec<ExprId>],
) -> Vec<(String, Vec<ExprId>)> {
    let m = cols.len();
    let mut gens = Vec::with_capacity(m);
    for (j, c) in cols.iter().enumerate() {
        let minus: Vec<ExprId> = c.iter().map(|&e| cas.neg(e)).collect();
        let mut v = red.group.reconstruct(cas, &minus);
        for i in 0..m {
            v.push(if i == j { cas.one() } else { cas.zero() });
        }
        gens.push((format!("X_{}", names[j]), v));
    }
    gens
}

/// Labelled Lie algebra elements.
type Elements = Vec<(String, Vec<ExprId>)>;

/// The Lie algebra subspaces `𝔥₁ ⊂ 𝔥₂ ⊂ …` of a connection with columns
/// `A(∂_j)`, built level by level, with the ranks of the fiber part and of
/// the whole so far.
struct Subspaces<'a> {
    group: &'a Group,
    r: &'a [Symbol],
    names: &'a [String],
    cols: &'a [Vec<ExprId>],
    num: &'a Numeric,
    seen: Seen,
    fiber: Ranker,
    total: Ranker,
    levels: Vec<AlgebraLevel>,
}

impl Subspaces<'_> {
    /// Every level up to `opts.algebra_depth` (or until the ranks are full,
    /// the subspaces close, or an element is too large); returns the level
    /// at which they closed, if they did.
    fn build(
        &mut self,
        cas: &mut Cas,
        known: Option<&Curvature>,
        opts: &Options,
    ) -> Result<Option<usize>, ControlError> {
        let n = self.group.dim();
        self.first(cas)?;
        let mut prev: Elements = Vec::new();
        let mut upto: Elements = Vec::new();
        let mut stopped = false;
        if opts.algebra_depth >= 2 {
            prev = self.second(cas, known)?;
            upto.extend(prev.iter().cloned());
            stopped = self.levels.last().is_some_and(|l| l.too_large.is_some());
        }
        let mut closed: Option<usize> = None;
        for k in 3..=opts.algebra_depth {
            if stopped {
                break;
            }
            if prev.is_empty() {
                closed.get_or_insert(k - 1);
                break;
            }
            let last = self.levels.last().expect("𝔥₂");
            let reached = |p: PointRank, generic: usize| p.rank().is_none_or(|x| x >= generic);
            if (last.fiber_rank == n && last.total_rank == n || closed.is_some())
                && reached(last.fiber_rank_at_point, last.fiber_rank)
                && reached(last.total_rank_at_point, last.total_rank)
            {
                break;
            }
            let before = last.total_rank;
            let next = self.higher(cas, k, &prev, &upto, opts)?;
            let level = self.levels.last().expect("𝔥_k");
            let incomplete = level.truncated || level.too_large.is_some();
            stopped = level.too_large.is_some();
            let after = level.total_rank;
            if closed.is_none() && after == before && after < n && !incomplete {
                closed = Some(k - 1);
            }
            upto.extend(next.iter().cloned());
            prev = next;
        }
        if prev.is_empty() && closed.is_none() && !stopped {
            closed = Some(self.levels.last().map_or(1, |l| l.k));
        }
        Ok(closed)
    }

    /// Whether `v` is new: neither zero nor seen before (up to sign); it
    /// is remembered as seen.
    fn fresh(&mut self, cas: &mut Cas, v: &[ExprId]) -> Result<bool, ControlError> {
        Ok(!is_zero_vec(cas, v) && !self.seen.check(cas, v)?)
    }

    /// Adds `v` to the level's elements and to the ranks (the whole's too
    /// when `in_total`).
    fn record(
        &mut self,
        cas: &mut Cas,
        own: &mut Ranker,
        elems: &mut Vec<Bracket>,
        label: &str,
        v: &[ExprId],
        in_total: bool,
    ) -> Result<(), ControlError> {
        self.fiber.push(cas, self.num, v)?;
        if in_total {
            self.total.push(cas, self.num, v)?;
        }
        own.push(cas, self.num, v)?;
        elems.push(make_bracket(cas, label.to_string(), v.to_vec())?);
        Ok(())
    }

    /// Records level `k`.
    fn push_level(
        &mut self,
        k: usize,
        own: &Ranker,
        elements: Vec<Bracket>,
        truncated: bool,
        too_large: Option<String>,
    ) {
        let rtol = self.num.rtol;
        let first = k == 1;
        self.levels.push(AlgebraLevel {
            k,
            rank: own.generic(rtol),
            fiber_rank: self.fiber.generic(rtol),
            total_rank: if first { 0 } else { self.total.generic(rtol) },
            fiber_rank_at_point: self.fiber.at_point(rtol),
            total_rank_at_point: if first {
                PointRank::Rank(0)
            } else {
                self.total.at_point(rtol)
            },
            elements,
            truncated,
            too_large,
        });
    }

    /// `𝔥₁`: the columns `A(∂_j)`.
    fn first(&mut self, cas: &mut Cas) -> Result<(), ControlError> {
        let mut elems = Vec::new();
        let mut own = Ranker::new(self.num);
        for (j, c) in self.cols.iter().enumerate() {
            if self.fresh(cas, c)? {
                let label = format!("A(∂_{})", self.names[j]);
                self.record(cas, &mut own, &mut elems, &label, c, false)?;
            }
        }
        self.push_level(1, &own, elems, false, None);
        Ok(())
    }

    /// `𝔥₂`: `DA(∂_i, ∂_j) = ∂_i A_j − ∂_j A_i − [A_i, A_j]`, the
    /// reduction's curvature of the same connection when it has it
    /// (computed without differentiating quotients).
    fn second(
        &mut self,
        cas: &mut Cas,
        known: Option<&Curvature>,
    ) -> Result<Elements, ControlError> {
        let (n, m) = (self.group.dim(), self.cols.len());
        let mut elems = Vec::new();
        let mut own = Ranker::new(self.num);
        let mut too_large = None;
        let mut prev = Vec::new();
        'pairs: for i in 0..m {
            for j in i + 1..m {
                let v = match known.and_then(|c| c.iter().find(|(p, _)| *p == (i, j))) {
                    Some((_, v)) => simplify_all(cas, v)?,
                    None => {
                        let (ci, cj) = (&self.cols[i], &self.cols[j]);
                        let br = self.group.bracket(cas, ci, cj);
                        let mut v = Vec::with_capacity(n);
                        for k in 0..n {
                            let d1 = cas.diff(cj[k], &self.r[i]);
                            let d2 = cas.diff(ci[k], &self.r[j]);
                            let s = cas.sub(d1, d2);
                            let s = cas.sub(s, br[k]);
                            let Some(e) = budgeted(cas.simplify(s), &mut too_large)? else {
                                break 'pairs;
                            };
                            v.push(e);
                        }
                        v
                    }
                };
                if self.fresh(cas, &v)? {
                    let label = format!("DA(∂_{}, ∂_{})", self.names[i], self.names[j]);
                    self.record(cas, &mut own, &mut elems, &label, &v, true)?;
                    prev.push((label, v));
                }
            }
        }
        self.push_level(2, &own, elems, false, too_large);
        Ok(prev)
    }

    /// `D_i ξ = ∂_i ξ − [A_i, ξ]`.
    fn covariant(&self, cas: &mut Cas, i: usize, xi: &[ExprId]) -> Result<Vec<ExprId>, CasError> {
        let br = self.group.bracket(cas, &self.cols[i], xi);
        let mut out = Vec::with_capacity(xi.len());
        for k in 0..self.group.dim() {
            let d = cas.diff(xi[k], &self.r[i]);
            let s = cas.sub(d, br[k]);
            out.push(cas.simplify(s)?);
        }
        Ok(out)
    }

    /// `𝔥_k`, `k ≥ 3`: covariant derivatives of the last level's elements
    /// and their brackets with every element so far.
    fn higher(
        &mut self,
        cas: &mut Cas,
        k: usize,
        prev: &Elements,
        upto: &Elements,
        opts: &Options,
    ) -> Result<Elements, ControlError> {
        let n = self.group.dim();
        let mut next: Elements = Vec::new();
        let mut elems = Vec::new();
        let mut own = Ranker::new(self.num);
        let mut truncated = false;
        let mut too_large = None;
        'outer: for (xl, xv) in prev {
            let mut cands: Elements = Vec::new();
            for (i, name) in self.names.iter().enumerate() {
                let Some(v) = budgeted(self.covariant(cas, i, xv), &mut too_large)? else {
                    break 'outer;
                };
                cands.push((format!("D_{name} {xl}"), v));
            }
            for (yl, yv) in upto {
                if yv == xv {
                    continue;
                }
                let b = self.group.bracket(cas, xv, yv);
                let mut v = Vec::with_capacity(n);
                for e in b {
                    let Some(e) = budgeted(cas.simplify(e), &mut too_large)? else {
                        break 'outer;
                    };
                    v.push(e);
                }
                cands.push((format!("[{xl}, {yl}]"), v));
            }
            for (label, v) in cands {
                if !self.fresh(cas, &v)? {
                    continue;
                }
                if next.len() >= opts.max_per_level {
                    truncated = true;
                    break 'outer;
                }
                self.record(cas, &mut own, &mut elems, &label, &v, true)?;
                next.push((label, v));
            }
        }
        self.push_level(k, &own, elems, truncated, too_large);
        Ok(next)
    }
}

/// A copy of the model whose drives have no default laws.
fn with_free_drives(model: &Model) -> Model {
    let mut free = model.clone();
    for d in &mut free.drives {
        d.law = None;
    }
    free
}

/// A right-hand side split as `f` and the input fields `hᵢ`.
type Split = (Vec<ExprId>, Vec<Vec<ExprId>>);

/// The drift analysis of the reduced equations.
fn drift(
    cas: &mut Cas,
    model: &Model,
    red: &Reduction,
    opts: &Options,
    num: &Numeric,
    notes: &mut Vec<String>,
) -> Result<Option<Result<Drift, String>>, ControlError> {
    let eq = &red.equations;
    let mut state = eq.state.clone();
    let mut inputs = eq.inputs.clone();
    let mut rhs = eq.rhs.clone();
    // Which inputs are shape velocities: the free drives, in order.
    let free: Vec<&Drive> = model.drives.iter().filter(|d| d.law.is_none()).collect();
    let velocity: Vec<bool> = if free.len() == inputs.len() {
        free.iter().map(|d| d.mode == DriveMode::Velocity).collect()
    } else {
        vec![false; inputs.len()]
    };
    // Symbols allowed in the equations.
    let params: Vec<Symbol> = model
        .params
        .iter()
        .map(|p| Symbol::new(&p.name, 0))
        .collect();
    for &e in &rhs {
        for s in cas.free_symbols(e) {
            if !(state.contains(&s) || inputs.contains(&s) || params.contains(&s)) {
                return Ok(Some(Err(format!(
                    "the reduced equations depend on `{s}`, which is neither a state, an input nor a parameter (a time-varying law?)"
                ))));
            }
        }
    }
    let affine =
        |cas: &mut Cas, rhs: &[ExprId], inputs: &[Symbol]| -> Result<Option<Split>, ControlError> {
            let mut f = Vec::with_capacity(rhs.len());
            let mut h = vec![Vec::with_capacity(rhs.len()); inputs.len()];
            for &e in rhs {
                match cas.linear_coefficients(e, inputs)? {
                    Some((coef, rest)) => {
                        for (i, c) in coef.into_iter().enumerate() {
                            h[i].push(cas.simplify(c)?);
                        }
                        f.push(cas.simplify(rest)?);
                    }
                    None => return Ok(None),
                }
            }
            Ok(Some((f, h)))
        };
    let mut extended = Vec::new();
    let mut split = affine(cas, &rhs, &inputs)?;
    let extend = match opts.extension {
        Extension::Always => velocity.iter().any(|&v| v),
        Extension::Auto => split.is_none() && velocity.iter().any(|&v| v),
        Extension::Never => false,
    };
    if let Some((f, _)) = &split {
        if !extend && f.iter().all(|&e| e == cas.zero()) {
            return Ok(None);
        }
    }
    if extend {
        let mut new_inputs = Vec::new();
        for (u, &v) in eq.inputs.iter().zip(&velocity) {
            if v {
                state.push(u.clone());
                let du = u.dot();
                rhs.push(cas.symbol(du.clone()));
                new_inputs.push(du);
                extended.push(u.clone());
            } else {
                new_inputs.push(u.clone());
            }
        }
        inputs = new_inputs;
        notes.push(format!(
            "drift analysis: the velocity input{} {} made state{}, {} the input{} (the equations are {}affine in the shape velocities)",
            if extended.len() > 1 { "s" } else { "" },
            extended.iter().map(sym_name).collect::<Vec<_>>().join(", "),
            if extended.len() > 1 { "s" } else { "" },
            extended.iter().map(|u| sym_name(&u.dot())).collect::<Vec<_>>().join(", "),
            if extended.len() > 1 { "s" } else { "" },
            if split.is_none() { "not " } else { "" },
        ));
        split = affine(cas, &rhs, &inputs)?;
    }
    let Some((f, h)) = split else {
        return Ok(Some(Err(
            "the reduced equations are not affine in their inputs (and no velocity input can be extended): x' = f(x) + Σ hᵢ(x) uᵢ does not apply".into(),
        )));
    };
    let mut gens = vec![("f".to_string(), f.clone())];
    for (u, hv) in inputs.iter().zip(&h) {
        gens.push((format!("h[{u}]"), hv.clone()));
    }
    let tw = tower(cas, &state, gens, opts, num)?;
    let equilibrium_at_point = num
        .at_point(cas, &f)?
        .map(|v| v.iter().all(|x| x.abs() <= 1e-12));
    let mut bad = Vec::new();
    for (u, hv) in inputs.iter().zip(&h) {
        let mut too_large = None;
        let hf = budgeted(lie_bracket(cas, hv, &f, &state), &mut too_large)?;
        let b = match hf {
            Some(hf) => budgeted(lie_bracket(cas, hv, &hf, &state), &mut too_large)?,
            None => None,
        };
        let Some(b) = b else {
            notes.push(format!(
                "[h[{u}], [h[{u}], f]] exceeds the CAS size budget ({}): Lemma 4.2.1 not checked",
                too_large.unwrap_or_default()
            ));
            continue;
        };
        let zero = is_zero_vec(cas, &b);
        let zero_at_point = num
            .at_point(cas, &b)?
            .map(|v| v.iter().all(|x| x.abs() <= 1e-12));
        let label = format!("[h[{u}], [h[{u}], f]]");
        bad.push(BadBracket {
            input: u.clone(),
            bracket: make_bracket(cas, label, b)?,
            zero,
            zero_at_point,
        });
    }
    Ok(Some(Ok(Drift {
        state,
        inputs,
        extended,
        f,
        h,
        tower: tw,
        equilibrium_at_point,
        bad_brackets: bad,
    })))
}

/// Analyses a model: reduces it (with free drives when
/// [`Options::free_drives`]) and runs both analyses.
pub fn analyze(model: &Model, opts: &Options) -> Result<Controllability, ControlError> {
    let freed;
    let model = if opts.free_drives && model.drives.iter().any(|d| d.law.is_some()) {
        freed = with_free_drives(model);
        &freed
    } else {
        model
    };
    // Lie brackets differentiate the vector fields symbolically: they need
    // closed forms.
    let red = routh_compiler::mechanics::reduce_with(
        model,
        routh_compiler::mechanics::implicit::Form::Closed,
    )?;
    analyze_reduction(model, &red, opts)
}

/// Analyses a model's reduction as it is (its drives and laws as reduced).
pub fn analyze_reduction(
    model: &Model,
    red: &Reduction,
    opts: &Options,
) -> Result<Controllability, ControlError> {
    if !red.implicits.is_empty() {
        return err(format!(
            "{}'s reduction has implicit connections; controllability brackets its vector fields symbolically and needs closed forms (reduce with `Form::Closed`)",
            model.name
        ));
    }
    let mut cas = red.cas.clone();
    let mut params: Vec<(String, f64)> = model
        .params
        .iter()
        .map(|p| (p.name.clone(), p.default))
        .collect();
    for (name, v) in &opts.params {
        match params.iter_mut().find(|(n, _)| n == name) {
            Some(slot) => slot.1 = *v,
            None => return err(format!("`{name}` is not a parameter of {}", model.name)),
        }
    }
    let num = Numeric {
        params: params
            .iter()
            .map(|(n, v)| (Symbol::new(n, 0), *v))
            .collect(),
        point: opts
            .point
            .iter()
            .map(|(n, v)| (Symbol::from_primed(n), *v))
            .collect(),
        samples: opts.samples.max(1),
        seed: opts.seed,
        rtol: opts.tolerance,
    };
    let mut notes = Vec::new();
    for (name, _) in &opts.point {
        let s = Symbol::from_primed(name);
        let eq = &red.equations;
        let known = model.coordinate_symbols().contains(&s)
            || eq.state.contains(&s)
            || eq.inputs.contains(&s);
        if !known {
            notes.push(format!(
                "the point names `{name}`, which is neither a coordinate nor a state: ignored"
            ));
        }
    }
    let order = [
        Connection::Nonholonomic,
        Connection::Stokes,
        Connection::Mechanical,
    ];
    let kinematic = red.case == Case::PurelyKinematic;
    let kinds: Vec<Connection> = match opts.connections {
        Connections::Auto => order
            .iter()
            .copied()
            .find(|&k| red.connection(k).is_some())
            .into_iter()
            .collect(),
        Connections::All => order
            .iter()
            .copied()
            .filter(|&k| red.connection(k).is_some())
            .collect(),
        Connections::Only(k) => {
            if red.connection(k).is_none() {
                notes.push(format!(
                    "the model has no {} connection",
                    label(k, kinematic)
                ));
            }
            red.connection(k)
                .is_some()
                .then_some(k)
                .into_iter()
                .collect()
        }
    };
    let mut hs = Vec::new();
    for k in kinds {
        let a = red.connection(k).expect("present").clone();
        hs.push(horizontal(&mut cas, red, model, k, &a, opts, &num)?);
    }
    let drift = drift(&mut cas, model, red, opts, &num, &mut notes)?;
    if drift.is_none() {
        notes.push("the reduced equations have no drift (f = 0): the horizontal analysis is the whole story".into());
    }
    Ok(Controllability {
        model: model.name.clone(),
        case: red.case,
        group: format!("{}({})", model.group.name(), model.group_coords.join(", ")),
        shape: model.shape_coords.clone(),
        params,
        point: opts.point.clone(),
        options: opts.clone(),
        horizontal: hs,
        drift,
        notes,
        cas,
    })
}

impl Controllability {
    /// One level's brackets, labels aligned, after a note if the CAS's
    /// size budget stopped the level.
    fn write_brackets(&self, s: &mut String, brackets: &[Bracket], too_large: &Option<String>) {
        if let Some(why) = too_large {
            let _ = writeln!(s, "      (stopped here: {why} exceeds the CAS size budget)");
        }
        let w = brackets
            .iter()
            .map(|b| b.label.chars().count())
            .max()
            .unwrap_or(0);
        for b in brackets {
            let pad = w - b.label.chars().count();
            let _ = writeln!(
                s,
                "      {}{} = {}",
                b.label,
                " ".repeat(pad),
                self.vec_text(&b.shown)
            );
        }
    }

    fn vec_text(&self, v: &[ExprId]) -> String {
        let parts: Vec<String> = v.iter().map(|&e| self.cas.to_text(e)).collect();
        format!("({})", parts.join(", "))
    }

    fn write_tower(&self, s: &mut String, t: &Tower, what: &str) {
        let coords: Vec<String> = t.coords.iter().map(sym_name).collect();
        let _ = writeln!(s, "  {what}, dim {} on ({})", t.dim(), coords.join(", "));
        let _ = writeln!(
            s,
            "    level  brackets  rank (generic)  rank (at the point){}",
            if self.options.symbolic_rank {
                "  rank (exact)"
            } else {
                ""
            }
        );
        for l in &t.levels {
            let _ = writeln!(
                s,
                "    {:<5}  {:<8}  {:<14}  {}{}{}",
                l.order,
                l.brackets.len(),
                l.generic_rank,
                l.point_rank.text(),
                l.symbolic_rank
                    .map_or(String::new(), |r| format!("{:>20}", r)),
                if l.truncated { "  (truncated)" } else { "" }
            );
        }
        for l in &t.levels {
            let _ = writeln!(s, "    level {}:", l.order);
            if l.brackets.is_empty() {
                let _ = writeln!(s, "      (nothing new)");
            }
            self.write_brackets(s, &l.brackets, &l.too_large);
        }
    }

    /// Theorem 4.2.3: the Stokes or kinematic limit whose horizontal lifts
    /// satisfy LARC, when the system with drift was analysed (it is then
    /// accessible modulo momentum).
    pub fn dissipative_limit(&self) -> Option<&Horizontal> {
        if !matches!(self.drift, Some(Ok(_))) {
            return None;
        }
        self.horizontal.iter().find(|h| {
            (h.connection == Connection::Stokes || h.kinematic) && h.tower.verdict.holds()
        })
    }

    /// A readable text report: per analysis, the brackets level by level,
    /// the ranks and the verdicts.
    pub fn report(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "controllability of {} ({}; {} × ({}))",
            self.model,
            self.case.name(),
            self.group,
            self.shape.join(", ")
        );
        let assignments = |xs: &[(String, f64)]| -> Vec<String> {
            xs.iter().map(|(n, v)| format!("{n} = {v}")).collect()
        };
        let ps = assignments(&self.params);
        let _ = writeln!(
            s,
            "parameters: {}",
            if ps.is_empty() {
                "none".into()
            } else {
                ps.join(", ")
            }
        );
        let pt = assignments(&self.point);
        let _ = writeln!(
            s,
            "point: {}",
            if pt.is_empty() {
                "every coordinate and state 0".into()
            } else {
                format!("{} (every other coordinate and state 0)", pt.join(", "))
            }
        );
        let _ = writeln!(s, "ranks: SVD of the unit-normalised columns, singular values above {:e} of the largest; generic = largest over {} pseudo-random points (seed {})", self.options.tolerance, self.options.samples.max(1), self.options.seed);
        for h in &self.horizontal {
            let n = h.a.rows();
            let _ = writeln!(s);
            let _ = writeln!(
                s,
                "horizontal motion through the {} connection, ξ = -A(r) r'",
                h.name()
            );
            for c in &h.columns {
                let _ = writeln!(s, "  {} = {}", c.label, self.vec_text(&c.shown));
            }
            let _ = writeln!(
                s,
                "  Lie algebra subspaces (Definition 4.2.11), dim 𝔤 = {n}"
            );
            let _ = writeln!(
                s,
                "    k  elements  rank 𝔥_k  rank 𝔥_1+…+𝔥_k (point)  rank 𝔥_2+…+𝔥_k (point)"
            );
            for l in &h.algebra {
                let _ = writeln!(
                    s,
                    "    {:<2} {:<8}  {:<8}  {:<22}  {}{}",
                    l.k,
                    l.elements.len(),
                    l.rank,
                    format!("{} ({})", l.fiber_rank, l.fiber_rank_at_point.text()),
                    if l.k == 1 {
                        "-".into()
                    } else {
                        format!("{} ({})", l.total_rank, l.total_rank_at_point.text())
                    },
                    if l.truncated { "  (truncated)" } else { "" }
                );
            }
            for l in &h.algebra {
                let _ = writeln!(s, "    𝔥_{}:", l.k);
                if l.elements.is_empty() {
                    let _ = writeln!(s, "      (nothing new)");
                }
                self.write_brackets(&mut s, &l.elements, &l.too_large);
            }
            let at = |k: Option<usize>| match k {
                Some(k) => format!("yes at the point (k = {k})"),
                None => "not at the point".into(),
            };
            let _ = writeln!(
                s,
                "  fiber controllable (𝔤 = 𝔥_1 + 𝔥_2 + …, Theorem 4.2.2): {}; {}",
                h.fiber.text(n),
                at(h.fiber_at_point)
            );
            let _ = writeln!(
                s,
                "  totally controllable (𝔤 = 𝔥_2 + 𝔥_3 + …, Theorem 4.2.2): {}; {}",
                h.total.text(n),
                at(h.total_at_point)
            );
            self.write_tower(
                &mut s,
                &h.tower,
                "Lie bracket tower of the horizontal lifts on Q = G × M",
            );
            let _ = writeln!(
                s,
                "  LARC (Chow): {}; {}",
                h.tower.verdict.text(h.tower.dim()),
                match h.tower.full_at_point {
                    Some(k) => format!("full rank at the point from level {k}"),
                    None => "not of full rank at the point within the depth".into(),
                }
            );
        }
        match &self.drift {
            None => {}
            Some(Err(why)) => {
                let _ = writeln!(s);
                let _ = writeln!(s, "system with drift: refused: {why}");
            }
            Some(Ok(d)) => {
                let _ = writeln!(s);
                let st: Vec<String> = d.state.iter().map(sym_name).collect();
                let us: Vec<String> = d.inputs.iter().map(sym_name).collect();
                let _ = writeln!(
                    s,
                    "system with drift x' = f(x) + Σ h_i(x) u_i, state ({}), inputs ({})",
                    st.join(", "),
                    us.join(", ")
                );
                self.write_tower(
                    &mut s,
                    &d.tower,
                    "accessibility distribution (Definition 4.2.5)",
                );
                let _ = writeln!(
                    s,
                    "  accessible (LARC, Theorem 4.2.1): {}; {}",
                    d.tower.verdict.text(d.tower.dim()),
                    match d.tower.full_at_point {
                        Some(k) => format!("full rank at the point from level {k}"),
                        None => "not of full rank at the point within the depth".into(),
                    }
                );
                let _ = writeln!(
                    s,
                    "  the point is {}an equilibrium",
                    match d.equilibrium_at_point {
                        Some(true) => "",
                        Some(false) => "not ",
                        None => "singular, not ",
                    }
                );
                let _ = writeln!(s, "  bad brackets (Lemma 4.2.1):");
                for b in &d.bad_brackets {
                    let _ = writeln!(
                        s,
                        "    {} = {}{}",
                        b.bracket.label,
                        self.vec_text(&b.bracket.shown),
                        if b.zero { "  (identically zero)" } else { "" }
                    );
                }
                let _ = writeln!(
                    s,
                    "  STLC from equilibria (Lemma 4.2.1): {}",
                    if d.stlc_from_equilibria() {
                        "yes: accessible and every [h_i, [h_i, f]] = 0".to_string()
                    } else if !d.tower.verdict.holds() {
                        "not shown: accessibility not established".to_string()
                    } else if d.inputs.is_empty() {
                        "not shown: no inputs".to_string()
                    } else {
                        "not shown: some [h_i, [h_i, f]] ≠ 0 (the lemma is sufficient only)"
                            .to_string()
                    }
                );
            }
        }
        if let Some(h) = self.dissipative_limit() {
            let _ = writeln!(s);
            let _ = writeln!(s, "Theorem 4.2.3: the {} limit is controllable (LARC), so the system with dissipation is accessible modulo momentum", h.name());
        }
        if !self.notes.is_empty() {
            let _ = writeln!(s);
            for n in &self.notes {
                let _ = writeln!(s, "note: {n}");
            }
        }
        s
    }
}

/// The bracket values of a tower at a point, as a map from label to
/// values (for tests and tables).
pub fn values_at(
    c: &Controllability,
    t: &Tower,
    point: &[(String, f64)],
) -> Result<BTreeMap<String, Option<Vec<f64>>>, ControlError> {
    let num = Numeric {
        params: c
            .params
            .iter()
            .map(|(n, v)| (Symbol::new(n, 0), *v))
            .collect(),
        point: point
            .iter()
            .map(|(n, v)| (Symbol::from_primed(n), *v))
            .collect(),
        samples: 1,
        seed: 0,
        rtol: c.options.tolerance,
    };
    let mut out = BTreeMap::new();
    for b in t.brackets() {
        out.insert(b.label.clone(), num.at_point(&c.cas, &b.value)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(name: &str) -> Model {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../models")
            .join(format!("{name}.model"));
        routh_compiler::model::load(&path).unwrap_or_else(|d| panic!("{name}: {d:?}"))
    }

    fn at(point: &[(&str, f64)]) -> Options {
        Options {
            point: point.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
            ..Options::default()
        }
    }

    fn eval(cas: &Cas, v: &[ExprId], env: &[(&str, f64)]) -> Vec<f64> {
        let f = |s: &Symbol| {
            env.iter()
                .find(|(n, _)| s.primes == 0 && **n == *s.name)
                .map(|(_, x)| *x)
        };
        v.iter().map(|&e| cas.eval(e, &f).unwrap()).collect()
    }

    fn bracket<'a>(t: &'a Tower, label: &str) -> &'a Bracket {
        t.brackets()
            .find(|b| b.label == label)
            .unwrap_or_else(|| panic!("no bracket {label}"))
    }

    /// The kinematic car on (x, y, θ, φ, ν): rank 2, 3, 4, 5 — full rank
    /// at level 4, not 3 (the rolled distance ν is the fifth direction);
    /// LARC holds. At φ = 0 level 4 has rank 4 and level 5 is needed; at
    /// cos φ = 0 the fields have a pole.
    #[test]
    fn kinematic_car_bracket_tower() {
        let m = load("kinematic_car");
        let c = analyze(&m, &at(&[("phi", 0.3), ("theta", 0.7)])).unwrap();
        assert!(c.drift.is_none(), "driftless");
        assert_eq!(c.horizontal.len(), 1);
        let h = &c.horizontal[0];
        assert_eq!(
            (h.connection, h.kinematic),
            (Connection::Nonholonomic, true)
        );
        let t = &h.tower;
        assert_eq!(t.dim(), 5);
        assert_eq!(&t.generic_ranks()[..4], &[2, 3, 4, 5]);
        assert_eq!(t.verdict, Verdict::Yes { depth: 4 });
        assert_eq!(t.full_at_point, Some(4));
        // [X_phi, X_nu] = (0, 0, sec²φ/l, 0, 0), not the thesis's Eq. 253.
        let b = bracket(t, "[X_phi, X_nu]");
        let env = [
            ("x", 0.1),
            ("y", -0.4),
            ("theta", 0.7),
            ("phi", 0.3),
            ("nu", 2.0),
            ("l", 1.0),
        ];
        let v = eval(&c.cas, &b.value, &env);
        let sec2 = 1.0 / 0.3f64.cos().powi(2);
        for (x, y) in v.iter().zip([0.0, 0.0, sec2, 0.0, 0.0]) {
            assert!((x - y).abs() < 1e-12, "{v:?}");
        }
        // The fields are the reduced equations' input fields.
        let eq = routh_compiler::mechanics::reduce(&m).unwrap().equations;
        let mut cas = c.cas.clone();
        for (label, u) in [("X_phi", "u_phi"), ("X_nu", "u_nu")] {
            let x = &bracket(t, label).value;
            for (k, &e) in eq.rhs.iter().enumerate() {
                let d = cas.diff(e, &Symbol::new(u, 0));
                assert!(cas.equal(d, x[k]).unwrap(), "{label} row {k}");
            }
        }

        let zero = analyze(&m, &at(&[("phi", 0.0)])).unwrap();
        let t0 = &zero.horizontal[0].tower;
        let ranks: Vec<_> = t0.point_ranks().iter().map(|r| r.rank().unwrap()).collect();
        assert_eq!(ranks, [2, 3, 4, 4, 5]);
        assert_eq!(t0.full_at_point, Some(5));
        // The exact ranks are the generic numeric ones.
        let exact = Options {
            symbolic_rank: true,
            ..Options::default()
        };
        let e = analyze(&m, &exact).unwrap();
        let te = &e.horizontal[0].tower;
        let sym: Vec<usize> = te.levels.iter().map(|l| l.symbolic_rank.unwrap()).collect();
        assert_eq!(sym, te.generic_ranks());
        // Parameters are checked.
        let bad = Options {
            params: vec![("wheelbase".into(), 2.0)],
            ..Options::default()
        };
        assert!(analyze(&m, &bad).is_err());
        let pole = analyze(&m, &at(&[("phi", std::f64::consts::FRAC_PI_2)])).unwrap();
        let tp = &pole.horizontal[0].tower;
        assert!(tp.point_ranks().iter().all(|r| *r == PointRank::Singular));
        assert_eq!(tp.verdict, Verdict::Yes { depth: 4 });
        let text = c.report();
        assert!(
            text.contains("LARC (Chow): yes (rank 5 at level 4)"),
            "{text}"
        );
        assert!(
            text.contains("[X_phi, X_nu] = (0, 0, 1/(l*cos(phi)^2), 0, 0)"),
            "{text}"
        );
    }

    /// Theorem 4.2.2 for the car: 𝔥₁ + 𝔥₂ + 𝔥₃ = 𝔤 (fiber controllable),
    /// 𝔥₂ + 𝔥₃ + 𝔥₄ = 𝔤 (totally controllable); the Stokesian car's Stokes
    /// connection is the same connection and gives the same verdicts.
    #[test]
    fn car_fiber_and_total_controllability() {
        for name in ["kinematic_car", "stokes_car"] {
            let c = analyze(&load(name), &at(&[("phi", 0.0)])).unwrap();
            let h = &c.horizontal[0];
            assert_eq!(h.fiber, Verdict::Yes { depth: 3 }, "{name}");
            assert_eq!(h.total, Verdict::Yes { depth: 4 }, "{name}");
            assert_eq!((h.fiber_at_point, h.total_at_point), (Some(3), Some(4)));
            let fr: Vec<usize> = h.algebra.iter().map(|l| l.fiber_rank).collect();
            let tr: Vec<usize> = h.algebra.iter().map(|l| l.total_rank).collect();
            assert_eq!(fr, [1, 2, 3, 3], "{name}");
            assert_eq!(tr, [0, 1, 2, 3], "{name}");
        }
    }

    /// The vertical part of the lifts' brackets is the Lie algebra
    /// computation: `T(g)⁻¹ [X̃_φ, X̃_ν] = −DA(∂_φ, ∂_ν)` and
    /// `T(g)⁻¹ [X̃_ν, [X̃_φ, X̃_ν]] = −D_ν DA(∂_φ, ∂_ν)`.
    #[test]
    fn lifted_brackets_are_the_algebra_elements() {
        let c = analyze(&load("kinematic_car"), &Options::default()).unwrap();
        let h = &c.horizontal[0];
        let env = [
            ("x", 0.3),
            ("y", 0.2),
            ("theta", -0.9),
            ("phi", 0.4),
            ("nu", 1.0),
            ("l", 1.0),
        ];
        let element = |label: &str| {
            let e = h
                .algebra
                .iter()
                .flat_map(|l| &l.elements)
                .find(|b| b.label == label);
            eval(&c.cas, &e.unwrap().value, &env)
        };
        let th: f64 = -0.9;
        for (lifted, algebra) in [
            ("[X_phi, X_nu]", "DA(∂_phi, ∂_nu)"),
            ("[X_nu, [X_phi, X_nu]]", "D_nu DA(∂_phi, ∂_nu)"),
        ] {
            let v = eval(&c.cas, &bracket(&h.tower, lifted).value, &env);
            let body = [
                th.cos() * v[0] + th.sin() * v[1],
                -th.sin() * v[0] + th.cos() * v[1],
                v[2],
            ];
            let da = element(algebra);
            for k in 0..3 {
                assert!(
                    (body[k] + da[k]).abs() < 1e-12,
                    "{lifted}: {body:?} vs {da:?}"
                );
            }
            assert_eq!(&v[3..], &[0.0, 0.0]);
        }
    }

    /// [X, X] = 0, [X, Y] = −[Y, X] and the Jacobi identity at a point.
    #[test]
    fn brackets_are_antisymmetric_and_satisfy_jacobi() {
        let mut cas = Cas::new();
        let z: Vec<Symbol> = ["x", "y", "theta"]
            .iter()
            .map(|n| Symbol::new(n, 0))
            .collect();
        let parse = |cas: &mut Cas, v: [&str; 3]| -> Vec<ExprId> {
            v.iter()
                .map(|s| routh_compiler::syntax::parse_expr(cas, s).unwrap())
                .collect()
        };
        let x = parse(&mut cas, ["cos(theta)", "sin(theta)", "y^2"]);
        let y = parse(&mut cas, ["x*y", "sin(x + theta)", "1/(2 + cos(y))"]);
        let w = parse(&mut cas, ["theta^2", "exp(x)", "x - y"]);
        let xx = lie_bracket(&mut cas, &x, &x, &z).unwrap();
        assert!(xx.iter().all(|&e| e == cas.zero()));
        let xy = lie_bracket(&mut cas, &x, &y, &z).unwrap();
        let yx = lie_bracket(&mut cas, &y, &x, &z).unwrap();
        for (&a, &b) in xy.iter().zip(&yx) {
            let s = cas.add2(a, b);
            assert!(cas.is_zero(s).unwrap());
        }
        let yw = lie_bracket(&mut cas, &y, &w, &z).unwrap();
        let wx = lie_bracket(&mut cas, &w, &x, &z).unwrap();
        let j1 = lie_bracket(&mut cas, &x, &yw, &z).unwrap();
        let j2 = lie_bracket(&mut cas, &y, &wx, &z).unwrap();
        let j3 = lie_bracket(&mut cas, &w, &xy, &z).unwrap();
        let env = [("x", 0.37), ("y", -0.81), ("theta", 1.3)];
        let (a, b, d) = (
            eval(&cas, &j1, &env),
            eval(&cas, &j2, &env),
            eval(&cas, &j3, &env),
        );
        for k in 0..3 {
            let scale = a[k].abs() + b[k].abs() + d[k].abs();
            assert!(scale > 1e-3, "a non-trivial test");
            assert!(
                (a[k] + b[k] + d[k]).abs() < 1e-12 * scale,
                "Jacobi, row {k}"
            );
        }
    }

    /// The pinned beanie (Case A): the joint cannot translate, so x and y
    /// never change — neither fiber nor totally controllable, the lifted
    /// field spans one direction, and with drift (the conserved momentum
    /// p_1 makes θ drift) the accessible directions are two of five.
    #[test]
    fn beanie_nh_a_is_not_controllable() {
        let c = analyze(&load("beanie_nh_a"), &Options::default()).unwrap();
        assert_eq!(c.case, Case::GeneralPrincipalBundle);
        let h = &c.horizontal[0];
        assert_eq!(
            (h.connection, h.kinematic),
            (Connection::Nonholonomic, false)
        );
        assert_eq!(
            h.fiber,
            Verdict::No {
                closed_at: 2,
                rank: 1
            }
        );
        assert_eq!(
            h.total,
            Verdict::No {
                closed_at: 2,
                rank: 0
            }
        );
        assert_eq!(
            h.tower.verdict,
            Verdict::No {
                closed_at: 1,
                rank: 1
            }
        );
        let d = c.drift.as_ref().unwrap().as_ref().unwrap();
        assert_eq!(d.tower.dim(), 5);
        assert_eq!(
            d.tower.verdict,
            Verdict::No {
                closed_at: 1,
                rank: 2
            }
        );
        assert!(!d.stlc_from_equilibria());
    }

    /// The Chaplygin beanie: the shape velocity enters ṗ₁ squared, so the
    /// input is extended (u_phi a state, u_phi' the input); the system is
    /// accessible (rank 7 at level 4), but [h, [h, f]] ≠ 0 — indeed
    /// ṗ₁ = l m (J_B u − p₂)²/I² ≥ 0: the forward momentum never decreases,
    /// and Lemma 4.2.1 rightly does not apply.
    #[test]
    fn chaplygin_beanie_accessibility() {
        let m = load("chaplygin_beanie");
        let c = analyze(&m, &Options::default()).unwrap();
        let d = c.drift.as_ref().unwrap().as_ref().unwrap();
        assert_eq!(d.extended, [Symbol::new("u_phi", 0)]);
        assert_eq!(d.inputs, [Symbol::new("u_phi", 1)]);
        assert_eq!(&d.tower.generic_ranks()[..4], &[2, 3, 5, 7]);
        assert_eq!(d.tower.verdict, Verdict::Yes { depth: 4 });
        assert_eq!(d.equilibrium_at_point, Some(true));
        assert_eq!(d.bad_brackets.len(), 1);
        assert!(!d.bad_brackets[0].zero);
        assert!(!d.stlc_from_equilibria());
        // Without extension the equations are refused as non-affine.
        let never = Options {
            extension: Extension::Never,
            ..Options::default()
        };
        let c = analyze(&m, &never).unwrap();
        match &c.drift {
            Some(Err(why)) => assert!(why.contains("not affine"), "{why}"),
            _ => panic!("refused"),
        }
    }

    /// The car on ice with its drives freed (φ'' and ν' the inputs): the
    /// accessibility distribution has full rank 9 at level 4 and every
    /// [hᵢ, [hᵢ, f]] vanishes, so Lemma 4.2.1 gives STLC from equilibria;
    /// its Stokes limit is the kinematic car (Theorem 4.2.3).
    #[test]
    fn car_on_ice_accessibility() {
        let c = analyze(&load("car_on_ice"), &Options::default()).unwrap();
        assert_eq!(c.horizontal[0].connection, Connection::Stokes);
        assert_eq!(c.horizontal[0].tower.verdict, Verdict::Yes { depth: 4 });
        let d = c.drift.as_ref().unwrap().as_ref().unwrap();
        assert_eq!(d.tower.dim(), 9);
        assert_eq!(d.tower.verdict, Verdict::Yes { depth: 4 });
        assert!(d.bad_brackets.iter().all(|b| b.zero));
        assert!(d.stlc_from_equilibria());
        assert!(c.report().contains("Theorem 4.2.3"));
    }

    /// The free beanie: the locked body's inertia is symmetric about the
    /// mass point, about which the joint turns it, so [f, h] lies in
    /// span{f, h}: the accessible set is two-dimensional.
    #[test]
    fn free_beanie_drift_closes_at_rank_two() {
        let c = analyze(&load("beanie"), &Options::default()).unwrap();
        assert_eq!(c.horizontal[0].connection, Connection::Mechanical);
        let d = c.drift.as_ref().unwrap().as_ref().unwrap();
        assert_eq!(
            d.tower.verdict,
            Verdict::No {
                closed_at: 1,
                rank: 2
            }
        );
    }

    #[test]
    fn numeric_rank_tolerances() {
        let e = |i: usize| {
            (0..3)
                .map(|k| if k == i { 1.0 } else { 0.0 })
                .collect::<Vec<f64>>()
        };
        assert_eq!(numeric_rank(&[], 1e-8), 0);
        assert_eq!(numeric_rank(&[vec![0.0; 3]], 1e-8), 0);
        assert_eq!(numeric_rank(&[e(0), e(1), vec![1.0, 1.0, 0.0]], 1e-8), 2);
        // Scale does not matter (down to ZERO_COLUMN of the longest
        // column); rounding residue does not count.
        assert_eq!(
            numeric_rank(&[vec![1e3, 0.0, 0.0], vec![0.0, 1e-6, 0.0]], 1e-8),
            2
        );
        assert_eq!(numeric_rank(&[e(0), vec![0.0, 1e-17, 0.0]], 1e-8), 1);
        assert_eq!(numeric_rank(&[e(0), vec![1.0, 1e-12, 0.0]], 1e-8), 1);
        assert_eq!(numeric_rank(&[e(0), vec![1.0, 1e-6, 0.0]], 1e-8), 2);
    }
}
