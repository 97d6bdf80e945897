//! Planar ideal flows and the measures of thesis Chapter 8 and §9.2.2.
//!
//! **Fields.** Every field here is axisymmetric about a centre and given in
//! polar form `(v_r, v_θ)` (THEORY.md "Flow fields"):
//!
//! | term | `v_r` | `v_θ` |
//! |---|---|---|
//! | [`Term::Source`] | `c q / r` | 0 |
//! | [`Term::Vortex`] | 0 | `c Γ / r` |
//! | [`Term::SolidRotation`] | 0 | `r Ω` |
//! | [`Term::ModifiedRankine`], `r > R` | `c q / r^ν` | `c Γ / r^ν` |
//! | [`Term::ModifiedRankine`], `r ≤ R` | core ([`RankineCore`]) | core |
//!
//! with `c = 1/(2π)` for [`Normalisation::TwoPi`] (THEORY.md's
//! `q/(2πr)`, `Γ/(2πr)`, thesis Eqs. 284–286) and `c = 1` for
//! [`Normalisation::Unit`] (the thesis's Table 6 writes `q/r`, `Γ/r`). A
//! [`Flow`] is a sum of terms with one normalisation and one centre.
//!
//! **Vorticity and divergence** (Eqs. 282–283),
//! `ω = (1/r) ∂(r v_θ)/∂r − (1/r) ∂v_r/∂θ` and
//! `∇·v = ∂v_r/∂r + (1/r)(∂v_θ/∂θ + v_r)`, which for axisymmetric fields are
//! `ω = v_θ' + v_θ/r` and `∇·v = v_r' + v_r/r`: analytic per term
//! ([`Flow::vorticity`], [`Flow::divergence`]: 0 for sources and vortices
//! away from the centre, `2Ω` for solid rotation, `(1 − ν) c Γ r^{−ν−1}`
//! outside a modified Rankine core), and by finite differences on a grid for
//! any sampled field, measured ones included ([`Samples::vorticity`],
//! [`Samples::divergence`]: `ω = ∂v_y/∂x − ∂v_x/∂y`, `∇·v = ∂v_x/∂x + ∂v_y/∂y`,
//! second-order central differences inside, second-order one-sided ones on
//! the edges). Values at the centre of a singular term are `NaN`.
//!
//! **Non-ideality coefficient** (Eq. 287) of two fields sampled on the same
//! points, [`non_ideality`]: `Σ|v₂ − v₁| / Σ(|v₂| + |v₁|)`, 0 for identical
//! fields, 1 for opposite fields or when one is zero.
//!
//! **Table 5** ([`table5`]). The first block compares point vortices of
//! strengths `Γ₁ = 1` and `Γ₂`; both have the same `1/r` profile, so
//! `|v₂ − v₁| / (|v₂| + |v₁|) = |Γ₂ − Γ₁| / (Γ₂ + Γ₁)` at every point and the
//! coefficient is that, on any grid: 1, 1/3, 0, 1/3, 1/2, 3/5, 2/3, 5/7, 3/4
//! for `Γ₂ = 0, ½, 1, 2, …, 7` — the printed values exactly (the printed
//! row `Γ₂ = 3` is garbled in the recovered text, "1 3 1 2 3 5 5 7 7 3 4";
//! the formula's 1/2 fits it). The second block adds a source `q₂` to `v₂`
//! (`Γ₁ = Γ₂ = 1`, `q₁ = 0`). With the table's own `q/r` and `Γ/r` the ratio
//! is again the same at every point, `q₂ / (Γ + √(Γ² + q₂²))`, so on any grid
//! the stated definition gives 0.123106, 0.162278, 0.236068, 0.414214
//! (`√2 − 1`), 0.535184, 0.618034 (`(√5 − 1)/2`), 0.720759, 0.780776,
//! 0.847127, 0.895043, 0.935553 for `q₂ = ¼, ⅓, ½, 1, 3/2, 2, 3, 4, 6, 9, 15`,
//! where the thesis prints 0.068545, 0.090943, 0.13458, 0.25298, 0.35057,
//! 0.429549, 0.545993, 0.625747, 0.725631, 0.805823, 0.878595. No grid and no
//! common normalisation can give the printed column: writing a printed value
//! as `c = kq/(1 + √(1 + k²q²))` (a source `k` times weaker than stated,
//! the same at every point) needs `k` = 0.551 at `q₂ = ¼`, 0.541 at 1, 0.511
//! at 9 and 0.514 at 15 — not a constant, and every same-profile pair of
//! fields gives a constant `k`. The printed numbers therefore come from a
//! source and a vortex of different radial profiles (or another norm) on a
//! grid the thesis does not give; [`table5`] reports the stated
//! definition's values beside the printed ones.
//!
//! **Table 6** ([`table6`]): the seven ideal fields compared with the
//! measured PIV field (which is not available, so only the printed
//! coefficients are given). Signs lost in the recovered text and the
//! choices made are documented on [`table6`].
//!
//! **Tail effort** (Eqs. 288–289), [`tail_effort`]:
//! `θ_net = ∫|θ̇| dt`, `θ̇_net = ∫|θ̈| dt` of a sampled tail angle. For a
//! sinusoid `A sin ωt` over `n` periods these are `4An` and `4Aωn`, so
//! `θ̇_net / θ_net = ω`: the free-swimming row of the thesis's Table 7
//! (860.36°, 5403.70°/s) has ratio 6.2807 rad/s, a 1 Hz gait (over about
//! 7.2 s at ±30°), although the text says 60 Hz.

