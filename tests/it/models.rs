//! The bundled models: every one checks, and what it declares is what the
//! thesis (and THEORY.md) says, compared as canonical expressions.

use std::path::PathBuf;

use routh::model::{load, DriveMode, GroupKind, Model};
use routh::syntax::parse_expr;

pub use routh::model::BUNDLED;

pub fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn check(name: &str) -> Model {
    let path = models_dir().join(format!("{name}.model"));
    match load(&path) {
        Ok(m) => m,
        Err(d) => panic!("{name} does not check:\n{d}"),
    }
}

/// Asserts that `e` equals the expression `src` (in the model's workspace).
fn same(m: &mut Model, e: routh::cas::ExprId, src: &str) {
    let want = parse_expr(&mut m.cas, src).unwrap();
    assert!(
        m.cas.equal(e, want).unwrap(),
        "{}: got {}, want {src}",
        m.name,
        m.cas.to_text(e)
    );
}

#[test]
fn every_bundled_model_checks_and_starts_with_its_thesis_section() {
    for name in BUNDLED {
        let m = check(name);
        assert_eq!(m.name, name);
        let text = std::fs::read_to_string(models_dir().join(format!("{name}.model"))).unwrap();
        let first = text.lines().next().unwrap();
        assert!(
            first.starts_with("# ") && first.contains("thesis"),
            "{name}: the first line should name the thesis section: {first}"
        );
    }
    let mut on_disk = routh::model::load::models_in(&models_dir());
    let mut want: Vec<String> = BUNDLED.iter().map(|s| s.to_string()).collect();
    on_disk.sort();
    want.sort();
    assert_eq!(on_disk, want, "models/ holds exactly the bundled systems");
}

#[test]
fn beanie_lagrangian_is_theory_md() {
    let mut m = check("beanie");
    assert_eq!(m.group, GroupKind::SE2);
    assert_eq!(m.group_coords, ["x", "y", "theta"]);
    assert_eq!(m.shape_coords, ["phi"]);
    let l = m.lagrangian.unwrap();
    same(
        &mut m,
        l,
        "1/2*m*((x' - l*sin(theta)*theta')^2 + (y' + l*cos(theta)*theta')^2) + 1/2*J_J*theta'^2 + 1/2*J_B*(theta' + phi')^2",
    );
    assert!(m.rayleigh.is_none() && m.constraints.is_empty());
    assert_eq!(m.drives[0].mode, DriveMode::Velocity);
    assert_eq!(m.outputs.len(), 4);
}

#[test]
fn damped_beanies_have_table_3_dissipation() {
    let mut a = check("beanie_damped_a");
    let r = a.rayleigh.unwrap();
    same(
        &mut a,
        r,
        "1/2*C_d*(x'*cos(theta) + y'*sin(theta))^2 + 1/2*C_b*(x'*sin(theta) - y'*cos(theta))^2",
    );
    assert_eq!(a.ancestors, ["beanie"]);
    let mut b = check("beanie_damped_b");
    let r = b.rayleigh.unwrap();
    same(&mut b, r, "1/2*C_b*(x'*sin(theta) - y'*cos(theta))^2");
    let mut c = check("beanie_damped_c");
    let r = c.rayleigh.unwrap();
    same(&mut c, r, "1/2*C_d*(x'*cos(theta) + y'*sin(theta))^2");
}

#[test]
fn nonholonomic_beanies_have_table_3_constraints() {
    let cases: [(&str, &[&str]); 3] = [
        (
            "beanie_nh_a",
            &[
                "x'*sin(theta) - y'*cos(theta)",
                "x'*cos(theta) + y'*sin(theta)",
            ],
        ),
        ("chaplygin_beanie", &["x'*sin(theta) - y'*cos(theta)"]),
        ("beanie_nh_c", &["x'*cos(theta) + y'*sin(theta)"]),
    ];
    for (name, want) in cases {
        let mut m = check(name);
        assert_eq!(m.constraints.len(), want.len(), "{name}");
        for (c, w) in m.constraints.clone().iter().zip(want) {
            same(&mut m, c.expr, w);
            // The one-form has a coefficient per coordinate, none on phi.
            assert_eq!(c.form.len(), 4);
            assert_eq!(c.form[3], m.cas.zero());
        }
    }
}

