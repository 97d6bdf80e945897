//! Benchmark of `routh derive` on every bundled model (not a timed test):
//! parse and check the model file, derive every object of the reduction,
//! and render the text report. Prints the best of several runs per model,
//! with the phases split out, and the whole-process time of the release
//! binary (`routh derive MODEL > /dev/null`) where it has been built.
//!
//! Run with `cargo bench -p routh-compiler --bench derive` (`cargo build --release` first, for the process column).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use routh_compiler::mechanics::{reduce, report};
use routh_compiler::model::{load, BUNDLED as MODELS};

fn best(runs: usize, mut f: impl FnMut()) -> Duration {
    let mut b = Duration::MAX;
    for _ in 0..runs {
        let t = Instant::now();
        f();
        b = b.min(t.elapsed());
    }
    b
}

fn ms(d: Duration) -> String {
    format!("{:8.2} ms", d.as_secs_f64() * 1e3)
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let bin = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/release/routh");
    println!(
        "{:34} {:>11} {:>11} {:>11} {:>11}",
        "model", "check", "reduce", "report", "process"
    );
    // `cargo bench --bench derive -- NAME` keeps the models whose name
    // contains NAME.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let mut total = Duration::ZERO;
    for name in MODELS {
        if filter.as_deref().is_some_and(|f| !name.contains(f)) {
            continue;
        }
        let path = dir.join(format!("{name}.model"));
        let runs: usize = std::env::var("ROUTH_BENCH_RUNS")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(10);
        let t_check = best(runs, || {
            load(&path).expect("bundled models check");
        });
        let model = load(&path).expect("bundled models check");
        let t_reduce = best(runs, || {
            reduce(&model).expect("bundled models reduce");
        });
        let red = reduce(&model).expect("bundled models reduce");
        let t_report = best(runs, || {
            std::hint::black_box(report::text(&model, &red));
        });
        let process = process_time(&bin, &path);
        total += t_check + t_reduce + t_report;
        println!(
            "{name:34} {} {} {} {}",
            ms(t_check),
            ms(t_reduce),
            ms(t_report),
            process.map_or("        n/a".to_string(), ms)
        );
    }
    println!("{:34} {}", "all models (in process)", ms(total));
}

/// Whole-process time of the release binary, best of 5.
fn process_time(bin: &Path, model: &Path) -> Option<Duration> {
    if !bin.exists() {
        return None;
    }
    Some(best(5, || {
        let out = std::process::Command::new(bin)
            .arg("derive")
            .arg(model)
            .stdout(std::process::Stdio::null())
            .status()
            .expect("runs routh");
        assert!(out.success());
    }))
}
