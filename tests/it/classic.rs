//! Classic systems beyond the thesis (`models/classic/`): Ostrowski's
//! snakeboard, the Chaplygin sleigh, the differential-drive robot, Elroy's
//! beanie, and three-link chains as `routh new
//! chain` writes them (the kinematic snake, Purcell's swimmer, the floating
//! snake). They agree with their unreduced equations and with the
//! literature's closed forms, their constrained fiber bases are regular
//! wherever the constraint distribution is, and they simulate from natural
//! initial conditions.

use routh::mechanics::{reduce, report, verify::verify, Reduction};
use routh::model::{load, Model};
use routh::nalgebra::DVector;
use routh::simulate::Simulation;
use routh::{Interpreted, Reduced};

use crate::models::models_dir;

pub const CLASSIC: [&str; 7] = [
    "chaplygin_sleigh",
    "differential_drive",
    "elroys_beanie",
    "floating_snake",
    "kinematic_snake",
    "purcell_swimmer",
    "snakeboard",
];

/// The classic chains are what `routh new chain` writes.
#[test]
fn the_classic_chains_are_what_new_chain_writes() {
    use routh::model::chain::{Chain, Physics};
    for (name, physics) in [
        ("floating_snake", Physics::Inertial),
        ("kinematic_snake", Physics::Wheels),
        ("purcell_swimmer", Physics::Rft),
    ] {
        let file = std::fs::read_to_string(path(name)).unwrap();
        let written = Chain::new(name, 3, physics).model().unwrap();
        assert_eq!(file, written, "{name} is not what `routh new chain` writes");
    }
}

fn path(name: &str) -> std::path::PathBuf {
    models_dir().join("classic").join(format!("{name}.model"))
}

fn derive(name: &str) -> (Model, Reduction) {
    let m = load(path(name)).expect("the classic models check");
    let r = reduce(&m).unwrap_or_else(|e| panic!("{name} does not reduce: {e}"));
    (m, r)
}

fn interpreted(name: &str) -> Interpreted {
    Interpreted::load(path(name)).expect("the classic models interpret")
}

#[test]
fn classic_models_agree_with_their_unreduced_equations() {
    for name in CLASSIC {
        let (m, mut r) = derive(name);
        let v = verify(&m, &mut r, 100, 11).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            v.max_relative_error < 1e-9,
            "{name}: reduced and unreduced differ by {:e}",
            v.max_relative_error
        );
    }
}

#[test]
fn classic_reports_are_snapshots() {
    for name in CLASSIC {
        let (m, r) = derive(name);
        insta::assert_snapshot!(format!("classic_{name}"), report::text(&m, &r));
    }
}

/// The row-reduced kernel of the snakeboard's constraints is
/// `(r cot φ, 0, 1)`, with a pole at `φ = 0` (going straight) although the
/// constraints keep their rank there. The basis routh chooses is
/// `(r cos φ, 0, sin φ)`: finite and non-zero at every steering angle.
#[test]
fn the_snakeboard_basis_is_regular_where_the_constraints_are() {
    let (_, mut r) = derive("snakeboard");
    let f = r.constraint_basis.clone().expect("a constrained fiber");
    assert_eq!((f.rows(), f.cols()), (3, 1));
    let want = ["r*cos(phi)", "0", "sin(phi)"];
    for (i, src) in want.iter().enumerate() {
        let w = routh::syntax::parse_expr(&mut r.cas, src).unwrap();
        assert!(
            r.cas.equal(f.get(i, 0), w).unwrap(),
            "f[{i}] = {}, want {src}",
            r.cas.to_text(f.get(i, 0))
        );
    }
    // Every object of the reduction is finite at φ = 0 and at φ = π.
    let sys = interpreted("snakeboard");
    for phi in [0.0, std::f64::consts::PI, 1e-12] {
        let shape = DVector::from_vec(vec![0.3, phi]);
        let a = sys
            .nonholonomic_connection(&shape)
            .expect("a nonholonomic connection");
        assert!(a.iter().all(|x| x.is_finite()), "A_nh at phi = {phi}: {a}");
        let x = DVector::from_vec(vec![0.1, 0.2, 0.3, 0.7, 0.3, phi]);
        let u = DVector::from_vec(vec![0.4, -0.2]);
        let dx = sys.rhs(0.0, &x, &u);
        assert!(dx.iter().all(|x| x.is_finite()), "rhs at phi = {phi}: {dx}");
    }
}

