//! `routh codegen`: the code `#[derive(Reduced)]` emits for every bundled
//! model is snapshot-tested (so code generation changes are reviewed like
//! code), deterministic, valid Rust, and as cheap as the lowering promises.

use routh::codegen::{generate_model, type_name, Options};

/// Generated items as a Rust file, as `routh codegen` prints them.
fn format(tokens: &proc_macro2::TokenStream) -> String {
    prettyplease::unparse(&syn::parse2::<syn::File>(tokens.clone()).expect("generated code parses"))
}
use routh::model::load;

use crate::models::{models_dir, BUNDLED};

fn code(name: &str) -> String {
    let m = load(models_dir().join(format!("{name}.model"))).expect("bundled models check");
    let mut opts = Options::new(&type_name(name));
    opts.default = true;
    let g = generate_model(&m, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
    format(&g.tokens)
}

#[test]
fn generated_code_of_every_bundled_model() {
    for name in BUNDLED {
        let text = code(name);
        // The formatted code parses as a Rust file.
        syn::parse_file(&text).unwrap_or_else(|e| panic!("{name}: generated code: {e}"));
        insta::assert_snapshot!(format!("codegen_{name}"), text);
    }
}

#[test]
fn generated_code_is_deterministic() {
    for name in ["beanie_damped_a", "car_on_ice", "three_link_swimmer"] {
        assert_eq!(code(name), code(name), "{name}");
    }
}

#[test]
fn right_hand_sides_cost_what_a_careful_hand_writes() {
    // The references in generated/benches/rhs.rs: 27 operations for the
    // damped beanie (Case A), 47 for the car on ice (a sin_cos counts once).
    for (name, hand) in [("beanie_damped_a", 27), ("car_on_ice", 47)] {
        let m = load(models_dir().join(format!("{name}.model"))).unwrap();
        let g = generate_model(&m, &Options::new("M")).unwrap();
        let rhs = g.programs.ops.iter().find(|(f, _)| *f == "rhs").unwrap().1;
        assert!(
            rhs.total() <= hand,
            "{name}: {} operations, the hand-written reference has {hand}",
            rhs.total()
        );
    }
}

#[test]
fn type_names_are_upper_camel_case() {
    assert_eq!(type_name("chaplygin_beanie"), "ChaplyginBeanie");
    assert_eq!(type_name("beanie_nh_a"), "BeanieNhA");
    assert_eq!(type_name("three_link_swimmer"), "ThreeLinkSwimmer");
}
