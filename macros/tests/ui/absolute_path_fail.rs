use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "/models/beanie.model"]
pub struct Beanie {
    pub m: f64,
}

fn main() {}
