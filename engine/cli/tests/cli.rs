//! The `routh` binary end to end: outputs, formats, and errors with exit
//! codes.

use std::process::Command;

/// Runs `routh` with `args`; returns (exit code, stdout, stderr).
fn routh(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_routh"))
        .args(args)
        .output()
        .expect("runs the binary");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).trim_end().to_string(),
        String::from_utf8_lossy(&out.stderr).trim_end().to_string(),
    )
}

#[test]
fn simplify_reduces_identities_to_zero() {
    for e in [
        "sin(x)^2 + cos(x)^2 - 1",
        "sin(2*x) - 2*sin(x)*cos(x)",
        "cos(x + y) - cos(x)*cos(y) + sin(x)*sin(y)",
        "(a*b + a*c)/(a*(b + c)) - 1",
        "tan(x) - sin(x)/cos(x)",
    ] {
        assert_eq!(
            routh(&["simplify", e]),
            (0, "0".into(), String::new()),
            "{e}"
        );
    }
}

#[test]
fn simplify_leaves_non_identities_alone() {
    let (code, out, _) = routh(&["simplify", "sin(x)^2 + cos(x)^2 - 2"]);
    assert_eq!((code, out.as_str()), (0, "-1"));
    let (code, out, _) = routh(&["simplify", "-x + y"]);
    assert_eq!((code, out.as_str()), (0, "y - x"));
}

#[test]
fn formats() {
    let (_, latex, _) = routh(&["simplify", "theta'^2/2 + J_B", "--format", "latex"]);
    assert_eq!(latex, r"\frac{2 J_{B} + \dot{\theta}^{2}}{2}");
    let (_, rust, _) = routh(&["simplify", "sqrt(x)*y", "--format", "rust"]);
    assert_eq!(rust, "(x.sqrt() * y)");
}

#[test]
fn diff_prints_the_canonical_derivative() {
    let (code, out, _) = routh(&["diff", "1/2*m*(x'^2 + y'^2) + m*g*y", "x'"]);
    assert_eq!((code, out.as_str()), (0, "m*x'"));
    let (code, out, _) = routh(&["diff", "sin(theta)^2", "theta"]);
    assert_eq!((code, out.as_str()), (0, "2*sin(theta)*cos(theta)"));
}

