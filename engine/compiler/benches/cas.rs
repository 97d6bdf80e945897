//! Benchmark of the CAS core on representative mechanics work (not a timed
//! test): normalising a Lagrangian, differentiating it into a mass matrix,
//! and inverting that matrix. Prints times (best of several runs, each in a
//! fresh workspace) and node counts.
//!
//! Run with `cargo bench -p routh --bench cas`.

use std::time::{Duration, Instant};

use routh_compiler::cas::{Cas, Matrix, Symbol};
use routh_compiler::syntax::parse_expr;

/// Kinetic energy of a planar three-link chain with relative joint angles
/// q1, q2, q3, link lengths l1..l3, masses m1..m3 at the link midpoints and
/// rotational inertias J1..J3.
const THREE_LINK: &str = "1/2*m1*((l1/2*sin(q1)*q1')^2 + (l1/2*cos(q1)*q1')^2) \
 + 1/2*m2*((-l1*sin(q1)*q1' - l2/2*sin(q1 + q2)*(q1' + q2'))^2 + (l1*cos(q1)*q1' + l2/2*cos(q1 + q2)*(q1' + q2'))^2) \
 + 1/2*m3*((-l1*sin(q1)*q1' - l2*sin(q1 + q2)*(q1' + q2') - l3/2*sin(q1 + q2 + q3)*(q1' + q2' + q3'))^2 \
 + (l1*cos(q1)*q1' + l2*cos(q1 + q2)*(q1' + q2') + l3/2*cos(q1 + q2 + q3)*(q1' + q2' + q3'))^2) \
 + 1/2*J1*q1'^2 + 1/2*J2*(q1' + q2')^2 + 1/2*J3*(q1' + q2' + q3')^2";

/// A floating three-link chain: base position (x, y), absolute heading q1
/// and joint angles q2, q3 (five degrees of freedom, like the unreduced
/// systems the reduction is checked against).
const FLOATING_CHAIN: &str = "1/2*m1*(x'^2 + y'^2) + 1/2*J1*q1'^2 \
 + 1/2*m2*((x' - l1*sin(q1)*q1' - l2/2*sin(q1 + q2)*(q1' + q2'))^2 + (y' + l1*cos(q1)*q1' + l2/2*cos(q1 + q2)*(q1' + q2'))^2) + 1/2*J2*(q1' + q2')^2 \
 + 1/2*m3*((x' - l1*sin(q1)*q1' - l2*sin(q1 + q2)*(q1' + q2') - l3/2*sin(q1 + q2 + q3)*(q1' + q2' + q3'))^2 \
 + (y' + l1*cos(q1)*q1' + l2*cos(q1 + q2)*(q1' + q2') + l3/2*cos(q1 + q2 + q3)*(q1' + q2' + q3'))^2) + 1/2*J3*(q1' + q2' + q3')^2";

/// The Chaplygin beanie's Lagrangian (THEORY.md), written in SE(2) coordinates.
const BEANIE: &str = "1/2*m*((x' - l*sin(theta)*theta')^2 + (y' + l*cos(theta)*theta')^2) \
 + 1/2*J_J*theta'^2 + 1/2*J_B*(theta' + phi')^2";

struct Report {
    name: &'static str,
    best: Duration,
    nodes: usize,
    detail: String,
}

fn bench(name: &'static str, runs: usize, mut f: impl FnMut() -> (usize, String)) -> Report {
    let mut best = Duration::MAX;
    let mut out = (0, String::new());
    for _ in 0..runs {
        let t = Instant::now();
        out = f();
        best = best.min(t.elapsed());
    }
    Report {
        name,
        best,
        nodes: out.0,
        detail: out.1,
    }
}

/// A fresh workspace holding the mass matrix `∂²T/∂q̇ᵢ∂q̇ⱼ` of a Lagrangian.
fn setup(src: &str, names: &[&str]) -> (Cas, Matrix) {
    let mut cas = Cas::new();
    let t = parse_expr(&mut cas, src).unwrap();
    let m = Matrix::hessian(&mut cas, t, &vels(names)).unwrap();
    (cas, m)
}

fn vels(names: &[&str]) -> Vec<Symbol> {
    names.iter().map(|n| Symbol::new(n, 1)).collect()
}

fn dag(cas: &Cas, m: &Matrix) -> usize {
    cas.dag_size(m.entries())
}

