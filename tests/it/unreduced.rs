//! Reduced against unreduced trajectories: every bundled model integrated
//! twice from the same coordinates and velocities under the same inputs —
//! through its reduced equations (`Interpreted`) and through the
//! Euler–Lagrange / Lagrange–d'Alembert equations in its original
//! coordinates (`Unreduced`) — must trace the same configuration.

use std::path::{Path, PathBuf};

use routh::model::{self, DriveMode, Model};
use routh::nalgebra::DVector;
use routh::simulate::ode::{solve, Method, Options, System};
use routh::simulate::unreduced::{ShapeInput, Unreduced};
use routh::{interpret::Scratch, Interpreted, Reduced};

/// Both integrations: DOPRI5 at tight tolerances.
const RTOL: f64 = 1e-10;
const ATOL: f64 = 1e-12;
/// Largest deviation of the coordinates, relative to their scale
/// (`max(1, |q|)` over the trajectory): the integrations' own errors are
/// about 1e-9 at these tolerances.
const BOUND: f64 = 1e-7;
/// Largest constraint residual `⟨ω, q̇⟩` of the unreduced velocities.
const RESIDUAL: f64 = 1e-8;
/// The horizon and the number of samples compared.
const HORIZON: f64 = 4.0;
const SAMPLES: usize = 20;

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
}

/// The input of the `j`-th shape coordinate and its time derivative:
/// `0.8 cos(ω t + φ)` with a frequency and phase of its own.
fn forcing(j: usize, t: f64) -> (f64, f64) {
    let w = 1.3 + 0.4 * j as f64;
    let phase = 0.5 * j as f64;
    let s = w * t + phase;
    (0.8 * s.cos(), -0.8 * w * s.sin())
}

/// The reduced equations as an ODE, fed the forcing.
struct ReducedSystem {
    model: Interpreted,
    /// Per input of the reduced model: which shape coordinate it drives.
    shape_of_input: Vec<usize>,
    u: Vec<f64>,
    dim: usize,
    scratch: Scratch,
}

impl ReducedSystem {
    fn inputs_at(&self, t: f64) -> DVector<f64> {
        DVector::from_iterator(
            self.shape_of_input.len(),
            self.shape_of_input.iter().map(|&j| forcing(j, t).0),
        )
    }
}

impl System for ReducedSystem {
    fn dim(&self) -> usize {
        self.dim
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        for (u, &j) in self.u.iter_mut().zip(&self.shape_of_input) {
            *u = forcing(j, t).0;
        }
        self.model.rhs_into(t, x, &self.u, &mut self.scratch, dx);
        Ok(())
    }
}

/// What one comparison measured.
#[derive(Debug)]
struct Deviation {
    coordinates: f64,
    velocities: f64,
    residual: f64,
    /// How far the configuration moved (the comparison is not vacuous).
    travel: f64,
}

/// The coordinates most comparisons start from (their first entries).
const Q0: [f64; 5] = [0.3, -0.2, 0.4, 0.5, -0.3];

