//! Symmetry groups as data.
//!
//! A group is a table: its dimension, the structure constants of its Lie
//! algebra (`[e_i, e_j] = Σ_k c_ijᵏ e_k`), and three formulas in the
//! conventional coordinates — the body velocity `ξ = g⁻¹ġ`, the left action
//! of `h` on `g`, and the infinitesimal generators `(e_a)_Q`. Formulas are
//! written in the expression syntax and instantiated with the model's own
//! coordinate names, so adding SE(3) or SO(3) is adding a table.
//!
//! Conventions (THEORY.md): SE(2) body velocity
//! `ξ = (ẋ cosθ + ẏ sinθ, −ẋ sinθ + ẏ cosθ, θ̇)`, bracket
//! `[ξ, η] = (ξ_y η_θ − ξ_θ η_y, ξ_θ η_x − ξ_x η_θ, 0)`, left action
//! `(x, y, θ) ↦ (a₁ + x cosα − y sinα, a₂ + x sinα + y cosα, α + θ)`.

use crate::cas::{Cas, CasError, ExprId, Matrix, Symbol};
use crate::model::GroupKind;
use crate::syntax::parse_expr;

/// The table of one group.
#[derive(Debug, Clone)]
pub struct GroupTable {
    /// The group.
    pub kind: GroupKind,
    /// Conventional coordinate names used in the formulas below.
    pub coords: Vec<String>,
    /// Structure constants: `(i, j, k, c)` for `[e_i, e_j] ∋ c e_k`, `i < j`.
    pub structure: Vec<(usize, usize, usize, i64)>,
    /// `ξ_a` in terms of coordinates and velocities (primes).
    pub body_velocity: Vec<String>,
    /// `(h·g)_i` in terms of coordinates and `h1 … hn`.
    pub action: Vec<String>,
    /// Generators: `generator[i][a]` is component `i` of `(e_a)_Q`.
    pub generator: Vec<Vec<String>>,
    /// Reconstruction `ġ = T(g) ξ`: `reconstruction[i][a]` (the inverse of
    /// `∂ξ/∂ġ`, checked in the tests).
    pub reconstruction: Vec<Vec<String>>,
}

fn identity(n: usize) -> Vec<Vec<String>> {
    (0..n)
        .map(|i| {
            (0..n)
                .map(|a| if i == a { "1" } else { "0" }.into())
                .collect()
        })
        .collect()
}

fn strings(xs: &[&str]) -> Vec<String> {
    xs.iter().map(|s| s.to_string()).collect()
}

/// The table of a group.
pub fn table(kind: GroupKind) -> GroupTable {
    match kind {
        GroupKind::SE2 => GroupTable {
            kind,
            coords: strings(&["x", "y", "theta"]),
            // [e_y, e_θ] = e_x, [e_θ, e_x] = e_y, i.e. [e_x, e_θ] = -e_y.
            structure: vec![(1, 2, 0, 1), (0, 2, 1, -1)],
            body_velocity: strings(&[
                "x'*cos(theta) + y'*sin(theta)",
                "-x'*sin(theta) + y'*cos(theta)",
                "theta'",
            ]),
            action: strings(&[
                "h1 + x*cos(h3) - y*sin(h3)",
                "h2 + x*sin(h3) + y*cos(h3)",
                "h3 + theta",
            ]),
            generator: vec![
                strings(&["1", "0", "-y"]),
                strings(&["0", "1", "x"]),
                strings(&["0", "0", "1"]),
            ],
            reconstruction: vec![
                strings(&["cos(theta)", "-sin(theta)", "0"]),
                strings(&["sin(theta)", "cos(theta)", "0"]),
                strings(&["0", "0", "1"]),
            ],
        },
        GroupKind::SO2 => GroupTable {
            kind,
            coords: strings(&["theta"]),
            structure: vec![],
            body_velocity: strings(&["theta'"]),
            action: strings(&["h1 + theta"]),
            generator: vec![strings(&["1"])],
            reconstruction: vec![strings(&["1"])],
        },
        GroupKind::R(n) => {
            let coords: Vec<String> = (1..=n).map(|i| format!("x{i}")).collect();
            GroupTable {
                kind,
                body_velocity: coords.iter().map(|c| format!("{c}'")).collect(),
                action: coords
                    .iter()
                    .enumerate()
                    .map(|(i, c)| format!("h{} + {c}", i + 1))
                    .collect(),
                generator: identity(n),
                reconstruction: identity(n),
                coords,
                structure: vec![],
            }
        }
    }
}

