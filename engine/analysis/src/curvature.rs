//! The curvature of a model's connection over shape space (THEORY.md,
//! "Curvature, geometric phase"; thesis Chapter 6, Figs. 24–25).
//!
//! The local curvature of a connection `A = Σ_j A_j(r) drʲ` (a matrix of
//! dim G rows and dim M columns, column `j` the Lie-algebra element `A_j`)
//! is
//!
//! ```text
//! DA(∂_i, ∂_j) = ∂A_j/∂rⁱ − ∂A_i/∂rʲ − [A_i, A_j]
//! ```
//!
//! (for abelian groups the bracket vanishes and `DA = dA`). For a small
//! gait in the plane of `(rⁱ, rʲ)` the net displacement is, to second
//! order, `−∬ DA dr^i dr^j` over the region it encloses (exactly so for
//! abelian groups, the area rule), so gaits are designed by plotting `DA`
//! and encircling its high regions. [`sample`] evaluates `DA` on a grid over
//! a box of one plane of shape space (the other shape coordinates held
//! fixed), with CSV output and a summary of each component's peaks.
//!
//! The values come from the model's own curvature (the symbolic `DA` of the
//! reduction, evaluated by [`Reduced::curvature`]); the tests check them
//! against central differences of the connection.
//!
//! ```
//! use routh_analysis::curvature::{sample, GridOptions};
//! use routh_compiler::Interpreted;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/three_link_swimmer.model");
//! let swimmer = Interpreted::load(path).unwrap();
//! let grid = sample(&swimmer, &GridOptions { n: 21, ..GridOptions::default() }).unwrap();
//! assert_eq!(grid.components, ["x"]);
//! let peak = grid.peak(0).unwrap();
//! assert!(peak.value.abs() > 0.0);
//! assert!(grid.csv().starts_with("phi,beta,DA_x\n"));
//! ```

use std::fmt::Write as _;

use nalgebra::DMatrix;

use routh_compiler::mechanics::group::table;
use routh_compiler::model::GroupKind;
use routh_runtime::reduced::{Connection, Info, Matrix, Reduced, Vector};

/// Why the curvature (or a gait) cannot be evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CurvatureError {
    /// The model has no connection (or not the one asked for).
    #[error("model `{model}` has no {what}")]
    NoConnection {
        /// The model.
        model: String,
        /// What is missing (`connection`, `stokes connection`, …).
        what: String,
    },
    /// The model has fewer than two shape coordinates, or a shape index is
    /// out of range or repeated.
    #[error("{0}")]
    Shape(String),
    /// The group named by the model is not one this module knows.
    #[error("unknown group `{0}`")]
    Group(String),
    /// Invalid options (grid size, box).
    #[error("bad input: {0}")]
    BadInput(String),
}

/// The Lie algebra of a model's symmetry group, numerically: component
/// names and the bracket from the group table's structure constants.
#[derive(Clone, Debug, PartialEq)]
pub struct Algebra {
    /// The group.
    pub kind: GroupKind,
    /// The model's names for the group coordinates (`x`, `y`, `theta` for
    /// SE(2)), which name the algebra's components.
    pub names: Vec<String>,
    /// `(i, j, k, c)`: `[e_i, e_j] ∋ c e_k` for `i < j`.
    structure: Vec<(usize, usize, usize, f64)>,
}

impl Algebra {
    /// The algebra of the model described by `info`.
    pub fn of(info: &Info) -> Result<Algebra, CurvatureError> {
        let kind = GroupKind::from_name(&info.group)
            .ok_or_else(|| CurvatureError::Group(info.group.clone()))?;
        if kind.dim() != info.group_dim || info.coordinates.len() < info.group_dim {
            return Err(CurvatureError::Group(info.group.clone()));
        }
        let structure = table(kind)
            .structure
            .iter()
            .map(|&(i, j, k, c)| (i, j, k, c as f64))
            .collect();
        Ok(Algebra {
            kind,
            names: info.coordinates[..info.group_dim].to_vec(),
            structure,
        })
    }

    /// The dimension.
    pub fn dim(&self) -> usize {
        self.names.len()
    }

    /// Whether every bracket vanishes.
    pub fn is_abelian(&self) -> bool {
        self.structure.is_empty()
    }

    /// The bracket `[a, b]` (for SE(2):
    /// `(a_y b_θ − a_θ b_y, a_θ b_x − a_x b_θ, 0)`).
    pub fn bracket(&self, a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.dim()];
        for &(i, j, k, c) in &self.structure {
            out[k] += c * (a[i] * b[j] - a[j] * b[i]);
        }
        out
    }
}

/// The number of shape coordinates of a model.
pub fn shape_dim(info: &Info) -> usize {
    info.coordinates.len().saturating_sub(info.group_dim)
}

/// The names of a model's shape coordinates.
pub fn shape_names(info: &Info) -> Vec<String> {
    info.coordinates[info.group_dim.min(info.coordinates.len())..].to_vec()
}

/// The connection that governs a model's horizontal motion: the
/// nonholonomic (kinematic) connection if the model has constraints, else
/// the mechanical connection (zero momentum), else the Stokes connection;
/// `None` if it has none of them.
pub fn default_connection<R: Reduced>(model: &R) -> Option<Connection> {
    let info = model.info();
    let r = vec![0.0; shape_dim(&info)];
    let mut order = vec![Connection::Mechanical, Connection::Stokes];
    if info.constraints > 0 {
        order.insert(0, Connection::Nonholonomic);
    }
    order
        .into_iter()
        .find(|&c| connection_at(model, c, &r).is_some())
}