use std::f64::consts::PI;

/// How source and vortex strengths are scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Normalisation {
    /// `v_r = q/(2πr)`, `v_θ = Γ/(2πr)` (THEORY.md, thesis Eqs. 284–286).
    TwoPi,
    /// `v_r = q/r`, `v_θ = Γ/r` (the thesis's Table 6).
    Unit,
}

impl Normalisation {
    /// The factor `c` multiplying `q` and `Γ`.
    pub fn factor(self) -> f64 {
        match self {
            Normalisation::TwoPi => 1.0 / (2.0 * PI),
            Normalisation::Unit => 1.0,
        }
    }
}

/// The core `r ≤ R` of a modified Rankine vortex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RankineCore {
    /// Constant speeds (the thesis's Table 6 prints
    /// `v_θ = −0.004913`, `v_r = 0.004913` for `r ≤ R`).
    Constant {
        /// Radial speed inside the core.
        v_r: f64,
        /// Tangential speed inside the core.
        v_theta: f64,
    },
    /// Speeds growing linearly, `v(r) = v(R) r/R`, continuous at `R` (a
    /// solid-body core as in the classic Rankine vortex).
    Matched,
}

/// One axisymmetric term of a flow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Term {
    /// A point source (sink for `q < 0`): `v_r = c q / r`.
    Source {
        /// Strength.
        q: f64,
    },
    /// A point vortex (counterclockwise for `Γ > 0`): `v_θ = c Γ / r`.
    Vortex {
        /// Circulation.
        gamma: f64,
    },
    /// Solid-body rotation: `v_θ = r Ω`.
    SolidRotation {
        /// Angular velocity.
        omega: f64,
    },
    /// A modified Rankine vortex with a source: `v_θ = c Γ / r^ν`,
    /// `v_r = c q / r^ν` outside the radius `R`, the core inside.
    ModifiedRankine {
        /// Circulation-like strength.
        gamma: f64,
        /// Source-like strength.
        q: f64,
        /// Core radius `R`.
        radius: f64,
        /// Decay exponent `ν`.
        nu: f64,
        /// The core.
        core: RankineCore,
    },
}

/// `(v_r, v_θ, ∂v_r/∂r, ∂v_θ/∂r)` at radius `r`.
type Radial = [f64; 4];

impl Term {
    fn radial(&self, r: f64, c: f64) -> Radial {
        match *self {
            Term::Source { q } => {
                if r == 0.0 {
                    return [f64::NAN; 4];
                }
                let k = c * q;
                [k / r, 0.0, -k / (r * r), 0.0]
            }
            Term::Vortex { gamma } => {
                if r == 0.0 {
                    return [f64::NAN; 4];
                }
                let k = c * gamma;
                [0.0, k / r, 0.0, -k / (r * r)]
            }
            Term::SolidRotation { omega } => [0.0, r * omega, 0.0, omega],
            Term::ModifiedRankine {
                gamma,
                q,
                radius,
                nu,
                core,
            } => {
                let (kg, kq) = (c * gamma, c * q);
                if r > radius {
                    let p = r.powf(-nu);
                    [kq * p, kg * p, -nu * kq * p / r, -nu * kg * p / r]
                } else {
                    match core {
                        RankineCore::Constant { v_r, v_theta } => [v_r, v_theta, 0.0, 0.0],
                        RankineCore::Matched => {
                            let s = radius.powf(-nu) / radius;
                            [kq * s * r, kg * s * r, kq * s, kg * s]
                        }
                    }
                }
            }
        }
    }
}

/// A planar flow: a sum of axisymmetric terms about one centre.
#[derive(Debug, Clone, PartialEq)]
pub struct Flow {
    /// The terms (none: the zero field).
    pub terms: Vec<Term>,
    /// The scaling of source and vortex strengths.
    pub normalisation: Normalisation,
    /// The centre of every term.
    pub centre: [f64; 2],
}

impl Flow {
    /// A flow of the given terms, centred at the origin.
    pub fn new(terms: Vec<Term>, normalisation: Normalisation) -> Flow {
        Flow {
            terms,
            normalisation,
            centre: [0.0, 0.0],
        }
    }

    /// The zero field.
    pub fn zero() -> Flow {
        Flow::new(Vec::new(), Normalisation::Unit)
    }

    /// The same flow about another centre.
    pub fn with_centre(mut self, centre: [f64; 2]) -> Flow {
        self.centre = centre;
        self
    }

    fn radial(&self, r: f64) -> Radial {
        let c = self.normalisation.factor();
        let mut out = [0.0; 4];
        for t in &self.terms {
            let v = t.radial(r, c);
            for k in 0..4 {
                out[k] += v[k];
            }
        }
        out
    }

