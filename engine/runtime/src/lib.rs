//! What routh's generated code runs on.
//!
//! - [`Reduced`]: the interface of a reduced model, which
//!   `#[derive(Reduced)]` implements for a parameter struct and simulators
//!   are generic over, with [`Vector`] and [`Matrix`] over nalgebra's
//!   fixed-size (allocation-free) and dynamic types;
//! - [`simulate`]: the ODE solvers (RK4, DOPRI5, RODAS4) and
//!   [`simulate::Simulation`], which integrates any `Reduced` model from
//!   initial coordinates and velocities under open-loop or feedback inputs.
//!
//! The crate depends on nalgebra alone. Without its default `std` feature
//! it is `#![no_std]` (with `alloc`), for the microcontrollers that run
//! robots: the trait and its types always build, and the solvers build
//! with the `libm` feature, which takes the transcendental functions from
//! libm.

#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs, rust_2018_idioms, unused_qualifications)]

extern crate alloc;

/// The `alloc` items that `std`'s prelude would provide.
mod prelude {
    #[allow(unused_imports)]
    pub(crate) use alloc::{
        boxed::Box,
        format,
        string::{String, ToString},
        vec,
        vec::Vec,
    };
    /// `f64`'s transcendental functions without `std`, from libm through
    /// nalgebra's simba (with `std`, `f64`'s own methods are used).
    #[cfg(all(not(feature = "std"), feature = "libm"))]
    pub(crate) use nalgebra::ComplexField as _;
}

pub mod reduced;
#[cfg(any(feature = "std", feature = "libm"))]
pub mod simulate;

/// nalgebra, whose fixed-size types generated code uses.
pub use nalgebra;
pub use reduced::{Connection, Info, Matrix, Reduced, Vector};