/// The connection chosen by `which`, or [`default_connection`]; an error
/// names what is missing.
pub fn choose_connection<R: Reduced>(
    model: &R,
    which: Option<Connection>,
) -> Result<Connection, CurvatureError> {
    let info = model.info();
    let r = vec![0.0; shape_dim(&info)];
    match which {
        Some(c) => match connection_at(model, c, &r) {
            Some(_) => Ok(c),
            None => Err(CurvatureError::NoConnection {
                model: info.name,
                what: format!("{} connection", c.name()),
            }),
        },
        None => default_connection(model).ok_or(CurvatureError::NoConnection {
            model: info.name,
            what: "connection (mechanical, Stokes or nonholonomic)".into(),
        }),
    }
}

fn shape_vector<R: Reduced>(r: &[f64]) -> R::Shape {
    let mut s = R::Shape::zeros(r.len());
    s.as_mut_slice().copy_from_slice(r);
    s
}

/// The connection's matrix at shape `r` (dim G × dim M, column `j` the
/// algebra element `A_j`), if the model has that connection.
pub fn connection_at<R: Reduced>(model: &R, which: Connection, r: &[f64]) -> Option<DMatrix<f64>> {
    let s = shape_vector::<R>(r);
    let a = match which {
        Connection::Mechanical => model.mechanical_connection(&s),
        Connection::Stokes => model.stokes_connection(&s),
        Connection::Nonholonomic => model.nonholonomic_connection(&s),
    }?;
    let (rows, cols) = a.shape();
    Some(DMatrix::from_fn(rows, cols, |i, j| a[(i, j)]))
}

/// The curvature `DA(∂_i, ∂_j)` at shape `r`, one value per algebra
/// component, if the model has that connection.
pub fn curvature_at<R: Reduced>(
    model: &R,
    which: Connection,
    r: &[f64],
    i: usize,
    j: usize,
) -> Option<Vec<f64>> {
    let s = shape_vector::<R>(r);
    model
        .curvature(which, &s, i, j)
        .map(|v| v.as_slice().to_vec())
}

/// What to sample: the connection, the plane, the box and the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct GridOptions {
    /// The connection (default: [`default_connection`]).
    pub connection: Option<Connection>,
    /// The two shape coordinates `(i, j)` spanning the plane, by index
    /// among the shape coordinates (default `(0, 1)`); `DA(∂_i, ∂_j)` is
    /// sampled.
    pub pair: (usize, usize),
    /// Grid points along each side, ends included (default 61; at least 2).
    pub n: usize,
    /// The range of `rⁱ` (default: [`default_range`]).
    pub range_i: Option<(f64, f64)>,
    /// The range of `rʲ` (default: [`default_range`]).
    pub range_j: Option<(f64, f64)>,
    /// The whole shape point whose `i` and `j` entries the grid replaces:
    /// the values at which the other shape coordinates are held, and the
    /// centre of the default ranges (default all zero).
    pub base: Option<Vec<f64>>,
}

impl Default for GridOptions {
    fn default() -> Self {
        GridOptions {
            connection: None,
            pair: (0, 1),
            n: 61,
            range_i: None,
            range_j: None,
            base: None,
        }
    }
}

/// The default range of shape coordinate `k`: `[−π/2, π/2]` if the
/// connection is 2π-periodic in it (an angle, or a coordinate it does not
/// depend on, such as a wheel's roll), else `[−1, 1]`; shrunk by tenths
/// (at most ten times) while the connection at either end (the other
/// coordinates at `base`) is not finite or more than a million times its
/// size at `base`.
///
/// Model files do not say which coordinates are angles, so periodicity is
/// tested numerically at a few points near `base`. A quarter turn each way
/// keeps links from folding back on each other (the swimmer). A connection
/// singular at the edge is kept off it (the kinematic car's `tan φ`: the
/// range of `φ` becomes `±0.45π`); the curvature may still grow towards
/// the edge, and peaks there are marked ([`Peak::on_boundary`]).
pub fn default_range<R: Reduced>(
    model: &R,
    which: Connection,
    k: usize,
    base: &[f64],
) -> (f64, f64) {
    let tau = std::f64::consts::TAU;
    let probes = [0.0, 0.37, -0.81, 1.13];
    let periodic = probes.iter().enumerate().all(|(p, &d)| {
        let mut r: Vec<f64> = base
            .iter()
            .enumerate()
            .map(|(q, &b)| b + 0.29 * ((p + 2 * q) as f64).sin())
            .collect();
        r[k] = base[k] + d;
        let a = connection_at(model, which, &r);
        r[k] += tau;
        let b = connection_at(model, which, &r);
        match (a, b) {
            (Some(a), Some(b)) => a.iter().zip(b.iter()).all(|(x, y)| {
                !(x.is_finite() && y.is_finite())
                    || (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()))
            }),
            _ => false,
        }
    });
    let mut half = if periodic { tau / 4.0 } else { 1.0 };
    let size = |a: &DMatrix<f64>| a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scale = connection_at(model, which, base).map_or(f64::NAN, |a| size(&a));
    for _ in 0..10 {
        let singular = [-half, half].iter().any(|&d| {
            let mut r = base.to_vec();
            r[k] = base[k] + d;
            connection_at(model, which, &r).is_some_and(|a| {
                let s = size(&a);
                // (A connection vanishing at `base`, the swimmer's at the
                // straight shape, is measured against 1.)
                let reference = if scale > 0.0 { scale } else { 1.0 };
                !s.is_finite() || (scale.is_finite() && s > 1e6 * reference)
            })
        });
        if !singular {
            break;
        }
        half *= 0.9;
    }
    (base[k] - half, base[k] + half)
}

/// A peak of one curvature component: a local maximum of `|DA_k|`.
#[derive(Clone, Debug, PartialEq)]
pub struct Peak {
    /// The component (index into [`CurvatureGrid::components`]).
    pub component: usize,
    /// Where, `(rⁱ, rʲ)`: the grid maximum refined by a compass search on
    /// the model's curvature, inside the box.
    pub at: (f64, f64),
    /// `DA_k` there (signed).
    pub value: f64,
    /// Whether it lies on the edge of the box (the curvature may grow
    /// beyond it).
    pub on_boundary: bool,
}