    /// Polar coordinates `(r, θ)` of a point about the centre.
    pub fn polar_coordinates(&self, p: [f64; 2]) -> (f64, f64) {
        let (dx, dy) = (p[0] - self.centre[0], p[1] - self.centre[1]);
        (dx.hypot(dy), dy.atan2(dx))
    }

    /// `(v_r, v_θ)` at radius `r` from the centre.
    pub fn polar(&self, r: f64) -> (f64, f64) {
        let v = self.radial(r);
        (v[0], v[1])
    }

    /// The Cartesian velocity at a point (`NaN` at the centre of a singular
    /// term).
    pub fn velocity(&self, p: [f64; 2]) -> [f64; 2] {
        let (r, th) = self.polar_coordinates(p);
        let (vr, vt) = self.polar(r);
        let (s, c) = th.sin_cos();
        [vr * c - vt * s, vr * s + vt * c]
    }

    /// The vorticity (Eq. 282), analytically: `v_θ' + v_θ/r`.
    pub fn vorticity(&self, p: [f64; 2]) -> f64 {
        let (r, _) = self.polar_coordinates(p);
        let c = self.normalisation.factor();
        self.terms
            .iter()
            .map(|t| match t {
                // 2Ω everywhere, the centre included.
                Term::SolidRotation { omega } => 2.0 * omega,
                _ if r == 0.0 => f64::NAN,
                _ => {
                    let v = t.radial(r, c);
                    v[3] + v[1] / r
                }
            })
            .sum()
    }

    /// The divergence (Eq. 283), analytically: `v_r' + v_r/r`.
    pub fn divergence(&self, p: [f64; 2]) -> f64 {
        let (r, _) = self.polar_coordinates(p);
        let c = self.normalisation.factor();
        self.terms
            .iter()
            .map(|t| match t {
                Term::SolidRotation { .. } => 0.0,
                _ if r == 0.0 => f64::NAN,
                _ => {
                    let v = t.radial(r, c);
                    v[2] + v[0] / r
                }
            })
            .sum()
    }
}

/// A rectangular grid of `nx × ny` points, row by row (`x` fastest).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// `x` range, both ends included.
    pub x: (f64, f64),
    /// `y` range, both ends included.
    pub y: (f64, f64),
    /// Points along `x` (at least 2).
    pub nx: usize,
    /// Points along `y` (at least 2).
    pub ny: usize,
}

impl Grid {
    /// A square grid of `n × n` points on `[−h, h]²`.
    pub fn square(h: f64, n: usize) -> Grid {
        Grid {
            x: (-h, h),
            y: (-h, h),
            nx: n,
            ny: n,
        }
    }

    /// The spacing along `x`.
    pub fn dx(&self) -> f64 {
        (self.x.1 - self.x.0) / (self.nx - 1) as f64
    }

    /// The spacing along `y`.
    pub fn dy(&self) -> f64 {
        (self.y.1 - self.y.0) / (self.ny - 1) as f64
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    /// Whether the grid has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The index of point `(i, j)` (`i` along `x`).
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    /// Point `(i, j)`.
    pub fn point(&self, i: usize, j: usize) -> [f64; 2] {
        [
            self.x.0 + i as f64 * self.dx(),
            self.y.0 + j as f64 * self.dy(),
        ]
    }

    /// Every point, row by row.
    pub fn points(&self) -> Vec<[f64; 2]> {
        (0..self.ny)
            .flat_map(|j| (0..self.nx).map(move |i| (i, j)))
            .map(|(i, j)| self.point(i, j))
            .collect()
    }
}

/// A field sampled on a grid: points and vectors (a quiver plot's data).
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    /// The grid.
    pub grid: Grid,
    /// The points, row by row.
    pub points: Vec<[f64; 2]>,
    /// The velocity at each point.
    pub vectors: Vec<[f64; 2]>,
}

/// Samples a flow on a grid.
pub fn sample(flow: &Flow, grid: &Grid) -> Samples {
    let points = grid.points();
    let vectors = points.iter().map(|&p| flow.velocity(p)).collect();
    Samples {
        grid: *grid,
        points,
        vectors,
    }
}

/// `∂f/∂s` along one grid line of `n` values `f(k)` spaced `h`: central
/// differences inside, second-order one-sided differences at the ends.
fn line_derivative(n: usize, h: f64, f: impl Fn(usize) -> f64, k: usize) -> f64 {
    if n < 3 {
        return (f(1) - f(0)) / h;
    }
    if k == 0 {
        (-3.0 * f(0) + 4.0 * f(1) - f(2)) / (2.0 * h)
    } else if k == n - 1 {
        (3.0 * f(n - 1) - 4.0 * f(n - 2) + f(n - 3)) / (2.0 * h)
    } else {
        (f(k + 1) - f(k - 1)) / (2.0 * h)
    }
}

impl Samples {
    /// Measured (or any) vectors on a grid, row by row.
    ///
    /// # Panics
    ///
    /// If there are not `grid.len()` vectors or the grid has fewer than 2
    /// points along an axis.
    pub fn from_vectors(grid: Grid, vectors: Vec<[f64; 2]>) -> Samples {
        assert!(
            grid.nx >= 2 && grid.ny >= 2,
            "a grid of 2 × 2 points at least"
        );
        assert_eq!(vectors.len(), grid.len(), "one vector per grid point");
        Samples {
            points: grid.points(),
            grid,
            vectors,
        }
    }

