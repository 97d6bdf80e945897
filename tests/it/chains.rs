//! n-link chains in SE(2), as `routh new chain` writes them, in every
//! physics: they reduce, agree with their unreduced equations, and their
//! implicit connections agree with closed forms, with central differences
//! (curvature) and with differences of the right-hand side (Jacobian).
//!
//! `ROUTH_CHAINS_MAX=N` runs the reduced-against-unreduced check up to N
//! links (6 in CI). A centre-of-mass frame puts the lengths' sum
//! `L_1 + … + L_n` in a denominator of every position (numbers there, as
//! `routh new chain` writes them, not parameters); in CI its resistive-force
//! and ellipse chains run at three links (inertial chains up to N).

use routh::compile::{compile, Goal, Options, Source};
use routh::mechanics::implicit::Form;
use routh::mechanics::verify::verify;
use routh::model::chain::{AddedMass, Base, Chain, Physics};
use routh::nalgebra::{DMatrix, DVector};
use routh::{Connection, Interpreted, Reduced};

const PHYSICS: [Physics; 3] = [Physics::Inertial, Physics::Rft, Physics::Ellipse];

fn chain(n: usize, physics: Physics, base: Base) -> Chain {
    let mut c = Chain::new("chain", n, physics);
    c.base = base;
    // Unequal links, so that no symmetry hides a wrong index.
    c.lengths = (0..n).map(|i| 1.0 + 0.25 * i as f64).collect();
    c
}

fn compiled(c: &Chain, goal: Goal, form: Form) -> routh::compile::Compiled {
    let text = c.model().expect("a valid chain");
    compile(
        Source::Text {
            name: "chain.model",
            text: &text,
            dir: None,
        },
        &Options { goal, form },
    )
    .unwrap_or_else(|e| panic!("{c:?} does not compile: {e}\n{text}"))
}

/// The chain's reduction alone (no programs: the cross-check needs only
/// the reduction, and lowering was half its time).
fn reduced(c: &Chain) -> (routh::model::Model, routh::mechanics::Reduction) {
    let text = c.model().expect("a valid chain");
    let model = routh::compile::check(Source::Text {
        name: "chain.model",
        text: &text,
        dir: None,
    })
    .unwrap_or_else(|e| panic!("{c:?} does not check: {e}\n{text}"));
    let red = routh::mechanics::reduce_unpresented_with(&model, Form::Auto)
        .unwrap_or_else(|e| panic!("{c:?} does not reduce: {e}\n{text}"));
    (model, red)
}

fn max_links() -> usize {
    std::env::var("ROUTH_CHAINS_MAX")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(6)
}

