//! `routh derive` reports: readable text, LaTeX and JSON.

use std::fmt::Write as _;

use super::reduce::{Eigenvalues, Reduction};
use crate::cas::{ExprId, Matrix};
use crate::model::Model;
use routh_runtime::Connection;

/// One derived object, for every format.
struct Object<'a> {
    key: &'static str,
    title: &'static str,
    meaning: &'static str,
    value: Value<'a>,
}

enum Value<'a> {
    Scalar(ExprId),
    Vector(&'a [ExprId]),
    Matrix(&'a Matrix),
    /// A shape metric: its entries, or (not derived:
    /// [`Reduction::complete_metrics_with`]) the implicit connection's
    /// block it is defined through.
    Metric(Result<&'a Matrix, usize>),
}

/// A shape metric's value, if the model has one: along an implicit
/// connection it is there (by its definition) before its entries are.
fn metric<'a>(red: &Reduction, which: Connection, m: Option<&'a Matrix>) -> Option<Value<'a>> {
    let defined = match which {
        Connection::Mechanical => red.shape_metric.is_some(),
        _ => red.metric_hessian(which).is_some(),
    };
    match m {
        Some(m) => Some(Value::Metric(Ok(m))),
        None if defined => red
            .implicit_connection(which)
            .map(|b| Value::Metric(Err(b))),
        None => None,
    }
}

/// The line that stands for an implicit metric's entries.
fn implicit_metric_text(red: &Reduction, b: usize) -> String {
    let blk = &red.implicits.blocks[b];
    format!(
        "implicit: a {n}×{n} matrix in the unknowns of {}, as long as the objects it is built from; `--at` evaluates it, `--format json` writes its entries",
        blk.name,
        n = blk.cols()
    )
}

fn objects<'a>(red: &'a Reduction) -> Vec<Object<'a>> {
    let mut out = Vec::new();
    let mut push = |key, title, meaning, value: Option<Value<'a>>| {
        if let Some(value) = value {
            out.push(Object {
                key,
                title,
                meaning,
                value,
            });
        }
    };
    push(
        "reduced_lagrangian",
        "reduced Lagrangian l(ξ, r, r')",
        "the Lagrangian in body velocities at g = e",
        red.reduced_lagrangian.map(Value::Scalar),
    );
    push(
        "locked_inertia",
        "locked inertia I_loc = ∂²l/∂ξ∂ξ",
        "the inertia of the system with its shape frozen",
        red.locked_inertia.as_ref().map(Value::Matrix),
    );
    push(
        "mechanical_connection",
        "mechanical connection A_mech = I_loc⁻¹ B",
        "ξ = -A_mech r' + I_loc⁻¹ p; column j is A_j",
        red.mechanical_connection.as_ref().map(Value::Matrix),
    );
    push(
        "body_momentum",
        "body momentum p = ∂l/∂ξ",
        "= I_loc (ξ + A_mech r')",
        red.body_momentum.as_deref().map(Value::Vector),
    );
    push(
        "reduced_shape_metric",
        "reduced shape metric m - Bᵀ I_loc⁻¹ B",
        "the inertia the shape feels once the group is eliminated",
        metric(
            red,
            Connection::Mechanical,
            red.reduced_shape_metric.as_ref(),
        ),
    );
    push(
        "spatial_momentum",
        "spatial momentum J = Ad*_{g⁻¹} p",
        "conserved without external forces (Noether)",
        red.spatial_momentum.as_deref().map(Value::Vector),
    );
    push(
        "reduced_rayleigh",
        "reduced Rayleigh function R(ξ, r, r')",
        "the dissipation in body velocities at g = e",
        red.reduced_rayleigh.map(Value::Scalar),
    );
    push(
        "viscosity_tensor",
        "viscosity tensor V_loc = -∂²R/∂ξ∂ξ",
        "the thesis's sign",
        red.viscosity_tensor.as_ref().map(Value::Matrix),
    );
    push(
        "stokes_connection",
        "Stokes connection A_Stokes = V_hess⁻¹ C",
        "the purely viscous limit is ξ = -A_Stokes r'",
        red.stokes_connection.as_ref().map(Value::Matrix),
    );
    push(
        "stokes_metric",
        "dissipation metric along A_Stokes M = [-A; I]ᵀ ∂²R/∂(ξ, r')² [-A; I]",
        "r'ᵀ M r' is the power a shape motion dissipates in the viscous limit",
        metric(red, Connection::Stokes, red.metric.get(&Connection::Stokes)),
    );
    push(
        "reynolds_tensor",
        "Reynolds tensor I_loc V_hess⁻¹",
        "its eigenvalues are the time constants m/C",
        red.reynolds_tensor.as_ref().map(Value::Matrix),
    );
    push(
        "body_force",
        "body force F = -∂R/∂ξ",
        "the dissipative force on the group",
        red.body_force.as_deref().map(Value::Vector),
    );
    push(
        "constraint_group_form",
        "constraint one-forms ω_g (rows: constraints)",
        "ω_g ξ + ω_r r' = 0",
        red.constraint_group_form.as_ref().map(Value::Matrix),
    );
    push(
        "constraint_shape_form",
        "constraint one-forms ω_r (rows: constraints)",
        "ω_g ξ + ω_r r' = 0",
        red.constraint_shape_form.as_ref().map(Value::Matrix),
    );
    push(
        "constraint_basis",
        "constrained fiber basis f_α (columns)",
        "a basis of ker ω_g; p_α = ⟨∂l/∂ξ, f_α⟩",
        red.constraint_basis.as_ref().map(Value::Matrix),
    );
    push(
        "nonholonomic_connection",
        if red.momentum_inverse.is_some() {
            "nonholonomic connection A_nh"
        } else {
            "kinematic connection A_kin = ω_g⁻¹ ω_r"
        },
        if red.momentum_inverse.is_some() {
            "ξ = -A_nh r' + Ĩ⁻¹ p"
        } else {
            "ξ = -A_kin r': the constraints determine the motion"
        },
        red.nonholonomic_connection.as_ref().map(Value::Matrix),
    );
    push(
        "nonholonomic_metric",
        if red.reduced_rayleigh.is_some() {
            "dissipation metric along the nonholonomic connection M = [-A; I]ᵀ ∂²R/∂(ξ, r')² [-A; I]"
        } else {
            "kinetic metric along the nonholonomic connection M = [-A; I]ᵀ ∂²l/∂(ξ, r')² [-A; I]"
        },
        if red.reduced_rayleigh.is_some() {
            "r'ᵀ M r' is the power a horizontal shape motion dissipates"
        } else {
            "½ r'ᵀ M r' is the kinetic energy of a horizontal shape motion"
        },
        metric(
            red,
            Connection::Nonholonomic,
            red.metric.get(&Connection::Nonholonomic),
        ),
    );
    push(
        "momentum_inverse",
        "constrained inverse inertia Ĩ⁻¹",
        "ξ = -A_nh r' + Ĩ⁻¹ p",
        red.momentum_inverse.as_ref().map(Value::Matrix),
    );
    out
}

