//! Gaits and their net displacement (THEORY.md, "Curvature, geometric
//! phase"; thesis §6.1 and Eq. 274).
//!
//! A gait is a periodic shape motion `r(t)` of period `T = 2π/ω`: an
//! ellipse in one plane of shape space ([`Gait::ellipse`], [`Gait::circle`])
//! or a sum of sinusoids per shape coordinate ([`Gait::sinusoids`]). Along a
//! horizontal motion (zero momentum, kinematic constraints, or Stokes flow)
//! the body velocity is `ξ = −A(r) ṙ` and the group part follows
//! `ġ = g ξ`, that is `ġ = T(g) ξ` in coordinates (SE(2):
//! `ẋ = cos θ ξ_x − sin θ ξ_y`, `ẏ = sin θ ξ_x + cos θ ξ_y`, `θ̇ = ξ_θ`;
//! abelian groups: `ġ = ξ`). [`evaluate`] integrates this exactly (DOPRI5 at
//! tight tolerance) over one cycle and compares it with two second-order
//! predictions.
//!
//! # The series (thesis Eq. 274, derived)
//!
//! Write `g(t) = g(0) exp Ω(t)`. The left-trivialised derivative of the
//! exponential gives `ξ = g⁻¹ġ = dexp_{−Ω} Ω̇ = Ω̇ − ½[Ω, Ω̇] + ⅙[Ω, [Ω, Ω̇]] − …`,
//! so `Ω̇ = ξ + ½[Ω, ξ] + (1/12)[Ω, [Ω, ξ]] + …` (the Bernoulli numbers), and
//! Picard iteration from `Ω = 0` orders the terms by the number of factors
//! of `ξ` (the Magnus expansion for `ġ = gξ`, whose brackets are reversed
//! from those of the more common `Ẏ = AY`):
//!
//! ```text
//! Ω₁ = ∫₀ᵀ ξ dt                  = −∮ A dr,
//! Ω₂ = ½ ∫₀ᵀ [∫₀ᵗ ξ dτ, ξ(t)] dt  = ½ ∫₀ᵀ [∫₀ᵗ A ṙ dτ, A ṙ(t)] dt,
//! Ω₃, … = O(ε³)                 (three or more factors A ṙ),
//! ```
//!
//! for a gait of size `ε`. This is Eq. 274, `ξ(c) = −Ā + ½[Ā, A]‾ − …`
//! (the two minus signs of `ξ = −Aṙ` cancel in `Ω₂`); its printed
//! third-order coefficients are not used. For an abelian group only `Ω₁`
//! is left, and it is exact. By Stokes, `Ω₁ = −∬ dA` over any surface the
//! loop bounds (it is not zero: `A` is not exact unless `dA = 0`). For a
//! small loop, with `A ≈ A(r₀)`, `∫₀ᵗ A ṙ ≈ A_i (rⁱ(t) − rⁱ(0))` and
//! `∮ rⁱ drʲ` is the signed area `S_ij` (antisymmetric), so
//! `Ω₂ = Σ_{i<j} [A_i, A_j] S_ij + O(ε³)`: together
//!
//! ```text
//! Ω₁ + Ω₂ = −∬ (dA − [A_i, A_j] drⁱ∧drʲ) + O(ε³) = −∬ DA + O(ε³),
//! ```
//!
//! the curvature with its bracket term: the area rule, exact for abelian
//! groups and a second-order approximation otherwise. [`evaluate`] reports
//! both second-order predictions: [`GaitReport::series`], `exp(Ω₁ + Ω₂)`
//! with `Ω₁` and `Ω₂` integrated along the loop, and
//! [`GaitReport::area_prediction`], `exp(−∬ DA)` over the cone from the
//! gait's centre (the ellipse's interior for an ellipse). Both differ from
//! the exact displacement by `O(ε³)` in general (the series by `O(ε⁴)` for
//! the kinematic car, whose `A_φ` vanishes, and the area rule by `O(ε³)`
//! there too, since it misses the car's third-order sideways motion,
//! which `Ω₂` carries): the exact one depends on where on the
//! loop the cycle starts (a different start conjugates it by the motion
//! over part of the loop, `O(ε)`, which changes it by `O(ε³)`), and the
//! predictions at this order cannot see that. Since `Ω = O(ε²)`,
//! `exp Ω` and `Ω` differ in group coordinates by `O(ε⁴)` only.
//!
//! # The area rule's quadrature
//!
//! For a loop `γ` and a centre `c`, the cone `σ(ρ, t) = c + ρ (γ(t) − c)`,
//! `ρ ∈ [0, 1]`, is a surface bounded by `γ` (counted with its winding
//! number about `c` when the loop is planar), so `−∬ DA` is
//! `−∫₀ᵀ∫₀¹ Σ_{i<j} DA_ij(σ) (∂_ρσⁱ ∂_tσʲ − ∂_ρσʲ ∂_tσⁱ) dρ dt`, with
//! `∂_ρσ = γ − c` and `∂_tσ = ρ γ̇`: Gauss–Legendre in `ρ`, the trapezoidal
//! rule in `t` (spectrally accurate for a smooth periodic integrand).
//!
//! ```
//! use routh_analysis::gait::{evaluate, Gait, GaitOptions};
//! use routh_compiler::Interpreted;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/three_link_swimmer.model");
//! let swimmer = Interpreted::load(path).unwrap();
//! // A circle of radius 0.3 about the straight configuration, at 1 rad/s.
//! let gait = Gait::circle((0, 1), vec![0.0, 0.0], 0.3, 1.0);
//! let r = evaluate(&swimmer, &gait, &GaitOptions::default()).unwrap();
//! // Abelian group: the area rule is exact.
//! assert!((r.body_displacement[0] - r.area_rule[0]).abs() < 1e-9);
//! assert!(r.body_displacement[0] < 0.0);
//! ```

use std::f64::consts::{PI, TAU};
use std::fmt::Write as _;

use super::curvature::{
    choose_connection, connection_at, curvature_at, shape_dim, shape_names, Algebra, CurvatureError,
};
use routh_compiler::model::GroupKind;
use routh_runtime::reduced::{Connection, Reduced};
use routh_runtime::simulate::ode::{self, Method, Options, Stats, System};

/// Why a gait cannot be evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GaitError {
    /// No connection, an unknown group, or a bad shape index.
    #[error(transparent)]
    Curvature(#[from] CurvatureError),
    /// The gait or the options are invalid.
    #[error("bad input: {0}")]
    BadInput(String),
    /// The integration failed (a singular connection on the loop, say).
    #[error("integration failed: {0}")]
    Solve(String),
}

