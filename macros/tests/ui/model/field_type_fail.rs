// The path is relative to trybuild's project, target/tests/trybuild/routh-macros.
#![allow(non_snake_case)]
use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "../../../../models/beanie.model"]
pub struct Beanie {
    pub m: f64,
    pub l: f32,
    pub J_B: f64,
    pub J_J: f64,
}

fn main() {}