/// `DA` sampled over a grid of one plane of shape space.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvatureGrid {
    /// The model.
    pub model: String,
    /// The connection sampled.
    pub connection: Connection,
    /// The plane: shape coordinates `(i, j)`.
    pub pair: (usize, usize),
    /// Their names.
    pub names: (String, String),
    /// The algebra components' names (`x`, `y`, `theta` for SE(2)).
    pub components: Vec<String>,
    /// The shape point the grid varies `i` and `j` of.
    pub base: Vec<f64>,
    /// The grid values of `rⁱ` (increasing).
    pub ri: Vec<f64>,
    /// The grid values of `rʲ` (increasing).
    pub rj: Vec<f64>,
    /// `DA(∂_i, ∂_j)`, row-major: the value of component `k` at
    /// `(ri[a], rj[b])` is `values[(a * rj.len() + b) * dim + k]`; NaN where
    /// the curvature is missing (not finite, or not evaluable).
    pub values: Vec<f64>,
    /// The peaks of each component, in component order and, within one,
    /// by decreasing `|DA|` (the first of each is the global maximum).
    pub peaks: Vec<Peak>,
    /// Whether the values are the height functions `−dA'` in
    /// minimum-perturbation coordinates
    /// ([`super::coordinates::height_grid`]) rather than `DA` in the
    /// model's frame.
    pub optimal: bool,
}

impl CurvatureGrid {
    /// The number of algebra components.
    pub fn dim(&self) -> usize {
        self.components.len()
    }

    /// `DA` at grid point `(ri[a], rj[b])`, one value per component (NaN
    /// where missing).
    pub fn at(&self, a: usize, b: usize) -> &[f64] {
        let d = self.dim();
        let s = (a * self.rj.len() + b) * d;
        &self.values[s..s + d]
    }

    /// The global peak (largest `|DA|`) of component `k`, if it is not zero
    /// everywhere.
    pub fn peak(&self, k: usize) -> Option<&Peak> {
        self.peaks.iter().find(|p| p.component == k)
    }

    /// The grid as CSV: a header `r_i,r_j,DA_x,DA_y,…` with the model's
    /// names, then one row per grid point (`rⁱ` outer, `rʲ` inner); missing
    /// values are empty fields.
    pub fn csv(&self) -> String {
        let mut s = format!("{},{}", self.names.0, self.names.1);
        for c in &self.components {
            write!(s, ",{}", self.label(c)).unwrap();
        }
        s.push('\n');
        for (a, x) in self.ri.iter().enumerate() {
            for (b, y) in self.rj.iter().enumerate() {
                write!(s, "{x},{y}").unwrap();
                for v in self.at(a, b) {
                    if v.is_finite() {
                        write!(s, ",{v}").unwrap();
                    } else {
                        s.push(',');
                    }
                }
                s.push('\n');
            }
        }
        s
    }

    /// The number of missing grid values (all components together).
    pub fn missing(&self) -> usize {
        self.values.iter().filter(|v| !v.is_finite()).count()
    }

    /// The least and greatest finite value of component `k` over the grid
    /// (`None`: no finite value).
    pub fn extent(&self, k: usize) -> Option<(f64, f64)> {
        let finite = self
            .values
            .iter()
            .skip(k)
            .step_by(self.dim())
            .copied()
            .filter(|v| v.is_finite());
        finite.fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((f64::min(lo, v), f64::max(hi, v))),
        })
    }

    /// The name of component `c`'s values: `DA_c`, or `-dA'_c` in the
    /// optimal frame.
    pub fn label(&self, c: &str) -> String {
        match self.optimal {
            false => format!("DA_{c}"),
            true => format!("-dA'_{c}"),
        }
    }

    /// A text summary: the box, missing values, and each component's
    /// range and peaks (for gait design: encircle the peaks).
    pub fn summary(&self) -> String {
        let (ni, nj) = (self.ri.len(), self.rj.len());
        let mut s = String::new();
        let what = match self.optimal {
            false => "curvature DA",
            true => "height functions -dA' in minimum-perturbation coordinates,",
        };
        writeln!(
            s,
            "{what}(d{}, d{}) of the {} connection of {}",
            self.names.0,
            self.names.1,
            self.connection.name(),
            self.model
        )
        .unwrap();
        writeln!(
            s,
            "  grid {ni} x {nj}: {} in [{:.6}, {:.6}], {} in [{:.6}, {:.6}]",
            self.names.0,
            self.ri[0],
            self.ri[ni - 1],
            self.names.1,
            self.rj[0],
            self.rj[nj - 1],
        )
        .unwrap();
        if self.base.len() > 2 {
            writeln!(s, "  other shape coordinates held at {:?}", self.base).unwrap();
        }
        let missing = self.missing();
        if missing > 0 {
            writeln!(s, "  {missing} values missing (singular points)").unwrap();
        }
        for (k, c) in self.components.iter().enumerate() {
            let Some((lo, hi)) = self.extent(k) else {
                writeln!(s, "  {}: no values", self.label(c)).unwrap();
                continue;
            };
            writeln!(s, "  {}: from {lo:.6e} to {hi:.6e}", self.label(c)).unwrap();
            let peaks: Vec<&Peak> = self.peaks.iter().filter(|p| p.component == k).collect();
            if peaks.is_empty() {
                writeln!(s, "    zero everywhere").unwrap();
            }
            for (n, p) in peaks.iter().enumerate() {
                writeln!(
                    s,
                    "    {} at ({} = {}, {} = {}): {:.6e}{}",
                    if n == 0 { "peak" } else { "local peak" },
                    self.names.0,
                    fixed(p.at.0),
                    self.names.1,
                    fixed(p.at.1),
                    p.value,
                    if p.on_boundary {
                        " (on the box's edge)"
                    } else {
                        ""
                    }
                )
                .unwrap();
            }
        }
        s
    }
}