/// Which way an ellipse is traced in its plane `(rⁱ, rʲ)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// From `rⁱ` towards `rʲ` (positive signed area).
    Counterclockwise,
    /// From `rʲ` towards `rⁱ`.
    Clockwise,
}

/// An ellipse in the plane of shape coordinates `(i, j)`:
/// `(rⁱ, rʲ) = c + R(rotation) (a cos s, b sin s)` with `s = phase ± ωt`
/// (`+` counterclockwise), the other shape coordinates held at their
/// entries of `centre`.
#[derive(Clone, Debug, PartialEq)]
pub struct Ellipse {
    /// The plane: shape coordinates `(i, j)`, by index.
    pub plane: (usize, usize),
    /// The whole shape point at the centre.
    pub centre: Vec<f64>,
    /// The semi-axes `(a, b)`, along the rotated `rⁱ` and `rʲ` directions;
    /// one may be zero (a line traced back and forth).
    pub semi_axes: (f64, f64),
    /// The angle of the first semi-axis from the `rⁱ` axis.
    pub rotation: f64,
    /// The ellipse's parameter at `t = 0`.
    pub phase: f64,
    /// Which way it is traced.
    pub direction: Direction,
}

/// One term `amplitude · sin(harmonic · ω t + phase)` of one shape
/// coordinate.
#[derive(Clone, Debug, PartialEq)]
pub struct Sinusoid {
    /// The shape coordinate, by index.
    pub coordinate: usize,
    /// The harmonic `k ≥ 1` (frequency `kω`).
    pub harmonic: u32,
    /// The amplitude.
    pub amplitude: f64,
    /// The phase.
    pub phase: f64,
}

/// The path of a gait through shape space.
#[derive(Clone, Debug, PartialEq)]
pub enum Path {
    /// An ellipse in one plane.
    Ellipse(Ellipse),
    /// `r(t) = mean + Σ terms`.
    Sinusoids {
        /// The mean shape (also the cone's apex for the area rule).
        mean: Vec<f64>,
        /// The terms.
        terms: Vec<Sinusoid>,
    },
}

/// A gait: a periodic shape motion with frequency `ω` (period `2π/ω`).
#[derive(Clone, Debug, PartialEq)]
pub struct Gait {
    /// The angular frequency `ω > 0`.
    pub omega: f64,
    /// The path.
    pub path: Path,
}

impl Gait {
    /// A circle of `radius` about `centre` (the whole shape point) in the
    /// plane `(i, j)`, counterclockwise from `rⁱ = cᵢ + radius`.
    pub fn circle(plane: (usize, usize), centre: Vec<f64>, radius: f64, omega: f64) -> Gait {
        Gait::ellipse(plane, centre, (radius, radius), 0.0, omega)
    }

    /// An ellipse with semi-axes `(a, b)` rotated by `rotation`,
    /// counterclockwise from the end of its first semi-axis.
    pub fn ellipse(
        plane: (usize, usize),
        centre: Vec<f64>,
        semi_axes: (f64, f64),
        rotation: f64,
        omega: f64,
    ) -> Gait {
        Gait {
            omega,
            path: Path::Ellipse(Ellipse {
                plane,
                centre,
                semi_axes,
                rotation,
                phase: 0.0,
                direction: Direction::Counterclockwise,
            }),
        }
    }

    /// `r(t) = mean + Σ terms`.
    pub fn sinusoids(mean: Vec<f64>, terms: Vec<Sinusoid>, omega: f64) -> Gait {
        Gait {
            omega,
            path: Path::Sinusoids { mean, terms },
        }
    }

    /// The same ellipse traced clockwise (no change for sinusoids).
    pub fn clockwise(mut self) -> Gait {
        if let Path::Ellipse(e) = &mut self.path {
            e.direction = Direction::Clockwise;
        }
        self
    }

    /// The ellipse starting at parameter `phase` (no change for
    /// sinusoids).
    pub fn with_phase(mut self, phase: f64) -> Gait {
        if let Path::Ellipse(e) = &mut self.path {
            e.phase = phase;
        }
        self
    }

    /// The same loop traced backwards from the same start:
    /// `r_reversed(t) = r(−t)`.
    pub fn reversed(mut self) -> Gait {
        match &mut self.path {
            Path::Ellipse(e) => {
                e.direction = match e.direction {
                    Direction::Counterclockwise => Direction::Clockwise,
                    Direction::Clockwise => Direction::Counterclockwise,
                }
            }
            Path::Sinusoids { terms, .. } => {
                for s in terms {
                    s.amplitude = -s.amplitude;
                    s.phase = -s.phase;
                }
            }
        }
        self
    }

    /// The period `2π/ω`.
    pub fn period(&self) -> f64 {
        TAU / self.omega
    }

    /// The cone's apex for the area rule: the ellipse's centre, or the
    /// sinusoids' mean.
    pub fn centre(&self) -> &[f64] {
        match &self.path {
            Path::Ellipse(e) => &e.centre,
            Path::Sinusoids { mean, .. } => mean,
        }
    }

    /// The shape at time `t` and its velocity.
    pub fn shape_at(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        let w = self.omega;
        match &self.path {
            Path::Ellipse(e) => {
                let sign = match e.direction {
                    Direction::Counterclockwise => 1.0,
                    Direction::Clockwise => -1.0,
                };
                let s = e.phase + sign * w * t;
                let (a, b) = e.semi_axes;
                let (u, v) = (a * s.cos(), b * s.sin());
                let (du, dv) = (-a * s.sin() * sign * w, b * s.cos() * sign * w);
                let (cr, sr) = (e.rotation.cos(), e.rotation.sin());
                let (i, j) = e.plane;
                let mut r = e.centre.clone();
                let mut rd = vec![0.0; r.len()];
                r[i] += cr * u - sr * v;
                r[j] += sr * u + cr * v;
                rd[i] = cr * du - sr * dv;
                rd[j] = sr * du + cr * dv;
                (r, rd)
            }
            Path::Sinusoids { mean, terms } => {
                let mut r = mean.clone();
                let mut rd = vec![0.0; r.len()];
                for s in terms {
                    let k = s.harmonic as f64 * w;
                    r[s.coordinate] += s.amplitude * (k * t + s.phase).sin();
                    rd[s.coordinate] += s.amplitude * k * (k * t + s.phase).cos();
                }
                (r, rd)
            }
        }
    }