/// Integrates `model` reduced and unreduced from the coordinates `q`
/// (their first entries) and measures how far apart they end.
fn compare_from(model: &Model, q: &[f64]) -> Deviation {
    let name = &model.name;
    let reduced = Interpreted::new(model).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut unreduced = Unreduced::new(model).unwrap_or_else(|e| panic!("{name}: {e}"));
    let info = reduced.info();
    // The same forcing on both sides, for the drives without a default law.
    let mut shape_of_input = vec![usize::MAX; info.inputs.len()];
    for (j, d) in model.drives.iter().enumerate() {
        if d.law.is_some() {
            continue;
        }
        let mode = d.mode;
        let input = match mode {
            DriveMode::Torque => format!("tau_{}", d.coordinate),
            _ => format!("u_{}", d.coordinate),
        };
        let slot = info
            .inputs
            .iter()
            .position(|u| *u == input)
            .unwrap_or_else(|| panic!("{name}: no input {input} in {:?}", info.inputs));
        shape_of_input[slot] = j;
        unreduced
            .set_input(&d.coordinate, move |t, _, _| {
                let (f, df) = forcing(j, t);
                match mode {
                    DriveMode::Velocity => ShapeInput::Velocity { v: f, a: df },
                    DriveMode::Acceleration => ShapeInput::Acceleration(f),
                    DriveMode::Torque => ShapeInput::Torque(f),
                }
            })
            .unwrap();
    }
    assert!(
        !shape_of_input.contains(&usize::MAX),
        "{name}: unmatched inputs"
    );
    assert!(unreduced.missing_inputs().is_empty(), "{name}");

    // Initial coordinates, and velocities made admissible: the velocity
    // drives' inputs at t = 0, the constraints met by the group velocities.
    let n = info.coordinates.len();
    let q0: Vec<f64> = q[..n].to_vec();
    let v0: Vec<f64> = [0.5, -0.2, 0.3, 0.2, 0.1][..n].to_vec();
    let xu0 = unreduced.admissible_state(0.0, &q0, &v0).unwrap();
    let v = unreduced.velocities(0.0, &xu0).unwrap();
    let qv = DVector::from_column_slice(&q0);
    let vv = DVector::from_column_slice(&v);
    let r0 = reduced.constraint_residuals(&qv, &vv);
    assert!(r0.amax() < 1e-12, "{name}: initial velocities {v:?}: {r0}");
    let xr0 = reduced.state_from(&qv, &vv);

    let times: Vec<f64> = (1..=SAMPLES)
        .map(|i| HORIZON * i as f64 / SAMPLES as f64)
        .collect();
    let opts = Options {
        method: Method::Dopri5,
        rtol: RTOL,
        atol: ATOL,
        ..Options::default()
    };
    let mut rsys = ReducedSystem {
        dim: info.state.len(),
        u: vec![0.0; info.inputs.len()],
        model: reduced,
        shape_of_input,
        scratch: Scratch::default(),
    };
    let rsol = solve(&mut rsys, 0.0, xr0.as_slice(), &times, &opts)
        .unwrap_or_else(|e| panic!("{name}, reduced: {e}"));
    let usol = solve(&mut unreduced, 0.0, &xu0, &times, &opts)
        .unwrap_or_else(|e| panic!("{name}, unreduced: {e}"));

    let mut dev = Deviation {
        coordinates: 0.0,
        velocities: 0.0,
        residual: 0.0,
        travel: 0.0,
    };
    let mut q_scale: f64 = 1.0;
    let mut v_scale: f64 = 1.0;
    let mut dq: f64 = 0.0;
    let mut dv: f64 = 0.0;
    for (i, &t) in times.iter().enumerate() {
        let xr = DVector::from_column_slice(&rsol.x[i]);
        let u = rsys.inputs_at(t);
        let qr = rsys.model.coordinates(&xr);
        let vr = rsys.model.velocities(t, &xr, &u);
        let qu = unreduced.coordinates(&usol.x[i]);
        let vu = unreduced.velocities(t, &usol.x[i]).unwrap();
        for c in 0..n {
            q_scale = q_scale.max(qr[c].abs()).max(qu[c].abs());
            v_scale = v_scale.max(vr[c].abs()).max(vu[c].abs());
            dq = dq.max((qr[c] - qu[c]).abs());
            dv = dv.max((vr[c] - vu[c]).abs());
            dev.travel = dev.travel.max((qu[c] - q0[c]).abs());
        }
        // The unreduced velocities stay on the constraints (by the reduced
        // model's residuals and the unreduced one's).
        let quv = DVector::from_column_slice(&qu);
        let vuv = DVector::from_column_slice(&vu);
        let res = rsys.model.constraint_residuals(&quv, &vuv);
        let own = unreduced.constraint_residuals(&qu, &vu).unwrap();
        for (a, b) in res.iter().zip(&own) {
            assert!((a - b).abs() < 1e-12, "{name}: residuals {res} vs {own:?}");
            dev.residual = dev.residual.max(a.abs());
        }
    }
    dev.coordinates = dq / q_scale;
    dev.velocities = dv / v_scale;
    dev
}

fn check(model: &Model) {
    check_from(model, &Q0);
}

fn check_from(model: &Model, q: &[f64]) {
    let dev = compare_from(model, q);
    eprintln!("{:34} {dev:?}", model.name);
    assert!(
        dev.coordinates <= BOUND,
        "{}: reduced and unreduced coordinates differ by {:e} (relative)",
        model.name,
        dev.coordinates
    );
    assert!(
        dev.velocities <= BOUND,
        "{}: reduced and unreduced velocities differ by {:e} (relative)",
        model.name,
        dev.velocities
    );
    assert!(
        dev.travel > 0.1,
        "{}: the configuration hardly moves",
        model.name
    );
    assert!(
        dev.residual <= RESIDUAL,
        "{}: the unreduced velocities leave the constraints by {:e}",
        model.name,
        dev.residual
    );
}

#[test]
fn reduced_and_unreduced_trajectories_agree_for_every_bundled_model() {
    for name in model::BUNDLED {
        let path = models_dir().join(format!("{name}.model"));
        let m = model::load(&path).unwrap_or_else(|d| panic!("{name}: {d}"));
        check(&m);
    }
}

