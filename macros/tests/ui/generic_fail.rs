use routh_macros::Reduced;

#[derive(Reduced)]
#[model = "beanie.model"]
pub struct Beanie<T> {
    pub m: T,
}

fn main() {}
