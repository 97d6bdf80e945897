//! Every bundled model compiled through `#[derive(Reduced)]`.
//!
//! Each type's fields are its model's parameters; `Default` gives the
//! model's defaults. Simulators and reproductions use these types; the
//! tests in `tests/` check them against the engine's symbolic objects.

#![allow(non_snake_case)]

pub use routh::{Connection, Info, Reduced};

/// The free Chaplygin beanie (thesis §2.4): a spinning body on a carrying body, no constraints.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/beanie.model"]
#[reduced(default)]
pub struct Beanie {
    pub m: f64,
    pub l: f64,
    pub J_B: f64,
    pub J_J: f64,
}

/// The damped beanie, Case A (§3.2.3): slip damped along and across the body axis.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/beanie_damped_a.model"]
#[reduced(default)]
pub struct BeanieDampedA {
    pub m: f64,
    pub l: f64,
    pub J_B: f64,
    pub J_J: f64,
    pub C_d: f64,
    pub C_b: f64,
}

/// The damped beanie, Case B: sideways slip damped.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/beanie_damped_b.model"]
#[reduced(default)]
pub struct BeanieDampedB {
    pub m: f64,
    pub l: f64,
    pub J_B: f64,
    pub J_J: f64,
    pub C_b: f64,
}

/// The damped beanie, Case C: slip along the body axis damped.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/beanie_damped_c.model"]
#[reduced(default)]
pub struct BeanieDampedC {
    pub m: f64,
    pub l: f64,
    pub J_B: f64,
    pub J_J: f64,
    pub C_d: f64,
}

/// The beanie with both wheel constraints (Case A, purely kinematic).
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/beanie_nh_a.model"]
#[reduced(default)]
pub struct BeanieNhA {
    pub m: f64,
    pub l: f64,
    pub J_B: f64,
    pub J_J: f64,
}

/// The Chaplygin beanie: no sideways slip at the joint.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/chaplygin_beanie.model"]
#[reduced(default)]
pub struct ChaplyginBeanie {
    pub m: f64,
    pub l: f64,
    pub J_B: f64,
    pub J_J: f64,
}

/// The beanie with no slip along the body axis (Case C).
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/beanie_nh_c.model"]
#[reduced(default)]
pub struct BeanieNhC {
    pub m: f64,
    pub l: f64,
    pub J_B: f64,
    pub J_J: f64,
}

/// The Stokesian car (§3.3): friction only, no inertia.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/stokes_car.model"]
#[reduced(default)]
pub struct StokesCar {
    pub l: f64,
    pub C_c: f64,
}

/// The car on ice (Eq. 246) with a steering servo on the heading.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/car_on_ice.model"]
#[reduced(default)]
pub struct CarOnIce {
    pub l: f64,
    pub C_c: f64,
    pub m: f64,
    pub J_J: f64,
    pub J_w: f64,
    pub k_p: f64,
    pub k_d: f64,
    pub theta_d: f64,
    pub omega_s: f64,
    pub v: f64,
}

/// The kinematic car: the Stokesian car with its three no-slip constraints.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/kinematic_car.model"]
#[reduced(default)]
pub struct KinematicCar {
    pub l: f64,
    pub C_c: f64,
}

/// The three-link swimmer in an ideal fluid (§5), links with added mass.
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/three_link_swimmer.model"]
#[reduced(default)]
pub struct ThreeLinkSwimmer {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub rho_f: f64,
    pub rho_s: f64,
}

/// The Chaplygin beanie with the heading law phi'' = k theta (Eq. 270).
#[derive(routh::Reduced, Clone, Copy, Debug, PartialEq)]
#[model = "../models/chaplygin_beanie_heading_control.model"]
#[reduced(default)]
pub struct ChaplyginBeanieHeadingControl {
    pub m: f64,
    pub l: f64,
    pub J_B: f64,
    pub J_J: f64,
    pub k: f64,
}

/// Calls `$m!(Type, "model_name")` for every bundled model (for tests and
/// benchmarks that cover them all).
#[macro_export]
macro_rules! for_each_model {
    ($m:ident) => {
        $m!($crate::Beanie, "beanie");
        $m!($crate::BeanieDampedA, "beanie_damped_a");
        $m!($crate::BeanieDampedB, "beanie_damped_b");
        $m!($crate::BeanieDampedC, "beanie_damped_c");
        $m!($crate::BeanieNhA, "beanie_nh_a");
        $m!($crate::ChaplyginBeanie, "chaplygin_beanie");
        $m!($crate::BeanieNhC, "beanie_nh_c");
        $m!($crate::StokesCar, "stokes_car");
        $m!($crate::CarOnIce, "car_on_ice");
        $m!($crate::KinematicCar, "kinematic_car");
        $m!($crate::ThreeLinkSwimmer, "three_link_swimmer");
        $m!(
            $crate::ChaplyginBeanieHeadingControl,
            "chaplygin_beanie_heading_control"
        );
    };
}
