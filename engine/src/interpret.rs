//! A model file loaded at run time, evaluated by the engine's numeric tape:
//! the same [`Reduced`] interface as generated code, without compiling.
//!
//! Each function is the straight-line program code generation prints,
//! interpreted by a [`Tape`]. The trait's methods return dynamically sized
//! nalgebra vectors (one allocation each); the `*_into` methods with a
//! [`Scratch`] are allocation-free.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{DMatrix, DVector};

use crate::cas::Tape;
use crate::codegen::{generate, CodegenError, Options};
use crate::mechanics::reduce_unpresented;
use crate::model::Model;
use crate::reduced::{Connection, Info, Reduced};

/// Why a model cannot be interpreted.
#[derive(Debug, thiserror::Error)]
pub enum InterpretError {
    /// The model file does not check (the rendered diagnostics).
    #[error("{0}")]
    Model(String),
    /// The reduction or lowering failed.
    #[error(transparent)]
    Codegen(#[from] CodegenError),
    /// `set_parameter` with a name the model does not declare.
    #[error("model `{model}` has no parameter `{name}` (its parameters: {known})")]
    UnknownParameter {
        /// The model.
        model: String,
        /// The name asked for.
        name: String,
        /// The model's parameters.
        known: String,
    },
}

/// One function: its tape, and how many inputs precede the parameters.
#[derive(Clone, Debug)]
struct Function {
    tape: Tape,
    args: usize,
}

/// Reusable buffers for the allocation-free `*_into` methods.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    inputs: Vec<f64>,
    regs: Vec<f64>,
    /// The [`Interpreted::stamp`] the right-hand side's registers were
    /// prepared for (constants and parameters in place).
    prepared: Option<u64>,
}