/// The snakeboard started straight (φ = 0, rolling forward) rolls
/// straight on, and a wave of the steering that crosses φ = 0 integrates
/// through it (a pole there stopped the integrator at t ≈ 3.8).
#[test]
fn the_snakeboard_simulates_through_straight_steering() {
    let sys = interpreted("snakeboard");
    // Coordinates x, y, theta, psi, phi.
    let q = DVector::zeros(5);
    let mut v = DVector::zeros(5);
    v[0] = 1.0;
    let run = Simulation::new(&sys)
        .t_end(5.0)
        .run_from(&q, &v)
        .expect("rolling straight is admissible");
    let x = run.column("x").unwrap();
    let y = run.column("y").unwrap();
    assert!(
        (x[x.len() - 1] - 5.0).abs() < 1e-9,
        "x = {}",
        x[x.len() - 1]
    );
    assert!(y.iter().all(|y| y.abs() < 1e-12));

    let mut q = DVector::zeros(5);
    q[4] = 0.3;
    let mut given = vec![false; 5];
    given[0] = true;
    let mut sim = Simulation::new(&sys)
        .input(|t| DVector::from_vec(vec![t.sin(), 0.5 * t.cos()]))
        .t_end(10.0);
    let (x0, solved) = sim
        .initial_state_completing(&q, &v, &given)
        .expect("the heading rate follows from the forward speed");
    // −2 sin φ ẋ + 2 r cos φ θ̇ = 0 at θ = 0 (y' = 0 by the other).
    let theta_rate = 0.3f64.tan() / 0.5;
    let got: Vec<(usize, f64)> = solved;
    assert_eq!(got.len(), 2, "{got:?}");
    assert_eq!((got[0].0, got[1].0), (1, 2));
    assert!(got[0].1.abs() < 1e-12 && (got[1].1 - theta_rate).abs() < 1e-12);
    let run = sim.run(x0).expect("integrates through phi = 0");
    let phi = run.column("phi").unwrap();
    assert!(phi.iter().any(|&p| p < 0.0) && phi.iter().any(|&p| p > 0.0));
    assert_eq!(*run.column("t").unwrap().last().unwrap(), 10.0);
}

/// Velocities that no choice of the others makes admissible are still
/// refused: the sleigh cannot slide sideways.
#[test]
fn completing_velocities_refuses_what_cannot_be_admissible() {
    let sys = interpreted("chaplygin_sleigh");
    let q = DVector::zeros(4);
    let mut v = DVector::zeros(4);
    v[1] = 1.0; // y' across the knife edge at theta = 0
    let mut given = vec![false; 4];
    given[1] = true;
    let e = Simulation::new(&sys)
        .initial_state_completing(&q, &v, &given)
        .unwrap_err();
    assert!(e.to_string().contains("violate constraint 1"), "{e}");
}

/// Without the sliding mass, the sleigh's body velocities obey
/// `v̇ = a ω²`, `ω̇ = −m a v ω / (I + m a²)` (Bloch, Nonholonomic Mechanics
/// and Control, §1.7), with `v = ξ_x`, `ω = ξ_θ` at the knife edge.
#[test]
fn the_chaplygin_sleigh_is_the_closed_form() {
    let mut sys = interpreted("chaplygin_sleigh");
    sys.set_parameter("m_s", 0.0).unwrap();
    let (m, i, a) = (1.0, 0.2, 0.5);
    // State x, y, theta, p_1, p_2, s; p_1 = m v, p_2 = (I + m a²) ω.
    for (k, &(v, w)) in [(0.7, 0.3), (-0.4, 1.1), (1.3, -0.8)].iter().enumerate() {
        let x = DVector::from_vec(vec![
            0.1,
            -0.2,
            0.3 * k as f64,
            m * v,
            (i + m * a * a) * w,
            0.0,
        ]);
        let u = DVector::from_vec(vec![0.0]);
        let dx = sys.rhs(0.0, &x, &u);
        let xi = sys.body_velocity(0.0, &x, &u);
        assert!((xi[0] - v).abs() < 1e-14 && xi[1].abs() < 1e-14 && (xi[2] - w).abs() < 1e-14);
        let vdot = dx[3] / m;
        let wdot = dx[4] / (i + m * a * a);
        assert!((vdot - a * w * w).abs() < 1e-13, "v' = {vdot}");
        assert!(
            (wdot + m * a * v * w / (i + m * a * a)).abs() < 1e-13,
            "w' = {wdot}"
        );
    }
}

