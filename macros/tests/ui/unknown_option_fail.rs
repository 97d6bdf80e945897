use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "beanie.model"]
#[reduced(debug)]
pub struct Beanie {
    pub m: f64,
}

fn main() {}
