//! `routh derive`: every bundled model reduces, agrees with its unreduced
//! equations, matches what THEORY.md (and, where it is right, the thesis)
//! says, and its reports are snapshot-tested.

use routh::mechanics::{reduce, report, verify::verify, Case, Reduction};
use routh::model::{load, load_str, Model};
use routh::syntax::parse_expr;

use crate::models::{models_dir, BUNDLED};

fn derive(name: &str) -> (Model, Reduction) {
    let m = load(models_dir().join(format!("{name}.model"))).expect("bundled models check");
    let r = reduce(&m).unwrap_or_else(|e| panic!("{name} does not reduce: {e}"));
    (m, r)
}

/// Asserts that `e` equals `src` as a function.
fn same(red: &mut Reduction, e: routh::cas::ExprId, src: &str, what: &str) {
    let want = parse_expr(&mut red.cas, src).unwrap();
    assert!(
        red.cas.equal(e, want).unwrap(),
        "{what}: got {}, want {src}",
        red.cas.to_text(e)
    );
}

fn same_matrix(red: &mut Reduction, m: &routh::cas::Matrix, rows: &[&[&str]], what: &str) {
    assert_eq!(
        (m.rows(), m.cols()),
        (rows.len(), rows[0].len()),
        "{what}: shape"
    );
    for (i, row) in rows.iter().enumerate() {
        for (j, src) in row.iter().enumerate() {
            same(red, m.get(i, j), src, &format!("{what}[{i}][{j}]"));
        }
    }
}

#[test]
fn every_bundled_model_agrees_with_its_unreduced_equations() {
    for name in BUNDLED {
        let (m, mut r) = derive(name);
        let v = verify(&m, &mut r, 100, 7).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            v.max_relative_error < 1e-9,
            "{name}: reduced and unreduced differ by {:e}",
            v.max_relative_error
        );
        if let Some(rate) = v.max_noether_rate {
            assert!(
                rate < 1e-9,
                "{name}: spatial momentum changes at rate {rate:e}"
            );
        }
        // Noether is checked for every unconstrained, undamped model.
        let free = m.constraints.is_empty() && m.rayleigh.is_none() && m.lagrangian.is_some();
        assert_eq!(v.max_noether_rate.is_some(), free, "{name}");
    }
}

#[test]
fn a_wrong_reduction_is_caught() {
    // The check is not vacuous: a reduction with the wrong sign of the
    // coadjoint term disagrees with the unreduced equations.
    let (m, mut r) = derive("beanie");
    for e in r.momentum_rhs.iter_mut() {
        *e = r.cas.neg(*e);
    }
    let v = verify(&m, &mut r, 20, 3).unwrap();
    assert!(v.max_relative_error > 1e-3, "{v:?}");
}

#[test]
fn cases_are_those_of_table_1() {
    let want = [
        ("beanie", Case::Unconstrained),
        ("beanie_damped_a", Case::Unconstrained),
        ("beanie_nh_a", Case::GeneralPrincipalBundle),
        ("chaplygin_beanie", Case::GeneralPrincipalBundle),
        ("beanie_nh_c", Case::HorizontalSymmetries),
        ("kinematic_car", Case::PurelyKinematic),
        ("stokes_car", Case::Unconstrained),
    ];
    for (name, case) in want {
        assert_eq!(derive(name).1.case, case, "{name}");
    }
}

#[test]
fn the_beanie_objects_are_theory_md() {
    let (_, mut r) = derive("beanie");
    let i = r.locked_inertia.clone().unwrap();
    same_matrix(
        &mut r,
        &i,
        &[
            &["m", "0", "0"],
            &["0", "m", "l*m"],
            &["0", "l*m", "J_B + J_J + l^2*m"],
        ],
        "I_loc",
    );
    // THEORY.md: A_mech = I_loc⁻¹ B. The thesis's Eq. 153 prints the
    // opposite sign (its Eq. 57 convention), which its own Eq. 115 contradicts.
    let a = r.mechanical_connection.clone().unwrap();
    same_matrix(
        &mut r,
        &a,
        &[&["0"], &["-J_B*l/(J_B + J_J)"], &["J_B/(J_B + J_J)"]],
        "A_mech",
    );
}

