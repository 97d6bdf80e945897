use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "no_such.model"]
pub struct Beanie {
    pub m: f64,
}

fn main() {}