/// A group instantiated on a model's coordinates.
#[derive(Clone)]
pub struct Group {
    /// The table.
    pub table: GroupTable,
    /// The model's names for the coordinates.
    pub coords: Vec<String>,
    /// `ξ` as expressions in the model's coordinates and velocities.
    pub body_velocity: Vec<ExprId>,
    /// `h·g`, with `h` the symbols [`Group::h`].
    pub action: Vec<ExprId>,
    /// The symbols of `h`.
    pub h: Vec<Symbol>,
    /// `(e_a)_Q` components over the group coordinates (`dim × dim`).
    pub generator: Matrix,
    /// `ġ = T(g) ξ` (`dim × dim`).
    pub reconstruction: Matrix,
}

/// The name of the `i`-th symbol of the acting element (not writable in a
/// model file, so it never clashes with a model's names).
fn h_name(i: usize) -> String {
    format!("h#{}", i + 1)
}

/// A group table's formula when it is a sum of products of integers,
/// names with primes and `sin`/`cos` of names (`-x'*sin(theta) +
/// y'*cos(theta)`); `None` for anything else (the full parser reads it).
fn simple_expr(cas: &mut Cas, src: &str) -> Option<ExprId> {
    use crate::cas::Func;
    let b = src.as_bytes();
    let mut i = 0;
    let skip = |i: &mut usize| {
        while *i < b.len() && b[*i] == b' ' {
            *i += 1;
        }
    };
    let mut terms = Vec::new();
    let mut negative = false;
    loop {
        skip(&mut i);
        if i < b.len() && (b[i] == b'-' || b[i] == b'+') {
            negative = b[i] == b'-';
            i += 1;
            skip(&mut i);
        }
        let mut factors = Vec::new();
        loop {
            skip(&mut i);
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            if start == i {
                return None;
            }
            let word = &src[start..i];
            let mut primes = 0u8;
            while i < b.len() && b[i] == b'\'' {
                primes += 1;
                i += 1;
            }
            let factor = if word.bytes().all(|c| c.is_ascii_digit()) {
                cas.int(word.parse().ok()?)
            } else if i < b.len() && b[i] == b'(' {
                let f = match word {
                    "sin" => Func::Sin,
                    "cos" => Func::Cos,
                    _ => return None,
                };
                let close = src[i..].find(')')? + i;
                let arg = &src[i + 1..close];
                if !arg.bytes().all(|c| c.is_ascii_alphanumeric() || c == b'_') || arg.is_empty() {
                    return None;
                }
                i = close + 1;
                let a = cas.symbol(Symbol::new(arg, 0));
                cas.func(f, a)
            } else {
                cas.symbol(Symbol::new(word, primes))
            };
            factors.push(factor);
            skip(&mut i);
            if i < b.len() && b[i] == b'*' {
                i += 1;
                continue;
            }
            break;
        }
        let t = cas.mul(&factors);
        terms.push(if negative { cas.neg(t) } else { t });
        negative = false;
        skip(&mut i);
        if i == b.len() {
            break;
        }
        if b[i] != b'+' && b[i] != b'-' {
            return None;
        }
    }
    Some(cas.add(&terms))
}

