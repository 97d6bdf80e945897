use routh_macros::Reduced;

#[derive(Reduced)]
#[model = 42]
pub struct Beanie {
    pub m: f64,
}

fn main() {}
