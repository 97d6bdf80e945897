//! Physics that must hold along simulated trajectories of the generated
//! models (not timed): energy, its dissipation at the rate `2R`, Noether's
//! spatial momentum, the constraints, the thesis's conserved `Λ`, and the
//! stiff solver's cost when dissipation acts as a constraint (`m/C → 0`).
//!
//! Each bound is stated where it is asserted; the measured values are far
//! below them (the test prints them with `--nocapture`).

use generated::*;
use routh::nalgebra::SVector;
use routh::simulate::{Method, Simulation, Trajectory};
use routh::{Reduced, Vector};

/// The largest `|f_i − f_0|`, relative to `max(|f_0|, floor)`.
fn drift(f: &[f64], floor: f64) -> f64 {
    let scale = f[0].abs().max(floor);
    f.iter().map(|x| (x - f[0]).abs()).fold(0.0, f64::max) / scale
}

/// The coordinates and velocities of each sample.
fn configurations<M: Reduced>(m: &M, traj: &Trajectory) -> Vec<(M::Coords, M::Coords)> {
    let n = m.info().coordinates.len();
    traj.rows
        .iter()
        .map(|r| {
            let mut q = M::Coords::zeros(n);
            let mut v = M::Coords::zeros(n);
            q.as_mut_slice().copy_from_slice(&r[1..=n]);
            v.as_mut_slice().copy_from_slice(&r[n + 1..=2 * n]);
            (q, v)
        })
        .collect()
}

fn energies<M: Reduced>(m: &M, traj: &Trajectory) -> Vec<f64> {
    configurations(m, traj)
        .iter()
        .map(|(q, v)| m.energy(q, v).expect("the model has a Lagrangian"))
        .collect()
}