    /// The shape coordinates that move.
    fn moving(&self, m: usize) -> Vec<bool> {
        let mut v = vec![false; m];
        match &self.path {
            Path::Ellipse(e) => {
                v[e.plane.0] = true;
                v[e.plane.1] = true;
            }
            Path::Sinusoids { terms, .. } => {
                for s in terms {
                    if s.amplitude != 0.0 {
                        v[s.coordinate] = true;
                    }
                }
            }
        }
        v
    }

    /// The highest frequency in the gait, in units of `ω`.
    pub(crate) fn top_harmonic(&self) -> u32 {
        match &self.path {
            Path::Ellipse(_) => 1,
            Path::Sinusoids { terms, .. } => terms.iter().map(|s| s.harmonic).max().unwrap_or(1),
        }
    }

    /// Checks the gait against a shape space of dimension `m`.
    pub fn validate(&self, m: usize) -> Result<(), GaitError> {
        let bad = |s: String| Err(GaitError::BadInput(s));
        if !(self.omega.is_finite() && self.omega > 0.0) {
            return bad(format!("frequency {} (must be positive)", self.omega));
        }
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        if self.centre().len() != m {
            return bad(format!(
                "the gait's shape point has {} entries, the shape {m}",
                self.centre().len()
            ));
        }
        if !finite(self.centre()) {
            return bad("the gait's centre is not finite".into());
        }
        match &self.path {
            Path::Ellipse(e) => {
                let (i, j) = e.plane;
                if i >= m || j >= m || i == j {
                    return bad(format!(
                        "plane ({i}, {j}) is not two distinct shape coordinates of {m}"
                    ));
                }
                if !finite(&[e.semi_axes.0, e.semi_axes.1, e.rotation, e.phase]) {
                    return bad("the ellipse's axes, rotation or phase are not finite".into());
                }
            }
            Path::Sinusoids { terms, .. } => {
                for s in terms {
                    if s.coordinate >= m {
                        return bad(format!(
                            "sinusoid of shape coordinate {} of {m}",
                            s.coordinate
                        ));
                    }
                    if s.harmonic == 0 || !finite(&[s.amplitude, s.phase]) {
                        return bad(format!("sinusoid {s:?}: harmonic 0 or not finite"));
                    }
                }
            }
        }
        Ok(())
    }
}

/// How to evaluate a gait.
#[derive(Clone, Debug, PartialEq)]
pub struct GaitOptions {
    /// The connection (default: the model's, see
    /// [`super::curvature::default_connection`]).
    pub connection: Option<Connection>,
    /// The group coordinates at `t = 0` (default the identity, all zero).
    pub start: Option<Vec<f64>>,
    /// The integration's relative tolerance (default 1e-12).
    pub rtol: f64,
    /// The integration's absolute tolerance (default 1e-14).
    pub atol: f64,
    /// Trajectory samples over the cycle, ends included (default 201; at
    /// least 2).
    pub samples: usize,
    /// Gauss–Legendre nodes along the cone's radius (default 24).
    pub radial_nodes: usize,
    /// Trapezoidal nodes around the loop (default 256, times the highest
    /// harmonic of a sum of sinusoids).
    pub loop_nodes: usize,
}

impl Default for GaitOptions {
    fn default() -> Self {
        GaitOptions {
            connection: None,
            start: None,
            rtol: 1e-12,
            atol: 1e-14,
            samples: 201,
            radial_nodes: 24,
            loop_nodes: 256,
        }
    }
}

/// One sample of the trajectory over a cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The time.
    pub t: f64,
    /// The shape.
    pub shape: Vec<f64>,
    /// The group coordinates.
    pub group: Vec<f64>,
}

/// A gait evaluated: the exact net displacement per cycle, the series and
/// the area rule, and the trajectory.
///
/// Group elements are in the model's group coordinates (SE(2):
/// `(x, y, θ)`, `θ` not wrapped); Lie-algebra elements in its components.
#[derive(Clone, Debug, PartialEq)]
pub struct GaitReport {
    /// The model.
    pub model: String,
    /// The connection followed.
    pub connection: Connection,
    /// The group (`SE2`, `R1`, …).
    pub group: String,
    /// The group coordinates' (and algebra components') names.
    pub components: Vec<String>,
    /// The shape coordinates' names.
    pub shape_names: Vec<String>,
    /// The gait.
    pub gait: Gait,
    /// Its period.
    pub period: f64,
    /// `g(0)`.
    pub start: Vec<f64>,
    /// `g(T)`, exactly (numerically).
    pub end: Vec<f64>,
    /// `g(T) − g(0)` in coordinates: the displacement in the spatial frame.
    pub displacement: Vec<f64>,
    /// `g(0)⁻¹ g(T)` in coordinates: the displacement in the body frame at
    /// the start (the same as [`GaitReport::displacement`] for abelian
    /// groups or a start at the identity). The predictions are of this.
    pub body_displacement: Vec<f64>,
    /// `log(g(0)⁻¹ g(T))`: the exact `ξ(c)` of Eq. 274 (NaN where the
    /// logarithm is undefined: SE(2) with a net turn of a nonzero multiple
    /// of 2π).
    pub log_displacement: Vec<f64>,
    /// `Ω₁ = −∮ A dr`: the body-velocity integral (BVI) of sysplotter,
    /// `∫ ξ dt`, which is also `−∬ dA` over the loop.
    pub first_order: Vec<f64>,
    /// `exp(Ω₁)` in coordinates: the BVI's prediction of
    /// [`GaitReport::body_displacement`].
    pub bvi_prediction: Vec<f64>,
    /// `Ω₂ = ½ ∫[∫ A ṙ, A ṙ] dt` (zero for abelian groups).
    pub second_order: Vec<f64>,
    /// `exp(Ω₁ + Ω₂)` in coordinates: the series' prediction of
    /// [`GaitReport::body_displacement`].
    pub series: Vec<f64>,
    /// `−∬ DA` over the cone from the gait's centre (the ellipse's interior,
    /// signed by the direction), in the algebra: sysplotter's corrected BVI
    /// (cBVI, `∬ (−dA + [A_1, A_2])`) in the model's body frame.
    pub area_rule: Vec<f64>,
    /// `exp(−∬ DA)` in coordinates: the area rule's prediction of
    /// [`GaitReport::body_displacement`].
    pub area_prediction: Vec<f64>,
    /// The loop's length in shape space (Euclidean in the coordinates).
    pub path_length: f64,
    /// Signed areas `½∮(rⁱ drʲ − rʲ drⁱ)` of the loop's projections, for
    /// every pair `i < j` of moving shape coordinates.
    pub areas: Vec<((usize, usize), f64)>,
    /// The trajectory over one cycle.
    pub trajectory: Vec<Sample>,
    /// The integration's work.
    pub stats: Stats,
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

impl GaitReport {
    /// The largest difference between the exact body-frame displacement
    /// and the series' prediction, over components.
    pub fn series_error(&self) -> f64 {
        max_abs_diff(&self.body_displacement, &self.series)
    }