#[test]
fn the_chaplygin_beanie_is_eq_161_corrected() {
    let (_, mut r) = derive("chaplygin_beanie");
    let inv = r.momentum_inverse.clone().unwrap();
    same_matrix(
        &mut r,
        &inv,
        &[&["1/m", "0"], &["0", "0"], &["0", "1/(J_B + J_J + l^2*m)"]],
        "Ĩ⁻¹",
    );
    // State x, y, theta, p_1, p_2, phi; Eq. 161 prints ẏ = sin(θ) p₂/m where
    // p₁ is meant.
    let rhs = r.equations.rhs.clone();
    let want = [
        "p_1*cos(theta)/m",
        "p_1*sin(theta)/m",
        "(p_2 - J_B*u_phi)/(J_B + J_J + l^2*m)",
        "m*l*(p_2 - J_B*u_phi)^2/(J_B + J_J + l^2*m)^2",
        "-l*p_1*(p_2 - J_B*u_phi)/(J_B + J_J + l^2*m)",
        "u_phi",
    ];
    for (k, (e, w)) in rhs.into_iter().zip(want).enumerate() {
        same(&mut r, e, w, &format!("rhs[{k}]"));
    }
}

#[test]
fn damped_beanies_have_the_thesis_viscosity_tensors() {
    let cases: [(&str, [&str; 3]); 3] = [
        ("beanie_damped_a", ["-C_d", "-C_b", "0"]),
        ("beanie_damped_b", ["0", "-C_b", "0"]),
        ("beanie_damped_c", ["-C_d", "0", "0"]),
    ];
    for (name, diag) in cases {
        let (_, mut r) = derive(name);
        let v = r.viscosity_tensor.clone().unwrap();
        let rows: Vec<Vec<&str>> = (0..3)
            .map(|i| (0..3).map(|j| if i == j { diag[i] } else { "0" }).collect())
            .collect();
        let rows: Vec<&[&str]> = rows.iter().map(|r| r.as_slice()).collect();
        same_matrix(&mut r, &v, &rows, name);
        // V_hess is singular: no Stokes connection (Eqs. 166, 175, 186 print
        // zero for it).
        assert!(r.stokes_connection.is_none(), "{name}");
    }
}

#[test]
fn the_stokesian_car_is_eq_68_and_the_kinematic_car_eq_251() {
    let (_, mut r) = derive("stokes_car");
    let v = r.viscosity_tensor.clone().unwrap();
    same_matrix(
        &mut r,
        &v,
        &[
            &[
                "C_c*(-3 + cos(2*phi))",
                "C_c*sin(2*phi)",
                "C_c*l*sin(2*phi)",
            ],
            &[
                "C_c*sin(2*phi)",
                "-C_c*(3 + cos(2*phi))",
                "-2*C_c*l*cos(phi)^2",
            ],
            &[
                "C_c*l*sin(2*phi)",
                "-2*C_c*l*cos(phi)^2",
                "-2*C_c*l^2*cos(phi)^2",
            ],
        ],
        "V_loc",
    );
    // ξ = -A_Stokes r' moves the car forward at the rear wheel speed:
    // ξ = (nu', 0, tan(phi)/l nu') (Eq. 69 prints A with the other sign).
    let a = r.stokes_connection.clone().unwrap();
    same_matrix(
        &mut r,
        &a,
        &[&["0", "-1"], &["0", "0"], &["0", "-tan(phi)/l"]],
        "A_Stokes",
    );
    let (_, mut k) = derive("kinematic_car");
    let xi = k.equations.xi.clone();
    for (e, w) in xi.into_iter().zip(["u_nu", "0", "tan(phi)/l*u_nu"]) {
        same(&mut k, e, w, "kinematic car ξ");
    }
}

