//! Evaluation to `f64`: a direct evaluator and a compiled flat [`Tape`].
//!
//! The tape is the engine's fast interpreter: the reachable part of the DAG
//! is laid out in arena order (children before parents), every shared node
//! becomes one instruction evaluated once, and evaluation is a single loop
//! over a register file with no allocation.

use rustc_hash::FxHashMap as HashMap;

use thiserror::Error;

use super::expr::{ExprId, Func, Node, Symbol};
use super::num;
use super::Cas;

/// What can go wrong in numeric evaluation.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EvalError {
    /// A symbol has no value.
    #[error("no value for symbol `{0}`")]
    Unbound(Symbol),
    /// The result is infinite or not a number (division by zero, log of a
    /// negative number, …).
    #[error("evaluation gives a non-finite value ({0})")]
    NonFinite(f64),
}

/// The value of the function `f` at `a`.
pub fn apply(f: Func, a: f64) -> f64 {
    match f {
        Func::Sin => a.sin(),
        Func::Cos => a.cos(),
        Func::Tan => a.tan(),
        Func::Sec => a.cos().recip(),
        Func::Csc => a.sin().recip(),
        Func::Cot => a.tan().recip(),
        Func::Exp => a.exp(),
        Func::Log => a.ln(),
        Func::Abs => a.abs(),
    }
}

fn pow_f64(b: f64, e: f64) -> f64 {
    if e.fract() == 0.0 && e.abs() < i32::MAX as f64 {
        b.powi(e as i32)
    } else if e == 0.5 {
        b.sqrt()
    } else {
        b.powf(e)
    }
}

impl Cas {
    /// Evaluates `e` with symbol values from `env`.
    pub fn eval(&self, e: ExprId, env: &dyn Fn(&Symbol) -> Option<f64>) -> Result<f64, EvalError> {
        let mut memo: HashMap<ExprId, f64> = HashMap::default();
        let v = self.eval_rec(e, env, &mut memo)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(EvalError::NonFinite(v))
        }
    }

    fn eval_rec(
        &self,
        e: ExprId,
        env: &dyn Fn(&Symbol) -> Option<f64>,
        memo: &mut HashMap<ExprId, f64>,
    ) -> Result<f64, EvalError> {
        if let Some(&v) = memo.get(&e) {
            return Ok(v);
        }
        let v = match self.node(e) {
            Node::Num(q) => num::to_f64(q),
            Node::Pi => std::f64::consts::PI,
            Node::Sym(s) => env(s).ok_or_else(|| EvalError::Unbound(s.clone()))?,
            Node::Add(xs) => {
                let mut acc = 0.0;
                for &x in xs.iter() {
                    acc += self.eval_rec(x, env, memo)?;
                }
                acc
            }
            Node::Mul(xs) => {
                let mut acc = 1.0;
                for &x in xs.iter() {
                    acc *= self.eval_rec(x, env, memo)?;
                }
                acc
            }
            Node::Pow(b, p) => {
                let (b, p) = (*b, *p);
                pow_f64(self.eval_rec(b, env, memo)?, self.eval_rec(p, env, memo)?)
            }
            Node::Func(f, a) => {
                let (f, a) = (*f, *a);
                apply(f, self.eval_rec(a, env, memo)?)
            }
        };
        memo.insert(e, v);
        Ok(v)
    }

    /// Compiles expressions into a [`Tape`] over the given input symbols.
    ///
    /// Every symbol the outputs use must be among `inputs`.
    pub fn compile(&self, outputs: &[ExprId], inputs: &[Symbol]) -> Result<Tape, EvalError> {
        // Reachable nodes, in arena (topological) order.
        let mut reach = vec![false; self.len()];
        let mut stack: Vec<ExprId> = outputs.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut reach[id.index()], true) {
                continue;
            }
            stack.extend(self.children(id));
        }
        let mut slot = vec![u32::MAX; self.len()];
        let mut ops = Vec::new();
        let mut args: Vec<u32> = Vec::new();
        for (i, &r) in reach.iter().enumerate() {
            if !r {
                continue;
            }
            let id = ExprId::from_index(i);
            let op = match self.node(id) {
                Node::Num(q) => Op::Const(num::to_f64(q)),
                Node::Pi => Op::Const(std::f64::consts::PI),
                Node::Sym(s) => match inputs.iter().position(|t| t == s) {
                    Some(k) => Op::Input(k as u32),
                    None => return Err(EvalError::Unbound(s.clone())),
                },
                Node::Add(xs) | Node::Mul(xs) => {
                    let start = args.len() as u32;
                    args.extend(xs.iter().map(|x| slot[x.index()]));
                    let len = xs.len() as u32;
                    if matches!(self.node(id), Node::Add(_)) {
                        Op::Add(start, len)
                    } else {
                        Op::Mul(start, len)
                    }
                }
                Node::Pow(b, p) => {
                    let bs = slot[b.index()];
                    match self.as_num(*p).map(num::to_f64) {
                        Some(x) if x.fract() == 0.0 && x.abs() < 1e9 => Op::Powi(bs, x as i32),
                        Some(0.5) => Op::Sqrt(bs),
                        _ => Op::Powf(bs, slot[p.index()]),
                    }
                }
                Node::Func(f, a) => Op::Func(*f, slot[a.index()]),
            };
            slot[i] = ops.len() as u32;
            ops.push(op);
        }
        let outputs = outputs.iter().map(|o| slot[o.index()]).collect();
        Ok(Tape {
            ops,
            args,
            outputs,
            n_inputs: inputs.len(),
            first: 0,
            consts: Vec::new(),
        })
    }
}

