//! Benchmark of the ODE solvers on stiff problems (not a timed test): Van
//! der Pol's equation in Hairer's scaling for ε = 1e-3 … 1e-6 and Robertson's
//! kinetics, RODAS4 against DOPRI5 at the same tolerances. Prints accepted
//! and rejected steps, right-hand-side evaluations, the error against a
//! tight RODAS4 run, and the wall time (best of up to five runs).
//!
//! Run with `cargo bench -p routh-engine --bench ode` (a few seconds; the
//! dev profile, `--profile dev`, optimises the engine too).

use std::time::{Duration, Instant};

use routh_runtime::nalgebra::DMatrix;
use routh_runtime::simulate::ode::{solve, Method, Options, Solution, SolveError, System};

/// `y1' = y2`, `y2' = ((1 − y1²) y2 − y1) / ε`, from (2, 0) to t = 2.
struct VanDerPol {
    eps: f64,
    analytic: bool,
}

impl System for VanDerPol {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), String> {
        dy[0] = y[1];
        dy[1] = ((1.0 - y[0] * y[0]) * y[1] - y[0]) / self.eps;
        Ok(())
    }
    fn jacobian(&mut self, _t: f64, y: &[f64], j: &mut DMatrix<f64>) -> Result<bool, String> {
        if !self.analytic {
            return Ok(false);
        }
        j[(0, 1)] = 1.0;
        j[(1, 0)] = (-2.0 * y[0] * y[1] - 1.0) / self.eps;
        j[(1, 1)] = (1.0 - y[0] * y[0]) / self.eps;
        Ok(true)
    }
}

/// Robertson's chemical kinetics from (1, 0, 0).
struct Robertson;

impl System for Robertson {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), String> {
        dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
        dy[2] = 3e7 * y[1] * y[1];
        dy[1] = -dy[0] - dy[2];
        Ok(())
    }
    fn jacobian(&mut self, _t: f64, y: &[f64], j: &mut DMatrix<f64>) -> Result<bool, String> {
        j[(0, 0)] = -0.04;
        j[(0, 1)] = 1e4 * y[2];
        j[(0, 2)] = 1e4 * y[1];
        j[(1, 0)] = 0.04;
        j[(1, 1)] = -1e4 * y[2] - 6e7 * y[1];
        j[(1, 2)] = -1e4 * y[1];
        j[(2, 1)] = 6e7 * y[1];
        Ok(true)
    }
}

/// The best wall time of up to five runs (one when a run takes over 0.2 s).
fn timed(
    mut run: impl FnMut() -> Result<Solution, SolveError>,
) -> (Result<Solution, SolveError>, Duration) {
    let mut best = Duration::MAX;
    let mut out;
    let mut runs = 0;
    loop {
        let start = Instant::now();
        out = run();
        let took = start.elapsed();
        best = best.min(took);
        runs += 1;
        if runs == 5 || took > Duration::from_millis(200) {
            return (out, best);
        }
    }
}

/// The largest relative error (component scale `max(|ref|, floor)`).
fn error(x: &[f64], reference: &[f64], floor: f64) -> f64 {
    x.iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs() / b.abs().max(floor))
        .fold(0.0, f64::max)
}

fn row(
    problem: &str,
    label: &str,
    tol: &str,
    result: &Result<Solution, SolveError>,
    time: Duration,
    reference: &[f64],
    floor: f64,
) {
    match result {
        Ok(sol) => {
            let s = sol.stats;
            println!(
                "{problem:<24} {label:<14} {tol:<14} {:>9} {:>7} {:>10} {:>10.2e} {:>10}",
                s.steps,
                s.rejected,
                s.rhs_evals,
                error(&sol.x[0], reference, floor),
                format!("{time:.2?}")
            );
        }
        Err(e) => println!("{problem:<24} {label:<14} {tol:<14} failed after {time:.2?}: {e}"),
    }
}

fn main() {
    println!(
        "{:<24} {:<14} {:<14} {:>9} {:>7} {:>10} {:>10} {:>10}",
        "problem", "method", "rtol = atol", "steps", "reject", "f evals", "rel error", "time"
    );
    let cap = |o: Options| Options {
        max_steps: 20_000_000,
        ..o
    };
    for eps in [1e-3, 1e-4, 1e-5, 1e-6] {
        let problem = format!("van der Pol ε = {eps:.0e}");
        let reference = solve(
            &mut VanDerPol {
                eps,
                analytic: true,
            },
            0.0,
            &[2.0, 0.0],
            &[2.0],
            &cap(Options {
                method: Method::Rodas4,
                rtol: 1e-12,
                atol: 1e-12,
                ..Options::default()
            }),
        )
        .expect("reference")
        .x[0]
            .clone();
        for tol in [1e-4, 1e-7] {
            for (label, method, analytic) in [
                ("Rodas4", Method::Rodas4, true),
                ("Rodas4 (FD J)", Method::Rodas4, false),
                ("Dopri5", Method::Dopri5, true),
            ] {
                if !analytic && tol != 1e-7 {
                    continue;
                }
                let o = cap(Options {
                    method,
                    rtol: tol,
                    atol: tol,
                    ..Options::default()
                });
                let (result, time) = timed(|| {
                    solve(
                        &mut VanDerPol { eps, analytic },
                        0.0,
                        &[2.0, 0.0],
                        &[2.0],
                        &o,
                    )
                });
                row(
                    &problem,
                    label,
                    &format!("{tol:.0e}"),
                    &result,
                    time,
                    &reference,
                    1e-3,
                );
            }
        }
    }
    for (t_end, methods) in [
        (40.0, &[Method::Rodas4, Method::Dopri5][..]),
        (1e11, &[Method::Rodas4][..]),
    ] {
        let problem = format!("Robertson to {t_end:e}");
        let reference = solve(
            &mut Robertson,
            0.0,
            &[1.0, 0.0, 0.0],
            &[t_end],
            &cap(Options {
                method: Method::Rodas4,
                rtol: 1e-11,
                atol: 1e-20,
                ..Options::default()
            }),
        )
        .expect("reference")
        .x[0]
            .clone();
        for (rtol, atol) in [(1e-6, 1e-12), (1e-8, 1e-14)] {
            for &method in methods {
                let o = cap(Options {
                    method,
                    rtol,
                    atol,
                    ..Options::default()
                });
                let (result, time) =
                    timed(|| solve(&mut Robertson, 0.0, &[1.0, 0.0, 0.0], &[t_end], &o));
                let label = format!("{method:?}");
                row(
                    &problem,
                    &label,
                    &format!("{rtol:.0e}, {atol:.0e}"),
                    &result,
                    time,
                    &reference,
                    0.0,
                );
            }
        }
    }
}
