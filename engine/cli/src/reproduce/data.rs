//! The numbers behind the reproduced figures and tables of Chapters 3–5:
//! every trajectory comes from a bundled model file, interpreted, driven as
//! the thesis drives it. Parameters the thesis does not give are chosen
//! here and stated with each result.

use std::path::{Path, PathBuf};

use nalgebra::DVector;

use routh_analysis::simulate::command::load;
use routh_analysis::simulate::{Method, Options, Simulation, Trajectory};
use routh_compiler::interpret::Interpreted;

/// Where the bundled model files are: `models/` under the current
/// directory when it has them, else the source tree's.
pub fn models_dir() -> PathBuf {
    let here = PathBuf::from("models");
    if here.join("beanie.model").is_file() {
        return here;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

/// A bundled model with `inputs` as its drives (`routh simulate --input`
/// syntax) and parameters set.
pub fn model(
    dir: &Path,
    name: &str,
    inputs: &[&str],
    params: &[(&str, f64)],
) -> Result<Interpreted, String> {
    let inputs: Vec<String> = inputs.iter().map(|s| s.to_string()).collect();
    let m = load(&dir.join(format!("{name}.model")), &inputs).map_err(|e| e.to_string())?;
    let mut sys = Interpreted::new(&m).map_err(|e| format!("{name}: {e}"))?;
    for (p, v) in params {
        sys.set_parameter(p, *v).map_err(|e| e.to_string())?;
    }
    Ok(sys)
}

/// Simulates from coordinates `q` and velocities `v` (zero inputs: every
/// drive has a law here).
pub fn simulate(
    sys: &Interpreted,
    q: &[f64],
    v: &[f64],
    t_end: f64,
    samples: usize,
    method: Method,
) -> Result<Trajectory, String> {
    let q = DVector::from_column_slice(q);
    let v = DVector::from_column_slice(v);
    Simulation::new(sys)
        .options(Options {
            method,
            rtol: 1e-9,
            atol: 1e-11,
            ..Options::default()
        })
        .t_end(t_end)
        .samples(samples)
        .run_from(&q, &v)
        .map_err(|e| e.to_string())
}

// ----- Chapter 3 ---------------------------------------------------------

/// One of the thesis's constraint cases (Table 3): the damped beanie and
/// the nonholonomic beanie whose constraints its damping stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Case {
    /// "A", "B" or "C".
    pub name: &'static str,
    /// The damped model.
    pub damped: &'static str,
    /// The constrained model.
    pub constrained: &'static str,
    /// The damping parameters that go to infinity.
    pub damping: &'static [&'static str],
    /// In words.
    pub what: &'static str,
    /// The initial group velocity `(x', y', θ')`: one the constraints
    /// allow, so that the case's constraint has work to do (from rest,
    /// Case C's constraint never acts).
    pub start: [f64; 3],
}

/// Cases A, B and C.
pub const CASES: [Case; 3] = [
    Case {
        name: "A",
        damped: "beanie_damped_a",
        constrained: "beanie_nh_a",
        damping: &["C_d", "C_b"],
        what: "no slip at the joint in either direction (purely kinematic)",
        start: [0.0, 0.0, 0.0],
    },
    Case {
        name: "B",
        damped: "beanie_damped_b",
        constrained: "chaplygin_beanie",
        damping: &["C_b"],
        what: "no sideways slip at the joint (the Chaplygin beanie)",
        start: [0.3, 0.0, 0.0],
    },
    Case {
        name: "C",
        damped: "beanie_damped_c",
        constrained: "beanie_nh_c",
        damping: &["C_d"],
        what: "no slip along the body axis",
        start: [0.0, 0.3, 0.0],
    },
];

/// The joint's forcing of Chapter 3: `φ(t) = 0.8 sin 2t`, so `φ'' =
/// −3.2 sin 2t` from `φ'(0) = 1.6`.
pub const CH3_FORCING: &str = "phi''=-3.2*sin(2*t)";
/// `φ'(0)` of [`CH3_FORCING`].
pub const CH3_PHI_RATE: f64 = 1.6;
/// The span of Chapter 3's runs.
pub const CH3_T_END: f64 = 10.0;

/// The damped and the constrained beanie of a case under the same forcing,
/// from the origin with the case's initial velocity and the joint rate
/// [`CH3_PHI_RATE`], with damping `C` (mass `m = 1`, so `m/C = 1/C`).
pub fn case_pair(
    dir: &Path,
    case: &Case,
    c: f64,
    samples: usize,
) -> Result<[Trajectory; 2], String> {
    let params: Vec<(&str, f64)> = case.damping.iter().map(|p| (*p, c)).collect();
    let damped = model(dir, case.damped, &[CH3_FORCING], &params)?;
    let constrained = model(dir, case.constrained, &[CH3_FORCING], &[])?;
    let q = [0.0; 4];
    let [xd, yd, td] = case.start;
    let v = [xd, yd, td, CH3_PHI_RATE];
    Ok([
        simulate(&damped, &q, &v, CH3_T_END, samples, Method::Rodas4)?,
        simulate(&constrained, &q, &v, CH3_T_END, samples, Method::Dopri5)?,
    ])
}

/// The largest distance between the joints `(x, y)` of two trajectories
/// sampled at the same times.
pub fn deviation(a: &Trajectory, b: &Trajectory) -> f64 {
    let (xa, ya) = (
        a.column("x").unwrap_or_default(),
        a.column("y").unwrap_or_default(),
    );
    let (xb, yb) = (
        b.column("x").unwrap_or_default(),
        b.column("y").unwrap_or_default(),
    );
    (0..xa.len().min(xb.len()))
        .map(|i| (xa[i] - xb[i]).hypot(ya[i] - yb[i]))
        .fold(0.0, f64::max)
}