/// One instruction of a [`Tape`]; operands are register numbers.
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)] // each variant is the operation it names
pub enum Op {
    Const(f64),
    Input(u32),
    /// `Σ regs[args[start..start + len]]`.
    Add(u32, u32),
    /// `Π regs[args[start..start + len]]`.
    Mul(u32, u32),
    Powi(u32, i32),
    Sqrt(u32),
    Powf(u32, u32),
    Func(Func, u32),
    Add2(u32, u32),
    Sub(u32, u32),
    Mul2(u32, u32),
    Div(u32, u32),
    Neg(u32),
    /// `regs[s], regs[c] = sin, cos of regs[a]` (`(a, s, c)`; the other
    /// register's own instruction is a `Nop`).
    SinCos(u32, u32, u32),
    Nop,
    /// `a·b + c` (`(a, b, c)`).
    MulAdd(u32, u32, u32),
    /// `a·b − c`.
    MulSub(u32, u32, u32),
    /// `c − a·b`.
    SubMul(u32, u32, u32),
    /// `a·b + c·d`.
    Dot(u32, u32, u32, u32),
    /// `a·b − c·d`.
    Cross(u32, u32, u32, u32),
}

/// A compiled, allocation-free evaluator for a set of expressions.
#[derive(Clone, Debug)]
pub struct Tape {
    ops: Vec<Op>,
    args: Vec<u32>,
    outputs: Vec<u32>,
    n_inputs: usize,
    /// Register of the first instruction's result (instruction `i` writes
    /// register `first + i`); registers below hold the inputs and then
    /// `consts`. Zero for tapes of [`Cas::compile`], whose inputs and
    /// constants are instructions.
    first: usize,
    /// Constants held in registers `n_inputs..first`.
    consts: Vec<f64>,
}

impl Tape {
    /// A tape from instructions in register order (for code generation's
    /// straight-line programs).
    /// Registers: the inputs, then `consts`, then one per instruction.
    pub fn from_ops(ops: Vec<Op>, consts: Vec<f64>, outputs: Vec<u32>, n_inputs: usize) -> Tape {
        Tape {
            ops,
            args: Vec::new(),
            outputs,
            n_inputs,
            first: n_inputs + consts.len(),
            consts,
        }
    }

    /// Writes the constants into a register file (once; see
    /// [`Tape::eval_prepared`]).
    pub fn prepare(&self, regs: &mut [f64]) {
        regs[self.n_inputs..self.first].copy_from_slice(&self.consts);
    }