    /// The largest difference between the exact body-frame displacement
    /// and the area rule's prediction, over components.
    pub fn area_rule_error(&self) -> f64 {
        max_abs_diff(&self.body_displacement, &self.area_prediction)
    }

    /// The body-frame displacement per unit time (per cycle over the
    /// period).
    pub fn rate(&self) -> Vec<f64> {
        self.body_displacement
            .iter()
            .map(|d| d / self.period)
            .collect()
    }

    /// A text report: the gait, the exact displacement, the predictions
    /// and their differences.
    pub fn report(&self) -> String {
        let mut s = String::new();
        let names = self.components.join(", ");
        writeln!(
            s,
            "gait of {} ({} connection, group {}): period {:.6}, path length {:.6}",
            self.model,
            self.connection.name(),
            self.group,
            self.period,
            self.path_length
        )
        .unwrap();
        writeln!(s, "  {}", describe(&self.gait, &self.shape_names)).unwrap();
        for &((i, j), a) in &self.areas {
            writeln!(
                s,
                "  signed area in ({}, {}): {a:.6e}",
                self.shape_names[i], self.shape_names[j]
            )
            .unwrap();
        }
        let row = |s: &mut String, label: &str, v: &[f64]| {
            let vals: Vec<String> = v.iter().map(|x| format!("{x:+.9e}")).collect();
            writeln!(s, "  {label:<34} ({})", vals.join(", ")).unwrap();
        };
        writeln!(s, "  ({names}):").unwrap();
        row(&mut s, "start g(0)", &self.start);
        row(&mut s, "end g(T)", &self.end);
        row(&mut s, "net g(T) - g(0) (spatial)", &self.displacement);
        row(
            &mut s,
            "net g(0)^-1 g(T) (body frame)",
            &self.body_displacement,
        );
        row(&mut s, "per unit time (body frame)", &self.rate());
        row(&mut s, "log g(0)^-1 g(T)", &self.log_displacement);
        row(&mut s, "BVI: first order -loop(A)", &self.first_order);
        row(&mut s, "second order 1/2 int[int A, A]", &self.second_order);
        row(&mut s, "series exp(O1 + O2)", &self.series);
        row(&mut s, "cBVI: area rule -int(DA)", &self.area_rule);
        row(&mut s, "area rule exp(-int DA)", &self.area_prediction);
        let diff =
            |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x - y).collect() };
        row(
            &mut s,
            "exact - series",
            &diff(&self.body_displacement, &self.series),
        );
        row(
            &mut s,
            "exact - area rule (cBVI)",
            &diff(&self.body_displacement, &self.area_prediction),
        );
        row(
            &mut s,
            "exact - exp(BVI)",
            &diff(&self.body_displacement, &self.bvi_prediction),
        );
        writeln!(
            s,
            "  integration: {} steps, {} rejected, {} evaluations",
            self.stats.steps, self.stats.rejected, self.stats.rhs_evals
        )
        .unwrap();
        s
    }

    /// The trajectory as CSV: `t`, the shape coordinates, the group
    /// coordinates.
    pub fn csv(&self) -> String {
        let mut s = String::from("t");
        for n in self.shape_names.iter().chain(&self.components) {
            write!(s, ",{n}").unwrap();
        }
        s.push('\n');
        for p in &self.trajectory {
            write!(s, "{}", p.t).unwrap();
            for v in p.shape.iter().chain(&p.group) {
                write!(s, ",{v}").unwrap();
            }
            s.push('\n');
        }
        s
    }
}

fn describe(g: &Gait, names: &[String]) -> String {
    match &g.path {
        Path::Ellipse(e) => {
            let (i, j) = e.plane;
            let kind = if e.semi_axes.0 == e.semi_axes.1 {
                format!("circle of radius {}", e.semi_axes.0)
            } else {
                format!(
                    "ellipse of semi-axes ({}, {}) rotated by {}",
                    e.semi_axes.0, e.semi_axes.1, e.rotation
                )
            };
            format!(
                "{kind} in ({}, {}) about ({}, {}), {}, phase {}, omega {}",
                names[i],
                names[j],
                e.centre[i],
                e.centre[j],
                match e.direction {
                    Direction::Counterclockwise => "counterclockwise",
                    Direction::Clockwise => "clockwise",
                },
                e.phase,
                g.omega
            )
        }
        Path::Sinusoids { mean, terms } => {
            let mut s = format!("sinusoids about {mean:?}, omega {}:", g.omega);
            for t in terms {
                write!(
                    s,
                    " {} += {}*sin({}wt + {});",
                    names[t.coordinate], t.amplitude, t.harmonic, t.phase
                )
                .unwrap();
            }
            s
        }
    }
}

/// The group operations a gait needs, in coordinates.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Ops {
    Se2,
    Abelian,
}

impl Ops {
    pub(crate) fn of(kind: GroupKind) -> Ops {
        match kind {
            GroupKind::SE2 => Ops::Se2,
            GroupKind::SO2 | GroupKind::R(_) => Ops::Abelian,
        }
    }

    /// `ġ = T(g) ξ`.
    pub(crate) fn reconstruct(self, g: &[f64], xi: &[f64], out: &mut [f64]) {
        match self {
            Ops::Se2 => {
                let (s, c) = g[2].sin_cos();
                out[0] = c * xi[0] - s * xi[1];
                out[1] = s * xi[0] + c * xi[1];
                out[2] = xi[2];
            }
            Ops::Abelian => out.copy_from_slice(xi),
        }
    }

    /// `g⁻¹ h`.
    pub(crate) fn between(self, g: &[f64], h: &[f64]) -> Vec<f64> {
        match self {
            Ops::Se2 => {
                let (s, c) = g[2].sin_cos();
                let (dx, dy) = (h[0] - g[0], h[1] - g[1]);
                vec![c * dx + s * dy, -s * dx + c * dy, h[2] - g[2]]
            }
            Ops::Abelian => h.iter().zip(g).map(|(a, b)| a - b).collect(),
        }
    }