    fn d_dx(&self, c: usize, i: usize, j: usize) -> f64 {
        let g = &self.grid;
        line_derivative(g.nx, g.dx(), |k| self.vectors[g.index(k, j)][c], i)
    }

    fn d_dy(&self, c: usize, i: usize, j: usize) -> f64 {
        let g = &self.grid;
        line_derivative(g.ny, g.dy(), |k| self.vectors[g.index(i, k)][c], j)
    }

    /// The vorticity `∂v_y/∂x − ∂v_x/∂y` at every point, by finite
    /// differences.
    pub fn vorticity(&self) -> Vec<f64> {
        let g = self.grid;
        (0..g.ny)
            .flat_map(|j| (0..g.nx).map(move |i| (i, j)))
            .map(|(i, j)| self.d_dx(1, i, j) - self.d_dy(0, i, j))
            .collect()
    }

    /// The divergence `∂v_x/∂x + ∂v_y/∂y` at every point, by finite
    /// differences.
    pub fn divergence(&self) -> Vec<f64> {
        let g = self.grid;
        (0..g.ny)
            .flat_map(|j| (0..g.nx).map(move |i| (i, j)))
            .map(|(i, j)| self.d_dx(0, i, j) + self.d_dy(1, i, j))
            .collect()
    }
}

/// The non-ideality coefficient (Eq. 287) of two fields sampled on the same
/// points: `Σ|v₂ − v₁| / Σ(|v₂| + |v₁|)`.
///
/// Points where either vector is not finite (the centre of a vortex or a
/// source) are left out of both sums. Two fields that are zero everywhere
/// are identical: 0.
///
/// # Panics
///
/// If the fields have different numbers of points.
pub fn non_ideality(v1: &[[f64; 2]], v2: &[[f64; 2]]) -> f64 {
    assert_eq!(v1.len(), v2.len(), "fields sampled on the same points");
    let norm = |v: [f64; 2]| v[0].hypot(v[1]);
    let (mut num, mut den) = (0.0, 0.0);
    for (&a, &b) in v1.iter().zip(v2) {
        if !(a.iter().chain(&b).all(|x| x.is_finite())) {
            continue;
        }
        num += norm([b[0] - a[0], b[1] - a[1]]);
        den += norm(a) + norm(b);
    }
    if den == 0.0 {
        0.0
    } else {
        num / den
    }
}

/// One row of the thesis's Table 5.
#[derive(Debug, Clone, PartialEq)]
pub struct Table5Row {
    /// `Γ₁` of the baseline vortex.
    pub gamma1: f64,
    /// `Γ₂` of the compared vortex.
    pub gamma2: f64,
    /// `q₁`, the baseline's source.
    pub q1: f64,
    /// `q₂`, the compared field's source.
    pub q2: f64,
    /// The coefficient as printed.
    pub printed: f64,
    /// The printed coefficient as text (fractions as printed).
    pub printed_text: &'static str,
    /// Eq. 287 on [`TABLE5_GRID`] with the table's normalisation.
    pub computed: f64,
}

/// The grid Table 5 is computed on: 20 × 20 points on `[−1, 1]²` (no point
/// at the centre). The coefficients do not depend on it (see the module
/// docs); the thesis does not give its grid.
pub const TABLE5_GRID: Grid = Grid {
    x: (-1.0, 1.0),
    y: (-1.0, 1.0),
    nx: 20,
    ny: 20,
};

/// Table 5's rows as printed: `(Γ₁, Γ₂, q₁, q₂, printed, printed text)`.
const TABLE5: [(f64, f64, f64, f64, f64, &str); 21] = [
    (1.0, 0.0, 0.0, 0.0, 1.0, "1"),
    (1.0, 0.5, 0.0, 0.0, 1.0 / 3.0, "1/3"),
    (1.0, 1.0, 0.0, 0.0, 0.0, "0"),
    (1.0, 2.0, 0.0, 0.0, 1.0 / 3.0, "1/3"),
    // Garbled in the recovered text; 1/2 is the value the row's
    // neighbours and the formula give.
    (1.0, 3.0, 0.0, 0.0, 0.5, "1/2"),
    (1.0, 4.0, 0.0, 0.0, 0.6, "3/5"),
    (1.0, 5.0, 0.0, 0.0, 2.0 / 3.0, "2/3"),
    (1.0, 6.0, 0.0, 0.0, 5.0 / 7.0, "5/7"),
    (1.0, 7.0, 0.0, 0.0, 0.75, "3/4"),
    (1.0, 1.0, 0.0, 0.0, 0.0, "0"),
    (1.0, 1.0, 0.0, 0.25, 0.068545, ".068545"),
    (1.0, 1.0, 0.0, 1.0 / 3.0, 0.090943, ".090943"),
    (1.0, 1.0, 0.0, 0.5, 0.13458, ".13458"),
    (1.0, 1.0, 0.0, 1.0, 0.25298, ".25298"),
    (1.0, 1.0, 0.0, 1.5, 0.35057, ".35057"),
    (1.0, 1.0, 0.0, 2.0, 0.429549, ".429549"),
    (1.0, 1.0, 0.0, 3.0, 0.545993, ".545993"),
    (1.0, 1.0, 0.0, 4.0, 0.625747, ".625747"),
    (1.0, 1.0, 0.0, 6.0, 0.725631, ".725631"),
    (1.0, 1.0, 0.0, 9.0, 0.805823, ".805823"),
    (1.0, 1.0, 0.0, 15.0, 0.878595, ".878595"),
];