impl Group {
    /// Instantiates the table of `kind` on coordinates named `coords`.
    pub fn new(cas: &mut Cas, kind: GroupKind, coords: &[String]) -> Result<Group, CasError> {
        let table = table(kind);
        let n = table.coords.len();
        assert_eq!(coords.len(), n, "coordinates match the group");
        // Renaming: conventional coordinate (and velocity) -> the model's.
        let mut map = Vec::new();
        for (conv, own) in table.coords.iter().zip(coords) {
            for primes in 0..2 {
                let a = cas.symbol(Symbol::new(conv, primes));
                let b = cas.symbol(Symbol::new(own, primes));
                map.push((a, b));
            }
        }
        let h: Vec<Symbol> = (0..n).map(|i| Symbol::new(&h_name(i), 0)).collect();
        for (i, hs) in h.iter().enumerate() {
            let a = cas.symbol(Symbol::new(&format!("h{}", i + 1), 0));
            let b = cas.symbol(hs.clone());
            map.push((a, b));
        }
        let inst = |cas: &mut Cas, src: &str| -> Result<ExprId, CasError> {
            match src {
                "0" => return Ok(cas.zero()),
                "1" => return Ok(cas.one()),
                _ => {}
            }
            // The tables are fixed text; a parse failure is a bug in them.
            // Their simple sums of products are read directly (pest's
            // machinery is most of the cost of a group for small models).
            let e = match simple_expr(cas, src) {
                Some(e) => e,
                None => parse_expr(cas, src).unwrap_or_else(|e| panic!("group table `{src}`: {e}")),
            };
            let e = cas.subst(e, &map);
            cas.simplify(e)
        };
        let body_velocity = table
            .body_velocity
            .iter()
            .map(|s| inst(cas, s))
            .collect::<Result<Vec<_>, _>>()?;
        let action = table
            .action
            .iter()
            .map(|s| inst(cas, s))
            .collect::<Result<Vec<_>, _>>()?;
        let mut gen = Vec::with_capacity(n * n);
        for row in &table.generator {
            for s in row {
                gen.push(inst(cas, s)?);
            }
        }
        let generator = Matrix::new(n, n, gen);
        let mut rec = Vec::with_capacity(n * n);
        for row in &table.reconstruction {
            for s in row {
                rec.push(inst(cas, s)?);
            }
        }
        let reconstruction = Matrix::new(n, n, rec);
        Ok(Group {
            table,
            coords: coords.to_vec(),
            body_velocity,
            action,
            h,
            generator,
            reconstruction,
        })
    }

    /// The dimension.
    pub fn dim(&self) -> usize {
        self.coords.len()
    }

    /// The group velocity `ġ = T(g) ξ` of a body velocity.
    pub fn reconstruct(&self, cas: &mut Cas, xi: &[ExprId]) -> Vec<ExprId> {
        let n = self.dim();
        (0..n)
            .map(|i| {
                let terms: Vec<ExprId> = (0..n)
                    .map(|a| cas.mul2(self.reconstruction.get(i, a), xi[a]))
                    .collect();
                cas.add(&terms)
            })
            .collect()
    }

    /// `[ξ, η]` from the structure constants.
    pub fn bracket(&self, cas: &mut Cas, xi: &[ExprId], eta: &[ExprId]) -> Vec<ExprId> {
        let n = self.dim();
        let mut out: Vec<Vec<ExprId>> = vec![Vec::new(); n];
        for &(i, j, k, c) in &self.table.structure {
            // c (ξ_i η_j − ξ_j η_i) e_k
            let a = cas.mul2(xi[i], eta[j]);
            let b = cas.mul2(xi[j], eta[i]);
            let d = cas.sub(a, b);
            let ci = cas.int(c);
            out[k].push(cas.mul2(ci, d));
        }
        out.into_iter().map(|t| cas.add(&t)).collect()
    }

    /// `ad*_ξ p`, defined by `⟨ad*_ξ p, η⟩ = ⟨p, [ξ, η]⟩`.
    pub fn ad_star(&self, cas: &mut Cas, xi: &[ExprId], p: &[ExprId]) -> Vec<ExprId> {
        let n = self.dim();
        let zero = cas.zero();
        let one = cas.one();
        (0..n)
            .map(|j| {
                let mut e = vec![zero; n];
                e[j] = one;
                let b = self.bracket(cas, xi, &e);
                let terms: Vec<ExprId> =
                    b.iter().zip(p).map(|(&bi, &pi)| cas.mul2(bi, pi)).collect();
                cas.add(&terms)
            })
            .collect()
    }