/// Six decimals, without a minus sign on zero.
fn fixed(v: f64) -> String {
    let s = format!("{v:.6}");
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

/// The plane a grid covers: the connection, the shape point whose
/// coordinates `i` and `j` vary, and their grid values.
pub(crate) struct Plane {
    pub(crate) which: Connection,
    pub(crate) algebra: Algebra,
    /// Every shape coordinate's name.
    pub(crate) names: Vec<String>,
    pub(crate) base: Vec<f64>,
    pub(crate) pair: (usize, usize),
    pub(crate) bounds: ((f64, f64), (f64, f64)),
    pub(crate) ri: Vec<f64>,
    pub(crate) rj: Vec<f64>,
}

impl Plane {
    /// The plane `opts` asks for, its options checked.
    pub(crate) fn of<R: Reduced>(model: &R, opts: &GridOptions) -> Result<Plane, CurvatureError> {
        let info = model.info();
        let algebra = Algebra::of(&info)?;
        let m = shape_dim(&info);
        let names = shape_names(&info);
        let (i, j) = opts.pair;
        if m < 2 {
            return Err(CurvatureError::Shape(format!(
                "model `{}` has {m} shape coordinate{}: a curvature plane needs two",
                info.name,
                if m == 1 { "" } else { "s" }
            )));
        }
        if i >= m || j >= m || i == j {
            return Err(CurvatureError::Shape(format!(
                "shape coordinates ({i}, {j}) are not two distinct ones of {m}"
            )));
        }
        if opts.n < 2 {
            return Err(CurvatureError::BadInput(format!(
                "grid of {} points a side",
                opts.n
            )));
        }
        let which = choose_connection(model, opts.connection)?;
        let base = match &opts.base {
            Some(b) if b.len() != m => {
                return Err(CurvatureError::BadInput(format!(
                    "base point has {} entries, the shape {m}",
                    b.len()
                )))
            }
            Some(b) => b.clone(),
            None => vec![0.0; m],
        };
        if base.iter().any(|v| !v.is_finite()) {
            return Err(CurvatureError::BadInput("base point not finite".into()));
        }
        let range = |given: Option<(f64, f64)>, k: usize| -> Result<(f64, f64), CurvatureError> {
            let (lo, hi) = given.unwrap_or_else(|| default_range(model, which, k, &base));
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(CurvatureError::BadInput(format!(
                    "range [{lo}, {hi}] of {}",
                    names[k]
                )));
            }
            Ok((lo, hi))
        };
        let (bi, bj) = (range(opts.range_i, i)?, range(opts.range_j, j)?);
        let n = opts.n;
        let lin = |(lo, hi): (f64, f64)| -> Vec<f64> {
            (0..n)
                .map(|a| {
                    if a + 1 == n {
                        hi
                    } else {
                        lo + (hi - lo) * a as f64 / (n - 1) as f64
                    }
                })
                .collect()
        };
        let (ri, rj) = (lin(bi), lin(bj));
        Ok(Plane {
            which,
            algebra,
            names,
            base,
            pair: (i, j),
            bounds: (bi, bj),
            ri,
            rj,
        })
    }

    /// The whole shape point at grid values `(x, y)`.
    pub(crate) fn at(&self, x: f64, y: f64) -> Vec<f64> {
        let mut r = self.base.clone();
        r[self.pair.0] = x;
        r[self.pair.1] = y;
        r
    }
}

/// Samples `DA(∂_i, ∂_j)` of a model's connection over a grid (see
/// [`GridOptions`]) and finds each component's peaks.
///
/// Points where the curvature is not finite are missing (NaN in
/// [`CurvatureGrid::values`], empty in the CSV) and skipped by the peaks;
/// nothing panics on singular models.
pub fn sample<R: Reduced>(model: &R, opts: &GridOptions) -> Result<CurvatureGrid, CurvatureError> {
    let which = choose_connection(model, opts.connection)?;
    let (i, j) = opts.pair;
    sample_with(model, opts, false, &|r: &[f64]| {
        curvature_at(model, which, r, i, j)
    })
}

/// [`sample`] of another field of the plane: `field(r)` at the whole shape
/// point `r`, one value per algebra component (`None` where it is
/// missing); `optimal` as [`CurvatureGrid::optimal`].
pub(crate) fn sample_with<R: Reduced>(
    model: &R,
    opts: &GridOptions,
    optimal: bool,
    field: &dyn Fn(&[f64]) -> Option<Vec<f64>>,
) -> Result<CurvatureGrid, CurvatureError> {
    let info = model.info();
    let Plane {
        which,
        algebra,
        names,
        base,
        pair: (i, j),
        bounds: (bi, bj),
        ri,
        rj,
    } = Plane::of(model, opts)?;
    let d = algebra.dim();
    let eval = |x: f64, y: f64| -> Vec<f64> {
        let mut r = base.clone();
        r[i] = x;
        r[j] = y;
        match field(&r) {
            Some(v) if v.len() == d => v
                .into_iter()
                .map(|v| if v.is_finite() { v } else { f64::NAN })
                .collect(),
            _ => vec![f64::NAN; d],
        }
    };
    if field(&base).is_none() {
        return Err(CurvatureError::NoConnection {
            model: info.name,
            what: format!("curvature of its {} connection", which.name()),
        });
    }
    let mut values = Vec::with_capacity(ri.len() * rj.len() * d);
    for &x in &ri {
        for &y in &rj {
            values.extend(eval(x, y));
        }
    }
    let peaks = find_peaks(&values, &ri, &rj, d, bi, bj, &eval);
    Ok(CurvatureGrid {
        model: info.name.clone(),
        connection: which,
        pair: (i, j),
        names: (names[i].clone(), names[j].clone()),
        components: algebra.names.clone(),
        base,
        ri,
        rj,
        values,
        peaks,
        optimal,
    })
}

