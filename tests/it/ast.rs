//! Random expressions for property tests, as a small AST that can be built
//! into a workspace directly or printed as source.

use proptest::prelude::*;
use routh::cas::{Cas, ExprId, Func};

/// The proptest seed: fixed, so CI runs are reproducible, unless
/// `ROUTH_PROPTEST_SEED` asks for another one (to explore locally).
pub fn seed() -> proptest::test_runner::RngSeed {
    let s = std::env::var("ROUTH_PROPTEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok());
    proptest::test_runner::RngSeed::Fixed(s.unwrap_or(0x5eed_2026))
}

pub const SYMS: [&str; 4] = ["x", "y", "z", "a"];

#[derive(Clone, Debug)]
pub enum Ast {
    Sym(usize),
    Int(i64),
    Rat(i64, i64),
    Add(Box<Ast>, Box<Ast>),
    Sub(Box<Ast>, Box<Ast>),
    Mul(Box<Ast>, Box<Ast>),
    Div(Box<Ast>, Box<Ast>),
    Pow(Box<Ast>, i32),
    Sin(Box<Ast>),
    Cos(Box<Ast>),
    Tan(Box<Ast>),
}

/// An angle: an integer combination of symbols, as the mechanics produces.
pub fn angle() -> impl Strategy<Value = Ast> {
    (
        0..SYMS.len(),
        -2i64..=2,
        proptest::option::of((0..SYMS.len(), -2i64..=2)),
    )
        .prop_map(|(s, k, other)| {
            let k = if k == 0 { 1 } else { k };
            let mut a = Ast::Mul(Box::new(Ast::Int(k)), Box::new(Ast::Sym(s)));
            if let Some((t, j)) = other {
                a = Ast::Add(
                    Box::new(a),
                    Box::new(Ast::Mul(Box::new(Ast::Int(j)), Box::new(Ast::Sym(t)))),
                );
            }
            a
        })
}

/// A random rational trigonometric expression.
pub fn expr() -> impl Strategy<Value = Ast> {
    expr_sized(4, 24)
}

/// A random expression of at most `depth` levels and about `size` nodes.
pub fn expr_sized(depth: u32, size: u32) -> impl Strategy<Value = Ast> {
    let leaf = prop_oneof![
        3 => (0..SYMS.len()).prop_map(Ast::Sym),
        1 => (-3i64..=3).prop_map(Ast::Int),
        1 => (-3i64..=3, 1i64..=4).prop_map(|(p, q)| Ast::Rat(p, q)),
        2 => angle().prop_map(|a| Ast::Sin(Box::new(a))),
        2 => angle().prop_map(|a| Ast::Cos(Box::new(a))),
    ];
    leaf.prop_recursive(depth, size, 2, |inner| {
        prop_oneof![
            3 => (inner.clone(), inner.clone()).prop_map(|(a, b)| Ast::Add(Box::new(a), Box::new(b))),
            2 => (inner.clone(), inner.clone()).prop_map(|(a, b)| Ast::Sub(Box::new(a), Box::new(b))),
            3 => (inner.clone(), inner.clone()).prop_map(|(a, b)| Ast::Mul(Box::new(a), Box::new(b))),
            1 => (inner.clone(), inner.clone()).prop_map(|(a, b)| Ast::Div(Box::new(a), Box::new(b))),
            1 => (inner.clone(), -2i32..=3).prop_map(|(a, n)| Ast::Pow(Box::new(a), n)),
            1 => angle().prop_map(|a| Ast::Tan(Box::new(a))),
        ]
    })
}

impl Ast {
    /// Builds the expression; `swap` reverses the operands of commutative
    /// operations, so the same function is built in another order.
    pub fn build(&self, cas: &mut Cas, swap: bool) -> ExprId {
        let bin = |cas: &mut Cas, a: &Ast, b: &Ast| {
            let (x, y) = (a.build(cas, swap), b.build(cas, swap));
            if swap {
                (y, x)
            } else {
                (x, y)
            }
        };
        match self {
            Ast::Sym(i) => cas.sym(SYMS[*i]),
            Ast::Int(n) => cas.int(*n),
            Ast::Rat(p, q) => cas.rational(*p, *q),
            Ast::Add(a, b) => {
                let (x, y) = bin(cas, a, b);
                cas.add(&[x, y])
            }
            Ast::Sub(a, b) => {
                let x = a.build(cas, swap);
                let y = b.build(cas, swap);
                let ny = cas.neg(y);
                if swap {
                    cas.add(&[ny, x])
                } else {
                    cas.add(&[x, ny])
                }
            }
            Ast::Mul(a, b) => {
                let (x, y) = bin(cas, a, b);
                cas.mul(&[x, y])
            }
            Ast::Div(a, b) => {
                let x = a.build(cas, swap);
                let y = b.build(cas, swap);
                cas.div(x, y)
            }
            Ast::Pow(a, n) => {
                let x = a.build(cas, swap);
                cas.powi(x, *n as i64)
            }
            Ast::Sin(a) => {
                let x = a.build(cas, swap);
                cas.func(Func::Sin, x)
            }
            Ast::Cos(a) => {
                let x = a.build(cas, swap);
                cas.func(Func::Cos, x)
            }
            Ast::Tan(a) => {
                let x = a.build(cas, swap);
                cas.func(Func::Tan, x)
            }
        }
    }

    /// The expression as source text (fully parenthesised).
    pub fn source(&self) -> String {
        match self {
            Ast::Sym(i) => SYMS[*i].to_string(),
            Ast::Int(n) => format!("({n})"),
            Ast::Rat(p, q) => format!("({p}/{q})"),
            Ast::Add(a, b) => format!("({} + {})", a.source(), b.source()),
            Ast::Sub(a, b) => format!("({} - {})", a.source(), b.source()),
            Ast::Mul(a, b) => format!("({} * {})", a.source(), b.source()),
            Ast::Div(a, b) => format!("({} / {})", a.source(), b.source()),
            Ast::Pow(a, n) => format!("({}^({n}))", a.source()),
            Ast::Sin(a) => format!("sin({})", a.source()),
            Ast::Cos(a) => format!("cos({})", a.source()),
            Ast::Tan(a) => format!("tan({})", a.source()),
        }
    }
}