/// One row of the convergence study.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Convergence {
    /// `m/C`.
    pub ratio: f64,
    /// [`deviation`] of the damped from the constrained trajectory.
    pub deviation: f64,
    /// Steps the stiff solver took.
    pub steps: usize,
}

/// The ratios `m/C` of the convergence study: 1 down to 1e-8.
pub const RATIOS: [f64; 9] = [1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8];

/// The convergence study of Proposition 3.1.1 for one case.
pub fn convergence(dir: &Path, case: &Case) -> Result<Vec<Convergence>, String> {
    RATIOS
        .iter()
        .map(|&ratio| {
            let [d, c] = case_pair(dir, case, 1.0 / ratio, 201)?;
            Ok(Convergence {
                ratio,
                deviation: deviation(&d, &c),
                steps: d.stats.steps,
            })
        })
        .collect()
}

/// The least-squares slope and intercept of `log10 y` against `log10 x`.
pub fn log_log_fit(points: &[(f64, f64)]) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.log10(), y.log10()))
        .collect();
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let sxy: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = pts.iter().map(|(x, _)| (x - mx) * (x - mx)).sum();
    let slope = sxy / sxx;
    (slope, my - slope * mx)
}

// ----- Chapter 4 ---------------------------------------------------------

/// The tractions of Chapter 4's car on ice.
pub const TRACTIONS: [f64; 3] = [0.5, 1.0, 2.0];

/// The car on ice steering to the heading `θ_d = 1` under the model's
/// law `φ = k_p (θ − θ_d) + k_d θ'` (tracked by its steering servo), at
/// rear-wheel speed 1, from rest at the origin heading along x.
pub fn car_on_ice(
    dir: &Path,
    traction: f64,
    t_end: f64,
    samples: usize,
) -> Result<Trajectory, String> {
    let car = model(dir, "car_on_ice", &[], &[("C_c", traction)])?;
    let q = [0.0; 5];
    let v = [1.0, 0.0, 0.0, 0.0, 1.0];
    simulate(&car, &q, &v, t_end, samples, Method::Dopri5)
}

// ----- Chapter 5 ---------------------------------------------------------

/// The gains of Chapter 5's heading control.
pub const GAINS: [f64; 3] = [0.5, 1.0, 2.0];

/// The Chaplygin beanie under `φ'' = kθ` from heading `θ₀ = 1` rolling at
/// unit speed with `θ'(0) = 0.3`.
pub fn heading_control(
    dir: &Path,
    k: f64,
    t_end: f64,
    samples: usize,
) -> Result<Trajectory, String> {
    let b = model(dir, "chaplygin_beanie_heading_control", &[], &[("k", k)])?;
    let th: f64 = 1.0;
    let q = [0.0, 0.0, th, 0.0];
    let v = [th.cos(), th.sin(), 0.3, 0.0];
    simulate(&b, &q, &v, t_end, samples, Method::Dopri5)
}

/// Eq. 271's check: `m Λ(0)` against the forward momentum `p₁² = (m ξ_x)²`
/// at the end of a run (`m = 1` by default).
pub fn forward_momentum_limit(traj: &Trajectory, m: f64) -> (f64, f64) {
    let lambda = traj.column("Lambda").unwrap_or_default();
    let n = traj.rows.len() - 1;
    let th = traj.column("theta").unwrap_or_default()[n];
    let xd = traj.column("x'").unwrap_or_default()[n];
    let yd = traj.column("y'").unwrap_or_default()[n];
    let xi_x = xd * th.cos() + yd * th.sin();
    (m * lambda[0], (m * xi_x).powi(2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damping_converges_to_the_constraint_at_first_order() {
        // Proposition 3.1.1: the damped beanie's trajectory approaches the
        // constrained one as m/C → 0; measured, the deviation is O(m/C).
        let dir = models_dir();
        for case in &CASES {
            let rows = convergence(&dir, case).unwrap();
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.ratio <= 1e-2)
                .map(|r| (r.ratio, r.deviation))
                .collect();
            let (slope, _) = log_log_fit(&pts);
            eprintln!("case {}: slope {slope:.3}, rows {rows:?}", case.name);
            assert!(
                (slope - 1.0).abs() < 0.1,
                "case {}: slope {slope}",
                case.name
            );
            let last = rows.last().unwrap();
            assert!(last.deviation < 1e-6, "case {}: {last:?}", case.name);
            // The stiff solver's work does not grow with C.
            assert!(last.steps < 3 * rows[2].steps.max(100), "{rows:?}");
        }
    }

    #[test]
    fn heading_control_conserves_lambda_and_reaches_its_limit() {
        let dir = models_dir();
        for k in GAINS {
            let t = heading_control(&dir, k, 200.0, 401).unwrap();
            let lambda = t.column("Lambda").unwrap();
            let drift = lambda
                .iter()
                .map(|l| (l - lambda[0]).abs())
                .fold(0.0, f64::max)
                / lambda[0];
            assert!(drift < 1e-7, "k = {k}: {drift:e}");
            let (predicted, reached) = forward_momentum_limit(&t, 1.0);
            eprintln!("k = {k}: m Lambda(0) = {predicted}, p1^2(200) = {reached}");
            assert!((predicted - reached).abs() < 1e-3 * predicted, "k = {k}");
        }
    }
}