/// Stamps of parameter sets: a new one at every change.
static STAMPS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn stamp() -> u64 {
    STAMPS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// A reduced model interpreted from its model file.
#[derive(Clone, Debug)]
pub struct Interpreted {
    info: Info,
    params: Vec<f64>,
    group_dim: usize,
    shape_dim: usize,
    functions: BTreeMap<String, Function>,
    /// The right-hand side, kept apart for the fast path.
    rhs: Function,
    jacobian_entries: Vec<(usize, usize)>,
    /// Identifies the current parameter values (see [`Scratch`]).
    stamp: u64,
}

impl Interpreted {
    /// Loads, checks and reduces a model file.
    pub fn load(path: impl AsRef<Path>) -> Result<Interpreted, InterpretError> {
        let model = crate::model::load(path).map_err(|d| InterpretError::Model(d.to_string()))?;
        Interpreted::new(&model)
    }

    /// Interprets a checked model (parameters at their defaults).
    pub fn new(model: &Model) -> Result<Interpreted, InterpretError> {
        let red = reduce_unpresented(model).map_err(CodegenError::from)?;
        let g = generate(model, &red, &Options::new("Interpreted"))?;
        let np = model.params.len();
        let eq = &red.equations;
        let (ns, nu, nq) = (eq.state.len(), eq.inputs.len(), model.coordinates().len());
        let m = model.shape_coords.len();
        let mut functions = BTreeMap::new();
        for (key, p) in &g.programs {
            let args = if [
                "energy",
                "spatial_momentum",
                "constraint_residuals",
                "state_from",
            ]
            .contains(&key.as_str())
            {
                2 * nq
            } else if key.starts_with("curvature")
                || key.ends_with("_connection")
                || key == "locked_inertia"
            {
                m
            } else {
                1 + ns + nu
            };
            functions.insert(
                key.clone(),
                Function {
                    tape: p.to_tape(args + np),
                    args,
                },
            );
        }
        let info = Info {
            name: model.name.clone(),
            group: model.group.name(),
            case: red.case.name().to_string(),
            coordinates: model.coordinates(),
            group_dim: red.group.dim(),
            state: eq.state.iter().map(|s| s.to_string()).collect(),
            inputs: eq.inputs.iter().map(|s| s.to_string()).collect(),
            parameters: model
                .params
                .iter()
                .map(|p| (p.name.clone(), p.default))
                .collect(),
            outputs: model.outputs.iter().map(|o| o.name.clone()).collect(),
            constraints: model.constraints.len(),
        };
        let rhs = functions
            .get("rhs")
            .cloned()
            .expect("every model has a right-hand side");
        Ok(Interpreted {
            params: model.params.iter().map(|p| p.default).collect(),
            info,
            group_dim: red.group.dim(),
            shape_dim: m,
            functions,
            rhs,
            jacobian_entries: g.jacobian_entries,
            stamp: stamp(),
        })
    }

    /// Sets a parameter.
    pub fn set_parameter(&mut self, name: &str, value: f64) -> Result<(), InterpretError> {
        match self.info.parameters.iter().position(|(n, _)| n == name) {
            Some(i) => {
                self.params[i] = value;
                self.stamp = stamp();
                Ok(())
            }
            None => Err(InterpretError::UnknownParameter {
                model: self.info.name.clone(),
                name: name.to_string(),
                known: self
                    .info
                    .parameters
                    .iter()
                    .map(|(n, _)| n.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
        }
    }

    /// The parameters' current values, in declared order.
    pub fn parameters(&self) -> &[f64] {
        &self.params
    }

    /// Runs function `key` on `parts` (concatenated, then the parameters).
    fn call_into(&self, key: &str, parts: &[&[f64]], s: &mut Scratch, out: &mut [f64]) -> bool {
        let Some(f) = self.functions.get(key) else {
            return false;
        };
        s.inputs.clear();
        for p in parts {
            s.inputs.extend_from_slice(p);
        }
        debug_assert_eq!(s.inputs.len(), f.args, "arguments of `{key}`");
        s.inputs.extend_from_slice(&self.params);
        s.regs.resize(f.tape.register_count(), 0.0);
        s.prepared = None;
        f.tape.eval_into(&s.inputs, &mut s.regs, out);
        true
    }

    fn call(&self, key: &str, parts: &[&[f64]], n: usize) -> Option<Vec<f64>> {
        let mut out = vec![0.0; n];
        let mut s = Scratch::default();
        self.call_into(key, parts, &mut s, &mut out).then_some(out)
    }

    /// The right-hand side into `out`, without allocating (once `scratch`
    /// has grown).
    ///
    /// # Panics
    ///
    /// If `x`, `u` or `out` have the wrong length.
    pub fn rhs_into(&self, t: f64, x: &[f64], u: &[f64], scratch: &mut Scratch, out: &mut [f64]) {
        let f = &self.rhs;
        let (ns, nu) = (self.info.state.len(), self.info.inputs.len());
        assert_eq!(x.len(), ns, "state length");
        assert_eq!(u.len(), nu, "input length");
        if scratch.prepared != Some(self.stamp) {
            scratch.regs = f.tape.registers();
            f.tape.prepare(&mut scratch.regs);
            scratch.regs[f.args..f.args + self.params.len()].copy_from_slice(&self.params);
            scratch.prepared = Some(self.stamp);
        }
        let regs = &mut scratch.regs;
        regs[0] = t;
        regs[1..1 + ns].copy_from_slice(x);
        regs[1 + ns..1 + ns + nu].copy_from_slice(u);
        f.tape.eval_prepared(&[], regs, out);
    }

    fn shape_matrix(&self, key: &str, r: &DVector<f64>, rows: usize) -> Option<DMatrix<f64>> {
        let cols = self.shape_dim;
        let v = self.call(key, &[r.as_slice()], rows * cols)?;
        Some(DMatrix::from_row_slice(rows, cols, &v))
    }
}

impl Reduced for Interpreted {
    type State = DVector<f64>;
    type Input = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    type Coords = DVector<f64>;
    type Algebra = DVector<f64>;
    type Shape = DVector<f64>;
    type Connection = DMatrix<f64>;
    type Inertia = DMatrix<f64>;
    type Outputs = DVector<f64>;
    type Residuals = DVector<f64>;

    fn info(&self) -> Info {
        let mut info = self.info.clone();
        for ((_, d), &v) in info.parameters.iter_mut().zip(&self.params) {
            *d = v;
        }
        info
    }

    fn rhs(&self, t: f64, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        let v = self
            .call("rhs", &[&[t], x.as_slice(), u.as_slice()], x.len())
            .expect("every model has a right-hand side");
        DVector::from_vec(v)
    }

    fn jacobian(&self, t: f64, x: &DVector<f64>, u: &DVector<f64>) -> DMatrix<f64> {
        let n = x.len();
        let v = self
            .call(
                "jacobian",
                &[&[t], x.as_slice(), u.as_slice()],
                self.jacobian_entries.len(),
            )
            .expect("every model has a Jacobian");
        let mut j = DMatrix::zeros(n, n);
        for (&(r, c), &e) in self.jacobian_entries.iter().zip(&v) {
            j[(r, c)] = e;
        }
        j
    }

    fn body_velocity(&self, t: f64, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        let v = self
            .call(
                "body_velocity",
                &[&[t], x.as_slice(), u.as_slice()],
                self.group_dim,
            )
            .expect("every model has a body velocity");
        DVector::from_vec(v)
    }

    fn coordinates(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_iterator(
            self.info.coordinates.len(),
            self.info.coordinates.iter().map(|c| {
                let i = self
                    .info
                    .state
                    .iter()
                    .position(|s| s == c)
                    .expect("every coordinate is in the state");
                x[i]
            }),
        )
    }

    fn velocities(&self, t: f64, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        let n = self.info.coordinates.len();
        let v = self
            .call("velocities", &[&[t], x.as_slice(), u.as_slice()], n)
            .expect("every model has velocities");
        DVector::from_vec(v)
    }

    fn state_from(&self, q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let n = self.info.state.len();
        let s = self
            .call("state_from", &[q.as_slice(), v.as_slice()], n)
            .expect("every model has a state map");
        DVector::from_vec(s)
    }

    fn locked_inertia(&self, r: &DVector<f64>) -> Option<DMatrix<f64>> {
        let n = self.group_dim;
        let v = self.call("locked_inertia", &[r.as_slice()], n * n)?;
        Some(DMatrix::from_row_slice(n, n, &v))
    }

    fn mechanical_connection(&self, r: &DVector<f64>) -> Option<DMatrix<f64>> {
        self.shape_matrix("mechanical_connection", r, self.group_dim)
    }

    fn stokes_connection(&self, r: &DVector<f64>) -> Option<DMatrix<f64>> {
        self.shape_matrix("stokes_connection", r, self.group_dim)
    }

    fn nonholonomic_connection(&self, r: &DVector<f64>) -> Option<DMatrix<f64>> {
        self.shape_matrix("nonholonomic_connection", r, self.group_dim)
    }

    fn curvature(
        &self,
        which: Connection,
        r: &DVector<f64>,
        i: usize,
        j: usize,
    ) -> Option<DVector<f64>> {
        let n = self.group_dim;
        let any = format!("curvature {} ", which.name());
        if !self.functions.keys().any(|k| k.starts_with(&any)) {
            return None;
        }
        if i == j && i < self.shape_dim {
            return Some(DVector::zeros(n));
        }
        let (a, b, sign) = if i < j { (i, j, 1.0) } else { (j, i, -1.0) };
        let v = self.call(&format!("{any}{a} {b}"), &[r.as_slice()], n)?;
        Some(DVector::from_vec(v) * sign)
    }

    fn energy(&self, q: &DVector<f64>, v: &DVector<f64>) -> Option<f64> {
        self.call("energy", &[q.as_slice(), v.as_slice()], 1)
            .map(|e| e[0])
    }

    fn spatial_momentum(&self, q: &DVector<f64>, v: &DVector<f64>) -> Option<DVector<f64>> {
        self.call(
            "spatial_momentum",
            &[q.as_slice(), v.as_slice()],
            self.group_dim,
        )
        .map(DVector::from_vec)
    }

    fn constraint_residuals(&self, q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let k = self.info.constraints;
        DVector::from_vec(
            self.call("constraint_residuals", &[q.as_slice(), v.as_slice()], k)
                .expect("every model has constraint residuals"),
        )
    }

    fn outputs(&self, t: f64, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        let n = self.info.outputs.len();
        DVector::from_vec(
            self.call("outputs", &[&[t], x.as_slice(), u.as_slice()], n)
                .expect("every model has outputs"),
        )
    }
}