/// The wheel rates determine the differential-drive robot's body velocity:
/// `v = ρ(φ̇_l + φ̇_r)/2`, `ω = ρ(φ̇_r − φ̇_l)/(2b)`, no sideways motion
/// (Siegwart et al., §3.2; Lynch and Park, §13.3), at any parameters.
#[test]
fn the_differential_drive_is_the_closed_form() {
    let mut sys = interpreted("differential_drive");
    for (k, &(rho, b)) in [(0.1, 0.25), (0.35, 0.6)].iter().enumerate() {
        sys.set_parameter("rho", rho).unwrap();
        sys.set_parameter("b", b).unwrap();
        // State x, y, theta, phi_l, phi_r; inputs the wheel rates.
        let x = DVector::from_vec(vec![0.4, -1.0, 0.7 + k as f64, 2.0, -1.0]);
        for &(wl, wr) in &[(1.0, 1.0), (-0.5, 2.0), (3.0, 0.0)] {
            let u = DVector::from_vec(vec![wl, wr]);
            let xi = sys.body_velocity(0.0, &x, &u);
            let (v, w) = (rho * (wl + wr) / 2.0, rho * (wr - wl) / (2.0 * b));
            assert!(
                (xi[0] - v).abs() < 1e-14 && xi[1].abs() < 1e-14 && (xi[2] - w).abs() < 1e-14,
                "xi = {xi} for wheel rates ({wl}, {wr})"
            );
            let dx = sys.rhs(0.0, &x, &u);
            let th = x[2];
            assert!((dx[0] - v * th.cos()).abs() < 1e-14 && (dx[1] - v * th.sin()).abs() < 1e-14);
        }
    }
    // Equal and opposite wheel rates turn it on the spot: a full turn
    // takes 2π b / (ρ ω_wheel).
    let (rho, b) = (0.35, 0.6);
    let run = Simulation::new(&sys)
        .input(|_| DVector::from_vec(vec![-1.0, 1.0]))
        .t_end(2.0 * std::f64::consts::PI * b / rho)
        .run_from(&DVector::zeros(5), &DVector::zeros(5))
        .unwrap();
    let theta = *run.column("theta").unwrap().last().unwrap();
    let x = run.column("x").unwrap();
    assert!(
        (theta - 2.0 * std::f64::consts::PI).abs() < 1e-9,
        "theta = {theta}"
    );
    assert!(x.iter().all(|x| x.abs() < 1e-12));
}

/// The singular sets `routh derive` reports: the snakeboard's constraints
/// lose rank only with both trucks across the board (`cos φ = 0`), its
/// basis nowhere; the kinematic snake's wheels determine the motion except
/// where their axles meet in a point (with unit links, `a_1 = a_2` among
/// others); the differential drive is regular everywhere. All exact.
#[test]
fn singular_sets_are_exact_where_they_can_be() {
    let (_, mut r) = derive("snakeboard");
    let s = r.singularities.clone().expect("a singular set");
    assert!(s.constraints.exact && s.constraints.points.is_empty());
    let f = s.constraints.factor.expect("cos(phi)");
    let want = routh::syntax::parse_expr(&mut r.cas, "cos(phi)").unwrap();
    assert!(r.cas.equal(f, want).unwrap(), "{}", r.cas.to_text(f));
    let basis = s.basis.expect("a fiber");
    assert!(basis.is_empty() && basis.exact);

    let (m, r) = derive("kinematic_snake");
    let s = r.singularities.clone().expect("a singular set");
    assert!(s.basis.is_none() && s.constraints.exact);
    let f = s.constraints.factor.expect("a factor");
    let at = |a1: f64, a2: f64| {
        let env = |x: &routh::cas::Symbol| match &*x.name {
            "a_1" => Some(a1),
            "a_2" => Some(a2),
            n => m.params.iter().find(|p| *p.name == *n).map(|p| p.default),
        };
        r.cas.eval(f, &env).unwrap()
    };
    for a in [-1.0, 0.2, 0.9] {
        assert!(at(a, a).abs() < 1e-12, "a_1 = a_2 = {a}");
    }
    assert!(at(0.5, -0.5).abs() > 0.1);

    for name in ["differential_drive", "chaplygin_sleigh"] {
        let (_, r) = derive(name);
        let s = r.singularities.clone().expect("a singular set");
        assert!(s.constraints.is_empty() && s.constraints.exact, "{name}");
    }
    // What the report says.
    let (m, r) = derive("snakeboard");
    let text = report::text(&m, &r);
    assert!(
        text.contains("constraints: where cos(phi) = 0 (exact)"),
        "{text}"
    );
}