    /// The number of instructions (shared nodes count once).
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// Whether the tape has no instructions.
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// The number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    /// The number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// A register file of the right size, to reuse across calls.
    pub fn registers(&self) -> Vec<f64> {
        vec![0.0; self.register_count()]
    }

    /// The size of the register file.
    pub fn register_count(&self) -> usize {
        self.first + self.ops.len()
    }

    /// Evaluates the tape: `inputs` in the order given to [`Cas::compile`],
    /// results written to `out`; `regs` comes from [`Tape::registers`].
    ///
    /// # Panics
    ///
    /// If `inputs`, `regs` or `out` have the wrong length (a programming
    /// error, not a property of the data).
    pub fn eval_into(&self, inputs: &[f64], regs: &mut [f64], out: &mut [f64]) {
        assert_eq!(inputs.len(), self.n_inputs, "wrong number of tape inputs");
        if self.first > 0 {
            regs[..self.n_inputs].copy_from_slice(inputs);
            self.prepare(regs);
        }
        self.eval_prepared(inputs, regs, out);
    }

    /// Evaluates a tape whose register file already holds the inputs (in
    /// its first registers) and the constants ([`Tape::prepare`]): the
    /// allocation-free inner loop for repeated calls. `inputs` is read only
    /// by tapes of [`Cas::compile`].
    ///
    /// # Panics
    ///
    /// If `regs` or `out` have the wrong length.
    pub fn eval_prepared(&self, inputs: &[f64], regs: &mut [f64], out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.outputs.len(),
            "wrong number of tape outputs"
        );
        assert!(
            regs.len() >= self.first + self.ops.len(),
            "register file too small"
        );
        let first = self.first;
        for (i, op) in self.ops.iter().enumerate() {
            let v = match *op {
                Op::Const(c) => c,
                Op::Input(k) => inputs[k as usize],
                Op::Add(s, n) => self.args[s as usize..(s + n) as usize]
                    .iter()
                    .map(|&r| regs[r as usize])
                    .sum(),
                Op::Mul(s, n) => self.args[s as usize..(s + n) as usize]
                    .iter()
                    .map(|&r| regs[r as usize])
                    .product(),
                Op::Powi(b, n) => regs[b as usize].powi(n),
                Op::Sqrt(b) => regs[b as usize].sqrt(),
                Op::Powf(b, p) => regs[b as usize].powf(regs[p as usize]),
                Op::Func(f, a) => apply(f, regs[a as usize]),
                Op::Add2(a, b) => regs[a as usize] + regs[b as usize],
                Op::Sub(a, b) => regs[a as usize] - regs[b as usize],
                Op::Mul2(a, b) => regs[a as usize] * regs[b as usize],
                Op::Div(a, b) => regs[a as usize] / regs[b as usize],
                Op::Neg(a) => -regs[a as usize],
                Op::SinCos(a, s, c) => {
                    let (sn, cs) = regs[a as usize].sin_cos();
                    regs[s as usize] = sn;
                    regs[c as usize] = cs;
                    continue;
                }
                Op::Nop => continue,
                Op::MulAdd(a, b, c) => regs[a as usize] * regs[b as usize] + regs[c as usize],
                Op::MulSub(a, b, c) => regs[a as usize] * regs[b as usize] - regs[c as usize],
                Op::SubMul(a, b, c) => regs[c as usize] - regs[a as usize] * regs[b as usize],
                Op::Dot(a, b, c, d) => {
                    regs[a as usize] * regs[b as usize] + regs[c as usize] * regs[d as usize]
                }
                Op::Cross(a, b, c, d) => {
                    regs[a as usize] * regs[b as usize] - regs[c as usize] * regs[d as usize]
                }
            };
            regs[first + i] = v;
        }
        for (o, &r) in out.iter_mut().zip(&self.outputs) {
            *o = regs[r as usize];
        }
    }

    /// Evaluates the tape, allocating the registers and the result.
    pub fn eval(&self, inputs: &[f64]) -> Vec<f64> {
        let mut regs = self.registers();
        let mut out = vec![0.0; self.outputs.len()];
        self.eval_into(inputs, &mut regs, &mut out);
        out
    }
}