/// The classic systems too. The snakeboard starts steered at φ = 0.3 and
/// the forcing, `φ' = 0.8 cos(1.7 t + 0.5)`, steers it through straight
/// ahead (φ = 0, where a row-reduced fiber basis has its pole) to
/// φ ≈ −0.40 at t ≈ 2.5 and back.
#[test]
fn reduced_and_unreduced_trajectories_agree_for_the_classic_models() {
    for name in crate::classic::CLASSIC {
        let path = models_dir().join("classic").join(format!("{name}.model"));
        let m = model::load(&path).unwrap_or_else(|d| panic!("{name}: {d}"));
        match name {
            "snakeboard" => {
                let (w, phase) = (1.7f64, 0.5f64);
                let phi = |t: f64| 0.3 + 0.8 / w * ((w * t + phase).sin() - phase.sin());
                assert!(
                    phi(2.5) < -0.3 && phi(HORIZON) > 0.0,
                    "the forcing crosses 0"
                );
                check_from(&m, &[0.3, -0.2, 0.4, 0.5, 0.3]);
            }
            _ => check(&m),
        }
    }
}

fn variant(name: &str, parent: &str, drive: &str) -> Model {
    let src = format!("model {name} extends {parent}\ndrive phi {drive}\n");
    model::load_str(
        &format!("{name}.model"),
        &src,
        Some(Path::new(&models_dir())),
    )
    .unwrap_or_else(|d| panic!("{src}\n{d}"))
}

#[test]
fn acceleration_torque_and_law_driven_variants_agree_too() {
    // No bundled model takes a free acceleration or torque, nor a velocity
    // law that varies: variants do.
    check(&variant("beanie_torque", "beanie", "torque"));
    check(&variant("damped_torque", "beanie_damped_a", "torque"));
    check(&variant(
        "damped_acceleration",
        "beanie_damped_b",
        "acceleration",
    ));
    check(&variant(
        "chaplygin_acceleration",
        "chaplygin_beanie",
        "acceleration",
    ));
    check(&variant("nh_c_acceleration", "beanie_nh_c", "acceleration"));
    // Without a Lagrangian: the shape velocity is state, the group's solved
    // (a damped law keeps the steering off φ = π/2, where the car is
    // singular).
    let law = "acceleration = -phi - phi' + 0.3*cos(t)";
    check(&variant("stokes_acceleration", "stokes_car", law));
    // A velocity law in time and coordinates, differentiated symbolically.
    let law = "velocity = 0.7*sin(1.1*t) + 0.2*theta";
    check(&variant("beanie_law", "beanie", law));
    check(&variant("chaplygin_law", "chaplygin_beanie", law));
}

#[test]
fn unreduced_errors_name_what_is_wrong() {
    let m = model::load(models_dir().join("beanie.model")).unwrap();
    let mut u = Unreduced::new(&m).unwrap();
    let e = u.state_from(&[0.0; 3], &[0.0; 4]).unwrap_err();
    assert!(e.contains("4 coordinates; got 3"), "{e}");
    let e = u.rhs(0.0, &[0.0; 3], &mut [0.0; 3]).unwrap_err();
    assert!(e.contains("the state has 7 components, not 3"), "{e}");
    let e = u.set_parameter("mass", 2.0).unwrap_err();
    assert!(
        e.contains("no parameter `mass`") && e.contains("J_B"),
        "{e}"
    );
    u.set_parameter("m", 2.0).unwrap();
    let e = u
        .set_input("theta", |_, _, _| ShapeInput::Torque(0.0))
        .unwrap_err();
    assert!(e.contains("`theta` is not a shape coordinate"), "{e}");
    assert_eq!(u.missing_inputs(), ["phi"]);
    let x = u.state_from(&[0.0; 4], &[0.0; 4]).unwrap();
    let mut dx = vec![0.0; x.len()];
    let e = u.rhs(0.0, &x, &mut dx).unwrap_err();
    assert!(
        e.contains("`phi` is driven by velocity") && e.contains("no input"),
        "{e}"
    );
    u.set_input("phi", |_, _, _| ShapeInput::Torque(1.0))
        .unwrap();
    let e = u.rhs(0.0, &x, &mut dx).unwrap_err();
    assert!(e.contains("must be ShapeInput::Velocity"), "{e}");
    // A shape coordinate without inertia: the mass matrix is singular.
    let mut u = Unreduced::new(&variant("beanie_torque", "beanie", "torque")).unwrap();
    u.set_parameter("J_B", 0.0).unwrap();
    u.set_input("phi", |_, _, _| ShapeInput::Torque(1.0))
        .unwrap();
    let x = u.state_from(&[0.0; 4], &[0.0; 4]).unwrap();
    let mut dx = vec![0.0; x.len()];
    let e = u.rhs(0.5, &x, &mut dx).unwrap_err();
    assert!(e.contains("singular") && e.contains("t = 0.5"), "{e}");
}