fn main() {
    let runs = 5;
    let mut reports = Vec::new();

    reports.push(bench("normalise three-link kinetic energy", runs, || {
        let mut cas = Cas::new();
        let t = parse_expr(&mut cas, THREE_LINK).unwrap();
        let s = cas.simplify(t).unwrap();
        (
            cas.len(),
            format!("{} DAG nodes in the result", cas.dag_size(&[s])),
        )
    }));

    reports.push(bench(
        "differentiate into the 3×3 mass matrix",
        runs,
        || {
            let (cas, m) = setup(THREE_LINK, &["q1", "q2", "q3"]);
            (
                cas.len(),
                format!("{} DAG nodes in the entries", dag(&cas, &m)),
            )
        },
    ));

    reports.push(bench("determinant of the 3×3 mass matrix", runs, || {
        let (mut cas, m) = setup(THREE_LINK, &["q1", "q2", "q3"]);
        let d = m.det(&mut cas).unwrap();
        (
            cas.len(),
            format!("{} DAG nodes in det", cas.dag_size(&[d])),
        )
    }));

    reports.push(bench("inverse of the 3×3 mass matrix", runs, || {
        let (mut cas, m) = setup(THREE_LINK, &["q1", "q2", "q3"]);
        let inv = m.inverse(&mut cas).unwrap();
        // Check it: M · M⁻¹ = I.
        let id = Matrix::identity(&mut cas, 3);
        assert_eq!(m.mul(&mut cas, &inv).unwrap(), id);
        (
            cas.len(),
            format!("{} DAG nodes in the entries", dag(&cas, &inv)),
        )
    }));

    reports.push(bench(
        "beanie: mass matrix and inverse (4×4)",
        runs,
        || {
            let (mut cas, m) = setup(BEANIE, &["x", "y", "theta", "phi"]);
            let inv = m.inverse(&mut cas).unwrap();
            (
                cas.len(),
                format!("{} DAG nodes in the entries", dag(&cas, &inv)),
            )
        },
    ));

    reports.push(bench(
        "floating chain: 5×5 mass matrix determinant",
        2,
        || {
            let (mut cas, m) = setup(FLOATING_CHAIN, &["x", "y", "q1", "q2", "q3"]);
            let d = m.det(&mut cas).unwrap();
            (
                cas.len(),
                format!("{} DAG nodes in det", cas.dag_size(&[d])),
            )
        },
    ));

    reports.push(bench("floating chain: 5×5 mass matrix inverse", 2, || {
        let (mut cas, m) = setup(FLOATING_CHAIN, &["x", "y", "q1", "q2", "q3"]);
        let inv = m.inverse(&mut cas).unwrap();
        (
            cas.len(),
            format!("{} DAG nodes in the entries", dag(&cas, &inv)),
        )
    }));

    reports.push(bench(
        "compile and run the inverse as a tape (1000 evals)",
        runs,
        || {
            let (mut cas, m) = setup(THREE_LINK, &["q1", "q2", "q3"]);
            let inv = m.inverse(&mut cas).unwrap();
            let mut inputs: Vec<Symbol> = Vec::new();
            for &e in inv.entries() {
                inputs.extend(cas.free_symbols(e));
            }
            inputs.sort();
            inputs.dedup();
            let tape = cas.compile(inv.entries(), &inputs).unwrap();
            let x: Vec<f64> = (0..inputs.len()).map(|i| 0.3 + 0.1 * i as f64).collect();
            let mut regs = tape.registers();
            let mut out = vec![0.0; tape.n_outputs()];
            let t0 = Instant::now();
            for _ in 0..1000 {
                tape.eval_into(&x, &mut regs, &mut out);
            }
            let per = t0.elapsed() / 1000;
            (
                cas.len(),
                format!("{} instructions, {:?} per evaluation", tape.len(), per),
            )
        },
    ));

    // Show what the derived objects look like.
    let (mut cas, m) = setup(THREE_LINK, &["q1", "q2", "q3"]);
    let d = m.det(&mut cas).unwrap();
    let inv = m.inverse(&mut cas).unwrap();
    println!("three-link mass matrix M = {}", m.to_text(&cas));
    println!("det M = {}", cas.to_text(d));
    println!("(M^-1)[0][0] = {}", cas.to_text(inv.get(0, 0)));
    println!();
    println!(
        "{:<52} {:>12} {:>12}  detail",
        "benchmark", "best time", "arena nodes"
    );
    for r in reports {
        println!(
            "{:<52} {:>12} {:>12}  {}",
            r.name,
            format!("{:.2?}", r.best),
            r.nodes,
            r.detail
        );
    }
}