    /// The substitution `g ↦ h·g`, `ġ ↦ d/dt(h·g)` (for constant `h`).
    pub fn action_map(&self, cas: &mut Cas) -> Vec<(ExprId, ExprId)> {
        let mut map = Vec::new();
        let coords = self.coords.clone();
        let is_coord = |s: &Symbol| coords.iter().any(|c| **c == *s.name);
        for (c, &a) in self.coords.iter().zip(&self.action) {
            let q = cas.symbol(Symbol::new(c, 0));
            let v = cas.symbol(Symbol::new(c, 1));
            let av = cas.time_derivative(a, &is_coord);
            map.push((q, a));
            map.push((v, av));
        }
        map
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn table_formulas_read_directly_as_the_parser_reads_them() {
        use crate::cas::Cas;
        for kind in [GroupKind::SE2, GroupKind::SO2, GroupKind::R(2)] {
            let t = table(kind);
            let all = t
                .body_velocity
                .iter()
                .chain(&t.action)
                .chain(t.generator.iter().flatten())
                .chain(t.reconstruction.iter().flatten());
            for src in all {
                let mut cas = Cas::new();
                let fast = simple_expr(&mut cas, src).expect("a simple formula");
                let slow = parse_expr(&mut cas, src).unwrap();
                assert_eq!(fast, slow, "{src}");
            }
        }
        let mut cas = Cas::new();
        for other in ["x/2", "tan(x)", "cos(2*x)", "x^2", "(a + b)", "x +", ""] {
            assert!(simple_expr(&mut cas, other).is_none(), "{other}");
        }
    }

    use super::*;

    /// Each table's reconstruction inverts its body velocity, and its
    /// bracket is antisymmetric and satisfies the Jacobi identity.
    #[test]
    fn tables_are_consistent() {
        for (kind, coords) in [
            (GroupKind::SE2, vec!["x", "y", "theta"]),
            (GroupKind::SO2, vec!["theta"]),
            (GroupKind::R(2), vec!["u", "v"]),
        ] {
            let mut cas = Cas::new();
            let coords: Vec<String> = coords.into_iter().map(String::from).collect();
            let g = Group::new(&mut cas, kind, &coords).unwrap();
            let vels: Vec<Symbol> = coords.iter().map(|c| Symbol::new(c, 1)).collect();
            let jac = Matrix::jacobian(&mut cas, &g.body_velocity, &vels).unwrap();
            let prod = g.reconstruction.mul(&mut cas, &jac).unwrap();
            let id = Matrix::identity(&mut cas, coords.len());
            assert_eq!(prod, id, "{kind:?}");
            let n = coords.len();
            let sym = |cas: &mut Cas, p: &str| -> Vec<ExprId> {
                (0..n).map(|i| cas.sym(&format!("{p}{i}"))).collect()
            };
            let (a, b, c) = (sym(&mut cas, "a"), sym(&mut cas, "b"), sym(&mut cas, "c"));
            let ab = g.bracket(&mut cas, &a, &b);
            let ba = g.bracket(&mut cas, &b, &a);
            for (x, y) in ab.iter().zip(&ba) {
                let s = cas.add2(*x, *y);
                assert!(cas.is_zero(s).unwrap());
            }
            let bc = g.bracket(&mut cas, &b, &c);
            let ca = g.bracket(&mut cas, &c, &a);
            let j1 = g.bracket(&mut cas, &a, &bc);
            let j2 = g.bracket(&mut cas, &b, &ca);
            let j3 = g.bracket(&mut cas, &c, &ab);
            for i in 0..n {
                let s = cas.add(&[j1[i], j2[i], j3[i]]);
                assert!(cas.is_zero(s).unwrap(), "{kind:?}: Jacobi");
            }
        }
    }
}
