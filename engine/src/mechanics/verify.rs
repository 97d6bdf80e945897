//! The reduction checked against the unreduced mechanics.
//!
//! The engine derives the Euler–Lagrange (or Lagrange–d'Alembert, with
//! multipliers) equations in the original coordinates,
//! `M(q) q̈ = ∂L/∂q − (∂²L/∂q̇∂q) q̇ − ∂R/∂q̇ + ωᵀλ (+ shape forces)`,
//! `ω q̈ + ω̇ q̇ = 0`, and at random states compares the group
//! accelerations they give (for prescribed shape accelerations) with those
//! of the reduced equations, `q̈_g = d/dt (T(g) ξ(p, r, ṙ))`. Purely
//! dissipative and kinematic models compare group velocities instead
//! (`∂R/∂q̇_g = 0`, `ω q̇ = 0`). For unconstrained, undamped models the
//! spatial momentum's rate `dJ/dt` along the unreduced flow is checked to
//! vanish (Noether).

// Index loops read like the formulas of the equations of motion.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};

use super::reduce::{copy_expr, Reduction};
use crate::cas::{Cas, ExprId, Matrix, Symbol};
use crate::model::Model;

/// The worst disagreement found.
#[derive(Debug, Clone, PartialEq)]
pub struct Verification {
    /// States compared.
    pub states: usize,
    /// Largest relative difference between reduced and unreduced.
    pub max_relative_error: f64,
    /// Largest `|dJ/dt|` relative to the momentum's scale, where checked.
    pub max_noether_rate: Option<f64>,
}

/// A small deterministic generator (splitmix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[-1, 1]`.
    fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

struct Env {
    values: Vec<(Symbol, f64)>,
}

impl Env {
    fn get(&self, s: &Symbol) -> Option<f64> {
        self.values.iter().find(|(k, _)| k == s).map(|(_, v)| *v)
    }

    fn set(&mut self, s: Symbol, v: f64) {
        match self.values.iter_mut().find(|(k, _)| *k == s) {
            Some(slot) => slot.1 = v,
            None => self.values.push((s, v)),
        }
    }
}

fn eval(cas: &Cas, e: ExprId, env: &Env) -> Result<f64, String> {
    cas.eval(e, &|s: &Symbol| env.get(s))
        .map_err(|err| format!("evaluating {}: {err:?}", cas.to_text(e)))
}

fn rddv_now(env: &Env, s: &Symbol) -> f64 {
    env.get(s).unwrap_or(0.0)
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale.max(a.abs()).max(b.abs()).max(1e-300)
}