#[test]
fn errors_exit_non_zero_with_a_pointer() {
    let (code, out, err) = routh(&["simplify", "1 + * 2"]);
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert_eq!(
        err,
        "syntax error at line 1, column 5: expected an expression, found `*`\n  1 + * 2\n      ^"
    );
    let (code, _, err) = routh(&["simplify", "(a + b)^100000"]);
    assert_eq!(code, 2);
    assert!(err.contains("too large"), "{err}");
    let (code, _, err) = routh(&["simplify", "1/(sin(x)^2 + cos(x)^2 - 1)"]);
    assert_eq!((code, err.as_str()), (2, "error: division by zero"));
    let (code, _, err) = routh(&["diff", "x^2", "2x"]);
    assert_eq!(code, 2);
    assert!(err.contains("not a variable name"), "{err}");
    let (code, _, err) = routh(&["simplify", "frob(x)"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown function `frob`"), "{err}");
}

/// The bundled models directory (the crate sits in `engine/`).
fn model(name: &str) -> String {
    format!("{}/../../models/{name}.model", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn check_prints_what_a_model_declares() {
    let (code, out, err) = routh(&["check", &model("chaplygin_beanie")]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with("model chaplygin_beanie (extends beanie)\n"),
        "{out}"
    );
    assert!(
        out.contains("configuration  SE2(x, y, theta) x shape(phi)"),
        "{out}"
    );
    assert!(out.contains("x'*sin(theta) - y'*cos(theta) = 0"), "{out}");
    assert!(out.contains("phi velocity: phi' = (input)"), "{out}");
    assert!(
        out.trim_end().ends_with("chaplygin_beanie.model checks"),
        "{out}"
    );
}

#[test]
fn check_reports_every_problem_with_its_position() {
    let dir = std::env::temp_dir().join(format!("routh-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.model");
    std::fs::write(
        &path,
        "model broken\ngroup SE2(x, y, theta)\nshape phi\nparam m\nlagrangian = 1/2*m*x'^2 + J_X*theta'^2\nconstraint x'^2 = 0\n",
    )
    .unwrap();
    let (code, out, err) = routh(&["check", path.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(err.contains("error: parameter `m` has no value"), "{err}");
    assert!(err.contains("broken.model:4:7"), "{err}");
    assert!(err.contains("error: unknown name `J_X`"), "{err}");
    assert!(err.contains("broken.model:5:27"), "{err}");
    assert!(err.contains("not linear in the velocities"), "{err}");
    assert!(err.contains("3 problems found"), "{err}");
    let (code, _, err) = routh(&["check", "no/such/file.model"]);
    assert_eq!(code, 2);
    assert!(
        err.starts_with("error: cannot read `no/such/file.model`"),
        "{err}"
    );
}

#[test]
fn derive_reports_in_three_formats_and_verifies() {
    let (code, out, err) = routh(&["derive", &model("chaplygin_beanie")]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("case           general principal bundle"),
        "{out}"
    );
    assert!(
        out.contains("d/dt p_1 = l*m*(J_B*u_phi - p_2)^2/(J_B + J_J + l^2*m)^2"),
        "{out}"
    );
    let (code, out, _) = routh(&["derive", &model("beanie"), "--format", "latex"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("\\mathbb{I}_{\\mathrm{loc}} = \\begin{pmatrix}"),
        "{out}"
    );
    assert!(out.contains("\\begin{align*}") && out.contains("\\end{align*}"));
    assert!(out.contains("\\usepackage{amsmath,amssymb}"), "{out}");
    let (code, out, _) = routh(&["derive", &model("stokes_car"), "--format", "json"]);
    assert_eq!(code, 0);
    assert!(out.starts_with("{\n  \"model\": \"stokes_car\""), "{out}");
    assert!(out.contains("\"locked_inertia\": null"), "{out}");
    let (code, out, _) = routh(&["derive", &model("beanie_damped_b"), "--verify", "20"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("verified against the unreduced equations at 20 states"),
        "{out}"
    );
}

#[test]
fn derive_refuses_a_model_that_is_not_invariant() {
    let dir = std::env::temp_dir().join(format!("routh-cli-inv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("heavy.model");
    std::fs::write(
        &path,
        "model heavy\ngroup SE2(x, y, theta)\nshape phi\nparam m = 1, g = 9.81\nlagrangian = 1/2*m*(x'^2 + y'^2 + theta'^2 + phi'^2) - m*g*y\n",
    )
    .unwrap();
    let (code, out, err) = routh(&["derive", path.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(
        err.contains("not SE2-invariant: the term `-g*m*y`"),
        "{err}"
    );
}

#[test]
fn codegen_prints_the_derive_expansion_and_its_costs() {
    let (code, out, err) = routh(&["codegen", &model("beanie_damped_a")]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("// Generated by `routh codegen "), "{out}");
    assert!(
        out.contains("impl ::routh::Reduced for BeanieDampedA {"),
        "{out}"
    );
    assert!(out.contains("fn rhs(&self, __t: f64"), "{out}");
    assert!(
        !out.contains("impl ::core::default::Default"),
        "no Default unless asked"
    );
    let (_, out, _) = routh(&[
        "codegen",
        &model("beanie_damped_a"),
        "--type",
        "Damped",
        "--default",
    ]);
    assert!(out.contains("impl ::routh::Reduced for Damped {"), "{out}");
    assert!(
        out.contains("impl ::core::default::Default for Damped {"),
        "{out}"
    );
    let (code, out, _) = routh(&["codegen", &model("beanie_damped_a"), "--ops"]);
    assert_eq!(code, 0);
    assert!(out.lines().next().unwrap().starts_with("rhs "), "{out}");
    assert!(out.contains("jacobian"), "{out}");
}

#[test]
fn codegen_reports_model_errors_and_bad_type_names() {
    let dir = std::env::temp_dir().join(format!("routh-cli-codegen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.model");
    std::fs::write(
        &bad,
        "model bad\ngroup SO2(theta)\nlagrangian = 1/2*J*theta'^2\n",
    )
    .unwrap();
    let (code, _, err) = routh(&["codegen", bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("bad.model:3:"), "{err}");
    let (code, _, err) = routh(&["codegen", &model("beanie"), "--type", "self"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("`self` cannot be a Rust identifier"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Parses `routh simulate`'s CSV: the header and the rows.
fn csv(out: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = out.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().expect("a number"))
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn simulate_runs_every_bundled_model() {
    // Every model, with its free inputs driven (velocity inputs by the
    // default mode's syntax) and a moving initial condition where the
    // constraints allow one.
    for (name, args) in [
        ("beanie", vec!["--input", "phi'=cos(t)", "--init", "x'=0.5"]),
        ("beanie_damped_a", vec!["--input", "phi''=sin(2*t)"]),
        ("beanie_damped_b", vec!["--input", "tau_phi=0.1*cos(t)"]),
        (
            "beanie_damped_c",
            vec!["--input", "phi'=cos(t)", "--solver", "rodas4"],
        ),
        ("beanie_nh_a", vec!["--input", "phi'=cos(t)"]),
        (
            "chaplygin_beanie",
            vec!["--input", "phi'=cos(t)", "--init", "x'=1"],
        ),
        (
            "beanie_nh_c",
            vec!["--input", "phi'=cos(t)", "--init", "y'=0.3"],
        ),
        (
            "stokes_car",
            vec!["--input", "phi'=0.2*cos(t)", "--input", "nu'=1"],
        ),
        ("car_on_ice", vec!["--param", "C_c=0.5", "--init", "x'=1"]),
        (
            "kinematic_car",
            vec!["--input", "phi'=0.2*cos(t)", "--input", "nu'=1"],
        ),
        (
            "three_link_swimmer",
            vec!["--input", "phi'=cos(t)", "--input", "beta'=-sin(t)"],
        ),
        (
            "chaplygin_beanie_heading_control",
            vec![
                "--init",
                "theta=0.5",
                "--init",
                "x'=0.8775825618903728",
                "--init",
                "y'=0.479425538604203",
            ],
        ),
    ] {
        let path = model(name);
        let mut a = vec!["simulate", path.as_str(), "--t-end", "5", "--samples", "11"];
        a.extend(args.iter().copied());
        let (code, out, err) = routh(&a);
        assert_eq!(code, 0, "{name}: {err}");
        let (header, rows) = csv(&out);
        assert_eq!(header[0], "t", "{name}");
        assert_eq!(rows.len(), 11, "{name}");
        assert!(
            rows.iter()
                .all(|r| r.len() == header.len() && r.iter().all(|v| v.is_finite())),
            "{name}"
        );
        assert_eq!(rows[10][0], 5.0, "{name}");
        assert!(err.contains("steps"), "{name}: {err}");
        // The group moved (columns 1 to 3 are group coordinates).
        let moved = (1..=3).any(|i| (rows[10][i] - rows[0][i]).abs() > 1e-3);
        assert!(moved, "{name}: the group did not move");
    }
}

#[test]
fn simulate_columns_and_output_file() {
    let dir = std::env::temp_dir().join(format!("routh-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("beanie.csv");
    let path = model("chaplygin_beanie_heading_control");
    let (code, out, err) = routh(&[
        "simulate",
        &path,
        "--t-end",
        "2",
        "--samples",
        "5",
        "--param",
        "k=2",
        "--init",
        "phi=pi/8",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("wrote 5 rows"), "{out}");
    let (header, rows) = csv(&std::fs::read_to_string(&file).unwrap());
    assert_eq!(
        header,
        [
            "t",
            "x",
            "y",
            "theta",
            "phi",
            "x'",
            "y'",
            "theta'",
            "phi'",
            "p_1",
            "p_2",
            "energy",
            "momentum_x",
            "momentum_y",
            "angular_momentum",
            "Lambda"
        ]
    );
    assert!((rows[0][4] - std::f64::consts::PI / 8.0).abs() < 1e-15);
    // phi'' = k theta with theta = 0 and phi' = 0 at rest: nothing moves.
    assert!(rows.iter().all(|r| r[1] == 0.0 && r[8] == 0.0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn simulate_errors_name_the_setting() {
    let beanie = model("beanie");
    let chaplygin = model("chaplygin_beanie");
    for (args, expected) in [
        (
            vec!["--param", "mass=2"],
            "no parameter `mass` (its parameters: m, l, J_B, J_J)",
        ),
        (vec!["--param", "m"], "`m` is not of the form NAME=VALUE"),
        (vec!["--param", "m=abc"], "`abc` is not a finite number"),
        (
            vec!["--init", "psi=1"],
            "`psi` is not a coordinate of the model (its coordinates: x, y, theta, phi)",
        ),
        (
            vec!["--input", "theta'=1"],
            "`theta` is not a shape coordinate",
        ),
        (vec!["--input", "phi=1"], "write `phi'=EXPR` (velocity)"),
        (vec!["--input", "phi'=1 + q"], "unknown name `q`"),
        (
            vec!["--input", "phi'=1", "--init", "phi'=2"],
            "`phi` is driven in velocity",
        ),
        (vec!["--solver", "euler"], "unknown solver `euler`"),
        (
            vec!["--t-end", "-1"],
            "must be finite and after the start time",
        ),
        (
            vec!["--input", "phi''=1/(t - 1)"],
            "step size underflow at t = 0.99",
        ),
    ] {
        let mut a = vec!["simulate", beanie.as_str()];
        a.extend(args.iter().copied());
        let (code, out, err) = routh(&a);
        assert_eq!(code, 2, "{args:?}: {out}");
        assert!(err.contains(expected), "{args:?}: {err}");
    }
    let (code, _, err) = routh(&["simulate", &chaplygin, "--init", "y'=1"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("violate constraint 1 (x'*sin(theta) - y'*cos(theta) = 0)"),
        "{err}"
    );
}

#[test]
fn curvature_writes_heat_maps_and_the_grid() {
    let dir = std::env::temp_dir().join(format!("routh-curv-{}", std::process::id()));
    let stem = dir.join("swimmer");
    let path = model("three_link_swimmer");
    let (code, out, err) = routh(&[
        "curvature",
        &path,
        "--grid",
        "21",
        "--gait",
        "0,0,0.3",
        "--out",
        stem.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("peak at (phi = 0.000000, beta = 0.000000): 2.666667e0"),
        "{out}"
    );
    for ext in ["png", "svg", "csv"] {
        let f = stem.with_extension(ext);
        assert!(
            std::fs::metadata(&f)
                .map(|m| m.len() > 100)
                .unwrap_or(false),
            "{}",
            f.display()
        );
    }
    let csv = std::fs::read_to_string(stem.with_extension("csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 21 * 21);
    // Errors name the setting.
    for (args, expected) in [
        (
            vec!["--shape", "phi,psi"],
            "`psi` is not a shape coordinate",
        ),
        (vec!["--connection", "magic"], "unknown connection `magic`"),
        (vec!["--range-i", "1"], "not of the form LO:HI"),
        (vec!["--connection", "stokes"], "has no"),
    ] {
        let mut a = vec!["curvature", path.as_str(), "--out", stem.to_str().unwrap()];
        a.extend(args.iter().copied());
        let (code, _, err) = routh(&a);
        assert_eq!(code, 2, "{args:?}");
        assert!(err.contains(expected), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gait_reports_exact_displacement_area_rule_and_series() {
    let path = model("three_link_swimmer");
    let (code, out, err) = routh(&[
        "gait",
        &path,
        "--circle",
        "0,0,0.5",
        "--omega",
        "3.141592653589793",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("net g(T) - g(0) (spatial)          (-1.171318656e0)"),
        "{out}"
    );
    assert!(
        out.contains("area rule -int(DA)                 (-1.171318656e0)"),
        "{out}"
    );
    // Reversed: the other way.
    let (_, out, _) = routh(&["gait", &path, "--circle", "0,0,0.5", "--clockwise"]);
    assert!(out.contains("(+1.171318656e0)"), "{out}");
    // SE(2), a sum of sinusoids on the kinematic car.
    let car = model("kinematic_car");
    let (code, out, err) = routh(&[
        "gait",
        &car,
        "--sinusoid",
        "phi:0.3",
        "--sinusoid",
        "nu:0.5:1:1.5707963267948966",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("series exp(O1 + O2)"), "{out}");
    for (args, expected) in [
        (vec!["--omega", "1"], "give exactly one gait"),
        (vec!["--circle", "0,0"], "3 numbers expected, 2 given"),
        (
            vec!["--sinusoid", "psi:1"],
            "`psi` is not a shape coordinate",
        ),
        (
            vec!["--circle", "0,0,1", "--omega", "-1"],
            "must be a positive frequency",
        ),
    ] {
        let mut a = vec!["gait", path.as_str()];
        a.extend(args.iter().copied());
        let (code, _, err) = routh(&a);
        assert_eq!(code, 2, "{args:?}");
        assert!(err.contains(expected), "{args:?}: {err}");
    }
}

#[test]
fn controllability_of_the_kinematic_car() {
    let (code, out, err) = routh(&["controllability", &model("kinematic_car")]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("LARC (Chow): yes (rank 5 at level 4)"),
        "{out}"
    );
    assert!(
        out.contains("fiber controllable (𝔤 = 𝔥_1 + 𝔥_2 + …, Theorem 4.2.2): yes"),
        "{out}"
    );
    // At a singular steering angle the rank at the point is lost.
    let (code, out, _) = routh(&[
        "controllability",
        &model("kinematic_car"),
        "--at",
        "phi=1.5707963267948966",
    ]);
    assert_eq!(code, 0);
    assert!(
        out.contains("singular") || out.contains("Singular"),
        "{out}"
    );
}

#[test]
fn reproduce_writes_every_chapter_with_its_numbers() {
    let dir = std::env::temp_dir().join(format!("routh-repro-{}", std::process::id()));
    let (code, out, err) = routh(&["reproduce", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("wrote"), "{out}");
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for c in [3, 4, 5, 6, 8] {
        assert!(report.contains(&format!("## Chapter {c}:")), "chapter {c}");
        assert!(dir.join(format!("chapter{c}/report.md")).is_file());
    }
    // Every embedded figure exists, as PNG and SVG.
    for line in report.lines().filter(|l| l.starts_with("![")) {
        let file = line.split("](").nth(1).unwrap().trim_end_matches(')');
        let png = dir.join(file);
        assert!(png.is_file(), "{}", png.display());
        assert!(png.with_extension("svg").is_file(), "{}", png.display());
    }
    // The numbers behind the figures: Chapter 3's slopes, Chapter 6's gaits
    // (the small gait farther, the other way), Table 5's first block.
    assert!(
        report.contains("gives slopes 1.000 (Case A), 0.999 (Case B), 0.999 (Case C)"),
        "{report}"
    );
    let (_, gaits) = csv(&std::fs::read_to_string(dir.join("chapter6/gaits.csv"))
        .unwrap()
        .lines()
        .map(|l| l.split(',').skip(1).take(5).collect::<Vec<_>>().join(","))
        .collect::<Vec<_>>()
        .join("\n"));
    let (big, small) = (gaits[0][4], gaits[1][4]);
    assert!(
        big > 0.0 && small < 0.0 && -small > 3.0 * big,
        "{big} {small}"
    );
    let t5 = std::fs::read_to_string(dir.join("chapter8/table5.csv")).unwrap();
    assert_eq!(
        t5.lines()
            .skip(1)
            .take(9)
            .filter(|l| l.ends_with(",yes"))
            .count(),
        9,
        "{t5}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    // An unknown chapter is an error.
    let (code, _, err) = routh(&["reproduce", "7", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("no chapter 7"), "{err}");
}

#[test]
fn analysis_commands_run_on_every_bundled_model() {
    let dir = std::env::temp_dir().join(format!("routh-every-{}", std::process::id()));
    let names = std::fs::read_dir(format!("{}/../../models", env!("CARGO_MANIFEST_DIR")))
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            if p.extension()? != "model" {
                return None;
            }
            Some(p.file_stem()?.to_str()?.to_string())
        });
    let mut count = 0;
    for name in names {
        count += 1;
        let path = model(&name);
        // Every model's first shape coordinate is phi.
        let (code, out, err) = routh(&["gait", &path, "--sinusoid", "phi:0.2"]);
        assert_eq!(code, 0, "{name}: {err}");
        assert!(out.contains("net g(T) - g(0)"), "{name}: {out}");
        let (code, out, err) = routh(&["controllability", &path, "--depth", "3"]);
        assert_eq!(code, 0, "{name}: {err}");
        assert!(out.starts_with("controllability of"), "{name}: {out}");
        let stem = dir.join(&name);
        let (code, out, err) = routh(&[
            "curvature",
            &path,
            "--grid",
            "11",
            "--out",
            stem.to_str().unwrap(),
        ]);
        let two = [
            "stokes_car",
            "car_on_ice",
            "kinematic_car",
            "three_link_swimmer",
        ]
        .contains(&name.as_str());
        if two {
            assert_eq!(code, 0, "{name}: {err}");
            assert!(out.contains("wrote"), "{name}: {out}");
        } else {
            assert_eq!(code, 2, "{name}: {out}");
            assert!(err.contains("a curvature plane needs two"), "{name}: {err}");
        }
    }
    assert_eq!(count, 12);
    let _ = std::fs::remove_dir_all(&dir);
}
