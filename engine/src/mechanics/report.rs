//! `routh derive` reports: readable text, LaTeX and JSON.

use std::fmt::Write as _;

use super::reduce::Reduction;
use crate::cas::{Cas, ExprId, Matrix};
use crate::model::Model;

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
        red.reduced_shape_metric.as_ref().map(Value::Matrix),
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
        "momentum_inverse",
        "constrained inverse inertia Ĩ⁻¹",
        "ξ = -A_nh r' + Ĩ⁻¹ p",
        red.momentum_inverse.as_ref().map(Value::Matrix),
    );
    out
}

fn matrix_text(cas: &Cas, m: &Matrix, indent: &str) -> String {
    let cells: Vec<Vec<String>> = (0..m.rows())
        .map(|i| (0..m.cols()).map(|j| cas.to_text(m.get(i, j))).collect())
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

/// The readable text report.
pub fn text(model: &Model, red: &Reduction) -> String {
    let cas = &red.cas;
    let mut s = String::new();
    let _ = write!(s, "model {}", model.name);
    if !model.ancestors.is_empty() {
        let _ = write!(s, " (extends {})", model.ancestors.join(" <- "));
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "configuration  {}({}) x shape({})",
        model.group.name(),
        model.group_coords.join(", "),
        model.shape_coords.join(", ")
    );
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
                let _ = writeln!(s, "  {}", cas.to_text(e));
            }
            Value::Vector(v) => {
                for (x, &e) in red.xi.iter().zip(v) {
                    let label = x.name.trim_start_matches("xi_");
                    let _ = writeln!(s, "  {label}: {}", cas.to_text(e));
                }
            }
            Value::Matrix(m) => s.push_str(&matrix_text(cas, m, "  ")),
        }
    }
    for (name, curv) in &red.curvature {
        let _ = writeln!(s, "\ncurvature of the {name} connection DA(∂_i, ∂_j)");
        for ((i, j), v) in curv {
            let texts: Vec<String> = v.iter().map(|&e| cas.to_text(e)).collect();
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
        let _ = writeln!(s, "  {} = {}", x, cas.to_text(e));
    }
    for (x, &e) in eq.state.iter().zip(&eq.rhs) {
        let _ = writeln!(s, "  d/dt {} = {}", x, cas.to_text(e));
    }
    s
}
