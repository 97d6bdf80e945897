//! Printing a finished [`Program`] as Rust statements and expressions.
//!
//! Values used more than once (and sines and cosines, which share one
//! `sin_cos` call) are bound with `let`; everything else is written inline,
//! with only the parentheses that the order of evaluation needs.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use super::program::{children, Op, Program, V};
use crate::cas::Func;

/// How a program input is read.
#[derive(Clone)]
pub struct Source {
    /// The local it is bound to.
    pub name: Ident,
    /// The expression that reads it (`__x[2]`, `self.m`, `__t`).
    pub read: TokenStream,
}

/// Statements that compute a program's outputs, and the outputs.
pub struct Body {
    /// `let` statements.
    pub stmts: TokenStream,
    /// One expression per output.
    pub outputs: Vec<TokenStream>,
}

/// Operator precedence of a printed expression.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Add,
    Mul,
    Unary,
    Atom,
}

struct Printer<'p> {
    p: &'p Program,
    names: Vec<Option<TokenStream>>,
}

impl Printer<'_> {
    fn expr(&self, v: V) -> (TokenStream, Prec) {
        let i = v.index();
        if let Some(n) = &self.names[i] {
            return (n.clone(), Prec::Atom);
        }
        match *self.p.op_of(v) {
            Op::Const(b) => {
                let x = f64::from_bits(b);
                let lit = Literal::f64_unsuffixed(x.abs());
                if x < 0.0 {
                    (quote!(-#lit), Prec::Unary)
                } else {
                    (quote!(#lit), Prec::Atom)
                }
            }
            Op::Load(_) => unreachable!("inputs are bound"),
            Op::Add(a, b) => {
                let a = self.at(a, Prec::Add);
                let b = self.at(b, Prec::Mul);
                (quote!(#a + #b), Prec::Add)
            }
            Op::Sub(a, b) => {
                let a = self.at(a, Prec::Add);
                let b = self.at(b, Prec::Mul);
                (quote!(#a - #b), Prec::Add)
            }
            Op::Mul(a, b) => {
                let a = self.at(a, Prec::Mul);
                let b = self.at(b, Prec::Unary);
                (quote!(#a * #b), Prec::Mul)
            }
            Op::Div(a, b) => {
                let a = self.at(a, Prec::Mul);
                let b = self.at(b, Prec::Unary);
                (quote!(#a / #b), Prec::Mul)
            }
            Op::Neg(a) => {
                let a = self.at(a, Prec::Unary);
                (quote!(-#a), Prec::Unary)
            }
            Op::Sin(a) => self.method(a, "sin"),
            Op::Cos(a) => self.method(a, "cos"),
            Op::Sqrt(a) => self.method(a, "sqrt"),
            Op::Func(f, a) => self.method(
                a,
                match f {
                    Func::Exp => "exp",
                    Func::Log => "ln",
                    Func::Abs => "abs",
                    Func::Sin => "sin",
                    Func::Cos => "cos",
                    Func::Tan => "tan",
                    // Lowering rewrites these through sin and cos.
                    Func::Sec | Func::Csc | Func::Cot => unreachable!("lowered"),
                },
            ),
            Op::Powf(a, b) => {
                let a = self.at(a, Prec::Atom);
                let (b, _) = self.expr(b);
                (quote!(#a.powf(#b)), Prec::Atom)
            }
        }
    }

    fn method(&self, a: V, name: &str) -> (TokenStream, Prec) {
        let a = self.at(a, Prec::Atom);
        let m = Ident::new(name, Span::call_site());
        (quote!(#a.#m()), Prec::Atom)
    }

    /// `v` printed where at least `need` binds.
    fn at(&self, v: V, need: Prec) -> TokenStream {
        let (t, p) = self.expr(v);
        if p >= need {
            t
        } else {
            quote!((#t))
        }
    }
}

/// Prints `p`: `let` bindings for its inputs (from `sources`, by input
/// number) and shared values, named `<temp>0`, `<temp>1`, ….
pub fn body(p: &Program, sources: &[Source], temp: &str) -> Body {
    let ops = p.ops();
    let mut uses = vec![0usize; ops.len()];
    for op in ops {
        for c in children(op) {
            uses[c.index()] += 1;
        }
    }
    for &o in &p.outputs {
        uses[o.index()] += 1;
    }
    let index_of = |op: &Op| ops.iter().position(|o| o == op);
    let mut printer = Printer {
        p,
        names: vec![None; ops.len()],
    };
    let mut stmts = TokenStream::new();
    let mut next = 0usize;
    let mut fresh = || {
        let id = format_ident!("{}{}", temp, next);
        next += 1;
        id
    };
    for (i, op) in ops.iter().enumerate() {
        if printer.names[i].is_some() {
            continue;
        }
        match *op {
            Op::Const(_) => {}
            Op::Load(k) => {
                let s = &sources[k as usize];
                let (name, read) = (&s.name, &s.read);
                stmts.extend(quote!(let #name = #read;));
                printer.names[i] = Some(quote!(#name));
            }
            Op::Sin(a) | Op::Cos(a) => {
                let (sin, cos) = (index_of(&Op::Sin(a)), index_of(&Op::Cos(a)));
                if let (Some(si), Some(ci)) = (sin, cos) {
                    let (s, c) = (fresh(), fresh());
                    let arg = printer.at(a, Prec::Atom);
                    stmts.extend(quote!(let (#s, #c) = #arg.sin_cos();));
                    printer.names[si] = Some(quote!(#s));
                    printer.names[ci] = Some(quote!(#c));
                } else if uses[i] >= 2 {
                    let (e, _) = printer.expr(V::from_index(i));
                    let n = fresh();
                    stmts.extend(quote!(let #n = #e;));
                    printer.names[i] = Some(quote!(#n));
                }
            }
            _ if uses[i] >= 2 => {
                let (e, _) = printer.expr(V::from_index(i));
                let n = fresh();
                stmts.extend(quote!(let #n = #e;));
                printer.names[i] = Some(quote!(#n));
            }
            _ => {}
        }
    }
    let outputs = p.outputs.iter().map(|&o| printer.expr(o).0).collect();
    Body { stmts, outputs }
}
