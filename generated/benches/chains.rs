//! Right-hand sides of ten-link chains in SE(2), one per physics, through
//! `#[derive(Reduced)]` and through the interpreter's tape: the scale
//! targets of generated code (≤ 2 µs per call at ten links) and of the tape
//! (within 5× of generated code).
//!
//! The model files in `benches/chains/` are what `routh new chain --links
//! 10 --physics P --name chain10_P` writes (a test in `tests/it/chains.rs`
//! keeps them so). `cargo bench -p generated --bench chains` prints each
//! right-hand side's operation count, then divan's timings (ns per call).

#![allow(non_snake_case)]

use std::path::PathBuf;

use divan::{black_box, Bencher};
use routh::interpret::Scratch;
use routh::{Interpreted, Reduced, Vector};

/// Free-floating unit rods (mechanical connection).
#[derive(routh::Reduced, Clone, Copy, Debug)]
#[model = "benches/chains/chain10_inertial.model"]
#[reduced(default)]
struct Inertial {
    L_1: f64,
    L_2: f64,
    L_3: f64,
    L_4: f64,
    L_5: f64,
    L_6: f64,
    L_7: f64,
    L_8: f64,
    L_9: f64,
    L_10: f64,
    rho: f64,
}

/// Resistive-force links (Stokes connection).
#[derive(routh::Reduced, Clone, Copy, Debug)]
#[model = "benches/chains/chain10_rft.model"]
#[reduced(default)]
struct Rft {
    L_1: f64,
    L_2: f64,
    L_3: f64,
    L_4: f64,
    L_5: f64,
    L_6: f64,
    L_7: f64,
    L_8: f64,
    L_9: f64,
    L_10: f64,
    c: f64,
    k: f64,
}

/// Ideal-fluid ellipses with added mass (mechanical connection).
#[derive(routh::Reduced, Clone, Copy, Debug)]
#[model = "benches/chains/chain10_ellipse.model"]
#[reduced(default)]
struct Ellipse {
    L_1: f64,
    L_2: f64,
    L_3: f64,
    L_4: f64,
    L_5: f64,
    L_6: f64,
    L_7: f64,
    L_8: f64,
    L_9: f64,
    L_10: f64,
    aspect: f64,
    rho: f64,
    rho_f: f64,
}

fn main() {
    println!("{:20} {:>8}", "model", "rhs ops");
    println!("{:20} {:>8}", "chain10_inertial", Inertial::RHS_OPS);
    println!("{:20} {:>8}", "chain10_rft", Rft::RHS_OPS);
    println!("{:20} {:>8}", "chain10_ellipse", Ellipse::RHS_OPS);
    println!();
    divan::main();
}

/// A state and input with entries in [-0.6, 0.6]: joint angles where no
/// chain folds onto itself.
fn point(len: usize, salt: u64) -> Vec<f64> {
    (0..len)
        .map(|i| {
            let z = (i as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ salt;
            ((z >> 11) as f64 / (1u64 << 53) as f64) * 1.2 - 0.6
        })
        .collect()
}

fn vector<V: Vector>(xs: &[f64]) -> V {
    let mut v = V::zeros(xs.len());
    v.as_mut_slice().copy_from_slice(xs);
    v
}

fn model_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("benches/chains/{name}.model"))
}

fn bench_generated<M: Reduced + Default>(b: Bencher<'_, '_>) {
    let m = M::default();
    let info = m.info();
    let x: M::State = vector(&point(info.state.len(), 1));
    let u: M::Input = vector(&point(info.inputs.len(), 2));
    b.bench_local(|| black_box(&m).rhs(black_box(0.25), black_box(&x), black_box(&u)));
}

fn bench_tape(b: Bencher<'_, '_>, name: &str) {
    let m = Interpreted::load(model_path(name)).expect("the chains interpret");
    let info = m.info();
    let x = point(info.state.len(), 1);
    let u = point(info.inputs.len(), 2);
    let mut out = vec![0.0; x.len()];
    let mut scratch = Scratch::default();
    m.rhs_into(0.25, &x, &u, &mut scratch, &mut out);
    b.bench_local(|| {
        black_box(&m).rhs_into(
            black_box(0.25),
            black_box(&x),
            black_box(&u),
            &mut scratch,
            &mut out,
        );
        black_box(&out);
    });
}

/// Generated code (`#[derive(Reduced)]`).
mod generated_code {
    use super::*;

    #[divan::bench]
    fn chain10_inertial(b: Bencher<'_, '_>) {
        bench_generated::<Inertial>(b);
    }

    #[divan::bench]
    fn chain10_rft(b: Bencher<'_, '_>) {
        bench_generated::<Rft>(b);
    }

    #[divan::bench]
    fn chain10_ellipse(b: Bencher<'_, '_>) {
        bench_generated::<Ellipse>(b);
    }
}

/// The interpreted tape ([`Interpreted::rhs_into`]).
mod tape {
    use super::*;

    #[divan::bench]
    fn chain10_inertial(b: Bencher<'_, '_>) {
        bench_tape(b, "chain10_inertial");
    }

    #[divan::bench]
    fn chain10_rft(b: Bencher<'_, '_>) {
        bench_tape(b, "chain10_rft");
    }

    #[divan::bench]
    fn chain10_ellipse(b: Bencher<'_, '_>) {
        bench_tape(b, "chain10_ellipse");
    }
}
