//! Benchmark of `routh derive` on n-link chains in SE(2) (not a timed
//! test): for each physics and n = 2…N, the model that `routh new chain`
//! writes (unit links, frame on the middle link) is checked, reduced
//! and printed as `routh derive`'s text report, lowered to every program of generated
//! code (`routh codegen`, the derive), and loaded by the interpreter with
//! its functions of the motion and over shape space (what `routh simulate`,
//! `curvature` and `gait` start with; the shape metrics are lowered on
//! first use); prints the time of each and the exponent `k` of a fit
//! `t ≈ c nᵏ` over n ≥ 4.
//!
//! Run with `cargo bench -p routh-compiler --bench chains` (`-- 8` for
//! n up to 8; default 10; `-- com` for the frame at the centre of mass,
//! with the middle link's heading). `ROUTH_BENCH_RUNS` sets the runs per
//! point (best of, default 3). A point that fails (the CAS's size budget)
//! is printed as such, and the series stops there.

use std::time::{Duration, Instant};

use routh_compiler::codegen::Part;
use routh_compiler::compile::{compile, Goal, Options, Source};
use routh_compiler::model::chain::{Base, Chain, Physics};
use routh_compiler::Interpreted;

fn best(runs: usize, mut f: impl FnMut() -> bool) -> Option<Duration> {
    let mut b = Duration::MAX;
    for _ in 0..runs {
        let t = Instant::now();
        if !f() {
            return None;
        }
        b = b.min(t.elapsed());
    }
    Some(b)
}

fn main() {
    let max: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(10);
    let com = std::env::args().skip(1).any(|a| a == "com");
    let runs: usize = std::env::var("ROUTH_BENCH_RUNS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(3);
    let physics = [
        ("inertial", Physics::Inertial),
        ("rft", Physics::Rft),
        ("ellipse", Physics::Ellipse),
    ];
    print!("{:10}", "n");
    for (name, _) in &physics {
        print!(
            " {:>12} {:>12} {:>12}",
            format!("{name} report"),
            format!("{name} code"),
            format!("{name} interp")
        );
    }
    println!();
    let mut series: Vec<Vec<(f64, f64)>> = vec![Vec::new(); physics.len()];
    let mut interp_series: Vec<Vec<(f64, f64)>> = vec![Vec::new(); physics.len()];
    let mut stopped = vec![false; physics.len()];
    for n in 2..=max {
        print!("{n:10}");
        for (k, (_, ph)) in physics.iter().enumerate() {
            if stopped[k] {
                print!(" {:>12} {:>12} {:>12}", "-", "-", "-");
                continue;
            }
            let mut chain = Chain::new("chain", n, *ph);
            if com {
                chain.base = Base::CentreOfMass;
            }
            let text = chain.model().expect("a chain");
            let source = Source::Text {
                name: "chain.model",
                text: &text,
                dir: None,
            };
            let run = |goal| {
                compile(
                    source,
                    &Options {
                        goal,
                        ..Options::default()
                    },
                )
            };
            // What `routh derive` does for its text report: the reduction
            // unpresented, what the report adds, the presentation, the text.
            let report = best(runs, || {
                run(Goal::Interpret).ok().is_some_and(|c| {
                    let (model, mut red) = (c.model, c.reduction);
                    red.prepare_report(&model, false).is_ok()
                        && red.present().is_ok()
                        && !routh_compiler::mechanics::report::text(&model, &red).is_empty()
                })
            });
            let code = report.and_then(|_| best(runs, || run(Goal::Code).is_ok()));
            let interp = code.and_then(|_| {
                best(runs, || {
                    run(Goal::Interpret)
                        .ok()
                        .and_then(|c| Interpreted::from_compiled_owned(c).ok())
                        .is_some_and(|sys| sys.prepare(Part::Geometry).is_ok())
                })
            });
            let cell = |d: Option<Duration>| match d {
                Some(d) => format!("{:9.1} ms", d.as_secs_f64() * 1e3),
                None => "fails".to_string(),
            };
            print!(
                " {:>12} {:>12} {:>12}",
                cell(report),
                cell(code),
                cell(interp)
            );
            if let Some(d) = interp.filter(|_| n >= 4) {
                interp_series[k].push(((n as f64).ln(), d.as_secs_f64().ln()));
            }
            match report {
                Some(d) if n >= 4 => series[k].push(((n as f64).ln(), d.as_secs_f64().ln())),
                Some(_) => {}
                None => stopped[k] = true,
            }
        }
        println!();
    }
    print!("{:10}", "exponent");
    let exponent = |s: &[(f64, f64)]| fit(s).map_or("-".into(), |k| format!("{k:.1}"));
    for (s, i) in series.iter().zip(&interp_series) {
        print!(" {:>12} {:>12} {:>12}", exponent(s), "", exponent(i));
    }
    println!();
}

/// The slope of a least-squares line through `(ln n, ln t)`.
fn fit(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let m = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / m, sy / m);
    let num: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let den: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    Some(num / den)
}