/// Rows of Table 5 in its first block (vortex against vortex).
pub const TABLE5_FIRST_BLOCK: std::ops::Range<usize> = 0..9;

/// Table 5 computed on [`TABLE5_GRID`] with the table's `Γ/r`, `q/r`
/// (see [`table5_on`]).
pub fn table5() -> Vec<Table5Row> {
    table5_on(&TABLE5_GRID, Normalisation::Unit)
}

/// Table 5 on any grid and normalisation: each row compares
/// `v₁ = vortex(Γ₁) + source(q₁)` with `v₂ = vortex(Γ₂) + source(q₂)` by
/// Eq. 287. The first block reproduces the printed values exactly; the
/// second does not (the module docs say why).
pub fn table5_on(grid: &Grid, normalisation: Normalisation) -> Vec<Table5Row> {
    TABLE5
        .iter()
        .map(|&(gamma1, gamma2, q1, q2, printed, printed_text)| {
            let field = |gamma: f64, q: f64| {
                Flow::new(
                    vec![Term::Vortex { gamma }, Term::Source { q }],
                    normalisation,
                )
            };
            let a = sample(&field(gamma1, q1), grid);
            let b = sample(&field(gamma2, q2), grid);
            Table5Row {
                gamma1,
                gamma2,
                q1,
                q2,
                printed,
                printed_text,
                computed: non_ideality(&a.vectors, &b.vectors),
            }
        })
        .collect()
}

/// Table 5 as CSV (`gamma1,gamma2,q1,q2,printed,computed`).
pub fn table5_csv(rows: &[Table5Row]) -> String {
    let mut s = String::from("gamma1,gamma2,q1,q2,printed,computed\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{:.6}\n",
            r.gamma1, r.gamma2, r.q1, r.q2, r.printed, r.computed
        ));
    }
    s
}

/// One of Table 6's ideal fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Table6Case {
    /// The table's name for it.
    pub name: &'static str,
    /// Its equations, as the table writes them.
    pub equation: &'static str,
    /// Its constants, as used here.
    pub constants: &'static str,
    /// The field (normalisation [`Normalisation::Unit`], centred at the
    /// origin, which stands for the measured vortex's centre).
    pub flow: Flow,
    /// The printed coefficient against the measured PIV field.
    pub printed_coefficient: f64,
    /// What the recovered text lost and what was chosen.
    pub note: &'static str,
}

/// The seven ideal fields of Table 6, in the table's order, with its
/// constants (SI units as printed: m²/s, rad/s, m).
///
/// Omitted or lost in the recovered text, and chosen here:
/// - signs: "Γ =023913", "Γ =016909", "Γ =083207" and "θ̇ =000112" lost a
///   character or two. The modified Rankine core prints
///   `v_θ = −0.004913` with its minus, so the measured vortex turns
///   clockwise and the circulations are read as negative: −0.023913,
///   −0.016909, −0.083207. The rotational case `v_θ = −r θ̇` is read with
///   `θ̇ = 0.000112`: with `θ̇ = −0.000112` it would be the reverse rotational
///   field `v_θ = r θ̇, θ̇ = 0.000112` itself, yet the two have different
///   printed coefficients (0.566 and 0.974); the clockwise one fits the
///   measured vortex better, as the printed values say.
/// - the modified Rankine vortex: its branches do not meet at `R`
///   (`Γ/R^ν = −1.883` outside against −0.004913 inside); the printed
///   constants are kept ([`RankineCore::Constant`]).
/// - the measured field, its grid and the vortex centre are not given, so
///   the coefficients cannot be recomputed: [`Table6Case::printed_coefficient`]
///   is the table's. Compare a measured [`Samples`] with
///   `sample(&case.flow, &samples.grid)` by [`non_ideality`].
pub fn table6() -> Vec<Table6Case> {
    let unit = |terms: Vec<Term>| Flow::new(terms, Normalisation::Unit);
    vec![
        Table6Case {
            name: "zero velocity",
            equation: "v_theta = 0, v_r = 0",
            constants: "Gamma = 0, q = 0",
            flow: Flow::zero(),
            printed_coefficient: 1.0,
            note: "any field against the zero field has coefficient 1",
        },
        Table6Case {
            name: "reverse rotational",
            equation: "v_theta = r*theta', v_r = 0",
            constants: "theta' = 0.000112 rad/s",
            flow: unit(vec![Term::SolidRotation { omega: 0.000112 }]),
            printed_coefficient: 0.974,
            note: "counterclockwise solid rotation",
        },
        Table6Case {
            name: "rotational",
            equation: "v_theta = -r*theta', v_r = 0",
            constants: "theta' = 0.000112 rad/s",
            flow: unit(vec![Term::SolidRotation { omega: -0.000112 }]),
            printed_coefficient: 0.566224,
            note: "printed \"theta' =000112\"; read as 0.000112 (clockwise), see table6",
        },
        Table6Case {
            name: "point source",
            equation: "v_theta = 0, v_r = q/r",
            constants: "q = 0.023913 m^2/s",
            flow: unit(vec![Term::Source { q: 0.023913 }]),
            printed_coefficient: 0.584776,
            note: "",
        },
        Table6Case {
            name: "irrotational",
            equation: "v_theta = Gamma/r, v_r = 0",
            constants: "Gamma = -0.023913 m^2/s",
            flow: unit(vec![Term::Vortex { gamma: -0.023913 }]),
            printed_coefficient: 0.396671,
            note: "printed \"Gamma =023913\"; read as -0.023913 (clockwise)",
        },
        Table6Case {
            name: "irrotational + source",
            equation: "v_theta = Gamma/r, v_r = q/r",
            constants: "Gamma = -0.016909 m^2/s, q = 0.016909 m^2/s",
            flow: unit(vec![
                Term::Vortex { gamma: -0.016909 },
                Term::Source { q: 0.016909 },
            ]),
            printed_coefficient: 0.346372,
            note: "printed \"Gamma =016909\"; read as -0.016909; |(Gamma, q)| = 0.023913, the strength of the single-term cases",
        },
        Table6Case {
            name: "modified Rankine + source",
            equation: "r <= R: v_theta = -0.004913, v_r = 0.004913; r > R: v_theta = Gamma/r^nu, v_r = q/r^nu",
            constants: "Gamma = -0.083207, q = 0.036981, R = 0.125 m, nu = 1.5",
            flow: unit(vec![Term::ModifiedRankine {
                gamma: -0.083207,
                q: 0.036981,
                radius: 0.125,
                nu: 1.5,
                core: RankineCore::Constant {
                    v_r: 0.004913,
                    v_theta: -0.004913,
                },
            }]),
            printed_coefficient: 0.251533,
            note: "printed \"Gamma =083207\"; read as -0.083207; the branches do not meet at R",
        },
    ]
}

