//! The generated code's values at pseudo-random points, as JSON, for the
//! Python bindings' tests (`python/tests`): for every bundled model, the
//! right-hand side at states and inputs, and each connection and its
//! curvature at shapes.
//!
//! `cargo run -p generated --example values -- [SEED] [POINTS]` (default
//! seed 1, 4 points per model). Numbers print in full precision (Rust's
//! shortest round-trip form), so the reader compares them exactly.

use generated::{for_each_model, Connection, Reduced};
use routh::{Matrix, Vector};

/// A deterministic generator in [-1, 1) (a 64-bit LCG's top bits).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    fn vector<V: Vector>(&mut self, n: usize) -> V {
        let mut v = V::zeros(n);
        for i in 0..n {
            v[i] = self.next();
        }
        v
    }
}

fn list(xs: impl IntoIterator<Item = f64>) -> String {
    let items: Vec<String> = xs.into_iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

fn vector<V: Vector>(v: &V) -> String {
    list((0..v.len()).map(|i| v[i]))
}

fn matrix<M: Matrix>(m: &M) -> String {
    let (r, c) = m.shape();
    let rows: Vec<String> = (0..r).map(|i| list((0..c).map(|j| m[(i, j)]))).collect();
    format!("[{}]", rows.join(", "))
}

fn model<M: Reduced + Default>(name: &str, rng: &mut Lcg, points: usize) -> String {
    let m = M::default();
    let info = m.info();
    let shape_dim = info.coordinates.len() - info.group_dim;
    let mut rhs = Vec::new();
    for _ in 0..points {
        let t = rng.next();
        let x: M::State = rng.vector(info.state.len());
        let u: M::Input = rng.vector(info.inputs.len());
        let f = m.rhs(t, &x, &u);
        rhs.push(format!(
            "{{\"t\": {t:?}, \"x\": {}, \"u\": {}, \"f\": {}}}",
            vector(&x),
            vector(&u),
            vector(&f)
        ));
    }
    let mut connections = Vec::new();
    for which in Connection::ALL {
        let mut at = Vec::new();
        for _ in 0..points {
            let r: M::Shape = rng.vector(shape_dim);
            let a = match which {
                Connection::Mechanical => m.mechanical_connection(&r),
                Connection::Stokes => m.stokes_connection(&r),
                Connection::Nonholonomic => m.nonholonomic_connection(&r),
            };
            let Some(a) = a else { break };
            let mut curvature = Vec::new();
            for i in 0..shape_dim {
                for j in i + 1..shape_dim {
                    if let Some(da) = m.curvature(which, &r, i, j) {
                        curvature.push(format!("[{i}, {j}, {}]", vector(&da)));
                    }
                }
            }
            at.push(format!(
                "{{\"r\": {}, \"A\": {}, \"DA\": [{}]}}",
                vector(&r),
                matrix(&a),
                curvature.join(", ")
            ));
        }
        if !at.is_empty() {
            connections.push(format!("\"{}\": [{}]", which.name(), at.join(", ")));
        }
    }
    format!(
        "\"{name}\": {{\"rhs\": [{}], \"connections\": {{{}}}}}",
        rhs.join(", "),
        connections.join(", ")
    )
}

fn main() {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let points: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(4);
    let mut rng = Lcg(seed);
    let mut models = Vec::new();
    macro_rules! each {
        ($t:ty, $name:expr) => {
            models.push(model::<$t>($name, &mut rng, points));
        };
    }
    for_each_model!(each);
    println!("{{{}}}", models.join(",\n "));
}