#[test]
fn cars_have_eq_66_friction_and_eq_251_constraints() {
    let mut s = check("stokes_car");
    assert!(s.lagrangian.is_none());
    let r = s.rayleigh.unwrap();
    same(
        &mut s,
        r,
        "C_c*((x'*sin(theta) - y'*cos(theta))^2 + (x'*sin(theta + phi + pi) - y'*cos(theta + phi + pi) - l*theta'*cos(phi + pi))^2 + (x'*cos(theta) + y'*sin(theta) - nu')^2)",
    );
    let mut k = check("kinematic_car");
    assert_eq!(k.constraints.len(), 3);
    // Eq. 251 satisfies every constraint: x' = cos(theta) nu',
    // y' = sin(theta) nu', theta' = tan(phi)/l nu'.
    for c in k.constraints.clone() {
        let sub = [
            ("x'", "cos(theta)*nu'"),
            ("y'", "sin(theta)*nu'"),
            ("theta'", "tan(phi)/l*nu'"),
        ]
        .map(|(a, b)| {
            (
                parse_expr(&mut k.cas, a).unwrap(),
                parse_expr(&mut k.cas, b).unwrap(),
            )
        });
        let e = k.cas.subst(c.expr, &sub);
        assert!(k.cas.is_zero(e).unwrap(), "{}", k.cas.to_text(c.expr));
    }
    let mut ice = check("car_on_ice");
    let l = ice.lagrangian.unwrap();
    same(
        &mut ice,
        l,
        "1/2*m*(x'^2 + y'^2) + 1/2*J_J*theta'^2 + 1/2*J_w*(theta' + phi')^2",
    );
    assert_eq!(ice.drives[0].mode, DriveMode::Acceleration);
    let law = ice.drives[1].law.unwrap();
    same(&mut ice, law, "v");
}

#[test]
fn heading_control_is_chapter_5() {
    let mut m = check("chaplygin_beanie_heading_control");
    assert_eq!(m.ancestors, ["chaplygin_beanie", "beanie"]);
    assert_eq!(m.drives[0].mode, DriveMode::Acceleration);
    let law = m.drives[0].law.unwrap();
    same(&mut m, law, "k*theta");
    let lambda = m.outputs.iter().find(|o| o.name == "Lambda").unwrap().expr;
    same(
        &mut m,
        lambda,
        "(m*l^2 + J_B + J_J)*theta'^2 + k*J_B*theta^2 + m*(x'*cos(theta) + y'*sin(theta))^2",
    );
}

#[test]
fn swimmer_bodies_give_the_thesis_locked_inertia() {
    let mut m = check("three_link_swimmer");
    assert_eq!(m.group, GroupKind::R(1));
    assert_eq!(m.bodies.len(), 3);
    let l = m.lagrangian.unwrap();
    let xd = routh::cas::Symbol::new("x", 1);
    let d1 = m.cas.diff(l, &xd);
    let i_loc = m.cas.diff(d1, &xd);
    // The denominator of Eqs. 278-279 is 25/pi times the locked inertia.
    same(
        &mut m,
        i_loc,
        "pi/25*(a^2*(rho_f + 5*rho_s) + (b^2 + c^2)*(13*rho_f + 5*rho_s) - 12*rho_f*(b^2*cos(2*phi) + c^2*cos(2*(beta + phi))))",
    );
    // A_2 = I_loc^-1 ∂²l/∂x'∂beta' (THEORY.md's A_mech = I_loc^-1 B) is
    // Eq. 279 as printed.
    let bd = routh::cas::Symbol::new("beta", 1);
    let b2 = m.cas.diff(d1, &bd);
    let a2 = m.cas.div(b2, i_loc);
    same(
        &mut m,
        a2,
        "-5*c^3*(5*rho_f + rho_s)*sin(beta + phi)/(a^2*(rho_f + 5*rho_s) + (b^2 + c^2)*(13*rho_f + 5*rho_s) - 12*rho_f*(b^2*cos(2*phi) + c^2*cos(2*(beta + phi))))",
    );
}