#[test]
fn the_swimmer_connection_is_eqs_278_279() {
    let (_, mut r) = derive("three_link_swimmer");
    let a = r.mechanical_connection.clone().unwrap();
    let d = "(a^2*(rho_f + 5*rho_s) + (b^2 + c^2)*(13*rho_f + 5*rho_s) - 12*rho_f*(b^2*cos(2*phi) + c^2*cos(2*(beta + phi))))";
    let a1 = format!(
        "(-(5*b^3*(5*rho_f + rho_s) + 2*b*c^2*(13*rho_f + 5*rho_s))*sin(phi) - c^2*(5*c*(5*rho_f + rho_s)*sin(beta + phi) + 24*b*rho_f*sin(2*beta + phi)))/{d}"
    );
    let a2 = format!("-5*c^3*(5*rho_f + rho_s)*sin(beta + phi)/{d}");
    same_matrix(&mut r, &a, &[&[&a1, &a2]], "A_mech");
    assert!(r.curvature.contains_key(&routh::Connection::Mechanical));
}

#[test]
fn a_model_that_breaks_the_symmetry_is_refused_naming_the_term() {
    let src = "model falling extends beanie\nparam g = 9.81\nlagrangian += -m*g*y\n";
    let m = load_str("falling.model", src, Some(&models_dir())).unwrap();
    let err = reduce(&m).err().expect("gravity breaks SE(2) invariance");
    assert!(err.message.contains("not SE2-invariant"), "{err}");
    assert!(err.message.contains("`-g*m*y`"), "{err}");
}

#[test]
fn reports_are_snapshots() {
    for name in BUNDLED {
        let (m, r) = derive(name);
        insta::assert_snapshot!(format!("derive_{name}"), report::text(&m, &r));
    }
}

#[test]
fn the_json_report_has_the_documented_layout() {
    for name in BUNDLED {
        let (m, r) = derive(name);
        let text = report::json(&m, &r);
        // Versioned: `schema_version` first (the layout is
        // docs/schema/derive.schema.json; the CLI's tests validate it).
        assert!(
            text.starts_with("{\n  \"schema_version\": 1,\n  \"model\": "),
            "{name}: {text}"
        );
        let v: serde_json::Value =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_eq!(v["schema_version"], report::SCHEMA_VERSION, "{name}");
        for key in [
            "schema_version",
            "model",
            "group",
            "group_coordinates",
            "shape_coordinates",
            "parameters",
            "invariant",
            "case",
            "objects",
            "equations",
        ] {
            assert!(v.get(key).is_some(), "{name}: no `{key}`");
        }
        assert_eq!(v["model"], name);
        for key in [
            "locked_inertia",
            "mechanical_connection",
            "viscosity_tensor",
            "stokes_connection",
            "reynolds_tensor",
            "constraint_basis",
            "nonholonomic_connection",
            "momentum_inverse",
            "singular_set",
            "curvature",
        ] {
            assert!(v["objects"].get(key).is_some(), "{name}: no objects.{key}");
        }
        let eq = &v["equations"];
        assert_eq!(
            eq["state"].as_array().unwrap().len(),
            eq["rhs"].as_array().unwrap().len(),
            "{name}"
        );
        // Expressions are in the `routh simplify` syntax: they parse back.
        let mut cas = routh::cas::Cas::new();
        for e in eq["rhs"].as_array().unwrap() {
            parse_expr(&mut cas, e.as_str().unwrap()).unwrap();
        }
        // Deterministic.
        assert_eq!(text, report::json(&m, &reduce(&m).unwrap()), "{name}");
    }
    let (m, r) = derive("kinematic_car");
    let v: serde_json::Value = serde_json::from_str(&report::json(&m, &r)).unwrap();
    let s = &v["objects"]["singular_set"];
    assert_eq!(s["constraints"]["zeros_of"], "cos(phi)");
    assert_eq!(s["constraints"]["exact"], true);
    assert!(s["basis"].is_null());
    let (m, r) = derive("beanie");
    let v: serde_json::Value = serde_json::from_str(&report::json(&m, &r)).unwrap();
    assert!(v["objects"]["singular_set"].is_null());
    assert!(v["objects"]["stokes_connection"].is_null());
    assert_eq!(v["invariant"]["lagrangian"], true);
    assert!(v["invariant"]["rayleigh"].is_null());
}