/// The connection's vector fields over a grid of one plane of shape
/// space: for each Lie-algebra component `k`, the field
/// `(−A_{k,i}, −A_{k,j})` at every grid point, the row of `−A` restricted
/// to the plane. Since `ξ = −A ṙ`, moving the shape along an arrow moves the
/// body forward in that component at the rate of the arrow's length
/// (sysplotter's connection vector fields).
#[derive(Clone, Debug, PartialEq)]
pub struct ConnectionField {
    /// The model.
    pub model: String,
    /// The connection sampled.
    pub connection: Connection,
    /// The plane: shape coordinates `(i, j)`.
    pub pair: (usize, usize),
    /// Their names.
    pub names: (String, String),
    /// The algebra components' names.
    pub components: Vec<String>,
    /// The shape point the grid varies `i` and `j` of.
    pub base: Vec<f64>,
    /// The grid values of `rⁱ` (increasing).
    pub ri: Vec<f64>,
    /// The grid values of `rʲ` (increasing).
    pub rj: Vec<f64>,
    /// `(−A_{k,i}, −A_{k,j})` at `(ri[a], rj[b])` is at
    /// `values[((a * rj.len() + b) * dim + k) * 2 ..][..2]`; NaN where the
    /// connection is not finite.
    pub values: Vec<f64>,
}

impl ConnectionField {
    /// The number of algebra components.
    pub fn dim(&self) -> usize {
        self.components.len()
    }

    /// The arrow of component `k` at grid point `(ri[a], rj[b])`.
    pub fn at(&self, a: usize, b: usize, k: usize) -> (f64, f64) {
        let s = ((a * self.rj.len() + b) * self.dim() + k) * 2;
        (self.values[s], self.values[s + 1])
    }

    /// The field as CSV: `r_i,r_j`, then `-A_k_r_i,-A_k_r_j` per component
    /// `k` with the model's names; missing values are empty fields.
    pub fn csv(&self) -> String {
        let mut s = format!("{},{}", self.names.0, self.names.1);
        for c in &self.components {
            write!(s, ",-A_{c}_{},-A_{c}_{}", self.names.0, self.names.1).unwrap();
        }
        s.push('\n');
        for (a, x) in self.ri.iter().enumerate() {
            for (b, y) in self.rj.iter().enumerate() {
                write!(s, "{x},{y}").unwrap();
                for k in 0..self.dim() {
                    let (u, v) = self.at(a, b, k);
                    for w in [u, v] {
                        if w.is_finite() {
                            write!(s, ",{w}").unwrap();
                        } else {
                            s.push(',');
                        }
                    }
                }
                s.push('\n');
            }
        }
        s
    }

    /// A text summary: the box and each component's largest arrow.
    pub fn summary(&self) -> String {
        let (ni, nj) = (self.ri.len(), self.rj.len());
        let mut s = String::new();
        writeln!(
            s,
            "connection vector fields (rows of -A in the plane of {}, {}) of the {} connection of {}",
            self.names.0,
            self.names.1,
            self.connection.name(),
            self.model
        )
        .unwrap();
        writeln!(
            s,
            "  grid {ni} x {nj}: {} in [{:.6}, {:.6}], {} in [{:.6}, {:.6}]",
            self.names.0,
            self.ri[0],
            self.ri[ni - 1],
            self.names.1,
            self.rj[0],
            self.rj[nj - 1],
        )
        .unwrap();
        if self.base.len() > 2 {
            writeln!(s, "  other shape coordinates held at {:?}", self.base).unwrap();
        }
        for (k, c) in self.components.iter().enumerate() {
            let mut best: Option<(f64, usize, usize)> = None;
            for a in 0..ni {
                for b in 0..nj {
                    let (u, v) = self.at(a, b, k);
                    let n = u.hypot(v);
                    if n.is_finite() && best.is_none_or(|(m, _, _)| n > m) {
                        best = Some((n, a, b));
                    }
                }
            }
            match best {
                Some((n, a, b)) if n > 0.0 => {
                    let (u, v) = self.at(a, b, k);
                    writeln!(
                        s,
                        "  {c}: largest at ({} = {}, {} = {}): ({:.6e}, {:.6e})",
                        self.names.0,
                        fixed(self.ri[a]),
                        self.names.1,
                        fixed(self.rj[b]),
                        u,
                        v
                    )
                    .unwrap();
                }
                Some(_) => writeln!(s, "  {c}: zero everywhere").unwrap(),
                None => writeln!(s, "  {c}: no values").unwrap(),
            }
        }
        s
    }
}

/// Samples the connection's vector fields over a grid (see
/// [`GridOptions`] and [`ConnectionField`]).
pub fn connection_field<R: Reduced>(
    model: &R,
    opts: &GridOptions,
) -> Result<ConnectionField, CurvatureError> {
    let info = model.info();
    let plane = Plane::of(model, opts)?;
    let (i, j) = plane.pair;
    let d = plane.algebra.dim();
    if connection_at(model, plane.which, &plane.base).is_none() {
        return Err(CurvatureError::NoConnection {
            model: info.name,
            what: format!("{} connection", plane.which.name()),
        });
    }
    let mut values = Vec::with_capacity(plane.ri.len() * plane.rj.len() * d * 2);
    for &x in &plane.ri {
        for &y in &plane.rj {
            let a = connection_at(model, plane.which, &plane.at(x, y));
            for k in 0..d {
                for c in [i, j] {
                    let v = a.as_ref().map_or(f64::NAN, |a| -a[(k, c)]);
                    values.push(if v.is_finite() { v } else { f64::NAN });
                }
            }
        }
    }
    Ok(ConnectionField {
        model: info.name.clone(),
        connection: plane.which,
        pair: (i, j),
        names: (plane.names[i].clone(), plane.names[j].clone()),
        components: plane.algebra.names.clone(),
        base: plane.base,
        ri: plane.ri,
        rj: plane.rj,
        values,
    })
}

