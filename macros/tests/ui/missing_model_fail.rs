use routh_macros::Reduced;

#[derive(Reduced)]
pub struct Beanie {
    pub m: f64,
}

fn main() {}