fn matrix_text(red: &Reduction, m: &Matrix, indent: &str) -> String {
    let cells: Vec<Vec<String>> = (0..m.rows())
        .map(|i| (0..m.cols()).map(|j| red.text(m.get(i, j))).collect())
        .collect();
    let widths: Vec<usize> = (0..m.cols())
        .map(|j| {
            cells
                .iter()
                .map(|r| r[j].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut s = String::new();
    for row in &cells {
        s.push_str(indent);
        s.push_str("[ ");
        for (j, c) in row.iter().enumerate() {
            s.push_str(c);
            if j + 1 < row.len() {
                s.push_str(&" ".repeat(widths[j] - c.chars().count() + 2));
            } else {
                s.push_str(&" ".repeat(widths[j] - c.chars().count()));
            }
        }
        s.push_str(" ]\n");
    }
    s
}

/// `SE2` as `\mathrm{SE}(2)`, `R1` as `\mathbb{R}`.
fn group_latex(g: crate::model::GroupKind) -> String {
    use crate::model::GroupKind;
    match g {
        GroupKind::SE2 => "\\mathrm{SE}(2)".into(),
        GroupKind::SO2 => "\\mathrm{SO}(2)".into(),
        GroupKind::R(1) => "\\mathbb{R}".into(),
        GroupKind::R(n) => format!("\\mathbb{{R}}^{{{n}}}"),
    }
}

/// A number for LaTeX: `4.902149 \times 10^{-2}`.
fn number_latex(x: f64) -> String {
    if x == 0.0 || (1e-3..1e4).contains(&x.abs()) {
        return format!("{x:.6}");
    }
    let e = x.abs().log10().floor() as i32;
    format!("{:.6} \\times 10^{{{e}}}", x / 10f64.powi(e))
}

fn complex_latex(re: f64, im: f64) -> String {
    if im == 0.0 {
        number_latex(re)
    } else {
        format!(
            "{} {} {} i",
            number_latex(re),
            if im < 0.0 { "-" } else { "+" },
            number_latex(im.abs())
        )
    }
}

/// `name = value, …`: where numbers were evaluated.
pub fn at_text(at: &[(String, f64)]) -> String {
    at.iter()
        .map(|(c, v)| format!("{c} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn number_text(x: f64) -> String {
    if x == 0.0 || (1e-3..1e4).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.6e}")
    }
}

fn complex_text(re: f64, im: f64) -> String {
    if im == 0.0 {
        number_text(re)
    } else {
        let sign = if im < 0.0 { "-" } else { "+" };
        format!("{} {sign} {}i", number_text(re), number_text(im.abs()))
    }
}

/// The singular set of a constrained model, as [`text`] shows it.
fn singular_text(s: &mut String, model: &Model, red: &Reduction) {
    let Some(sing) = &red.singularities else {
        return;
    };
    let kinematic = sing.basis.is_none();
    let _ = writeln!(
        s,
        "\nsingular set\n  ({})",
        if kinematic {
            "where ω_g is singular: the kinematic connection's poles"
        } else {
            "where the constraints lose rank, or the fiber basis does"
        }
    );
    let shown = |l: &super::singular::Locus| -> String {
        let mut parts = Vec::new();
        if let Some(f) = l.factor {
            parts.push(format!("where {} = 0", red.text(f)));
        }
        if let Some(d) = l.poles {
            parts.push(format!("poles where {} = 0", red.text(d)));
        }
        for p in l.points.iter().take(4) {
            let at: Vec<String> = model
                .shape_coords
                .iter()
                .zip(p)
                .map(|(c, x)| format!("{c} = {}", angle_text(*x)))
                .collect();
            parts.push(format!("at {}", at.join(", ")));
        }
        if l.points.len() > 4 {
            parts.push(format!("and {} more sampled shapes", l.points.len() - 4));
        }
        let how = match (l.exact, sing.samples) {
            (true, _) => "exact".to_string(),
            (false, n) => format!("on a sample of {n} shapes in [-pi, pi)"),
        };
        match parts.is_empty() {
            true => format!("nowhere ({how})"),
            false => format!("{} ({how})", parts.join("; ")),
        }
    };
    let what = if kinematic {
        "ω_g singular"
    } else {
        "constraints"
    };
    let _ = writeln!(s, "  {what}: {}", shown(&sing.constraints));
    if let Some(b) = &sing.basis {
        let _ = writeln!(s, "  basis f_α: {}", shown(b));
    }
}

/// An angle as a multiple of π where it is one of the sample grid's.
fn angle_text(x: f64) -> String {
    let q = x / std::f64::consts::PI;
    for den in [1.0f64, 2.0, 4.0, 8.0] {
        let num = q * den;
        if (num - num.round()).abs() < 1e-12 {
            let n = num.round() as i64;
            let times = match n {
                1 => String::new(),
                -1 => "-".into(),
                n => format!("{n}*"),
            };
            return match (n, den as i64) {
                (0, _) => "0".to_string(),
                (_, 1) => format!("{times}pi"),
                (_, d) => format!("{times}pi/{d}"),
            };
        }
    }
    format!("{x:.6}")
}

/// The readable text report.
pub fn text(model: &Model, red: &Reduction) -> String {
    let mut s = model.heading("");
    let verdict = |v: Option<bool>| match v {
        None => "none",
        Some(true) => "invariant",
        Some(false) => "NOT invariant",
    };
    let _ = writeln!(
        s,
        "invariance     lagrangian {}, rayleigh {}, constraints {}",
        verdict(red.invariant_lagrangian),
        verdict(red.invariant_rayleigh),
        verdict(red.invariant_constraints)
    );
    let _ = writeln!(s, "case           {} (thesis Table 1)", red.case.name());
    let _ = writeln!(
        s,
        "               rows: {}; columns: {}",
        red.xi
            .iter()
            .map(|x| x.name.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        model.shape_coords.join(", ")
    );
    for o in objects(red) {
        let _ = writeln!(s, "\n{}\n  ({})", o.title, o.meaning);
        match o.value {
            Value::Scalar(e) => {
                let _ = writeln!(s, "  {}", red.text(e));
            }
            Value::Vector(v) => {
                for (x, &e) in red.xi.iter().zip(v) {
                    let label = x.name.trim_start_matches("xi_");
                    let _ = writeln!(s, "  {label}: {}", red.text(e));
                }
            }
            Value::Matrix(m) => {
                if let Some(b) = red.implicits.block_of(&red.cas, m) {
                    let blk = &red.implicits.blocks[b];
                    let _ = writeln!(
                        s,
                        "  implicit: {}, a {n}×{n} system solved where it is used",
                        blk.equation,
                        n = blk.matrix.rows()
                    );
                }
                s.push_str(&matrix_text(red, m, "  "))
            }
            Value::Metric(Ok(m)) => s.push_str(&matrix_text(red, m, "  ")),
            Value::Metric(Err(b)) => {
                let _ = writeln!(s, "  {}", implicit_metric_text(red, b));
            }
        }
        // After the last object of the constrained fiber.
        let last = match red.momentum_inverse {
            Some(_) => "momentum_inverse",
            None => "nonholonomic_connection",
        };
        if o.key == last {
            singular_text(&mut s, model, red);
        }
    }
    if !red.implicits.is_empty() {
        let _ = writeln!(
            s,
            "\nimplicit objects\n  (closed forms too large to be useful; each is solved by elimination on its symmetric positive definite matrix, and `--full` derives closed forms)"
        );
        for blk in &red.implicits.blocks {
            let _ = writeln!(
                s,
                "  {}: {} ({}×{}, unknowns {} … {})",
                blk.name,
                blk.equation,
                blk.rows(),
                blk.cols(),
                blk.unknowns
                    .first()
                    .map_or(String::new(), |u| u.to_string()),
                blk.unknowns.last().map_or(String::new(), |u| u.to_string()),
            );
        }
    }
    if let Some(e) = &red.reynolds_eigenvalues {
        let _ = writeln!(s, "\neigenvalues of the Reynolds tensor\n  (the time constants; m/C -> 0 is the constrained limit)");
        match e {
            Eigenvalues::Symbolic(v) => {
                for &x in v {
                    let _ = writeln!(s, "  {}", red.text(x));
                }
            }
            Eigenvalues::Numeric { at, values } => {
                let _ = writeln!(s, "  at the defaults and {}:", at_text(at));
                for (re, im) in values {
                    let _ = writeln!(s, "  {}", complex_text(*re, *im));
                }
            }
        }
    }
    for (name, curv) in &red.curvature {
        let _ = writeln!(s, "\ncurvature of the {name} connection DA(∂_i, ∂_j)");
        for ((i, j), v) in curv {
            let texts: Vec<String> = v.iter().map(|&e| red.text(e)).collect();
            let _ = writeln!(
                s,
                "  ({}, {}): ({})",
                model.shape_coords[*i],
                model.shape_coords[*j],
                texts.join(", ")
            );
        }
    }
    let eq = &red.equations;
    let _ = writeln!(s, "\nreduced equations of motion");
    let _ = writeln!(
        s,
        "  state   {}",
        eq.state
            .iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !eq.inputs.is_empty() {
        let _ = writeln!(
            s,
            "  inputs  {}",
            eq.inputs
                .iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    for (x, &e) in red.xi.iter().zip(&eq.xi) {
        let _ = writeln!(s, "  {} = {}", x, red.text(e));
    }
    for (x, &e) in eq.state.iter().zip(&eq.rhs) {
        let _ = writeln!(s, "  d/dt {} = {}", x, red.text(e));
    }
    s
}

/// The version of the layout of every JSON document routh prints, its
/// first key `schema_version` (the schemas are in `docs/schema/`).
pub const SCHEMA_VERSION: u32 = 1;

/// A JSON value with ordered keys (deterministic output): the one writer
/// of every JSON document routh prints.
#[derive(Clone, Debug, PartialEq)]
pub enum Json {
    /// `null`.
    Null,
    /// `true` or `false`.
    Bool(bool),
    /// A number, written in full precision (the shortest digits that read
    /// back as the same `f64`, with an exponent below 1e-5 and from 1e16);
    /// a non-finite one is written `null`.
    Num(f64),
    /// A string.
    Str(String),
    /// An array.
    Arr(Vec<Json>),
    /// An object, its keys in this order.
    Obj(Vec<(String, Json)>),
}

impl Json {
    /// A document: `schema_version` ([`SCHEMA_VERSION`]) first, then
    /// `fields`.
    pub fn document(fields: Vec<(String, Json)>) -> Json {
        let mut kv = vec![("schema_version".into(), Json::Num(SCHEMA_VERSION.into()))];
        kv.extend(fields);
        Json::Obj(kv)
    }

    /// A string value.
    pub fn str(s: impl Into<String>) -> Json {
        Json::Str(s.into())
    }

    /// An array of strings.
    pub fn strs<S: AsRef<str>>(xs: impl IntoIterator<Item = S>) -> Json {
        Json::Arr(xs.into_iter().map(|s| Json::str(s.as_ref())).collect())
    }

    /// An array of numbers.
    pub fn nums(xs: impl IntoIterator<Item = f64>) -> Json {
        Json::Arr(xs.into_iter().map(Json::Num).collect())
    }

    /// The JSON pointer (RFC 6901) of the first number that is not finite
    /// (written `null`), if any.
    pub fn non_finite(&self) -> Option<String> {
        let escape = |k: &str| k.replace('~', "~0").replace('/', "~1");
        match self {
            Json::Num(x) if !x.is_finite() => Some(String::new()),
            Json::Arr(xs) => xs
                .iter()
                .enumerate()
                .find_map(|(i, x)| x.non_finite().map(|p| format!("/{i}{p}"))),
            Json::Obj(kv) => kv
                .iter()
                .find_map(|(k, v)| v.non_finite().map(|p| format!("/{}{p}", escape(k)))),
            _ => None,
        }
    }

    /// The value as indented text (two spaces; short arrays of scalars on
    /// one line), without a final newline.
    pub fn render(&self) -> String {
        let mut out = String::new();
        self.write(&mut out, 0);
        out
    }

    fn write(&self, out: &mut String, indent: usize) {
        let pad = |n: usize| "  ".repeat(n);
        match self {
            Json::Null => out.push_str("null"),
            Json::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            Json::Num(x) => {
                // Plain decimals where they are short, an exponent for
                // very small and very large magnitudes.
                if !x.is_finite() {
                    out.push_str("null");
                } else if *x == 0.0 || (1e-5..1e16).contains(&x.abs()) {
                    let _ = write!(out, "{x}");
                } else {
                    let _ = write!(out, "{x:e}");
                }
            }
            Json::Str(s) => {
                out.push('"');
                for c in s.chars() {
                    match c {
                        '"' => out.push_str("\\\""),
                        '\\' => out.push_str("\\\\"),
                        '\n' => out.push_str("\\n"),
                        c if (c as u32) < 0x20 => {
                            let _ = write!(out, "\\u{:04x}", c as u32);
                        }
                        c => out.push(c),
                    }
                }
                out.push('"');
            }
            Json::Arr(xs) => {
                // Short arrays of scalars stay on one line.
                let flat = xs.iter().all(|x| !matches!(x, Json::Arr(_) | Json::Obj(_)));
                if xs.is_empty() {
                    out.push_str("[]");
                } else if flat {
                    out.push('[');
                    for (i, x) in xs.iter().enumerate() {
                        if i > 0 {
                            out.push_str(", ");
                        }
                        x.write(out, indent);
                    }
                    out.push(']');
                } else {
                    out.push_str("[\n");
                    for (i, x) in xs.iter().enumerate() {
                        out.push_str(&pad(indent + 1));
                        x.write(out, indent + 1);
                        out.push_str(if i + 1 < xs.len() { ",\n" } else { "\n" });
                    }
                    out.push_str(&pad(indent));
                    out.push(']');
                }
            }
            Json::Obj(kv) => {
                if kv.is_empty() {
                    out.push_str("{}");
                    return;
                }
                out.push_str("{\n");
                for (i, (k, v)) in kv.iter().enumerate() {
                    out.push_str(&pad(indent + 1));
                    Json::Str(k.clone()).write(out, indent + 1);
                    out.push_str(": ");
                    v.write(out, indent + 1);
                    out.push_str(if i + 1 < kv.len() { ",\n" } else { "\n" });
                }
                out.push_str(&pad(indent));
                out.push('}');
            }
        }
    }
}

/// The singular set ([`Reduction::singularities`]), or `null`.
fn jsingular(red: &Reduction) -> Json {
    let Some(s) = &red.singularities else {
        return Json::Null;
    };
    let locus = |l: &super::singular::Locus| {
        Json::Obj(vec![
            (
                "zeros_of".into(),
                l.factor.map_or(Json::Null, |e| jexpr(red, e)),
            ),
            (
                "poles_of".into(),
                l.poles.map_or(Json::Null, |e| jexpr(red, e)),
            ),
            (
                "points".into(),
                Json::Arr(
                    l.points
                        .iter()
                        .map(|p| Json::Arr(p.iter().map(|&x| Json::Num(x)).collect()))
                        .collect(),
                ),
            ),
            ("exact".into(), Json::Bool(l.exact)),
        ])
    };
    Json::Obj(vec![
        ("constraints".into(), locus(&s.constraints)),
        ("basis".into(), s.basis.as_ref().map_or(Json::Null, locus)),
        ("samples".into(), Json::Num(s.samples as f64)),
    ])
}

fn jexpr(red: &Reduction, e: ExprId) -> Json {
    match red.shown_number(e) {
        Some(v) => Json::Num(v),
        None => Json::Str(red.text(e)),
    }
}

fn jmatrix(red: &Reduction, m: Option<&Matrix>) -> Json {
    match m {
        None => Json::Null,
        Some(m) => Json::Arr(
            (0..m.rows())
                .map(|i| Json::Arr((0..m.cols()).map(|j| jexpr(red, m.get(i, j))).collect()))
                .collect(),
        ),
    }
}

/// The machine-readable report, `schema_version` first (its layout is
/// `docs/schema/derive.schema.json`).
pub fn json(model: &Model, red: &Reduction) -> String {
    json_tree(model, red).render()
}

/// The report as a Python script of SymPy objects (`routh derive --format
/// sympy`): one variable per key of the JSON document (`locked_inertia`,
/// `mechanical_connection`, …, `rhs`), matrices as `sympy.Matrix`,
/// expressions parsed by `sympify` from [`Cas::to_sympy`]'s spelling, so
/// they are exact (rationals stay rational) and need no symbol
/// declarations.
///
/// [`Cas::to_sympy`]: crate::cas::Arena::to_sympy
pub fn sympy(model: &Model, red: &Reduction) -> String {
    let Json::Obj(top) = json_tree(model, red) else {
        unreachable!("a document is an object")
    };
    let mut out = format!(
        "# The reduction of `{}` (routh derive --format sympy), as SymPy objects.\n\
         # Velocities are spelled phi_d, phi_dd; names SymPy owns are Symbol('beta').\n\
         from sympy import Matrix, sympify\n\n",
        model.name
    );
    for (key, value) in top {
        match (key.as_str(), value) {
            ("schema_version", _) => {}
            ("objects", Json::Obj(objects)) => {
                for (name, v) in objects {
                    let _ = writeln!(out, "{name} = {}", py_expr(&v));
                }
            }
            ("equations", Json::Obj(fields)) => {
                for (name, v) in fields {
                    let text = match name.as_str() {
                        "rhs" => py_expr(&v),
                        _ => py_plain(&v),
                    };
                    let _ = writeln!(out, "{name} = {text}");
                }
            }
            ("implicit", Json::Arr(blocks)) => {
                let items: Vec<String> = blocks
                    .iter()
                    .map(|b| match b {
                        Json::Obj(kv) => {
                            let fields: Vec<String> = kv
                                .iter()
                                .map(|(k, v)| {
                                    let text = match k.as_str() {
                                        "name" | "equation" => py_plain(v),
                                        _ => py_expr(v),
                                    };
                                    format!("{}: {text}", py_plain(&Json::Str(k.clone())))
                                })
                                .collect();
                            format!("{{{}}}", fields.join(", "))
                        }
                        other => py_plain(other),
                    })
                    .collect();
                let _ = writeln!(out, "implicit = [{}]", items.join(", "));
            }
            (name, v) => {
                let _ = writeln!(out, "{name} = {}", py_plain(&v));
            }
        }
    }
    out
}

/// A JSON value as a Python literal (strings as strings).
fn py_plain(v: &Json) -> String {
    match v {
        Json::Null => "None".into(),
        Json::Bool(b) => if *b { "True" } else { "False" }.into(),
        // Whole numbers as integers (as the JSON writes them), others in
        // full precision.
        Json::Num(x) if x.is_finite() && x.fract() == 0.0 && x.abs() < 1e15 => {
            format!("{}", *x as i64)
        }
        Json::Num(x) if x.is_finite() => format!("{x:?}"),
        Json::Num(_) => "None".into(),
        Json::Str(s) => {
            let mut q = String::from('"');
            for c in s.chars() {
                match c {
                    '"' => q.push_str("\\\""),
                    '\\' => q.push_str("\\\\"),
                    '\n' => q.push_str("\\n"),
                    c => q.push(c),
                }
            }
            q.push('"');
            q
        }
        Json::Arr(xs) => format!(
            "[{}]",
            xs.iter().map(py_plain).collect::<Vec<_>>().join(", ")
        ),
        Json::Obj(kv) => py_dict(kv, py_plain),
    }
}

/// A JSON object as a Python `dict`, each value written by `value`.
fn py_dict(kv: &[(String, Json)], value: fn(&Json) -> String) -> String {
    let items: Vec<String> = kv
        .iter()
        .map(|(k, v)| format!("{}: {}", py_plain(&Json::Str(k.clone())), value(v)))
        .collect();
    format!("{{{}}}", items.join(", "))
}

/// A JSON value of the report as Python building SymPy objects: strings
/// are expressions, arrays of them matrices (an array of scalars a
/// column).
fn py_expr(v: &Json) -> String {
    let scalar = |x: &Json| matches!(x, Json::Str(_) | Json::Num(_));
    let literal = |x: &Json| match x {
        Json::Str(s) => py_plain(&Json::Str(crate::cas::print::sympy_text(s))),
        other => py_plain(other),
    };
    match v {
        Json::Str(_) => format!("sympify({})", literal(v)),
        Json::Arr(rows)
            if !rows.is_empty()
                && rows.iter().all(
                    |r| matches!(r, Json::Arr(xs) if !xs.is_empty() && xs.iter().all(scalar)),
                ) =>
        {
            let rows: Vec<String> = rows
                .iter()
                .map(|r| match r {
                    Json::Arr(xs) => format!(
                        "[{}]",
                        xs.iter().map(literal).collect::<Vec<_>>().join(", ")
                    ),
                    _ => unreachable!("checked above"),
                })
                .collect();
            format!("Matrix(sympify([{}]))", rows.join(", "))
        }
        Json::Arr(xs) if !xs.is_empty() && xs.iter().all(scalar) => format!(
            "Matrix(sympify([{}]))",
            xs.iter().map(literal).collect::<Vec<_>>().join(", ")
        ),
        Json::Arr(xs) => format!(
            "[{}]",
            xs.iter().map(py_expr).collect::<Vec<_>>().join(", ")
        ),
        Json::Obj(kv) => py_dict(kv, py_expr),
        other => py_plain(other),
    }
}

/// The JSON document as a tree.
fn json_tree(model: &Model, red: &Reduction) -> Json {
    let verdict = |v: Option<bool>| v.map_or(Json::Null, Json::Bool);
    let curvature = Json::Obj(
        red.curvature
            .iter()
            .map(|(name, c)| {
                let pairs = c
                    .iter()
                    .map(|((i, j), v)| {
                        (
                            format!("{},{}", model.shape_coords[*i], model.shape_coords[*j]),
                            Json::Arr(v.iter().map(|&e| jexpr(red, e)).collect()),
                        )
                    })
                    .collect();
                (name.to_string(), Json::Obj(pairs))
            })
            .collect(),
    );
    let objects = Json::Obj(vec![
        (
            "locked_inertia".into(),
            jmatrix(red, red.locked_inertia.as_ref()),
        ),
        (
            "mechanical_connection".into(),
            jmatrix(red, red.mechanical_connection.as_ref()),
        ),
        (
            "viscosity_tensor".into(),
            jmatrix(red, red.viscosity_tensor.as_ref()),
        ),
        (
            "stokes_connection".into(),
            jmatrix(red, red.stokes_connection.as_ref()),
        ),
        (
            "reynolds_tensor".into(),
            jmatrix(red, red.reynolds_tensor.as_ref()),
        ),
        (
            "constraint_basis".into(),
            jmatrix(red, red.constraint_basis.as_ref()),
        ),
        (
            "nonholonomic_connection".into(),
            jmatrix(red, red.nonholonomic_connection.as_ref()),
        ),
        (
            "momentum_inverse".into(),
            jmatrix(red, red.momentum_inverse.as_ref()),
        ),
        ("singular_set".into(), jsingular(red)),
        ("curvature".into(), curvature),
        (
            "metric".into(),
            Json::Obj(
                red.metric
                    .iter()
                    .map(|(name, m)| (name.to_string(), jmatrix(red, Some(m))))
                    .collect(),
            ),
        ),
        (
            "reduced_lagrangian".into(),
            red.reduced_lagrangian.map_or(Json::Null, |e| jexpr(red, e)),
        ),
        (
            "reduced_rayleigh".into(),
            red.reduced_rayleigh.map_or(Json::Null, |e| jexpr(red, e)),
        ),
        (
            "reduced_shape_metric".into(),
            jmatrix(red, red.reduced_shape_metric.as_ref()),
        ),
        (
            "body_momentum".into(),
            red.body_momentum.as_ref().map_or(Json::Null, |v| {
                Json::Arr(v.iter().map(|&e| jexpr(red, e)).collect())
            }),
        ),
        (
            "spatial_momentum".into(),
            red.spatial_momentum.as_ref().map_or(Json::Null, |v| {
                Json::Arr(v.iter().map(|&e| jexpr(red, e)).collect())
            }),
        ),
    ]);
    let eq = &red.equations;
    let mut fields = Vec::new();
    let root_implicit = (!red.implicits.is_empty()).then(|| {
        Json::Arr(
            red.implicits
                .blocks
                .iter()
                .map(|b| {
                    let names = Json::Arr(
                        (0..b.rows())
                            .map(|i| {
                                Json::strs(
                                    b.unknowns[i * b.cols()..(i + 1) * b.cols()]
                                        .iter()
                                        .map(|u| u.to_string()),
                                )
                            })
                            .collect(),
                    );
                    Json::Obj(vec![
                        ("name".into(), Json::Str(b.name.clone())),
                        ("equation".into(), Json::Str(b.equation.clone())),
                        ("unknowns".into(), names),
                        ("matrix".into(), jmatrix(red, Some(&b.matrix))),
                        ("rhs".into(), jmatrix(red, Some(&b.rhs))),
                    ])
                })
                .collect(),
        )
    });
    let root = Json::document(vec![
        ("model".into(), Json::Str(model.name.clone())),
        ("group".into(), Json::Str(model.group.name())),
        ("group_coordinates".into(), Json::strs(&model.group_coords)),
        ("shape_coordinates".into(), Json::strs(&model.shape_coords)),
        (
            "parameters".into(),
            Json::Obj(
                model
                    .params
                    .iter()
                    .map(|p| (p.name.clone(), Json::Num(p.default)))
                    .collect(),
            ),
        ),
        (
            "invariant".into(),
            Json::Obj(vec![
                ("lagrangian".into(), verdict(red.invariant_lagrangian)),
                ("rayleigh".into(), verdict(red.invariant_rayleigh)),
                ("constraints".into(), verdict(red.invariant_constraints)),
            ]),
        ),
        ("case".into(), Json::Str(red.case.name().into())),
        ("objects".into(), objects),
    ]);
    let Json::Obj(mut top) = root else {
        unreachable!("a document is an object")
    };
    if let Some(i) = root_implicit {
        fields.push(("implicit".to_string(), i));
    }
    fields.push((
        "equations".into(),
        Json::Obj(vec![
            (
                "state".into(),
                Json::Arr(eq.state.iter().map(|s| Json::Str(s.to_string())).collect()),
            ),
            (
                "inputs".into(),
                Json::Arr(eq.inputs.iter().map(|s| Json::Str(s.to_string())).collect()),
            ),
            (
                "rhs".into(),
                Json::Arr(eq.rhs.iter().map(|&e| jexpr(red, e)).collect()),
            ),
        ]),
    ));
    top.extend(fields);
    Json::Obj(top)
}

fn latex_escape(s: &str) -> String {
    s.replace('_', "\\_")
}

fn latex_matrix(red: &Reduction, m: &Matrix) -> String {
    let rows: Vec<String> = (0..m.rows())
        .map(|i| {
            (0..m.cols())
                .map(|j| red.latex(m.get(i, j)))
                .collect::<Vec<_>>()
                .join(" & ")
        })
        .collect();
    format!(
        "\\begin{{pmatrix}} {} \\end{{pmatrix}}",
        rows.join(" \\\\ ")
    )
}

/// The report as a LaTeX fragment (needs `amsmath`).
pub fn latex(model: &Model, red: &Reduction) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "% routh derive: model {} (requires \\usepackage{{amsmath,amssymb}})",
        model.name
    );
    let _ = writeln!(
        s,
        "\\paragraph{{Model \\texttt{{{}}}.}} Configuration space ${} \\times M$ with group coordinates $({})$ and shape $({})$; case: {}.",
        latex_escape(&model.name),
        group_latex(model.group),
        model.group_coords.iter().map(|c| crate::cas::print::latex_symbol(&crate::cas::Symbol::new(c, 0))).collect::<Vec<_>>().join(", "),
        model.shape_coords.iter().map(|c| crate::cas::print::latex_symbol(&crate::cas::Symbol::new(c, 0))).collect::<Vec<_>>().join(", "),
        red.case.name()
    );
    let xi_vec = format!(
        "\\begin{{pmatrix}} {} \\end{{pmatrix}}",
        red.xi
            .iter()
            .map(crate::cas::print::latex_symbol)
            .collect::<Vec<_>>()
            .join(" \\\\ ")
    );
    for o in objects(red) {
        let name = match o.key {
            "reduced_lagrangian" => "l".to_string(),
            "locked_inertia" => "\\mathbb{I}_{\\mathrm{loc}}".to_string(),
            "mechanical_connection" => "A_{\\mathrm{mech}}".to_string(),
            "body_momentum" => "p".to_string(),
            "reduced_shape_metric" => "m - B^{T}\\mathbb{I}_{\\mathrm{loc}}^{-1}B".to_string(),
            "spatial_momentum" => "J".to_string(),
            "reduced_rayleigh" => "R".to_string(),
            "viscosity_tensor" => "\\mathbb{V}_{\\mathrm{loc}}".to_string(),
            "stokes_connection" => "A_{\\mathrm{Stokes}}".to_string(),
            "reynolds_tensor" => {
                "\\mathbb{I}_{\\mathrm{loc}}\\mathbb{V}_{\\mathrm{hess}}^{-1}".to_string()
            }
            "body_force" => "F".to_string(),
            "constraint_group_form" => "\\omega_{g}".to_string(),
            "constraint_shape_form" => "\\omega_{r}".to_string(),
            "constraint_basis" => "(f_{1} \\cdots f_{s})".to_string(),
            "nonholonomic_connection" => "A_{\\mathrm{nh}}".to_string(),
            "stokes_metric" => "M_{\\mathrm{Stokes}}".to_string(),
            "nonholonomic_metric" => "M_{\\mathrm{nh}}".to_string(),
            "momentum_inverse" => "\\tilde{\\mathbb{I}}^{-1}".to_string(),
            k => latex_escape(k),
        };
        let value = match o.value {
            Value::Scalar(e) => red.latex(e),
            Value::Vector(v) => format!(
                "\\begin{{pmatrix}} {} \\end{{pmatrix}}",
                v.iter()
                    .map(|&e| red.latex(e))
                    .collect::<Vec<_>>()
                    .join(" \\\\ ")
            ),
            Value::Matrix(m) => latex_matrix(red, m),
            Value::Metric(Ok(m)) => latex_matrix(red, m),
            Value::Metric(Err(b)) => {
                let _ = writeln!(s, "% {}\n% {}", o.title, implicit_metric_text(red, b));
                continue;
            }
        };
        let _ = writeln!(s, "% {}\n\\[ {name} = {value} \\]", o.title);
    }
    for (name, curv) in &red.curvature {
        for ((i, j), v) in curv {
            let ri = crate::cas::print::latex_symbol(&crate::cas::Symbol::new(
                &model.shape_coords[*i],
                0,
            ));
            let rj = crate::cas::print::latex_symbol(&crate::cas::Symbol::new(
                &model.shape_coords[*j],
                0,
            ));
            let _ = writeln!(
                s,
                "% curvature of the {name} connection\n\\[ DA_{{\\mathrm{{{name}}}}}(\\partial_{{{ri}}}, \\partial_{{{rj}}}) = \\begin{{pmatrix}} {} \\end{{pmatrix}} \\]",
                v.iter().map(|&e| red.latex(e)).collect::<Vec<_>>().join(" \\\\ ")
            );
        }
    }
    if let Some(e) = &red.reynolds_eigenvalues {
        let list = match e {
            Eigenvalues::Symbolic(v) => v
                .iter()
                .map(|&x| red.latex(x))
                .collect::<Vec<_>>()
                .join(", "),
            Eigenvalues::Numeric { values, .. } => values
                .iter()
                .map(|(re, im)| complex_latex(*re, *im))
                .collect::<Vec<_>>()
                .join(", "),
        };
        let at = match e {
            Eigenvalues::Numeric { at, .. } => {
                format!(
                    " \\quad \\text{{at the defaults and }} {}",
                    at.iter()
                        .map(|(c, v)| format!(
                            "{} = {v}",
                            crate::cas::print::latex_symbol(&crate::cas::Symbol::new(c, 0))
                        ))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "% eigenvalues of the Reynolds tensor\n\\[ \\lambda = {list}{at} \\]"
        );
    }
    let _ = writeln!(s, "% reduced equations of motion");
    let _ = writeln!(s, "\\begin{{align*}}");
    let eq = &red.equations;
    let mut lines = Vec::new();
    lines.push(format!(
        "{xi_vec} &= \\begin{{pmatrix}} {} \\end{{pmatrix}}",
        eq.xi
            .iter()
            .map(|&e| red.latex(e))
            .collect::<Vec<_>>()
            .join(" \\\\ ")
    ));
    for (x, &e) in eq.state.iter().zip(&eq.rhs) {
        lines.push(format!(
            "\\frac{{d}}{{dt}} {} &= {}",
            crate::cas::print::latex_symbol(x),
            red.latex(e)
        ));
    }
    let _ = writeln!(s, "{}", lines.join(" \\\\\n"));
    let _ = writeln!(s, "\\end{{align*}}");
    s
}