/// The shape metric along a connection at shape `r`
/// ([`Reduced::shape_metric`]), if the model has one.
pub fn metric_at<R: Reduced>(model: &R, which: Connection, r: &[f64]) -> Option<DMatrix<f64>> {
    let m = model.shape_metric(which, &shape_vector::<R>(r))?;
    let (rows, cols) = m.shape();
    Some(DMatrix::from_fn(rows, cols, |i, j| m[(i, j)]))
}

/// Metric ellipses (Tissot's indicatrices) over a plane of shape space:
/// at the centre of each cell of an `n × n` division of the box `opts`
/// gives (its own grid size ignored), the curve `{δ : δᵀ M₂ δ = c²}` of the
/// shape metric `M` restricted to the plane, `c` the same for every
/// ellipse and chosen so that the largest fits 0.45 of a cell. Along a long axis a
/// shape change of a given size costs least. Each ellipse is 48 points,
/// closed; ellipses where the metric is missing, not finite or not
/// positive definite in the plane are left out.
pub fn metric_ellipses<R: Reduced>(
    model: &R,
    opts: &GridOptions,
    n: usize,
) -> Result<Vec<Vec<(f64, f64)>>, CurvatureError> {
    let info = model.info();
    let plane = Plane::of(
        model,
        &GridOptions {
            n: 2,
            ..opts.clone()
        },
    )?;
    let (i, j) = plane.pair;
    if metric_at(model, plane.which, &plane.base).is_none() {
        return Err(CurvatureError::NoConnection {
            model: info.name,
            what: format!("shape metric along its {} connection", plane.which.name()),
        });
    }
    // Per grid point: its centre and the semi-axes (direction times
    // 1/√λ) of the unit-cost ellipse.
    let n = n.max(1);
    let centres = |(lo, hi): (f64, f64)| -> Vec<f64> {
        (0..n)
            .map(|k| lo + (hi - lo) * (k as f64 + 0.5) / n as f64)
            .collect()
    };
    let (ci, cj) = (centres(plane.bounds.0), centres(plane.bounds.1));
    let mut axes = Vec::new();
    for &x in &ci {
        for &y in &cj {
            let Some(m) = metric_at(model, plane.which, &plane.at(x, y)) else {
                continue;
            };
            let block = nalgebra::Matrix2::new(m[(i, i)], m[(i, j)], m[(j, i)], m[(j, j)]);
            if block.iter().any(|v| !v.is_finite()) {
                continue;
            }
            let eig = nalgebra::SymmetricEigen::new(block);
            if !eig.eigenvalues.iter().all(|&l| l > 0.0) {
                continue;
            }
            let semi: Vec<(f64, f64)> = (0..2)
                .map(|k| {
                    let s = 1.0 / eig.eigenvalues[k].sqrt();
                    (eig.eigenvectors[(0, k)] * s, eig.eigenvectors[(1, k)] * s)
                })
                .collect();
            axes.push(((x, y), semi));
        }
    }
    let width = |(lo, hi): (f64, f64)| (hi - lo) / n as f64;
    let cell = width(plane.bounds.0).min(width(plane.bounds.1));
    let longest = axes
        .iter()
        .flat_map(|(_, s)| s.iter().map(|(u, v)| u.hypot(*v)))
        .fold(0.0f64, f64::max);
    if longest <= 0.0 {
        return Ok(Vec::new());
    }
    let c = 0.45 * cell / longest;
    Ok(axes
        .into_iter()
        .map(|((x, y), s)| {
            (0..48)
                .map(|q| {
                    let t = std::f64::consts::TAU * q as f64 / 48.0;
                    let (sn, cs) = t.sin_cos();
                    (
                        x + c * (s[0].0 * cs + s[1].0 * sn),
                        y + c * (s[0].1 * cs + s[1].1 * sn),
                    )
                })
                .collect()
        })
        .collect())
}

/// Peaks of every component: the global maximum of `|DA_k|` and the
/// strict interior local maxima of at least a twentieth of it, each
/// refined, merged when they meet, at most six per component.
fn find_peaks(
    values: &[f64],
    ri: &[f64],
    rj: &[f64],
    d: usize,
    bi: (f64, f64),
    bj: (f64, f64),
    eval: &dyn Fn(f64, f64) -> Vec<f64>,
) -> Vec<Peak> {
    let (ni, nj) = (ri.len(), rj.len());
    let (hi, hj) = (
        (bi.1 - bi.0) / (ni - 1) as f64,
        (bj.1 - bj.0) / (nj - 1) as f64,
    );
    let mut peaks = Vec::new();
    for k in 0..d {
        let v = |a: usize, b: usize| values[(a * nj + b) * d + k].abs();
        let mut best: Option<(usize, usize)> = None;
        for a in 0..ni {
            for b in 0..nj {
                let x = v(a, b);
                if x.is_finite() && best.is_none_or(|(p, q)| x > v(p, q)) {
                    best = Some((a, b));
                }
            }
        }
        let Some((ga, gb)) = best else { continue };
        let global = v(ga, gb);
        if global == 0.0 {
            continue;
        }
        let mut starts = vec![(ga, gb)];
        for a in 1..ni.saturating_sub(1) {
            for b in 1..nj.saturating_sub(1) {
                let x = v(a, b);
                if !(x.is_finite() && x >= 0.05 * global) || (a, b) == (ga, gb) {
                    continue;
                }
                let strict = (a - 1..=a + 1)
                    .flat_map(|p| (b - 1..=b + 1).map(move |q| (p, q)))
                    .filter(|&pq| pq != (a, b))
                    .all(|(p, q)| {
                        let y = v(p, q);
                        !y.is_finite() || x > y
                    });
                if strict {
                    starts.push((a, b));
                }
            }
        }
        starts[1..].sort_by(|p, q| v(q.0, q.1).total_cmp(&v(p.0, p.1)));
        starts.truncate(12);
        let mut found: Vec<Peak> = Vec::new();
        for (a, b) in starts {
            let p = refine(k, (ri[a], rj[b]), v(a, b), (hi, hj), bi, bj, eval);
            let same = found.iter().any(|q| {
                ((q.at.0 - p.at.0) / hi).abs() < 1.5 && ((q.at.1 - p.at.1) / hj).abs() < 1.5
            });
            if !same {
                found.push(p);
            }
        }
        found.sort_by(|p, q| q.value.abs().total_cmp(&p.value.abs()));
        found.truncate(6);
        peaks.extend(found);
    }
    peaks
}