#[test]
fn torque_drives_agree_with_the_unreduced_shape_equation() {
    // A torque law on the beanie's joint, a free torque on the swimmer's
    // middle joint beside an acceleration-driven tail, and a free torque
    // on a damped beanie: the reduced shape accelerations reproduce the
    // unreduced equations, including the torque on the shape rows.
    for (name, src) in [
        ("beanie_torque", "model beanie_torque extends beanie\nparam c = 0.3\ndrive phi torque = -c*phi - 0.1*phi'\n"),
        ("swim_torque", "model swim_torque extends three_link_swimmer\ndrive phi torque\ndrive beta acceleration = -beta\n"),
        ("damped_torque", "model damped_torque extends beanie_damped_a\ndrive phi torque\n"),
    ] {
        let m = load_str(&format!("{name}.model"), src, Some(&models_dir())).unwrap();
        let mut r = reduce(&m).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(r.equations.state.iter().any(|s| s.primes == 1), "{name}: r' is state");
        let v = verify(&m, &mut r, 50, 11).unwrap();
        assert!(v.max_relative_error < 1e-9, "{name}: {v:?}");
    }
    // Mixing a free velocity input with a torque drive is refused clearly.
    let src = "model mixed extends three_link_swimmer\ndrive phi torque\n";
    let m = load_str("mixed.model", src, Some(&models_dir())).unwrap();
    let err = reduce(&m).err().unwrap();
    assert!(
        err.message.contains("`beta` is driven by velocity"),
        "{err}"
    );
}

#[test]
fn reduction_refuses_what_it_cannot_reduce_and_never_panics() {
    // (extra statements for the beanie or a whole model, what the error says
    // — empty when the model must reduce).
    let cases: [(&str, &str); 16] = [
        ("lagrangian += theta'^3", "not quadratic in the velocities"),
        ("lagrangian += phi'*phi", "linear in the velocity"),
        ("lagrangian += -phi^2", ""),
        ("lagrangian += x*theta'^2", "not SE2-invariant"),
        // A body the group does not carry (mirrored): its speed is
        // invariant, its velocity along its axis is not.
        ("body odd {\n  at = (y, x), angle = theta\n  mass = 1, inertia = 1\n}", ""),
        ("body odd {\n  at = (y, x), angle = theta\n  mass = 1, added_mass = (1, 2, 0)\n}", "not SE2-invariant"),
        ("rayleigh = x'^2", "the Rayleigh function of model"),
        ("rayleigh = phi'^2", ""),
        ("rayleigh = (phi' + theta')^2", ""),
        ("constraint phi' = 0", "dependent"),
        ("constraint x' = 0", "constraint 1 of model"),
        ("constraint w_lat\ndrive phi torque", "torque drives of constrained models"),
        ("model rigid\ngroup SE2(x, y, theta)\nparam m = 1, J = 1\nlagrangian = 1/2*m*(x'^2 + y'^2) + 1/2*J*theta'^2", ""),
        ("model spin\ngroup SO2(theta)\nshape phi\nparam J = 1, K = 2\nlagrangian = 1/2*J*theta'^2 + 1/2*K*(theta' + phi')^2", ""),
        ("model visc\ngroup SE2(x, y, theta)\nshape phi\nrayleigh = (x'*cos(theta) + y'*sin(theta))^2", "not determined"),
        ("model floppy\ngroup SE2(x, y, theta)\nshape phi\nlagrangian = 1/2*phi'^2", "locked inertia tensor is singular"),
    ];
    for (i, (stmts, want)) in cases.iter().enumerate() {
        let src = if stmts.starts_with("model ") {
            stmts.to_string()
        } else {
            format!("model case{i} extends beanie\n{stmts}\n")
        };
        let name = src.split_whitespace().nth(1).unwrap().to_string();
        let m = load_str(&format!("{name}.model"), &src, Some(&models_dir()))
            .unwrap_or_else(|d| panic!("case {i} does not check:\n{d}"));
        match reduce(&m) {
            Ok(mut r) if want.is_empty() => {
                let v = verify(&m, &mut r, 20, 5).unwrap();
                assert!(v.max_relative_error < 1e-9, "case {i}: {v:?}");
            }
            Ok(_) => panic!("case {i} should be refused ({want})"),
            Err(e) if !want.is_empty() => {
                assert!(e.message.contains(want), "case {i}: {e}");
                // It points at the statements to blame, in the case's own
                // file where they are there.
                let shown = m.diagnose(&e).expect("a positioned error").to_string();
                assert!(shown.contains("-->"), "case {i}: {shown}");
                let own = stmts.lines().next().unwrap();
                let blamed: Vec<&str> =
                    e.at.iter()
                        .map(|(s, _)| &m.sources.get(s.file).text[s.start as usize..s.end as usize])
                        .collect();
                let keyword = own.split_whitespace().next().unwrap();
                // A body is blamed by its name.
                let name = own.split_whitespace().nth(1);
                assert!(
                    keyword == "model"
                        || blamed
                            .iter()
                            .any(|b| b.starts_with(keyword)
                                || (keyword == "body" && name == Some(b))),
                    "case {i}: blames {blamed:?}"
                );
            }
            Err(e) => panic!("case {i} should reduce: {e}"),
        }
    }
}

