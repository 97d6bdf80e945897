//! Geometric mechanics: groups as data ([`group`]) and the reduction of a
//! checked model to every object of docs/theory.md ([`reduce()`]).

pub mod group;
pub mod implicit;
pub mod reduce;
pub mod report;
pub mod singular;
pub mod verify;

pub use reduce::{
    reduce, reduce_unpresented, reduce_unpresented_with, reduce_with, Case, Eigenvalues, Equations,
    ReduceError, Reduction,
};

use crate::cas::{Cas, ExprId, Symbol};
use crate::model::Model;

/// The energy `Σ q̇ ∂L/∂q̇ − L` of a model with a Lagrangian, in
/// coordinates, velocities and parameters (not simplified), built in `cas`
/// (the model's workspace or a clone of it).
pub fn energy(cas: &mut Cas, model: &Model) -> Option<ExprId> {
    let l = model.lagrangian?;
    let mut terms = Vec::new();
    for c in model.coordinates() {
        let v = Symbol::new(&c, 1);
        let d = cas.diff(l, &v);
        let vs = cas.symbol(v);
        terms.push(cas.mul2(vs, d));
    }
    terms.push(cas.neg(l));
    Some(cas.add(&terms))
}