    /// `(sin θ/θ, (1 − cos θ)/θ)`, by series near 0.
    fn v(theta: f64) -> (f64, f64) {
        if theta.abs() < 1e-4 {
            let t2 = theta * theta;
            (1.0 - t2 / 6.0, theta / 2.0 - theta * t2 / 24.0)
        } else {
            (theta.sin() / theta, (1.0 - theta.cos()) / theta)
        }
    }

    /// `g h`.
    pub(crate) fn compose(self, g: &[f64], h: &[f64]) -> Vec<f64> {
        match self {
            Ops::Se2 => {
                let (s, c) = g[2].sin_cos();
                vec![
                    g[0] + c * h[0] - s * h[1],
                    g[1] + s * h[0] + c * h[1],
                    g[2] + h[2],
                ]
            }
            Ops::Abelian => g.iter().zip(h).map(|(a, b)| a + b).collect(),
        }
    }

    /// The exponential, in coordinates.
    pub(crate) fn exp(self, xi: &[f64]) -> Vec<f64> {
        match self {
            Ops::Se2 => {
                let (s, c) = Ops::v(xi[2]);
                vec![s * xi[0] - c * xi[1], c * xi[0] + s * xi[1], xi[2]]
            }
            Ops::Abelian => xi.to_vec(),
        }
    }

    /// The logarithm (the inverse of [`Ops::exp`], `θ` unwrapped).
    fn log(self, g: &[f64]) -> Vec<f64> {
        match self {
            Ops::Se2 => {
                let (s, c) = Ops::v(g[2]);
                let d = s * s + c * c;
                if d < 1e-24 {
                    return vec![f64::NAN, f64::NAN, g[2]];
                }
                vec![(s * g[0] + c * g[1]) / d, (-c * g[0] + s * g[1]) / d, g[2]]
            }
            Ops::Abelian => g.to_vec(),
        }
    }
}

/// The horizontal motion with the Magnus integrals:
/// state `(g, I = ∫ξ, Ω₂)`.
struct Horizontal<'a, R: Reduced> {
    model: &'a R,
    which: Connection,
    gait: &'a Gait,
    algebra: &'a Algebra,
    ops: Ops,
}

impl<R: Reduced> System for Horizontal<'_, R> {
    fn dim(&self) -> usize {
        3 * self.algebra.dim()
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        let n = self.algebra.dim();
        let (r, rd) = self.gait.shape_at(t);
        let a = connection_at(self.model, self.which, &r)
            .ok_or_else(|| "the connection is missing".to_string())?;
        let xi: Vec<f64> = (0..n)
            .map(|k| -(0..rd.len()).map(|j| a[(k, j)] * rd[j]).sum::<f64>())
            .collect();
        if xi.iter().any(|v| !v.is_finite()) {
            return Err(format!("the connection is not finite at shape {r:?}"));
        }
        let (g, rest) = dx.split_at_mut(n);
        self.ops.reconstruct(&x[..n], &xi, g);
        let (di, d2) = rest.split_at_mut(n);
        di.copy_from_slice(&xi);
        let b = self.algebra.bracket(&x[n..2 * n], &xi);
        for (o, v) in d2.iter_mut().zip(b) {
            *o = 0.5 * v;
        }
        Ok(())
    }
}

