//! Analysis of reduced models: curvature over shape space, gaits and their
//! net displacements, controllability, and the planar flows of thesis
//! Chapter 8.

#[cfg(feature = "plot")]
pub mod command;
pub mod controllability;
pub mod curvature;
pub mod flows;
pub mod gait;