#[test]
fn chains_agree_with_their_unreduced_equations() {
    for physics in PHYSICS {
        for n in 3..=max_links() {
            let mut bases = vec![Base::Link(n.div_ceil(2)), Base::Link(1)];
            if n <= 4 || physics == Physics::Inertial {
                bases.push(Base::CentreOfMass);
            }
            for base in bases {
                let c = chain(n, physics, base);
                let (model, mut red) = reduced(&c);
                if n >= 4 {
                    assert!(
                        !red.implicits.is_empty(),
                        "{n} links, {physics:?}: expected an implicit connection"
                    );
                }
                let v = verify(&model, &mut red, 8, 5)
                    .unwrap_or_else(|e| panic!("{n} links, {physics:?}, {base:?}: {e}"));
                assert!(
                    v.max_relative_error < 1e-9,
                    "{n} links, {physics:?}, {base:?}: reduced and unreduced differ by {:e}",
                    v.max_relative_error
                );
                if let Some(rate) = v.max_noether_rate {
                    assert!(
                        rate < 1e-9,
                        "{n} links, {physics:?}: momentum rate {rate:e}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_three_link_kinematic_snake_is_determined_by_its_wheels() {
    let c = chain(3, Physics::Wheels, Base::Link(2));
    let mut out = compiled(&c, Goal::Code, Form::Auto);
    assert!(
        out.reduction.momenta.is_empty(),
        "no momenta: ξ = −A_kin r'"
    );
    let v = verify(&out.model, &mut out.reduction, 20, 3).unwrap();
    assert!(v.max_relative_error < 1e-9, "{v:?}");
    // Four links would over-constrain the group.
    let e = chain(4, Physics::Wheels, Base::Link(2))
        .model()
        .unwrap_err();
    assert!(e.0.contains("three links"), "{e}");
}

/// A deterministic point in `[-1.2, 1.2]^k`.
fn point(k: usize, seed: usize) -> DVector<f64> {
    DVector::from_fn(k, |i, _| {
        let x = ((seed * 7919 + i * 104_729) % 1000) as f64 / 1000.0;
        2.4 * x - 1.2
    })
}

fn close(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, what: &str) {
    let scale = a.amax().max(b.amax()).max(1.0);
    let d = (a - b).amax();
    assert!(d <= tol * scale, "{what}: differ by {d:e}\n{a}\n{b}");
}

/// [`close`] for two vectors of values.
fn close_values(a: &[f64], b: &[f64], tol: f64, what: &str) {
    let col = |v: &[f64]| DMatrix::from_column_slice(v.len(), 1, v);
    close(&col(a), &col(b), tol, what);
}

/// Two interpreters of one chain agree at shape `r` and at the state
/// `(t, x, u)`: the connection and the right-hand side within 1e-12, the
/// curvature's `(0, 2)` block within `curvature_tol`.
fn same_motion(
    a: &Interpreted,
    b: &Interpreted,
    physics: Physics,
    r: &DVector<f64>,
    (t, x, u): (f64, &DVector<f64>, &DVector<f64>),
    curvature_tol: f64,
    what: &dyn Fn(&str) -> String,
) {
    close(
        &connection_of(a, physics, r),
        &connection_of(b, physics, r),
        1e-12,
        &what("connection"),
    );
    let da = a.curvature(which(physics), r, 0, 2).unwrap();
    let db = b.curvature(which(physics), r, 0, 2).unwrap();
    close_values(
        da.as_slice(),
        db.as_slice(),
        curvature_tol,
        &what("curvature"),
    );
    close_values(
        a.rhs(t, x, u).as_slice(),
        b.rhs(t, x, u).as_slice(),
        1e-12,
        &what("rhs"),
    );
}

fn connection_of(sys: &Interpreted, physics: Physics, r: &DVector<f64>) -> DMatrix<f64> {
    match physics {
        Physics::Rft => sys.stokes_connection(r),
        _ => sys.mechanical_connection(r),
    }
    .expect("the chain's connection")
}

fn which(physics: Physics) -> Connection {
    match physics {
        Physics::Rft => Connection::Stokes,
        _ => Connection::Mechanical,
    }
}

#[test]
fn implicit_connections_agree_with_closed_forms() {
    for physics in PHYSICS {
        // The closed form of a three-link ellipse chain is too large to
        // derive (the failure implicit connections remove); a three-link
        // resistive-force chain's takes 0.44 s in a release build, too long
        // for a debug test.
        let cases: &[(usize, Base)] = match physics {
            Physics::Rft => &[(2, Base::Link(1)), (2, Base::CentreOfMass)],
            Physics::Ellipse => &[(2, Base::Link(1)), (2, Base::Link(2))],
            _ => &[
                (2, Base::Link(1)),
                (3, Base::Link(2)),
                (3, Base::Link(1)),
                (3, Base::CentreOfMass),
            ],
        };
        for &(n, base) in cases {
            let c = chain(n, physics, base);
            let closed = compiled(&c, Goal::Code, Form::Closed);
            let implicit = compiled(&c, Goal::Code, Form::Implicit);
            assert!(closed.reduction.implicits.is_empty());
            assert!(!implicit.reduction.implicits.is_empty());
            let a = Interpreted::from_compiled(&closed).unwrap();
            let b = Interpreted::from_compiled(&implicit).unwrap();
            let what = |s: &str| format!("{n} links, {physics:?}, {base:?}: {s}");
            let (nx, nu) = (a.info().state.len(), a.info().inputs.len());
            for seed in 0..5 {
                let r = point(n - 1, seed);
                close(
                    &connection_of(&a, physics, &r),
                    &connection_of(&b, physics, &r),
                    1e-10,
                    &what("connection"),
                );
                if n >= 3 {
                    let (i, j) = (0, 1);
                    let da = a.curvature(which(physics), &r, i, j).unwrap();
                    let db = b.curvature(which(physics), &r, i, j).unwrap();
                    close_values(da.as_slice(), db.as_slice(), 1e-9, &what("curvature"));
                }
                let (x, u) = (point(nx, seed + 11), point(nu, seed + 23));
                let fa = a.rhs(0.3, &x, &u);
                let fb = b.rhs(0.3, &x, &u);
                close_values(fa.as_slice(), fb.as_slice(), 1e-10, &what("rhs"));
                close(
                    &a.jacobian(0.3, &x, &u),
                    &b.jacobian(0.3, &x, &u),
                    1e-9,
                    &what("jacobian"),
                );
            }
        }
    }
}

/// The systems of implicit objects evaluated in the Hessians' written forms
/// (`Reduction::written`: the model's structure, each body's velocity
/// shared) give the values of their normal forms, which they replace in
/// code generation and the interpreter.
#[test]
fn written_hessians_evaluate_as_their_normal_forms() {
    for physics in PHYSICS {
        for base in [Base::Link(2), Base::CentreOfMass] {
            let c = chain(5, physics, base);
            let written = compiled(&c, Goal::Interpret, Form::Auto);
            assert!(
                !written.reduction.written.is_empty(),
                "{physics:?}, {base:?}: written forms"
            );
            let mut normal = written.clone();
            normal.reduction.written.clear();
            // At five links the centre-of-mass frame's resistive-force and
            // ellipse systems take the written forms (their normal forms
            // are more than twice as large); the others keep theirs.
            let rhs_ops = |c: &routh::compile::Compiled| {
                let p = c.programs().expect("programs");
                p.ops
                    .iter()
                    .find(|(f, _)| *f == "rhs")
                    .expect("an rhs")
                    .1
                    .total()
            };
            let (w, n) = (rhs_ops(&written), rhs_ops(&normal));
            match (physics, base) {
                (Physics::Inertial, _) | (_, Base::Link(_)) => assert_eq!(w, n),
                _ => assert!(
                    2 * w < 3 * n,
                    "{physics:?}, {base:?}: {w} against {n} operations"
                ),
            }
            let a = Interpreted::from_compiled(&written).unwrap();
            let b = Interpreted::from_compiled(&normal).unwrap();
            let what = |s: &str| format!("{physics:?}, {base:?}: {s}");
            let (nx, nu) = (a.info().state.len(), a.info().inputs.len());
            for seed in 0..4 {
                let r = point(4, seed);
                let (x, u) = (point(nx, seed + 11), point(nu, seed + 23));
                same_motion(&a, &b, physics, &r, (0.3, &x, &u), 1e-11, &what);
            }
        }
    }
}

/// The interpreter lowers its functions over shape space and its metrics
/// on first use, each in a lowering of its own; they are those of the
/// programs lowered together (generated code's), and the functions of the
/// motion too.
#[test]
fn parts_lowered_on_first_use_agree_with_the_whole_lowering() {
    for physics in PHYSICS {
        let n = 4;
        let c = chain(n, physics, Base::Link(2));
        let whole = Interpreted::from_compiled(&compiled(&c, Goal::Code, Form::Auto)).unwrap();
        let lazy = compiled(&c, Goal::Interpret, Form::Auto);
        assert!(lazy.programs.is_none());
        let lazy = Interpreted::from_compiled_owned(lazy).unwrap();
        let what = |s: &str| format!("{physics:?}: {s}");
        let kind = which(physics);
        let (nx, nu) = (whole.info().state.len(), whole.info().inputs.len());
        for seed in 0..3 {
            let r = point(n - 1, seed);
            // The metric first, then the geometry: either order works.
            let (ma, mb) = (
                whole.shape_metric(kind, &r).unwrap(),
                lazy.shape_metric(kind, &r).unwrap(),
            );
            close(&ma, &mb, 1e-12, &what("metric"));
            close(
                &whole.shape_metric_derivatives(kind, &r).unwrap(),
                &lazy.shape_metric_derivatives(kind, &r).unwrap(),
                1e-12,
                &what("metric derivatives"),
            );
            let (x, u) = (point(nx, seed + 5), point(nu, seed + 7));
            same_motion(&whole, &lazy, physics, &r, (0.1, &x, &u), 1e-12, &what);
            // The Jacobian too, lowered on first use (or prepared).
            if seed == 1 {
                assert!(lazy.prepare(routh::codegen::Part::Dynamics).is_ok());
            }
            close(
                &whole.jacobian(0.1, &x, &u),
                &lazy.jacobian(0.1, &x, &u),
                1e-12,
                &what("jacobian"),
            );
        }
        // A clone shares the parts lowered so far.
        let copy = lazy.clone();
        assert!(copy.prepare(routh::codegen::Part::Metric).is_ok());
        assert!(copy.locked_inertia(&point(n - 1, 9)).is_some() == (physics != Physics::Rft));
    }
}

/// `[a, b]` of se(2) in routh's convention (`[e_y, e_θ] = e_x`,
/// `[e_x, e_θ] = −e_y`).
fn bracket(a: &[f64], b: &[f64]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], 0.0]
}

#[test]
fn implicit_curvature_is_the_exterior_derivative_of_the_connection() {
    for physics in PHYSICS {
        let n = 5;
        let c = chain(n, physics, Base::Link(3));
        let out = compiled(&c, Goal::Code, Form::Auto);
        assert!(!out.reduction.implicits.is_empty());
        let sys = Interpreted::from_compiled(&out).unwrap();
        let h = 1e-5;
        for seed in 0..3 {
            let r = point(n - 1, seed);
            let a = connection_of(&sys, physics, &r);
            // ∂A/∂r_k by central differences.
            let d: Vec<DMatrix<f64>> = (0..n - 1)
                .map(|k| {
                    let (mut rp, mut rm) = (r.clone(), r.clone());
                    rp[k] += h;
                    rm[k] -= h;
                    (connection_of(&sys, physics, &rp) - connection_of(&sys, physics, &rm))
                        / (2.0 * h)
                })
                .collect();
            for i in 0..n - 1 {
                for j in i + 1..n - 1 {
                    let br = bracket(a.column(i).as_slice(), a.column(j).as_slice());
                    let want: Vec<f64> = (0..3)
                        .map(|g| d[i][(g, j)] - d[j][(g, i)] - br[g])
                        .collect();
                    let got = sys.curvature(which(physics), &r, i, j).unwrap();
                    close_values(
                        got.as_slice(),
                        &want,
                        1e-6,
                        &format!("{physics:?} DA({i}, {j})"),
                    );
                }
            }
        }
    }
}

#[test]
fn the_rotational_added_mass_follows_its_convention() {
    let mut c = chain(3, Physics::Ellipse, Base::Link(2));
    let classical = c.model().unwrap();
    c.added_mass = AddedMass::Sysplotter;
    let sysplotter = c.model().unwrap();
    assert!(
        classical.contains("rho_f*pi*(1 - aspect^2)^2*L_1^4/128"),
        "{classical}"
    );
    assert!(
        sysplotter.contains("rho_f*(1 - aspect^2)^2*L_1^4/16"),
        "{sysplotter}"
    );
}

/// In the centre-of-mass frame the lengths are numbers (`let`), not
/// parameters: every position holds every length, and as variables of the
/// normal form they swelled the ten-link chains past the size budget. In a
/// link's frame they stay parameters.
#[test]
fn the_centre_of_mass_frame_writes_numeric_lengths() {
    let com = chain(4, Physics::Rft, Base::CentreOfMass).model().unwrap();
    assert!(com.contains("let L_1 = 1    # length of link 1"), "{com}");
    assert!(
        com.contains("let L_4 = 1.75    # length of link 4"),
        "{com}"
    );
    assert!(!com.contains("param L_"), "{com}");
    let link = chain(4, Physics::Rft, Base::Link(2)).model().unwrap();
    assert!(
        link.contains("param L_4 = 1.75 \"length of link 4\""),
        "{link}"
    );
    // The file with numeric lengths checks and reduces.
    let c = compiled(
        &chain(4, Physics::Rft, Base::CentreOfMass),
        Goal::Report,
        Form::Auto,
    );
    assert!(c.reduction.stokes_connection.is_some());
}

#[test]
fn bad_chains_are_refused_with_the_setting_at_fault() {
    let mut c = Chain::new("c", 3, Physics::Inertial);
    c.base = Base::Link(4);
    assert!(c.model().unwrap_err().0.contains("link:4"));
    let mut c = Chain::new("c", 3, Physics::Rft);
    c.drag_ratio = f64::NAN;
    assert!(c.model().unwrap_err().0.contains("--drag-ratio"));
    let c = Chain::new("c", 1, Physics::Rft);
    assert!(c.model().unwrap_err().0.contains("two links"));
    let mut c = Chain::new("c", 3, Physics::Ellipse);
    c.aspect = 2.0;
    assert!(c.model().unwrap_err().0.contains("--aspect"));
}

#[test]
fn the_three_link_swimmers_reports() {
    // Purcell's swimmer (resistive force, drag ratio 2) and the
    // three-ellipse swimmer, both framed on the middle link: their
    // connections are implicit, and the report says how each is defined.
    for physics in [Physics::Rft, Physics::Ellipse] {
        let c = Chain::new("swimmer", 3, physics);
        let out = compiled(&c, Goal::Report, Form::Auto);
        let text = routh::mechanics::report::text(&out.model, &out.reduction);
        assert!(text.contains("implicit objects"), "{text}");
        insta::assert_snapshot!(format!("chain3_{physics:?}").to_lowercase(), text);
    }
}

#[test]
fn a_wheeled_chain_has_the_same_case_closed_or_implicit() {
    // Two rods with a knife edge on the first only: nonholonomic, and the
    // case of Table 1 is decided through A_mech, implicit or not (three
    // rods have no closed form within the size budget).
    let mut text = Chain::new("wheeled", 2, Physics::Inertial).model().unwrap();
    text.push_str("constraint cross(e_1, p_1') = 0\n");
    let mut cases = Vec::new();
    for form in [Form::Closed, Form::Implicit] {
        let mut out = compile(
            Source::Text {
                name: "wheeled.model",
                text: &text,
                dir: None,
            },
            &Options {
                goal: Goal::Code,
                form,
            },
        )
        .unwrap_or_else(|e| panic!("{form:?}: {e}"));
        assert_eq!(out.reduction.implicits.is_empty(), form == Form::Closed);
        let v = verify(&out.model, &mut out.reduction, 10, 3).unwrap();
        assert!(v.max_relative_error < 1e-9, "{form:?}: {v:?}");
        cases.push(out.reduction.case);
    }
    assert_eq!(cases[0], cases[1]);
}

/// The ten-link chains of `cargo bench -p generated --bench chains` are
/// what `routh new chain` writes.
#[test]
fn the_benchmarked_chains_are_what_new_chain_writes() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../generated/benches/chains");
    for (name, physics) in [
        ("inertial", Physics::Inertial),
        ("rft", Physics::Rft),
        ("ellipse", Physics::Ellipse),
    ] {
        let name = format!("chain10_{name}");
        let path = format!("{dir}/{name}.model");
        let file = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let written = Chain::new(&name, 10, physics).model().unwrap();
        assert_eq!(file, written, "{path} is not what `routh new chain` writes");
    }
}

/// The power that a horizontal shape motion dissipates, `2R(ξ = −A ṙ, r, ṙ)`,
/// from the reduced Rayleigh function (the kinetic energy `2l` from the
/// reduced Lagrangian without one), in the reduction's own expressions.
fn horizontal_power(
    out: &routh::compile::Compiled,
    which: Connection,
    r: &DVector<f64>,
    rd: &DVector<f64>,
    a: &DMatrix<f64>,
) -> f64 {
    use routh::cas::Symbol;
    let (model, red) = (&out.model, &out.reduction);
    let form = match (which, red.reduced_rayleigh) {
        (Connection::Mechanical, _) | (_, None) => red.reduced_lagrangian.unwrap(),
        (_, Some(rf)) => rf,
    };
    let xi = -(a * rd);
    let params: Vec<(String, f64)> = model
        .params
        .iter()
        .map(|p| (p.name.clone(), p.default))
        .collect();
    let env = |s: &Symbol| -> Option<f64> {
        if let Some(i) = model.shape_coords.iter().position(|c| *c == *s.name) {
            return match s.primes {
                0 => Some(r[i]),
                1 => Some(rd[i]),
                _ => None,
            };
        }
        if let Some(i) = red.xi.iter().position(|x| x == s) {
            return Some(xi[i]);
        }
        params.iter().find(|(n, _)| *n == *s.name).map(|(_, v)| *v)
    };
    let unknowns = red.implicits.solve_where_defined(&red.cas, &env);
    let env = |s: &Symbol| unknowns.get(s).copied().or_else(|| env(s));
    2.0 * red.cas.eval(form, &env).expect("the form evaluates")
}

#[test]
fn the_shape_metric_prices_horizontal_motion_and_its_derivative_is_exact() {
    let cases = [
        (3, Physics::Rft, Base::Link(2)),
        (4, Physics::Rft, Base::Link(1)),
        (3, Physics::Rft, Base::CentreOfMass),
        (3, Physics::Inertial, Base::Link(2)),
        (4, Physics::Ellipse, Base::Link(2)),
        (3, Physics::Wheels, Base::Link(2)),
    ];
    for (n, physics, base) in cases {
        let c = chain(n, physics, base);
        let out = compiled(&c, Goal::Code, Form::Auto);
        let sys = Interpreted::from_compiled(&out).unwrap();
        let which = match physics {
            Physics::Wheels => Connection::Nonholonomic,
            p => which(p),
        };
        let what = |s: &str| format!("{n} links, {physics:?}, {base:?}: {s}");
        let h = 1e-5;
        for seed in 0..3 {
            let r = point(n - 1, seed);
            let rd = point(n - 1, seed + 5);
            let m = sys.shape_metric(which, &r).expect("a metric");
            assert!(
                (&m - m.transpose()).amax() <= 1e-12 * m.amax(),
                "{}",
                what("symmetric")
            );
            let a = match which {
                Connection::Nonholonomic => sys.nonholonomic_connection(&r).unwrap(),
                _ => connection_of(&sys, physics, &r),
            };
            let power = horizontal_power(&out, which, &r, &rd, &a);
            let quad = (rd.transpose() * &m * &rd)[(0, 0)];
            assert!(
                (quad - power).abs() <= 1e-10 * power.abs().max(1.0),
                "{}: ṙᵀMṙ = {quad}, the power {power}",
                what("metric")
            );
            let dm = sys.shape_metric_derivatives(which, &r).unwrap();
            let m_dim = n - 1;
            assert_eq!(dm.shape(), (m_dim, m_dim * m_dim));
            for k in 0..m_dim {
                let (mut rp, mut rm) = (r.clone(), r.clone());
                rp[k] += h;
                rm[k] -= h;
                let fd = (sys.shape_metric(which, &rp).unwrap()
                    - sys.shape_metric(which, &rm).unwrap())
                    / (2.0 * h);
                let d = dm.columns(k * m_dim, m_dim).into_owned();
                close(&d, &fd, 1e-6, &what(&format!("∂M/∂r_{k}")));
            }
        }
    }
}

/// The shape metrics wait for their first use: a reduction without
/// presentation has none, and completing it gives the report's, entry for
/// entry; the reduced shape metric in unknowns is symmetric as written.
#[test]
fn metrics_are_computed_on_first_use() {
    for physics in PHYSICS {
        let c = chain(3, physics, Base::Link(2));
        let (model, mut red) = reduced(&c);
        assert!(red.metric.is_empty(), "{physics:?}");
        let report = routh::mechanics::reduce(&model).expect("reduces");
        red.complete_metrics().expect("the metrics");
        assert_eq!(
            red.metric.keys().collect::<Vec<_>>(),
            report.metric.keys().collect::<Vec<_>>(),
            "{physics:?}"
        );
        for (k, m) in &red.metric {
            let r = &report.metric[k];
            for i in 0..m.rows() {
                for j in 0..m.cols() {
                    assert_eq!(
                        red.cas.to_text(m.get(i, j)),
                        report.cas.to_text(r.get(i, j)),
                        "{physics:?} {k:?} ({i}, {j})"
                    );
                    assert_eq!(m.get(i, j), m.get(j, i), "{physics:?} {k:?} symmetric");
                }
            }
        }
        if let Some(rsm) = &red.reduced_shape_metric {
            assert_eq!(Some(rsm), red.metric.get(&routh::Connection::Mechanical));
        }
    }
}