/// Gauss–Legendre nodes and weights on `[0, 1]`.
pub(crate) fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let mut x = (PI * (k as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            // P_n(x) and P_n'(x) by the three-term recurrence.
            let (mut p0, mut p1) = (1.0, x);
            for m in 2..=n {
                let p2 = ((2 * m - 1) as f64 * x * p1 - (m - 1) as f64 * p0) / m as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let step = p1 / dp;
            x -= step;
            if step.abs() < 1e-16 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push(((1.0 - x) / 2.0, w / 2.0));
    }
    out
}

/// `−∬ DA` over the cone from the gait's centre.
fn area_rule<R: Reduced>(
    model: &R,
    which: Connection,
    gait: &Gait,
    dim: usize,
    opts: &GaitOptions,
) -> Result<Vec<f64>, GaitError> {
    let c = gait.centre();
    let m = c.len();
    let moving = gait.moving(m);
    let pairs: Vec<(usize, usize)> = (0..m)
        .flat_map(|i| (i + 1..m).map(move |j| (i, j)))
        .filter(|&(i, j)| moving[i] && moving[j])
        .collect();
    let mut total = vec![0.0; dim];
    if pairs.is_empty() {
        return Ok(total);
    }
    let nt = opts.loop_nodes * gait.top_harmonic() as usize;
    let dt = gait.period() / nt as f64;
    let nodes = gauss_legendre(opts.radial_nodes);
    for p in 0..nt {
        let (g, gd) = gait.shape_at(p as f64 * dt);
        let d: Vec<f64> = g.iter().zip(c).map(|(a, b)| a - b).collect();
        for &(rho, w) in &nodes {
            let sigma: Vec<f64> = c.iter().zip(&d).map(|(c, d)| c + rho * d).collect();
            for &(i, j) in &pairs {
                let jac = rho * (d[i] * gd[j] - d[j] * gd[i]);
                if jac == 0.0 {
                    continue;
                }
                let da = curvature_at(model, which, &sigma, i, j).ok_or_else(|| {
                    CurvatureError::NoConnection {
                        model: model.info().name,
                        what: format!("curvature of its {} connection", which.name()),
                    }
                })?;
                if da.iter().any(|v| !v.is_finite()) {
                    return Err(GaitError::Solve(format!(
                        "the curvature is not finite at shape {sigma:?} inside the gait"
                    )));
                }
                for (t, v) in total.iter_mut().zip(&da) {
                    *t -= w * dt * jac * v;
                }
            }
        }
    }
    Ok(total)
}

/// Evaluates a gait on a model: the exact net displacement over one cycle
/// along the horizontal motion `ξ = −A(r) ṙ`, the second-order series and
/// the area rule (see the module documentation).
pub fn evaluate<R: Reduced>(
    model: &R,
    gait: &Gait,
    opts: &GaitOptions,
) -> Result<GaitReport, GaitError> {
    let info = model.info();
    let algebra = Algebra::of(&info)?;
    let ops = Ops::of(algebra.kind);
    let m = shape_dim(&info);
    if m == 0 {
        return Err(CurvatureError::Shape(format!("model `{}` has no shape", info.name)).into());
    }
    gait.validate(m)?;
    if opts.samples < 2 || opts.radial_nodes == 0 || opts.loop_nodes == 0 {
        return Err(GaitError::BadInput(
            "at least 2 samples and one node of each quadrature".into(),
        ));
    }
    let which = choose_connection(model, opts.connection)?;
    let n = algebra.dim();
    let start = opts.start.clone().unwrap_or_else(|| vec![0.0; n]);
    if start.len() != n || start.iter().any(|v| !v.is_finite()) {
        return Err(GaitError::BadInput(format!(
            "start {start:?}: {n} finite group coordinates wanted"
        )));
    }
    let period = gait.period();
    let times: Vec<f64> = (0..opts.samples)
        .map(|k| {
            if k + 1 == opts.samples {
                period
            } else {
                period * k as f64 / (opts.samples - 1) as f64
            }
        })
        .collect();
    let mut x0 = vec![0.0; 3 * n];
    x0[..n].copy_from_slice(&start);
    let mut sys = Horizontal {
        model,
        which,
        gait,
        algebra: &algebra,
        ops,
    };
    let top = gait.top_harmonic() as f64;
    let ode_opts = Options {
        method: Method::Dopri5,
        rtol: opts.rtol,
        atol: opts.atol,
        // Steps of at most a fiftieth of the fastest harmonic, so that the
        // step control sees the whole loop.
        max_step: period / (50.0 * top),
        ..Options::default()
    };
    let sol = ode::solve(&mut sys, 0.0, &x0, &times, &ode_opts)
        .map_err(|e| GaitError::Solve(e.to_string()))?;
    let last = sol.x.last().expect("at least two samples");
    let end = last[..n].to_vec();
    let first_order = last[n..2 * n].to_vec();
    let second_order = last[2 * n..].to_vec();
    let trajectory = sol
        .t
        .iter()
        .zip(&sol.x)
        .map(|(&t, x)| Sample {
            t,
            shape: gait.shape_at(t).0,
            group: x[..n].to_vec(),
        })
        .collect();
    let body_displacement = ops.between(&start, &end);
    let omega: Vec<f64> = first_order
        .iter()
        .zip(&second_order)
        .map(|(a, b)| a + b)
        .collect();
    let area = area_rule(model, which, gait, n, opts)?;
    // Length and projected areas by the trapezoidal rule (periodic).
    let nt = opts.loop_nodes * gait.top_harmonic() as usize;
    let dt = period / nt as f64;
    let moving = gait.moving(m);
    let mut path_length = 0.0;
    let mut areas: Vec<((usize, usize), f64)> = (0..m)
        .flat_map(|i| (i + 1..m).map(move |j| ((i, j), 0.0)))
        .filter(|&((i, j), _)| moving[i] && moving[j])
        .collect();
    for p in 0..nt {
        let (r, rd) = gait.shape_at(p as f64 * dt);
        path_length += dt * rd.iter().map(|v| v * v).sum::<f64>().sqrt();
        for ((i, j), a) in areas.iter_mut() {
            *a += 0.5 * dt * (r[*i] * rd[*j] - r[*j] * rd[*i]);
        }
    }
    Ok(GaitReport {
        model: info.name.clone(),
        connection: which,
        group: info.group.clone(),
        components: algebra.names.clone(),
        shape_names: shape_names(&info),
        gait: gait.clone(),
        period,
        displacement: end.iter().zip(&start).map(|(a, b)| a - b).collect(),
        log_displacement: ops.log(&body_displacement),
        body_displacement,
        start,
        end,
        series: ops.exp(&omega),
        bvi_prediction: ops.exp(&first_order),
        first_order,
        second_order,
        area_prediction: ops.exp(&area),
        area_rule: area,
        path_length,
        areas,
        trajectory,
        stats: sol.stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curvature::{sample, GridOptions};
    use routh_compiler::Interpreted;

    fn load(name: &str) -> Interpreted {
        let path = format!("{}/../../models/{name}.model", env!("CARGO_MANIFEST_DIR"));
        Interpreted::load(path).unwrap()
    }

    #[test]
    fn gauss_legendre_integrates_polynomials() {
        let q = gauss_legendre(8);
        for k in 0..16 {
            let s: f64 = q.iter().map(|&(x, w)| w * x.powi(k)).sum();
            assert!((s - 1.0 / (k + 1) as f64).abs() < 1e-14, "x^{k}: {s}");
        }
    }

    #[test]
    fn abelian_exact_equals_area_rule() {
        let swimmer = load("three_link_swimmer");
        let gaits = [
            Gait::circle((0, 1), vec![0.0, 0.0], 0.5, 1.0),
            Gait::ellipse((0, 1), vec![0.3, -0.4], (0.9, 0.4), 0.7, 2.5)
                .clockwise()
                .with_phase(1.1),
            Gait::sinusoids(
                vec![0.1, 0.2],
                vec![
                    Sinusoid {
                        coordinate: 0,
                        harmonic: 1,
                        amplitude: 0.8,
                        phase: 0.0,
                    },
                    Sinusoid {
                        coordinate: 1,
                        harmonic: 1,
                        amplitude: 0.6,
                        phase: 1.2,
                    },
                    Sinusoid {
                        coordinate: 1,
                        harmonic: 2,
                        amplitude: 0.2,
                        phase: -0.3,
                    },
                ],
                1.5,
            ),
        ];
        for gait in gaits {
            let r = evaluate(&swimmer, &gait, &GaitOptions::default()).unwrap();
            assert_eq!(r.connection, Connection::Mechanical);
            let (exact, area) = (r.body_displacement[0], r.area_rule[0]);
            assert!(
                (exact - area).abs() < 1e-8,
                "{}: exact {exact}, area rule {area}",
                r.report()
            );
            assert!(exact.abs() > 1e-3);
            // First order is exact, second order zero, for abelian groups.
            assert!((r.first_order[0] - exact).abs() < 1e-10);
            assert_eq!(r.second_order[0], 0.0);
            assert!(r.csv().lines().count() == 202);
        }
    }

    #[test]
    fn abelian_reversal_and_zero_area() {
        let swimmer = load("three_link_swimmer");
        let gait = Gait::ellipse((0, 1), vec![0.2, 0.1], (0.7, 0.5), 0.3, 1.0).with_phase(0.4);
        let fwd = evaluate(&swimmer, &gait, &GaitOptions::default()).unwrap();
        let back = evaluate(&swimmer, &gait.clone().reversed(), &GaitOptions::default()).unwrap();
        assert!((fwd.body_displacement[0] + back.body_displacement[0]).abs() < 1e-10);
        assert!(fwd.body_displacement[0].abs() > 1e-2);
        // A line traced back and forth, as a degenerate ellipse and as two
        // sinusoids in phase: no net motion.
        let line = Gait::ellipse((0, 1), vec![0.2, 0.1], (0.8, 0.0), 0.6, 1.0);
        let z = evaluate(&swimmer, &line, &GaitOptions::default()).unwrap();
        assert!(z.body_displacement[0].abs() < 1e-10 && z.area_rule[0].abs() < 1e-12);
        let line = Gait::sinusoids(
            vec![0.0, 0.3],
            vec![
                Sinusoid {
                    coordinate: 0,
                    harmonic: 1,
                    amplitude: 0.9,
                    phase: 0.5,
                },
                Sinusoid {
                    coordinate: 1,
                    harmonic: 1,
                    amplitude: -0.4,
                    phase: 0.5,
                },
            ],
            3.0,
        );
        let z = evaluate(&swimmer, &line, &GaitOptions::default()).unwrap();
        assert!(z.body_displacement[0].abs() < 1e-10);
        assert!(z.area_rule[0].abs() < 1e-12);
        // Mid-cycle the swimmer has moved.
        let mid = &z.trajectory[50].group;
        assert!(mid[0].abs() > 1e-3);
    }

    /// A kinematic SE(2) test vehicle whose connection has non-commuting
    /// columns (`[A_phi, A_nu] ≠ 0`), so that the series' bracket term
    /// matters at second order: it rolls forward with `nu`, slides
    /// sideways with `phi`, and turns with `sin(phi) nu'`.
    const SLIDER: &str = "\
model slider
group SE2(x, y, theta)
shape phi, nu
param k = 1.0 \"turning rate\"
point p = (x, y)
vector e = rot(theta, (1, 0))
vector n = rot(theta, (0, 1))
constraint dot(p', e) - nu' = 0
constraint dot(p', n) - cos(nu)*phi' = 0
constraint theta' - k*sin(phi)*nu' = 0
rayleigh = 1/2*(x'^2 + y'^2 + theta'^2)
drive phi velocity
drive nu velocity
";

    fn slope(sizes: &[f64], errors: &[f64]) -> f64 {
        let n = sizes.len() as f64;
        let (lx, ly): (Vec<f64>, Vec<f64>) = sizes
            .iter()
            .zip(errors)
            .map(|(s, e)| (s.ln(), e.ln()))
            .unzip();
        let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
        let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
        sxy / sxx
    }

    #[test]
    fn se2_series_error_is_third_order() {
        let model = routh_compiler::model::load_str("slider", SLIDER, None).unwrap();
        let slider = Interpreted::new(&model).unwrap();
        let sizes = [0.16, 0.08, 0.04, 0.02];
        let (mut series, mut area, mut first, mut wrong) = (vec![], vec![], vec![], vec![]);
        for &eps in &sizes {
            let gait =
                Gait::ellipse((0, 1), vec![0.4, 0.3], (eps, 0.7 * eps), 0.5, 1.0).with_phase(0.9);
            let r = evaluate(&slider, &gait, &GaitOptions::default()).unwrap();
            assert_eq!(r.connection, Connection::Nonholonomic);
            // The second-order term is of the same order as the first.
            assert!(r.second_order[0].abs() > 0.1 * eps * eps, "{}", r.report());
            series.push(r.series_error());
            area.push(r.area_rule_error());
            // Without Omega_2, or with its sign flipped, the error is of
            // second order: the bracket term and its sign are needed.
            let d = &r.body_displacement;
            let o1 = Ops::Se2.exp(&r.first_order);
            let flipped: Vec<f64> = r
                .first_order
                .iter()
                .zip(&r.second_order)
                .map(|(a, b)| a - b)
                .collect();
            first.push(max_abs_diff(d, &o1));
            wrong.push(max_abs_diff(d, &Ops::Se2.exp(&flipped)));
        }
        let (p1, pw) = (slope(&sizes, &first), slope(&sizes, &wrong));
        assert!(
            (p1 - 2.0).abs() < 0.1 && (pw - 2.0).abs() < 0.1,
            "first order {first:?}, flipped {wrong:?}"
        );
        let (ps, pa) = (slope(&sizes, &series), slope(&sizes, &area));
        assert!(
            (ps - 3.0).abs() < 0.2,
            "series errors {series:?}: slope {ps}"
        );
        assert!(
            (pa - 3.0).abs() < 0.2,
            "area rule errors {area:?}: slope {pa}"
        );
    }

    #[test]
    fn kinematic_car_orders() {
        // A_phi = 0 and A_nu = -(1, 0, tan(phi)/l): DA has only a theta
        // component, and no bracket has a theta part, so the net turn is
        // Omega_1, the area rule, exactly. Every xi(t) is nu'(1, 0, tan(phi)/l),
        // so brackets of two carry a difference of tan(phi) along the loop:
        // Omega_2 (sideways, y) is of third order and Omega_3 of fourth. The
        // area rule misses the sideways motion (error of third order); the
        // series has it (error of fourth order).
        let car = load("kinematic_car");
        let sizes = [0.16, 0.08, 0.04, 0.02];
        let (mut y, mut series, mut area) = (vec![], vec![], vec![]);
        for &eps in &sizes {
            let gait =
                Gait::ellipse((0, 1), vec![0.4, 0.0], (eps, 1.3 * eps), 0.2, 1.0).with_phase(0.7);
            let r = evaluate(&car, &gait, &GaitOptions::default()).unwrap();
            let d = &r.body_displacement;
            assert!(
                (d[2] - r.area_rule[2]).abs() < 1e-10 * (1.0 + d[2].abs()),
                "{}",
                r.report()
            );
            assert!((d[2] - r.first_order[2]).abs() < 1e-12);
            assert!(d[2].abs() > 0.5 * eps * eps);
            assert!(r.second_order[0] == 0.0 && r.second_order[2] == 0.0);
            y.push(d[1].abs());
            series.push(r.series_error());
            area.push(r.area_rule_error());
        }
        assert!((slope(&sizes, &y) - 3.0).abs() < 0.1, "{y:?}");
        assert!((slope(&sizes, &series) - 4.0).abs() < 0.1, "{series:?}");
        assert!((slope(&sizes, &area) - 3.0).abs() < 0.1, "{area:?}");
        // The Stokesian car's Stokes connection is the same.
        let stokes = load("stokes_car");
        let gait = Gait::circle((0, 1), vec![0.4, 0.0], 0.1, 1.0);
        let a = evaluate(&car, &gait, &GaitOptions::default()).unwrap();
        let b = evaluate(&stokes, &gait, &GaitOptions::default()).unwrap();
        assert_eq!(b.connection, Connection::Stokes);
        assert!(max_abs_diff(&a.end, &b.end) < 1e-10);
    }

    #[test]
    fn se2_start_and_reversal() {
        // g(0) = h moves the trajectory by h on the left: the body-frame
        // displacement does not change; reversing the loop inverts it.
        let car = load("kinematic_car");
        let gait = Gait::ellipse((0, 1), vec![0.3, 0.0], (0.4, 0.8), 0.0, 2.0);
        let at_e = evaluate(&car, &gait, &GaitOptions::default()).unwrap();
        let opts = GaitOptions {
            start: Some(vec![1.0, -2.0, 0.7]),
            ..GaitOptions::default()
        };
        let at_h = evaluate(&car, &gait, &opts).unwrap();
        assert!(max_abs_diff(&at_e.body_displacement, &at_h.body_displacement) < 1e-9);
        assert!(max_abs_diff(&at_e.body_displacement, &at_h.displacement) > 1e-3);
        let back = evaluate(&car, &gait.clone().reversed(), &GaitOptions::default()).unwrap();
        let inv = Ops::Se2.between(&back.body_displacement, &[0.0; 3]);
        assert!(max_abs_diff(&inv, &at_e.body_displacement) < 1e-9);
        let csv = at_h.csv();
        assert!(csv.starts_with("t,phi,nu,x,y,theta\n"));
        assert!(at_h.report().contains("body frame"));
    }

    #[test]
    fn bad_gaits_are_errors() {
        let swimmer = load("three_link_swimmer");
        let opts = GaitOptions::default();
        for gait in [
            Gait::circle((0, 1), vec![0.0], 0.3, 1.0),
            Gait::circle((0, 2), vec![0.0, 0.0], 0.3, 1.0),
            Gait::circle((0, 1), vec![0.0, 0.0], 0.3, 0.0),
            Gait::circle((0, 1), vec![0.0, 0.0], f64::NAN, 1.0),
        ] {
            assert!(matches!(
                evaluate(&swimmer, &gait, &opts),
                Err(GaitError::BadInput(_))
            ));
        }
        let opts = GaitOptions {
            connection: Some(Connection::Stokes),
            ..GaitOptions::default()
        };
        let gait = Gait::circle((0, 1), vec![0.0, 0.0], 0.3, 1.0);
        assert!(matches!(
            evaluate(&swimmer, &gait, &opts),
            Err(GaitError::Curvature(_))
        ));
        // Through the car's singular steering angle: an error, not a panic.
        let car = load("kinematic_car");
        let gait = Gait::circle((0, 1), vec![1.0, 0.0], 1.0, 1.0);
        assert!(evaluate(&car, &gait, &GaitOptions::default()).is_err());
    }

    /// Thesis §6.1 (Figs. 25, 28, 29): a large gait and one a sixth of its
    /// radius about the curvature peak, at six times the frequency, so that
    /// both trace the same length of shape space in the same time (one
    /// large cycle, six small ones). The thesis: the small gait moves the
    /// other way (−x, head first), and nearly three times as far.
    ///
    /// With the model's defaults (a = b = c = 1, ρ_f = ρ_s = 1) the peak of
    /// `DA` is at the straight shape, `DA = 8/3`, inside a ring of negative
    /// curvature. With both circles about the peak and traced the same way,
    /// the claim holds only for a large radius `R > R* ≈ 1.88` rad, where
    /// the large circle takes in enough of the negative ring for its net
    /// motion to change sign; the small gait then moves farther per unit
    /// time, by a factor of at least about 3.65 for `R` up to 3 rad (at
    /// `R ≈ 2.6`; the thesis has 0.398/0.1437 ≈ 2.8 for its unstated
    /// parameters), but per cycle it moves less than the large one. For
    /// smaller `R` both move head first, and the large gait farther.
    #[test]
    fn thesis_chapter_6_small_gait_about_the_peak() {
        let swimmer = load("three_link_swimmer");
        let grid = sample(&swimmer, &GridOptions::default()).unwrap();
        let peak = grid.peak(0).unwrap();
        assert!(peak.at.0.abs() < 1e-6 && peak.at.1.abs() < 1e-6, "{peak:?}");
        assert!((peak.value - 8.0 / 3.0).abs() < 1e-9, "{peak:?}");
        let centre = vec![peak.at.0, peak.at.1];
        let opts = GaitOptions {
            samples: 2,
            ..GaitOptions::default()
        };
        // Net x over one large period (1/2 Hz) and six small ones (3 Hz).
        let over_time = |radius: f64| {
            let big = Gait::circle((0, 1), centre.clone(), radius, PI);
            let small = Gait::circle((0, 1), centre.clone(), radius / 6.0, 6.0 * PI);
            let big = evaluate(&swimmer, &big, &opts).unwrap();
            let small = evaluate(&swimmer, &small, &opts).unwrap();
            assert!((big.path_length - 6.0 * small.path_length).abs() < 1e-9);
            (big.body_displacement[0], 6.0 * small.body_displacement[0])
        };
        // Holds for a large gait of radius 2.5 rad.
        let (big, small) = over_time(2.5);
        assert!(
            big > 0.0 && small < 0.0 && small.abs() > 3.0 * big,
            "{big} {small}"
        );
        // Per cycle, the small gait moves less.
        assert!((small / 6.0).abs() < big);
        // Does not hold for a radius of 1 rad: both move head first.
        let (big, small) = over_time(1.0);
        assert!(
            big < 0.0 && small < 0.0 && big.abs() > small.abs(),
            "{big} {small}"
        );
        // The radius at which the large gait's net motion changes sign.
        let (mut lo, mut hi) = (1.0, 2.5);
        while hi - lo > 1e-3 {
            let mid = 0.5 * (lo + hi);
            if over_time(mid).0 < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        assert!((1.87..1.90).contains(&lo), "R* = {lo}");
        // The smallest ratio beyond it.
        let ratio = |r: f64| {
            let (b, s) = over_time(r);
            -s / b
        };
        let best = (0..=8)
            .map(|k| ratio(2.2 + 0.1 * k as f64))
            .fold(f64::INFINITY, f64::min);
        assert!((3.6..3.7).contains(&best), "smallest ratio {best}");
    }
}
