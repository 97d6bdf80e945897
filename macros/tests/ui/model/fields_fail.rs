// The path is relative to trybuild's project, target/tests/trybuild/routh-macros.
use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "../../../../models/beanie.model"]
pub struct Beanie {
    pub m: f64,
    pub l: f64,
    pub mass: f64,
}

fn main() {}
