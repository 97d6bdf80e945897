// The path is relative to trybuild's project, target/tests/trybuild/routh-macros.
use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "../../../../macros/tests/ui/model/two_errors.model"]
pub struct TwoErrors {
    pub m: f64,
}

fn main() {}
