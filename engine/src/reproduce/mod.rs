//! `routh reproduce`: the thesis's figures and tables regenerated from the
//! bundled models.

pub mod data;