#[test]
fn energy_is_conserved_with_the_shape_locked() {
    // Undamped models, the shape input zero: no work is done on them.
    // Bound: relative drift 1e-8 over 200 time units at rtol 1e-11.
    fn long<M: Reduced>(s: Simulation<'_, M>) -> Simulation<'_, M> {
        s.tolerances(1e-11, 1e-13).t_end(200.0).samples(801)
    }
    let b = Beanie::default();
    let t = long(Simulation::new(&b))
        .run_from(
            &SVector::from([0.0, 0.0, 0.3, 0.5]),
            &SVector::from([0.4, -0.2, 0.7, 0.0]),
        )
        .unwrap();
    let d = drift(&energies(&b, &t), 0.0);
    println!("beanie energy drift {d:.2e}");
    assert!(d < 1e-8, "beanie: {d:e}");
    // The energy output agrees with the trait's energy.
    let out = t.column("energy").unwrap();
    let e = energies(&b, &t);
    assert!(out.iter().zip(&e).all(|(a, b)| (a - b).abs() < 1e-12));

    let c = ChaplyginBeanie::default();
    let t = long(Simulation::new(&c))
        .run_from(
            &SVector::from([0.0, 0.0, 0.0, 0.4]),
            &SVector::from([0.8, 0.0, -0.6, 0.0]),
        )
        .unwrap();
    let d = drift(&energies(&c, &t), 0.0);
    println!("chaplygin beanie energy drift {d:.2e}");
    assert!(d < 1e-8, "chaplygin beanie: {d:e}");

    let nc = BeanieNhC::default();
    let t = long(Simulation::new(&nc))
        .run_from(
            &SVector::from([0.0, 0.0, 0.0, 0.4]),
            &SVector::from([0.0, 0.5, 0.9, 0.0]),
        )
        .unwrap();
    let d = drift(&energies(&nc, &t), 0.0);
    println!("beanie_nh_c energy drift {d:.2e}");
    assert!(d < 1e-8, "beanie_nh_c: {d:e}");
}

/// The Rayleigh function of a model at `(q, v)`, from its model file.
struct Rayleigh {
    model: routh::model::Model,
}

impl Rayleigh {
    fn load(name: &str) -> Rayleigh {
        let path = format!("{}/../models/{name}.model", env!("CARGO_MANIFEST_DIR"));
        Rayleigh {
            model: routh::model::load(path).unwrap(),
        }
    }

    fn at(&self, q: &[f64], v: &[f64]) -> f64 {
        let m = &self.model;
        let coords = m.coordinates();
        let env = |s: &routh::cas::Symbol| {
            if let Some(i) = coords.iter().position(|c| *c == *s.name) {
                return match s.primes {
                    0 => Some(q[i]),
                    1 => Some(v[i]),
                    _ => None,
                };
            }
            m.params
                .iter()
                .find(|p| *p.name == *s.name)
                .map(|p| p.default)
        };
        m.cas.eval(m.rayleigh.expect("damped"), &env).unwrap()
    }
}

#[test]
fn damping_dissipates_energy_at_twice_the_rayleigh_rate() {
    // With the shape locked, dE/dt = −q̇·∂R/∂q̇ = −2R for a quadratic R:
    // E(t) − E(0) + ∫₀ᵗ 2R = 0, the integral by Simpson's rule on 2001
    // samples. Bound: 1e-7 relative to E(0).
    fn check<M: Reduced>(m: &M, name: &str) {
        let r = Rayleigh::load(name);
        let t = Simulation::new(m)
            .tolerances(1e-11, 1e-13)
            .t_end(4.0)
            .samples(2001)
            .run_from(&M::Coords::zeros(4), &{
                let mut v = M::Coords::zeros(4);
                v.as_mut_slice().copy_from_slice(&[0.6, -0.3, 0.9, 0.0]);
                v
            })
            .unwrap();
        let cfg = configurations(m, &t);
        let e = energies(m, &t);
        let power: Vec<f64> = cfg
            .iter()
            .map(|(q, v)| 2.0 * r.at(q.as_slice(), v.as_slice()))
            .collect();
        let h = t.rows[1][0] - t.rows[0][0];
        let mut worst: f64 = 0.0;
        let mut integral = 0.0;
        for k in (2..power.len()).step_by(2) {
            integral += h / 3.0 * (power[k - 2] + 4.0 * power[k - 1] + power[k]);
            worst = worst.max((e[k] - e[0] + integral).abs() / e[0]);
        }
        println!(
            "{name}: energy {:.4} -> {:.4}, balance error {worst:.2e}",
            e[0],
            e[e.len() - 1]
        );
        assert!(
            e[e.len() - 1] < 0.99 * e[0],
            "{name}: the damping dissipates"
        );
        assert!(worst < 1e-7, "{name}: {worst:e}");
    }
    check(&BeanieDampedA::default(), "beanie_damped_a");
    check(&BeanieDampedB::default(), "beanie_damped_b");
    check(&BeanieDampedC::default(), "beanie_damped_c");
}

#[test]
fn spatial_momentum_is_conserved_under_any_shape_motion() {
    // Unconstrained, undamped models: J = Ad*_{g⁻¹} p is constant whatever
    // the shape does. Bound: drift 1e-8 relative to max(|J|, 1) over 100.
    fn check<M: Reduced>(m: &M, name: &str, traj: &Trajectory) {
        let js: Vec<M::Algebra> = configurations(m, traj)
            .iter()
            .map(|(q, v)| m.spatial_momentum(q, v).expect("Lagrangian"))
            .collect();
        for a in 0..js[0].len() {
            let f: Vec<f64> = js.iter().map(|j| j[a]).collect();
            let d = drift(&f, 1.0);
            println!("{name}: J[{a}] = {:.6}, drift {d:.2e}", f[0]);
            assert!(d < 1e-8, "{name} J[{a}]: {d:e}");
        }
    }
    let b = Beanie::default();
    let t = Simulation::new(&b)
        .input(|t| SVector::from([0.9 * (1.3 * t).sin() + 0.2]))
        .tolerances(1e-11, 1e-13)
        .t_end(100.0)
        .samples(501)
        .run_from(
            &SVector::from([0.2, -0.1, 0.4, 0.0]),
            &SVector::from([0.3, 0.5, -0.2, 0.0]),
        )
        .unwrap();
    check(&b, "beanie", &t);

    let s = ThreeLinkSwimmer::default();
    let t = Simulation::new(&s)
        .input(|t| SVector::from([0.5 * t.cos(), -0.7 * (1.4 * t).sin()]))
        .tolerances(1e-11, 1e-13)
        .t_end(100.0)
        .samples(501)
        .run_from(
            &SVector::from([0.0, 0.3, -0.2]),
            &SVector::from([0.25, 0.0, 0.0]),
        )
        .unwrap();
    check(&s, "three_link_swimmer", &t);
    // The shape moved and the swimmer with it.
    let x = t.column("x").unwrap();
    assert!((x[x.len() - 1] - x[0]).abs() > 1.0);
}

#[test]
fn constraints_hold_along_trajectories() {
    // ⟨ωᵢ, q̇⟩ at every sample. Bound: 1e-9 (the velocities are
    // reconstructed from the momenta, so this checks the reduction and the
    // reconstruction, not only the solver).
    fn check<M: Reduced>(m: &M, name: &str, traj: &Trajectory) {
        let mut worst: f64 = 0.0;
        for (q, v) in configurations(m, traj) {
            let r = m.constraint_residuals(&q, &v);
            worst = r.as_slice().iter().fold(worst, |w, x| w.max(x.abs()));
        }
        println!("{name}: max constraint residual {worst:.2e}");
        assert!(worst < 1e-9, "{name}: {worst:e}");
    }
    let gait = |t: f64| SVector::from([0.8 * (1.1 * t).cos()]);
    let c = ChaplyginBeanie::default();
    let t = Simulation::new(&c)
        .input(gait)
        .t_end(50.0)
        .run_from(
            &SVector::from([0.0, 0.0, 0.5, 0.0]),
            &SVector::from([0.5f64.cos(), 0.5f64.sin(), 0.2, 0.0]),
        )
        .unwrap();
    check(&c, "chaplygin_beanie", &t);

    let nc = BeanieNhC::default();
    let t = Simulation::new(&nc)
        .input(gait)
        .t_end(50.0)
        .run_from(
            &SVector::from([0.0, 0.0, 0.0, 0.0]),
            &SVector::from([0.0, 0.4, 0.1, 0.0]),
        )
        .unwrap();
    check(&nc, "beanie_nh_c", &t);

    let na = BeanieNhA::default();
    let t = Simulation::new(&na)
        .input(gait)
        .t_end(50.0)
        .run_from(&SVector::from([0.0, 0.0, 0.0, 0.3]), &SVector::zeros())
        .unwrap();
    check(&na, "beanie_nh_a", &t);

    let h = ChaplyginBeanieHeadingControl::default();
    let t = Simulation::new(&h)
        .t_end(50.0)
        .run_from(
            &SVector::from([0.0, 0.0, 0.7, 0.0]),
            &SVector::from([0.7f64.cos(), 0.7f64.sin(), 0.0, 0.3]),
        )
        .unwrap();
    check(&h, "chaplygin_beanie_heading_control", &t);

    let k = KinematicCar::default();
    let t = Simulation::new(&k)
        .input(|t| SVector::from([0.3 * t.cos(), 1.0]))
        .t_end(20.0)
        .run_from(&SVector::zeros(), &SVector::zeros())
        .unwrap();
    check(&k, "kinematic_car", &t);
}

#[test]
fn heading_control_conserves_lambda() {
    // Thesis Eq. 270 under φ̈ = kθ. Bound: relative drift 1e-8 over 200.
    for k in [0.5, 1.0, 2.0] {
        let h = ChaplyginBeanieHeadingControl {
            k,
            ..Default::default()
        };
        let t = Simulation::new(&h)
            .tolerances(1e-11, 1e-13)
            .t_end(200.0)
            .samples(801)
            .run_from(
                &SVector::from([0.0, 0.0, 0.8, 0.0]),
                &SVector::from([0.5 * 0.8f64.cos(), 0.5 * 0.8f64.sin(), -0.3, 0.0]),
            )
            .unwrap();
        let lambda = t.column("Lambda").unwrap();
        let d = drift(&lambda, 0.0);
        println!("k = {k}: Lambda = {:.6}, drift {d:.2e}", lambda[0]);
        assert!(d < 1e-8, "k = {k}: {d:e}");
    }
}

#[test]
fn stiff_solver_cost_is_flat_as_damping_becomes_a_constraint() {
    // The damped beanie (Case A) with m/C from 1e-2 to 1e-8 under the same
    // sinusoidal joint rate: RODAS4 with the generated Jacobian takes about
    // as many steps at every C. Bound: at most twice the steps at m/C =
    // 1e-2. (DOPRI5's count grows like C; the benchmark shows both.)
    let steps = |c: f64| {
        let b = BeanieDampedA {
            C_d: c,
            C_b: c,
            ..Default::default()
        };
        let t = Simulation::new(&b)
            .input(|t| SVector::from([(2.0 * t).cos()]))
            .method(Method::Rodas4)
            .tolerances(1e-6, 1e-9)
            .t_end(10.0)
            .run_from(&SVector::zeros(), &SVector::zeros())
            .unwrap();
        let x = t.column("x").unwrap();
        assert!(x.iter().all(|v| v.is_finite()));
        t.stats.steps
    };
    let base = steps(1e2);
    for c in [1e4, 1e6, 1e8] {
        let n = steps(c);
        println!("m/C = {:.0e}: {n} steps (m/C = 1e-2: {base})", 1.0 / c);
        assert!(n <= 2 * base, "m/C = {}: {n} steps against {base}", 1.0 / c);
    }
}

#[test]
fn stopping_conditions_and_sample_times() {
    // Rolling straight at unit speed, the joint locked: x = t exactly.
    let c = ChaplyginBeanie::default();
    let q = SVector::zeros();
    let v = SVector::from([1.0, 0.0, 0.0, 0.0]);
    let t = Simulation::new(&c)
        .times(vec![0.0, 0.25, 0.5, 1.5, 3.0])
        .t_end(3.0)
        .run_from(&q, &v)
        .unwrap();
    assert_eq!(t.t(), [0.0, 0.25, 0.5, 1.5, 3.0]);
    for r in &t.rows {
        assert!((r[1] - r[0]).abs() < 1e-12, "x = t: {r:?}");
    }
    let t = Simulation::new(&c)
        .t_end(3.0)
        .samples(31)
        .stop_when(|_, x| x[0] > 1.0)
        .run_from(&q, &v)
        .unwrap();
    // Located inside the one long step the solver takes.
    let stop = t.stopped.expect("x passes 1");
    assert!((stop - 1.0).abs() < 1e-9, "{stop}");
    assert_eq!(t.rows.len(), 12);
    assert_eq!(t.last().unwrap()[0], stop);
}