mod random_models {
    //! Random symmetric models (the free beanie plus random invariant
    //! terms, dissipation, constraints and drives): the reduction must agree
    //! with the unreduced equations, whatever the combination.

    use proptest::prelude::*;

    use super::*;

    /// A shape-dependent coefficient.
    fn coefficient() -> impl Strategy<Value = String> {
        (
            -3i32..=3,
            prop::sample::select(&["1", "cos(phi)", "sin(phi)", "cos(phi)^2", "sin(2*phi)"][..]),
        )
            .prop_map(|(k, f)| format!("({k}/10)*{f}"))
    }

    /// A body velocity or the shape velocity, written in the coordinates.
    fn velocity() -> impl Strategy<Value = &'static str> {
        prop::sample::select(
            &[
                "(x'*cos(theta) + y'*sin(theta))",
                "(y'*cos(theta) - x'*sin(theta))",
                "theta'",
                "phi'",
            ][..],
        )
    }

    fn quadratic() -> impl Strategy<Value = String> {
        prop::collection::vec((coefficient(), velocity(), velocity()), 1..4).prop_map(|ts| {
            ts.iter()
                .map(|(c, a, b)| format!("{c}*{a}*{b}"))
                .collect::<Vec<_>>()
                .join(" + ")
        })
    }

    /// A one-form's value on the velocities, never identically zero.
    fn linear() -> impl Strategy<Value = String> {
        prop::collection::vec((coefficient(), velocity()), 1..3).prop_map(|ts| {
            let body: Vec<String> = ts.iter().map(|(c, v)| format!("{c}*{v}")).collect();
            format!("(x'*cos(theta) + y'*sin(theta)) + {}", body.join(" + "))
        })
    }

    fn constraint() -> impl Strategy<Value = String> {
        linear().prop_map(|w| format!("constraint {w} = 0"))
    }

    fn model() -> impl Strategy<Value = String> {
        (
            prop::option::of(quadratic()),
            prop::option::of((coefficient(), linear())),
            prop::option::of(constraint()),
            prop::sample::select(
                &["velocity", "acceleration = -phi - theta'", "torque = -phi'"][..],
            ),
        )
            .prop_map(|(l, r, c, drive)| {
                let mut s = String::from("model random extends beanie\n");
                if let Some(l) = l {
                    s.push_str(&format!("lagrangian += {l}\n"));
                }
                if let Some((_, w)) = r {
                    // Chapter 3's form: half the square of a one-form.
                    s.push_str(&format!("damping 2 on {w}\n"));
                }
                let has_c = c.is_some();
                if let Some(c) = c {
                    s.push_str(&format!("{c}\n"));
                }
                let drive = if has_c && drive.starts_with("torque") {
                    "velocity"
                } else {
                    drive
                };
                s.push_str(&format!("drive phi {drive}\n"));
                s
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 40,
            failure_persistence: None,
            rng_seed: crate::ast::seed(),
            ..ProptestConfig::default()
        })]

        #[test]
        fn random_symmetric_models_reduce_correctly(src in model()) {
            let m = load_str("random.model", &src, Some(&models_dir()))
                .unwrap_or_else(|d| panic!("{src}\n{d}"));
            match reduce(&m) {
                Ok(mut r) => {
                    let v = verify(&m, &mut r, 10, 3).unwrap_or_else(|e| panic!("{src}\n{e}"));
                    prop_assert!(v.max_relative_error < 1e-8, "{}\n{:?}", src, v);
                }
                // The only refusals expected: a singular locked inertia or
                // shape inertia from the random terms.
                Err(e) => prop_assert!(e.message.contains("singular"), "{}\n{}", src, e),
            }
        }
    }
}