/// Compares the reduction with the unreduced equations at `states` random
/// states (parameters at their defaults).
pub fn verify(
    model: &Model,
    red: &mut Reduction,
    states: usize,
    seed: u64,
) -> Result<Verification, String> {
    let cas = &mut red.cas;
    let coords = model.coordinates();
    let n = coords.len();
    let ng = model.group_coords.len();
    let nr = model.shape_coords.len();
    let q: Vec<Symbol> = coords.iter().map(|c| Symbol::new(c, 0)).collect();
    let qd: Vec<Symbol> = coords.iter().map(|c| Symbol::new(c, 1)).collect();
    let qd_e: Vec<ExprId> = qd.iter().map(|s| cas.symbol(s.clone())).collect();
    let lagrangian = model.lagrangian.map(|e| copy_expr(&model.cas, cas, e));
    let rayleigh = model.rayleigh.map(|e| copy_expr(&model.cas, cas, e));
    let forms: Vec<Vec<ExprId>> = model
        .constraints
        .iter()
        .map(|c| {
            c.form
                .iter()
                .map(|&w| copy_expr(&model.cas, cas, w))
                .collect()
        })
        .collect();
    let k = forms.len();
    let err = |e: crate::cas::CasError| e.to_string();

    // Unreduced: mass matrix, forces, constraint terms.
    let mass = match lagrangian {
        Some(l) => Some(Matrix::hessian(cas, l, &qd).map_err(err)?),
        None => None,
    };
    let mut force = Vec::new();
    if let Some(l) = lagrangian {
        for i in 0..n {
            let dl = cas.diff(l, &q[i]);
            let dv = cas.diff(l, &qd[i]);
            let mut t = vec![dl];
            for j in 0..n {
                let m = cas.diff(dv, &q[j]);
                let mq = cas.mul2(m, qd_e[j]);
                t.push(cas.neg(mq));
            }
            if let Some(r) = rayleigh {
                let dr = cas.diff(r, &qd[i]);
                t.push(cas.neg(dr));
            }
            force.push(cas.add(&t));
        }
    }
    // ω̇ q̇ per constraint.
    let mut wdot = Vec::new();
    for w in &forms {
        let mut t = Vec::new();
        for j in 0..n {
            for l in 0..n {
                let d = cas.diff(w[j], &q[l]);
                t.push(cas.mul(&[d, qd_e[l], qd_e[j]]));
            }
        }
        wdot.push(cas.add(&t));
    }
    // Viscous matrix for purely dissipative models.
    let visc = match (lagrangian, rayleigh) {
        (None, Some(r)) if k == 0 => Some(Matrix::hessian(cas, r, &qd).map_err(err)?),
        _ => None,
    };

    // Reduced: group velocity G = T(g) ξ and its time derivative.
    let gvel = red.group.reconstruct(cas, &red.xi_body);
    let momenta = red.momenta.clone();
    let has_momenta = !momenta.is_empty();
    let rdd = model.shape_symbols(2);
    let mut gacc = Vec::new();
    if has_momenta {
        for &gv in &gvel {
            let mut terms = Vec::new();
            for i in 0..ng {
                let d = cas.diff(gv, &q[i]);
                terms.push(cas.mul2(d, gvel[i]));
            }
            for (a, p) in momenta.iter().enumerate() {
                let d = cas.diff(gv, p);
                terms.push(cas.mul2(d, red.momentum_rhs[a]));
            }
            for j in 0..nr {
                let d = cas.diff(gv, &q[ng + j]);
                terms.push(cas.mul2(d, qd_e[ng + j]));
                let d2 = cas.diff(gv, &qd[ng + j]);
                let a = cas.symbol(rdd[j].clone());
                terms.push(cas.mul2(d2, a));
            }
            gacc.push(cas.add(&terms));
        }
    }
    // Noether: J and its rate.
    let noether = match (&red.spatial_momentum, rayleigh, k) {
        (Some(j), None, 0) => Some(j.clone()),
        _ => None,
    };

    let mut rng = Rng(seed);
    let mut env = Env { values: Vec::new() };
    for p in &model.params {
        env.set(Symbol::new(&p.name, 0), p.default);
    }
    let mut worst: f64 = 0.0;
    let mut worst_noether: Option<f64> = noether.as_ref().map(|_| 0.0);
    for _ in 0..states {
        for s in &q {
            env.set(s.clone(), rng.sym());
        }
        for j in 0..nr {
            env.set(qd[ng + j].clone(), rng.sym());
            env.set(rdd[j].clone(), rng.sym());
        }
        for p in &momenta {
            env.set(p.clone(), rng.sym());
        }
        for u in &red.equations.inputs {
            env.set(u.clone(), rng.sym());
        }
        env.set(Symbol::new("t", 0), rng.sym());
        // Group velocities from the reduced ξ.
        let gv: Vec<f64> = gvel
            .iter()
            .map(|&e| eval(cas, e, &env))
            .collect::<Result<_, _>>()?;
        for i in 0..ng {
            env.set(qd[i].clone(), gv[i]);
        }
        if !has_momenta {
            // Compare velocities: ∂R/∂q̇_g = 0 or ω q̇ = 0.
            let (a, b): (DMatrix<f64>, DVector<f64>) = if let Some(v) = &visc {
                let a = DMatrix::from_fn(ng, ng, |i, j| {
                    eval(cas, v.get(i, j), &env).unwrap_or(f64::NAN)
                });
                let b = DVector::from_fn(ng, |i, _| {
                    -(0..nr)
                        .map(|j| {
                            eval(cas, v.get(i, ng + j), &env).unwrap_or(f64::NAN)
                                * env.get(&qd[ng + j]).unwrap_or(0.0)
                        })
                        .sum::<f64>()
                });
                (a, b)
            } else {
                let a = DMatrix::from_fn(k, ng, |i, j| {
                    eval(cas, forms[i][j], &env).unwrap_or(f64::NAN)
                });
                let b = DVector::from_fn(k, |i, _| {
                    -(0..nr)
                        .map(|j| {
                            eval(cas, forms[i][ng + j], &env).unwrap_or(f64::NAN)
                                * env.get(&qd[ng + j]).unwrap_or(0.0)
                        })
                        .sum::<f64>()
                });
                (a, b)
            };
            let sol = a
                .clone()
                .lu()
                .solve(&b)
                .ok_or("the unreduced velocity equations are singular at a sample state")?;
            let scale = b.amax().max(1.0);
            for i in 0..ng {
                worst = worst.max(rel(sol[i], gv[i], scale));
            }
            continue;
        }
        let mass = mass.as_ref().expect("momenta come from a Lagrangian");
        // Shape accelerations the drives give (laws, inputs, torques).
        for (j, acc) in red.shape_accelerations.iter().enumerate() {
            if let Some(a) = acc {
                let v = eval(cas, *a, &env)?;
                env.set(rdd[j].clone(), v);
            }
        }
        // Unknowns: q̈_g (ng) and λ (k).
        let dim = ng + k;
        let mut a = DMatrix::<f64>::zeros(dim, dim);
        let mut b = DVector::<f64>::zeros(dim);
        let rddv: Vec<f64> = rdd.iter().map(|s| env.get(s).unwrap_or(0.0)).collect();
        for i in 0..ng {
            for j in 0..ng {
                a[(i, j)] = eval(cas, mass.get(i, j), &env)?;
            }
            let mut rhs = eval(cas, force[i], &env)?;
            for j in 0..nr {
                rhs -= eval(cas, mass.get(i, ng + j), &env)? * rddv[j];
            }
            for c in 0..k {
                // + ωᵀ λ on the right: move to the left as −ω.
                a[(i, ng + c)] = -eval(cas, forms[c][i], &env)?;
            }
            b[i] = rhs;
        }
        for c in 0..k {
            for j in 0..ng {
                a[(ng + c, j)] = eval(cas, forms[c][j], &env)?;
            }
            let mut rhs = -eval(cas, wdot[c], &env)?;
            for j in 0..nr {
                rhs -= eval(cas, forms[c][ng + j], &env)? * rddv[j];
            }
            b[ng + c] = rhs;
        }
        let sol = a
            .lu()
            .solve(&b)
            .ok_or("the unreduced equations are singular at a sample state")?;
        let scale = b.amax().max(1.0);
        for i in 0..ng {
            let reduced = eval(cas, gacc[i], &env)?;
            worst = worst.max(rel(sol[i], reduced, scale));
        }
        // Torque drives: the unreduced shape rows need exactly that torque.
        for (j, d) in model.drives.iter().enumerate() {
            if d.mode != crate::model::DriveMode::Torque {
                continue;
            }
            let row = ng + j;
            let mut lhs = 0.0;
            let mut size: f64 = 0.0;
            for c in 0..n {
                let acc = if c < ng {
                    sol[c]
                } else {
                    rddv_now(&env, &rdd[c - ng])
                };
                let t = eval(cas, mass.get(row, c), &env)? * acc;
                size = size.max(t.abs());
                lhs += t;
            }
            let f = eval(cas, force[row], &env)?;
            let tau = match red
                .equations
                .inputs
                .iter()
                .find(|u| *u.name == format!("tau_{}", d.coordinate))
            {
                Some(u) => env.get(u).unwrap_or(0.0),
                None => match d.law {
                    Some(law) => {
                        let l = copy_expr(&model.cas, cas, law);
                        eval(cas, l, &env)?
                    }
                    None => 0.0,
                },
            };
            worst = worst.max(rel(lhs - f, tau, size.max(f.abs())));
        }
        if let (Some(j), Some(wn)) = (&noether, worst_noether.as_mut()) {
            // dJ/dt = ∂J/∂q q̇ + ∂J/∂q̇ q̈ with the unreduced q̈.
            for &ja in j {
                let mut rate = 0.0;
                let mut size: f64 = eval(cas, ja, &env)?.abs();
                for i in 0..n {
                    let dq = cas.diff(ja, &q[i]);
                    let dv = cas.diff(ja, &qd[i]);
                    let acc = if i < ng { sol[i] } else { rddv[i - ng] };
                    let t1 = eval(cas, dq, &env)? * env.get(&qd[i]).unwrap_or(0.0);
                    let t2 = eval(cas, dv, &env)? * acc;
                    size = size.max(t1.abs()).max(t2.abs());
                    rate += t1 + t2;
                }
                *wn = wn.max(rate.abs() / size.max(1.0));
            }
        }
    }
    Ok(Verification {
        states,
        max_relative_error: worst,
        max_noether_rate: worst_noether,
    })
}