/// The tail effort of Eqs. 288–289.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailEffort {
    /// `θ_net = ∫|θ̇| dt` (Eq. 289), the total angle swept.
    pub theta_net: f64,
    /// `θ̇_net = ∫|θ̈| dt` (Eq. 288).
    pub theta_dot_net: f64,
}

/// `dy/dt` at the samples, second order on any (increasing) times: the
/// three-point formula inside, one-sided three-point formulas at the ends.
///
/// # Panics
///
/// If `t` and `y` differ in length or hold fewer than 2 samples.
pub fn derivative(t: &[f64], y: &[f64]) -> Vec<f64> {
    assert_eq!(t.len(), y.len(), "one value per time");
    let n = t.len();
    assert!(n >= 2, "two samples at least");
    if n == 2 {
        let d = (y[1] - y[0]) / (t[1] - t[0]);
        return vec![d, d];
    }
    // Derivative at t[k] of the parabola through samples a, b, c.
    let three = |a: usize, b: usize, c: usize, k: usize| {
        let (ta, tb, tc, x) = (t[a], t[b], t[c], t[k]);
        y[a] * ((x - tb) + (x - tc)) / ((ta - tb) * (ta - tc))
            + y[b] * ((x - ta) + (x - tc)) / ((tb - ta) * (tb - tc))
            + y[c] * ((x - ta) + (x - tb)) / ((tc - ta) * (tc - tb))
    };
    (0..n)
        .map(|k| match k {
            0 => three(0, 1, 2, 0),
            _ if k == n - 1 => three(n - 3, n - 2, n - 1, k),
            _ => three(k - 1, k, k + 1, k),
        })
        .collect()
}

/// `∫|y| dt` of the piecewise-linear interpolant of the samples (exact at
/// sign changes inside a step).
///
/// # Panics
///
/// If `t` and `y` differ in length.
pub fn integral_abs(t: &[f64], y: &[f64]) -> f64 {
    assert_eq!(t.len(), y.len(), "one value per time");
    let mut total = 0.0;
    for k in 1..t.len() {
        let (a, b, h) = (y[k - 1], y[k], t[k] - t[k - 1]);
        total += if a * b >= 0.0 {
            0.5 * h * (a.abs() + b.abs())
        } else {
            0.5 * h * (a * a + b * b) / (a.abs() + b.abs())
        };
    }
    total
}

