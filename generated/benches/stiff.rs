//! The stiff regime of thesis Chapter 3 (not a timed test): the damped
//! beanie, Case A, with the damping `C = C_d = C_b` growing until `m/C`
//! reaches 1e-8, under the same sinusoidal joint rate `φ' = cos 2t` for ten
//! time units. RODAS4 with the generated Jacobian against DOPRI5 at the
//! same tolerances: steps, right-hand-side evaluations and time. DOPRI5's
//! steps grow like `C` (its stability region bounds `h·C/m`); it is given
//! up after 20 million attempts.
//!
//! Run with `cargo bench -p generated --bench stiff`.

use std::time::Instant;

use generated::BeanieDampedA;
use routh::nalgebra::SVector;
use routh::simulate::{Method, Options, SimError, Simulation};

fn run(c: f64, method: Method) -> (Result<(usize, usize), SimError>, f64) {
    let b = BeanieDampedA {
        C_d: c,
        C_b: c,
        ..Default::default()
    };
    let start = Instant::now();
    let r = Simulation::new(&b)
        .input(|t| SVector::from([(2.0 * t).cos()]))
        .options(Options {
            method,
            rtol: 1e-6,
            atol: 1e-9,
            max_steps: 20_000_000,
            ..Default::default()
        })
        .t_end(10.0)
        .run_from(&SVector::zeros(), &SVector::zeros())
        .map(|t| (t.stats.steps, t.stats.rhs_evals));
    (r, start.elapsed().as_secs_f64() * 1e3)
}

fn main() {
    println!("damped beanie (Case A), m = 1, phi' = cos 2t, t in [0, 10], rtol 1e-6, atol 1e-9");
    println!(
        "{:>8} | {:>8} {:>10} {:>10} | {:>10} {:>10} {:>10}",
        "m/C", "RODAS4", "rhs", "ms", "DOPRI5", "rhs", "ms"
    );
    for k in 0..=8 {
        let c = 10f64.powi(k);
        let (stiff, ts) = run(c, Method::Rodas4);
        let (stiff_steps, stiff_rhs) = stiff.expect("RODAS4 integrates every C");
        let explicit = if k <= 6 {
            let (r, te) = run(c, Method::Dopri5);
            match r {
                Ok((s, f)) => format!("{s:>10} {f:>10} {te:>10.1}"),
                Err(e) => format!("gave up ({e}) after {te:.0} ms"),
            }
        } else {
            format!("(skipped: about {:.0e} steps)", 4.5e6 * 10f64.powi(k - 6))
        };
        println!(
            "{:>8.0e} | {stiff_steps:>8} {stiff_rhs:>10} {ts:>10.2} | {explicit}",
            1.0 / c
        );
    }
}