/// A model may declare its own fiber basis (`fiber` statements), such as
/// the row-reduced `(r cot φ, 0, 1)`: it is checked against the
/// constraints, the reduction uses it (the connection is the same, the
/// momentum is that basis's), `routh derive` reports its poles, and a run
/// that reaches them is refused with the statement's position.
#[test]
fn a_declared_fiber_basis_is_checked_used_and_guarded() {
    let dir = std::env::temp_dir().join(format!("routh-fiber-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(path("snakeboard"), dir.join("snakeboard.model")).unwrap();
    let write = |name: &str, fibers: &str| {
        let p = dir.join(format!("{name}.model"));
        std::fs::write(&p, format!("model {name} extends snakeboard\n{fibers}\n")).unwrap();
        p
    };
    let thesis = write("thesis_board", "fiber (r*cos(phi)/sin(phi), 0, 1)");
    let m = load(&thesis).unwrap();
    let mut r = reduce(&m).unwrap();
    let v = verify(&m, &mut r, 40, 3).unwrap();
    assert!(v.max_relative_error < 1e-9, "{v:?}");
    let (_, own) = derive("snakeboard");
    let (a, b) = (
        r.nonholonomic_connection.clone().unwrap(),
        own.nonholonomic_connection.clone().unwrap(),
    );
    for (x, y) in a.entries().iter().zip(b.entries()) {
        let (tx, ty) = (r.cas.to_text(*x), own.cas.to_text(*y));
        let y2 = routh::syntax::parse_expr(&mut r.cas, &ty).unwrap();
        assert!(r.cas.equal(*x, y2).unwrap(), "{tx} vs {ty}");
    }
    let text = report::text(&m, &r);
    assert!(
        text.contains("basis f_α: poles where sin(phi) = 0 (exact)"),
        "{text}"
    );

    // Refused: a vector outside the kernel, too many, a wrong length.
    for (name, fibers, says) in [
        (
            "off",
            "fiber (r*cos(phi), 1, sin(phi))",
            "not in the kernel of constraint 1",
        ),
        (
            "two",
            "fiber (r*cos(phi), 0, sin(phi))\nfiber (1, 0, 0)",
            "fiber of dimension 1",
        ),
        ("short", "fiber (r*cos(phi), 0)", "3 expected, 2 given"),
        (
            "moving",
            "fiber (r*cos(phi + theta), 0, sin(phi))",
            "not on the group coordinate `theta`",
        ),
    ] {
        let p = write(name, fibers);
        let e = match load(&p) {
            Err(d) => d.to_string(),
            Ok(m) => {
                let e = reduce(&m).err().unwrap_or_else(|| panic!("{name} reduces"));
                m.diagnose(&e).expect("positioned").to_string()
            }
        };
        assert!(e.contains(says), "{name}: {e}");
        assert!(e.contains(&format!("{name}.model:2:")), "{name}: {e}");
    }

    // Steering through φ = 0 reaches the declared basis's pole.
    let request = routh::simulate::command::Request {
        init: vec!["phi=0.3".into(), "x'=1".into()],
        inputs: vec!["phi'=-0.5".into()],
        t_end: 2.0,
        samples: 5,
        ..Default::default()
    };
    let mut out = Vec::new();
    let e = routh::simulate::command::simulate(&thesis, &request, |_| {}, &mut out)
        .err()
        .expect("refused at the pole");
    let e = e.to_string();
    assert!(
        e.contains("reaches the singular set of the declared fiber basis")
            && e.contains("thesis_board.model:2:1")
            && e.contains("where sin(phi) = 0"),
        "{e}"
    );
    let t: f64 = e
        .split("at t = ")
        .nth(1)
        .unwrap()
        .split(':')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((t - 0.6).abs() < 1e-3, "stopped at {t}");
    // Routh's own basis integrates through.
    let own =
        routh::simulate::command::simulate(&path("snakeboard"), &request, |_| {}, &mut Vec::new());
    assert!(own.is_ok());
    std::fs::remove_dir_all(&dir).ok();
}