#[test]
fn curvature_is_the_definition() {
    // DA(∂_i, ∂_j) = ∂A_j/∂r^i − ∂A_i/∂r^j − [A_i, A_j], computed here from
    // the connection directly, for every connection of every bundled model.
    for name in BUNDLED {
        let (m, mut r) = derive(name);
        for key in routh::Connection::ALL {
            let Some(a) = r.connection(key).cloned() else {
                continue;
            };
            let curv = r.curvature.get(&key).cloned().unwrap_or_default();
            assert_eq!(curv.is_empty(), m.shape_coords.len() < 2, "{name} {key}");
            for ((i, j), v) in curv {
                let ri = routh::cas::Symbol::new(&m.shape_coords[i], 0);
                let rj = routh::cas::Symbol::new(&m.shape_coords[j], 0);
                let col = |c: usize| -> Vec<routh::cas::ExprId> {
                    (0..a.rows()).map(|k| a.get(k, c)).collect()
                };
                let (ai, aj) = (col(i), col(j));
                let br = r.group.bracket(&mut r.cas, &ai, &aj);
                for k in 0..a.rows() {
                    let d1 = r.cas.diff(aj[k], &ri);
                    let d2 = r.cas.diff(ai[k], &rj);
                    let e = r.cas.sub(d1, d2);
                    let e = r.cas.sub(e, br[k]);
                    assert!(
                        r.cas.equal(e, v[k]).unwrap(),
                        "{name} {key} DA({i},{j})[{k}]"
                    );
                }
            }
        }
    }
}

/// Problems of particular statements found by the reduction point at them:
/// the later of two dependent constraints (with the earlier as a note), and
/// every constraint that leaves the group motion free without a Lagrangian.
#[test]
fn constraint_problems_point_at_the_constraints() {
    use routh::compile::{compile, CompileError, Options, Source};
    let rendered = |name: &str, text: &str| match compile(
        Source::Text {
            name,
            text,
            dir: None,
        },
        &Options::default(),
    ) {
        Err(CompileError::Model(d)) => d.to_string(),
        Err(e) => panic!("{name}: not a model error: {e}"),
        Ok(_) => panic!("{name}: compiled"),
    };
    let head = "group SE2(x, y, theta)\nparam m = 1.0\n";
    let knife = "constraint -sin(theta)*x' + cos(theta)*y' = 0\n";
    let dup =
        format!("model dup\n{head}lagrangian = 1/2*m*(x'^2 + y'^2 + theta'^2)\n{knife}{knife}");
    let d = rendered("dup.model", &dup);
    assert!(d.contains("the constraints are dependent"), "{d}");
    assert!(d.contains("--> dup.model:6:1"), "{d}");
    assert!(
        d.contains("this constraint adds nothing to those before it"),
        "{d}"
    );
    assert!(
        d.contains("= note: it depends on this one\n --> dup.model:5:1"),
        "{d}"
    );
    let free = format!("model free\n{head}rayleigh = 1/2*(x'^2 + y'^2 + theta'^2)\n{knife}");
    let d = rendered("free.model", &free);
    assert!(d.contains("need a Lagrangian"), "{d}");
    assert!(d.contains("--> free.model:5:1"), "{d}");
    assert!(
        d.contains("1 constraint for 3 group velocities leaves the motion free"),
        "{d}"
    );
}