/// The total variation `Σ|y_{k+1} − y_k|`: `∫|ẏ| dt` of the
/// piecewise-linear interpolant.
pub fn total_variation(y: &[f64]) -> f64 {
    y.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

/// The tail effort of a sampled tail angle `θ(t)`: `θ_net` is the total
/// variation of the samples (`∫|θ̇| dt` of their piecewise-linear
/// interpolant), `θ̇_net` that of `θ̇` estimated by [`derivative`].
///
/// # Panics
///
/// If `t` and `theta` differ in length or hold fewer than 2 samples.
pub fn tail_effort(t: &[f64], theta: &[f64]) -> TailEffort {
    let rate = derivative(t, theta);
    TailEffort {
        theta_net: total_variation(theta),
        theta_dot_net: total_variation(&rate),
    }
}

/// The tail effort from sampled rates `θ̇(t)` and `θ̈(t)` (e.g. the
/// derivatives of a curve fit, as the thesis used): the integrals of their
/// absolute values by [`integral_abs`].
///
/// # Panics
///
/// If the slices differ in length.
pub fn tail_effort_from_rates(t: &[f64], theta_dot: &[f64], theta_ddot: &[f64]) -> TailEffort {
    TailEffort {
        theta_net: integral_abs(t, theta_dot),
        theta_dot_net: integral_abs(t, theta_ddot),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq. 287's first block of Table 5 is |Γ₂ − Γ₁|/(Γ₂ + Γ₁): the printed
    /// fractions exactly, on any grid and either normalisation.
    #[test]
    fn table5_first_block_as_printed() {
        let rows = table5();
        assert_eq!(rows.len(), 21);
        for r in &rows[TABLE5_FIRST_BLOCK] {
            assert!(
                (r.computed - r.printed).abs() < 1e-12,
                "Γ₂ = {}: {} vs printed {}",
                r.gamma2,
                r.computed,
                r.printed_text
            );
        }
        let other = table5_on(&Grid::square(3.0, 15), Normalisation::TwoPi);
        for (a, b) in rows.iter().zip(&other) {
            assert!((a.computed - b.computed).abs() < 1e-12);
        }
    }

    /// The second block under the stated definition is
    /// q₂/(Γ + √(Γ² + q₂²)), not the printed column.
    #[test]
    fn table5_second_block_under_the_stated_definition() {
        let rows = table5();
        for r in &rows[9..] {
            let expected = r.q2 / (r.gamma2 + (r.gamma2 * r.gamma2 + r.q2 * r.q2).sqrt());
            assert!((r.computed - expected).abs() < 1e-12, "{r:?}");
            if r.q2 > 0.0 {
                assert!(r.computed > r.printed + 0.05, "{r:?}");
            }
        }
        let q1 = rows.iter().find(|r| r.q2 == 1.0).unwrap();
        assert!((q1.computed - (2f64.sqrt() - 1.0)).abs() < 1e-12);
        let csv = table5_csv(&rows);
        assert_eq!(csv.lines().count(), 22);
        assert!(csv.contains("1,1,0,1,0.25298,0.414214"), "{csv}");
    }

    #[test]
    fn analytic_vorticity_and_divergence() {
        let p = [0.3, -0.7];
        let rot = Flow::new(
            vec![Term::SolidRotation { omega: 1.7 }],
            Normalisation::Unit,
        );
        assert!((rot.vorticity(p) - 3.4).abs() < 1e-14);
        assert_eq!(rot.vorticity([0.0, 0.0]), 3.4);
        assert_eq!(rot.divergence(p), 0.0);
        for norm in [Normalisation::Unit, Normalisation::TwoPi] {
            let src = Flow::new(vec![Term::Source { q: 2.5 }], norm);
            assert!(src.divergence(p).abs() < 1e-14);
            assert!(src.vorticity(p).abs() < 1e-14);
            assert!(src.divergence([0.0, 0.0]).is_nan());
            let vtx = Flow::new(vec![Term::Vortex { gamma: -1.2 }], norm);
            assert!(vtx.vorticity(p).abs() < 1e-14);
            assert!(vtx.divergence(p).abs() < 1e-14);
        }
        // The 2π normalisation: v_θ = Γ/(2πr).
        let vtx = Flow::new(vec![Term::Vortex { gamma: 2.0 * PI }], Normalisation::TwoPi);
        let v = vtx.velocity([0.0, 2.0]);
        assert!((v[0] + 0.5).abs() < 1e-14 && v[1].abs() < 1e-14, "{v:?}");
        // Outside a modified Rankine core: (1 − ν) Γ r^(−ν−1).
        let mr = Flow::new(
            vec![Term::ModifiedRankine {
                gamma: 0.8,
                q: 0.3,
                radius: 0.2,
                nu: 1.5,
                core: RankineCore::Matched,
            }],
            Normalisation::Unit,
        );
        let r = 0.5f64;
        let q = [r, 0.0];
        assert!((mr.vorticity(q) - (1.0 - 1.5) * 0.8 * r.powf(-2.5)).abs() < 1e-12);
        assert!((mr.divergence(q) - (1.0 - 1.5) * 0.3 * r.powf(-2.5)).abs() < 1e-12);
        // The matched core is continuous at R and rotates rigidly inside.
        let (a, b) = (mr.polar(0.2), mr.polar(0.2 + 1e-12));
        assert!((a.1 - b.1).abs() < 1e-9);
        assert!((mr.vorticity([0.1, 0.0]) - 2.0 * 0.8 * 0.2f64.powf(-2.5)).abs() < 1e-9);
    }

    /// Finite differences on the grid agree with the analytic values away
    /// from the centre, for every kind of term, to second order.
    #[test]
    fn finite_differences_agree_with_analytic() {
        let flow = Flow::new(
            vec![
                Term::Vortex { gamma: 1.3 },
                Term::Source { q: -0.7 },
                Term::SolidRotation { omega: 0.4 },
                Term::ModifiedRankine {
                    gamma: 0.5,
                    q: 0.2,
                    radius: 0.1,
                    nu: 1.5,
                    core: RankineCore::Matched,
                },
            ],
            Normalisation::TwoPi,
        )
        .with_centre([0.1, -0.05]);
        // Largest differences over the whole grid and inside it.
        let errors = |n: usize| {
            let grid = Grid {
                x: (0.5, 1.5),
                y: (-0.5, 0.5),
                nx: n,
                ny: n,
            };
            let s = sample(&flow, &grid);
            let (w, d) = (s.vorticity(), s.divergence());
            let (mut all, mut inner) = (0.0f64, 0.0f64);
            for j in 0..n {
                for i in 0..n {
                    let k = grid.index(i, j);
                    let p = s.points[k];
                    let e = (w[k] - flow.vorticity(p))
                        .abs()
                        .max((d[k] - flow.divergence(p)).abs());
                    all = all.max(e);
                    if i > 0 && j > 0 && i < n - 1 && j < n - 1 {
                        inner = inner.max(e);
                    }
                }
            }
            (all, inner)
        };
        let (coarse, fine) = (errors(101), errors(201));
        assert!(fine.0 < 1e-2 && fine.1 < 1e-3, "{fine:?}");
        assert!(
            coarse.0 / fine.0 > 3.5 && coarse.1 / fine.1 > 3.5,
            "{coarse:?} {fine:?}"
        );
        // A solid rotation's vorticity is 2Ω to rounding: the field is linear.
        let rot = sample(
            &Flow::new(
                vec![Term::SolidRotation { omega: 0.9 }],
                Normalisation::Unit,
            ),
            &Grid::square(1.0, 11),
        );
        assert!(rot.vorticity().iter().all(|w| (w - 1.8).abs() < 1e-12));
        assert!(rot.divergence().iter().all(|d| d.abs() < 1e-12));
    }

    #[test]
    fn coefficient_of_identical_and_opposite_fields() {
        let grid = Grid::square(1.0, 21); // includes the centre: skipped
        let f = Flow::new(
            vec![Term::Vortex { gamma: 1.0 }, Term::Source { q: 0.4 }],
            Normalisation::Unit,
        );
        let g = Flow::new(
            vec![Term::Vortex { gamma: -1.0 }, Term::Source { q: -0.4 }],
            Normalisation::Unit,
        );
        let (a, b) = (sample(&f, &grid), sample(&g, &grid));
        assert!(a.vectors.iter().any(|v| v[0].is_nan()));
        assert_eq!(non_ideality(&a.vectors, &a.vectors), 0.0);
        assert!((non_ideality(&a.vectors, &b.vectors) - 1.0).abs() < 1e-12);
        let z = sample(&Flow::zero(), &grid);
        assert!((non_ideality(&z.vectors, &a.vectors) - 1.0).abs() < 1e-12);
        assert_eq!(non_ideality(&z.vectors, &z.vectors), 0.0);
        // Table 6: seven cases, the zero case printed 1.
        let cases = table6();
        assert_eq!(cases.len(), 7);
        let field = sample(&cases[6].flow, &Grid::square(0.3, 30));
        assert!(
            (non_ideality(&sample(&cases[0].flow, &field.grid).vectors, &field.vectors) - 1.0)
                .abs()
                < 1e-12
        );
        assert_eq!(cases[0].printed_coefficient, 1.0);
    }

    /// A sinusoid A sin ωt over n periods: θ_net = 4An, θ̇_net = 4Aωn.
    #[test]
    fn tail_effort_of_a_sinusoid() {
        let (a, w, periods) = (30.0f64, 2.0 * PI, 7usize);
        let t_end = periods as f64 * 2.0 * PI / w;
        let n = 20_000;
        let t: Vec<f64> = (0..=n).map(|k| t_end * k as f64 / n as f64).collect();
        let theta: Vec<f64> = t.iter().map(|&s| a * (w * s).sin()).collect();
        let e = tail_effort(&t, &theta);
        let (exact, exact_dot) = (4.0 * a * periods as f64, 4.0 * a * w * periods as f64);
        assert!((e.theta_net - exact).abs() < 1e-6 * exact, "{e:?}");
        assert!(
            (e.theta_dot_net - exact_dot).abs() < 1e-6 * exact_dot,
            "{e:?}"
        );
        let rates: Vec<f64> = t.iter().map(|&s| a * w * (w * s).cos()).collect();
        let accel: Vec<f64> = t.iter().map(|&s| -a * w * w * (w * s).sin()).collect();
        let f = tail_effort_from_rates(&t, &rates, &accel);
        assert!((f.theta_net - exact).abs() < 1e-6 * exact, "{f:?}");
        assert!(
            (f.theta_dot_net - exact_dot).abs() < 1e-6 * exact_dot,
            "{f:?}"
        );
        // Non-uniform samples differentiate to second order.
        let t2: Vec<f64> = (0..=400).map(|k| (k as f64 / 400.0).powi(2)).collect();
        let y: Vec<f64> = t2.iter().map(|&s| s.sin()).collect();
        let d = derivative(&t2, &y);
        assert!(t2.iter().zip(&d).all(|(s, d)| (d - s.cos()).abs() < 1e-4));
    }
}
