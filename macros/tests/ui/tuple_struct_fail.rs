use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "beanie.model"]
pub struct Beanie(pub f64, pub f64);

fn main() {}