/// Compass search for a local maximum of `|DA_k|` from a grid point,
/// clamped to the box.
fn refine(
    k: usize,
    start: (f64, f64),
    start_value: f64,
    (hi, hj): (f64, f64),
    bi: (f64, f64),
    bj: (f64, f64),
    eval: &dyn Fn(f64, f64) -> Vec<f64>,
) -> Peak {
    let f = |x: f64, y: f64| {
        let v = eval(x, y)[k];
        if v.is_finite() {
            v.abs()
        } else {
            f64::NEG_INFINITY
        }
    };
    let (mut x, mut y) = start;
    let mut fx = f(x, y).max(start_value.min(f64::MAX));
    let (mut sx, mut sy) = (hi / 2.0, hj / 2.0);
    let mut evals = 0;
    while sx > 1e-10 * (bi.1 - bi.0) && evals < 2000 {
        let mut moved = false;
        for (dx, dy) in [(sx, 0.0), (-sx, 0.0), (0.0, sy), (0.0, -sy)] {
            let (nx, ny) = ((x + dx).clamp(bi.0, bi.1), (y + dy).clamp(bj.0, bj.1));
            if (nx, ny) == (x, y) {
                continue;
            }
            evals += 1;
            let fv = f(nx, ny);
            if fv > fx {
                (x, y, fx) = (nx, ny, fv);
                moved = true;
                break;
            }
        }
        if !moved {
            sx /= 2.0;
            sy /= 2.0;
        }
    }
    let value = eval(x, y)[k];
    let tol = |lo: f64, hi: f64, z: f64| {
        (z - lo).abs() <= 1e-9 * (hi - lo) || (hi - z).abs() <= 1e-9 * (hi - lo)
    };
    Peak {
        component: k,
        // Never −0.
        at: (x + 0.0, y + 0.0),
        value,
        on_boundary: tol(bi.0, bi.1, x) || tol(bj.0, bj.1, y),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use routh_compiler::Interpreted;

    fn load(name: &str) -> Interpreted {
        let path = format!("{}/../../models/{name}.model", env!("CARGO_MANIFEST_DIR"));
        Interpreted::load(path).unwrap()
    }

    /// `∂A_j/∂rⁱ − ∂A_i/∂rʲ − [A_i, A_j]` by central differences.
    fn finite_difference(
        model: &Interpreted,
        which: Connection,
        r: &[f64],
        i: usize,
        j: usize,
    ) -> Vec<f64> {
        let alg = Algebra::of(&model.info()).unwrap();
        let h = 1e-5;
        let a = |r: &[f64]| connection_at(model, which, r).unwrap();
        let shifted = |k: usize, s: f64| {
            let mut q = r.to_vec();
            q[k] += s;
            a(&q)
        };
        let (pi, mi, pj, mj) = (shifted(i, h), shifted(i, -h), shifted(j, h), shifted(j, -h));
        let a0 = a(r);
        let ai: Vec<f64> = a0.column(i).iter().copied().collect();
        let aj: Vec<f64> = a0.column(j).iter().copied().collect();
        let br = alg.bracket(&ai, &aj);
        (0..alg.dim())
            .map(|k| {
                (pi[(k, j)] - mi[(k, j)]) / (2.0 * h)
                    - (pj[(k, i)] - mj[(k, i)]) / (2.0 * h)
                    - br[k]
            })
            .collect()
    }

    #[test]
    fn grid_agrees_with_finite_differences_of_the_connection() {
        for (name, which) in [
            ("three_link_swimmer", Connection::Mechanical),
            ("kinematic_car", Connection::Nonholonomic),
            ("stokes_car", Connection::Stokes),
        ] {
            let model = load(name);
            assert_eq!(default_connection(&model), Some(which), "{name}");
            let grid = sample(
                &model,
                &GridOptions {
                    n: 9,
                    ..GridOptions::default()
                },
            )
            .unwrap();
            assert_eq!(grid.connection, which);
            // Interior points (the car's connection is singular at ±π/2).
            for (a, b) in [(1, 2), (4, 4), (6, 3), (2, 7)] {
                let r = [grid.ri[a], grid.rj[b]];
                let fd = finite_difference(&model, which, &r, 0, 1);
                for (k, (&v, &w)) in grid.at(a, b).iter().zip(&fd).enumerate() {
                    assert!(
                        (v - w).abs() <= 1e-6 * (1.0 + w.abs()),
                        "{name} DA_{} at {r:?}: grid {v}, differences {w}",
                        grid.components[k]
                    );
                }
            }
            // The reverse pair is the negative.
            let rev = curvature_at(&model, which, &[0.3, -0.2], 1, 0).unwrap();
            let fwd = curvature_at(&model, which, &[0.3, -0.2], 0, 1).unwrap();
            for (x, y) in rev.iter().zip(&fwd) {
                assert_eq!(*x, -*y);
            }
        }
    }

    #[test]
    fn kinematic_car_curvature_is_minus_sec_squared_in_theta() {
        // ξ = (ν', 0, tan φ/l ν'): A_φ = 0, A_ν = −(1, 0, tan φ/l), so
        // DA(∂_φ, ∂_ν) = ∂_φ A_ν = (0, 0, −sec²φ/l).
        let model = load("kinematic_car");
        let grid = sample(
            &model,
            &GridOptions {
                n: 7,
                ..GridOptions::default()
            },
        )
        .unwrap();
        assert_eq!(grid.components, ["x", "y", "theta"]);
        assert_eq!(grid.names, ("phi".to_string(), "nu".to_string()));
        for a in 1..6 {
            let phi = grid.ri[a];
            let v = grid.at(a, 2);
            assert!(v[0].abs() < 1e-12 && v[1].abs() < 1e-12);
            assert!((v[2] + 1.0 / phi.cos().powi(2)).abs() < 1e-9);
        }
        // The default box stops short of the singular steering angle, at
        // ±0.45π; the peak is on its edge.
        assert!((grid.ri[6] - 0.45 * std::f64::consts::PI).abs() < 1e-12);
        let p = grid.peak(2).unwrap();
        assert!(p.on_boundary && p.at.0.abs() == grid.ri[6]);
        assert!(grid.peak(0).is_none() && grid.peak(1).is_none());
    }

    #[test]
    fn swimmer_peak() {
        let model = load("three_link_swimmer");
        let grid = sample(&model, &GridOptions::default()).unwrap();
        assert_eq!(grid.connection, Connection::Mechanical);
        assert_eq!(grid.missing(), 0);
        let p = grid.peak(0).unwrap().clone();
        assert!(grid
            .summary()
            .contains("peak at (phi = 0.000000, beta = 0.000000): 2.666667e0"));
        // The refined peak is a stationary point of DA: central
        // differences of the model's curvature vanish there.
        let h = 1e-4;
        let f = |x: f64, y: f64| {
            curvature_at(&model, Connection::Mechanical, &[x, y], 0, 1).unwrap()[0]
        };
        let gx = (f(p.at.0 + h, p.at.1) - f(p.at.0 - h, p.at.1)) / (2.0 * h);
        let gy = (f(p.at.0, p.at.1 + h) - f(p.at.0, p.at.1 - h)) / (2.0 * h);
        assert!(
            gx.abs() < 1e-5 && gy.abs() < 1e-5,
            "gradient ({gx}, {gy}) at {:?}",
            p.at
        );
        // No grid value exceeds it.
        assert!(grid.values.iter().all(|v| v.abs() <= p.value.abs() + 1e-12));
        let csv = grid.csv();
        assert_eq!(csv.lines().count(), 1 + 61 * 61);
    }

    #[test]
    fn errors_not_panics() {
        let beanie = load("beanie");
        assert!(matches!(
            sample(&beanie, &GridOptions::default()),
            Err(CurvatureError::Shape(_))
        ));
        let swimmer = load("three_link_swimmer");
        let bad = GridOptions {
            pair: (0, 0),
            ..GridOptions::default()
        };
        assert!(sample(&swimmer, &bad).is_err());
        let bad = GridOptions {
            n: 1,
            ..GridOptions::default()
        };
        assert!(sample(&swimmer, &bad).is_err());
        let bad = GridOptions {
            range_i: Some((1.0, f64::NAN)),
            ..GridOptions::default()
        };
        assert!(sample(&swimmer, &bad).is_err());
        let bad = GridOptions {
            connection: Some(Connection::Nonholonomic),
            ..GridOptions::default()
        };
        assert!(matches!(
            sample(&swimmer, &bad),
            Err(CurvatureError::NoConnection { .. })
        ));
        // A box through the car's singular steering angle: values there are
        // missing or huge, never a panic.
        let car = load("kinematic_car");
        let opts = GridOptions {
            n: 5,
            range_i: Some((-std::f64::consts::PI, std::f64::consts::PI)),
            ..GridOptions::default()
        };
        let grid = sample(&car, &opts).unwrap();
        assert!(grid.csv().lines().count() == 26);
        let _ = grid.summary();
    }

    #[test]
    fn metric_ellipses_are_curves_of_equal_cost_and_fields_are_minus_a() {
        let purcell = load("classic/purcell_swimmer");
        let opts = GridOptions {
            pair: (0, 1),
            range_i: Some((-1.0, 1.0)),
            range_j: Some((-0.5, 1.5)),
            ..GridOptions::default()
        };
        let ellipses = metric_ellipses(&purcell, &opts, 4).unwrap();
        assert_eq!(ellipses.len(), 16);
        let mut cost = None;
        let mut widest: f64 = 0.0;
        for e in &ellipses {
            assert_eq!(e.len(), 48);
            // The centre is the mean of the points.
            let c = e
                .iter()
                .fold((0.0, 0.0), |a, p| (a.0 + p.0 / 48.0, a.1 + p.1 / 48.0));
            let m = metric_at(&purcell, Connection::Stokes, &[c.0, c.1]).unwrap();
            for p in e {
                let d = (p.0 - c.0, p.1 - c.1);
                widest = widest.max(d.0.hypot(d.1));
                let q = m[(0, 0)] * d.0 * d.0 + 2.0 * m[(0, 1)] * d.0 * d.1 + m[(1, 1)] * d.1 * d.1;
                let want = *cost.get_or_insert(q);
                assert!((q - want).abs() < 1e-9 * want, "{q} against {want}");
            }
        }
        // The largest fits 0.45 of a cell (half a unit here).
        assert!((widest - 0.45 * 0.5).abs() < 1e-3, "{widest}");
        let field = connection_field(&purcell, &GridOptions { n: 5, ..opts }).unwrap();
        let r = [field.ri[1], field.rj[3]];
        let a = connection_at(&purcell, Connection::Stokes, &r).unwrap();
        for k in 0..3 {
            assert_eq!(field.at(1, 3, k), (-a[(k, 0)], -a[(k, 1)]));
        }
        assert_eq!(field.csv().lines().count(), 26);
        assert!(
            field.summary().contains("largest at"),
            "{}",
            field.summary()
        );
    }
}
