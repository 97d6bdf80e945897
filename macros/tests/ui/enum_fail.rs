use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "beanie.model"]
pub enum Beanie {
    M(f64),
}

fn main() {}
