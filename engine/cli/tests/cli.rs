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
    // A budget exceeded is a run-time failure; an undefined expression is
    // the argument's fault.
    let (code, _, err) = routh(&["simplify", "(a + b)^100000"]);
    assert_eq!(code, 1);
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

/// The path of a model of `models/classic/`.
fn classic(name: &str) -> String {
    format!(
        "{}/../../models/classic/{name}.model",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// The names of the bundled models (`models/*.model`), sorted.
fn bundled() -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(format!("{}/../../models", env!("CARGO_MANIFEST_DIR")))
            .unwrap()
            .filter_map(|e| {
                let p = e.ok()?.path();
                if p.extension()? != "model" {
                    return None;
                }
                Some(p.file_stem()?.to_str()?.to_string())
            })
            .collect();
    names.sort();
    names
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
    assert!(
        out.starts_with("{\n  \"schema_version\": 1,\n  \"model\": \"stokes_car\""),
        "{out}"
    );
    assert!(out.contains("\"locked_inertia\": null"), "{out}");
    let (code, out, _) = routh(&["derive", &model("beanie_damped_b"), "--verify", "20"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("verified against the unreduced equations at 20 states"),
        "{out}"
    );
}

#[test]
fn derive_prints_a_sympy_script() {
    let (code, out, err) = routh(&["derive", &model("chaplygin_beanie"), "--format", "sympy"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with("# The reduction of `chaplygin_beanie`"),
        "{out}"
    );
    assert!(out.contains("from sympy import Matrix, sympify"), "{out}");
    assert!(
        out.contains(r#"locked_inertia = Matrix(sympify([["m", "0", "0"], ["0", "m", "l*m"], ["0", "l*m", "J_B + J_J + l**2*m"]]))"#),
        "{out}"
    );
    assert!(out.contains("viscosity_tensor = None"), "{out}");
    assert!(
        out.contains(r#"state = ["x", "y", "theta", "p_1", "p_2", "phi"]"#),
        "{out}"
    );
    assert!(
        out.contains("reduced_lagrangian = sympify(\"(J_B*phi_d**2"),
        "{out}"
    );
    // The swimmer's `beta` is SymPy's beta function unless spelled as a symbol.
    let (code, out, _) = routh(&[
        "derive",
        &model("three_link_swimmer"),
        "--format",
        "sympy",
        "--at",
        "phi=0.3",
    ]);
    assert_eq!(code, 0);
    assert!(out.starts_with("# at phi = 0.3"), "{out}");
    assert!(out.contains("Symbol('beta')"), "{out}");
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
    // The model checks; its reduction refuses it, pointing at the
    // Lagrangian: bad input.
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(
        err.contains("not SE2-invariant: the term `-g*m*y`"),
        "{err}"
    );
    assert!(err.contains("heavy.model:5:1"), "{err}");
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
    // --out names a directory, created if missing; the file is named
    // after the model.
    let dir = std::env::temp_dir()
        .join(format!("routh-sim-{}", std::process::id()))
        .join("new");
    let file = dir.join("chaplygin_beanie_heading_control.csv");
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
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.ends_with(&format!("wrote 5 rows to {}", file.display())),
        "{out}"
    );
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
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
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
            "`psi` is not a coordinate of the model (its coordinates: x, y, theta, phi; its momenta: p_x, p_y, p_theta)",
        ),
        (
            vec!["--input", "theta'=1"],
            "`theta` is not a shape coordinate",
        ),
        (vec!["--input", "phi=1"], "write `phi'=EXPR` (velocity)"),
        (vec!["--input", "phi'=1 + q"], "unknown name `q`"),
        (
            vec!["--input", "phi'=1", "--init", "phi'=2"],
            "`phi` is driven in velocity, and its drive gives phi' = 1 at t = 0, not 2",
        ),
        (
            vec!["--t-end", "1e300"],
            "the time span, 1e300, is beyond the longest that routh integrates (1e12)",
        ),
        (
            vec!["--samples", "1000000000"],
            "1000000000 samples are more than routh writes (100000000",
        ),
        (
            vec!["--init", "p_theta=1", "--init", "theta'=3"],
            "the given momenta (p_theta) make theta' =",
        ),
        (vec!["--solver", "euler"], "unknown solver `euler`"),
        (
            vec!["--t-end", "-1"],
            "must be finite and after the start time",
        ),
    ] {
        let mut a = vec!["simulate", beanie.as_str()];
        a.extend(args.iter().copied());
        let (code, out, err) = routh(&a);
        assert_eq!(code, 2, "{args:?}: {out}");
        assert!(err.contains(expected), "{args:?}: {err}");
    }
    // A solver failure is a run-time failure.
    let (code, _, err) = routh(&["simulate", &beanie, "--input", "phi''=1/(t - 1)"]);
    assert_eq!(code, 1);
    assert!(err.contains("step size underflow at t = 0.99"), "{err}");
    let (code, _, err) = routh(&["simulate", &chaplygin, "--init", "y'=1"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("violate constraint 1 (x'*sin(theta) - y'*cos(theta) = 0)"),
        "{err}"
    );
}

/// Momenta may be given instead of velocities, and a velocity-driven
/// coordinate's velocity when it is the drive's.
#[test]
fn simulate_starts_from_momenta_and_agreeing_drives() {
    let board = classic("snakeboard");
    let (code, out, err) = routh(&[
        "simulate",
        &board,
        "--init",
        "phi=0.3",
        "--init",
        "p_1=0.5",
        "--samples",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("from the constraints"), "{err}");
    let first: Vec<f64> = out
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // t, x, y, theta, psi, phi, x', y', theta', psi', phi', p_1: the
    // momentum as given, and velocities in the constrained fiber (no
    // sideways slip: y' = 0 with theta = 0).
    assert_eq!(first[11], 0.5);
    assert_eq!(first[7], 0.0);
    assert!(first[6] > 0.0 && first[8] > 0.0, "{first:?}");
    // The sleigh's heading rate is free under its one constraint.
    let sleigh = classic("chaplygin_sleigh");
    let (code, _, err) = routh(&["simulate", &sleigh, "--init", "x'=1", "--samples", "3"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("note: theta' is free under the constraints and started at 0"),
        "{err}"
    );
    let beanie = model("beanie");
    let (code, _, err) = routh(&[
        "simulate",
        &beanie,
        "--input",
        "phi'=1 + t",
        "--init",
        "phi'=1",
        "--samples",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = routh(&["simulate", &board, "--init", "p_7=1"]);
    assert_eq!(code, 2);
    assert!(err.contains("its momenta: p_1"), "{err}");
}

/// Velocities not given follow from the constraints, and the run says so.
#[test]
fn simulate_completes_the_velocities_from_the_constraints() {
    let board = classic("snakeboard");
    let (code, out, err) = routh(&[
        "simulate",
        &board,
        "--init",
        "phi=0.3",
        "--init",
        "x'=1",
        "--input",
        "phi'=0.5*cos(t)",
        "--input",
        "psi'=sin(t)",
        "--samples",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("note: y' = 0.000000, theta' = 0.618672 from the constraints"),
        "{err}"
    );
    let first = out.lines().nth(1).unwrap();
    assert!(first.starts_with("0,0,0,0,0,0.3,"), "{first}");
}

#[test]
fn curvature_writes_heat_maps_and_the_grid() {
    let dir = std::env::temp_dir().join(format!("routh-curv-{}", std::process::id()));
    let path = model("three_link_swimmer");
    let (code, out, err) = routh(&[
        "curvature",
        &path,
        "--grid",
        "21",
        "--gait",
        "0,0,0.3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("peak at (phi = 0.000000, beta = 0.000000): 2.666667e0"),
        "{out}"
    );
    let stem = dir.join("three_link_swimmer_curvature");
    let files: Vec<String> = ["png", "svg", "csv"]
        .iter()
        .map(|ext| stem.with_extension(ext).display().to_string())
        .collect();
    assert!(
        out.ends_with(&format!("wrote {}", files.join(", "))),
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
        let mut a = vec!["curvature", path.as_str(), "--out", dir.to_str().unwrap()];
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
        out.contains("cBVI: area rule -int(DA)           (-1.171318656e0)"),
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
    for c in [3, 4, 5, 6, 7, 8, 9] {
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
    let table = std::fs::read_to_string(dir.join("chapter6/gaits.csv")).unwrap();
    let rows: Vec<Vec<&str>> = table
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let num = |r: usize, c: usize| -> f64 { rows[r][c].parse().expect("a number") };
    let (big, small) = (num(0, 5), num(1, 5));
    assert!(
        big > 0.0 && small < 0.0 && -small > 3.0 * big,
        "{big} {small}"
    );
    // The optimal gait: the most efficient of the three, and (abelian) its
    // simulated, exact and area-rule displacements agree.
    assert_eq!(rows[2][0], "optimal (4 harmonics)");
    assert!(num(2, 7) > num(0, 7).abs().max(num(1, 7).abs()), "{table}");
    assert!(
        (num(2, 3) - num(2, 5)).abs() < 1e-5 && (num(2, 3) - num(2, 4)).abs() < 1e-5,
        "{table}"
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
    // Chapter 7's threshold gain and Chapter 9's Table 7: the guided run in
    // the vortices sweeps its tail far less per metre than the free one.
    assert!(
        report.contains("The threshold gain, by bisection"),
        "{report}"
    );
    let t7 = std::fs::read_to_string(dir.join("chapter9/table7.csv")).unwrap();
    let rows: Vec<Vec<&str>> = t7.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert!(
        rows[0][0].starts_with("free") && rows[1][0].starts_with("guided"),
        "{t7}"
    );
    let per_metre = |r: usize| -> f64 { rows[r][7].parse().expect("a number") };
    assert!(per_metre(1) < 0.1 * per_metre(0), "{t7}");
    let _ = std::fs::remove_dir_all(&dir);
    // An unknown chapter is an error.
    let (code, _, err) = routh(&["reproduce", "10", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("no chapter 10"), "{err}");
}

#[test]
fn analysis_commands_run_on_every_bundled_model() {
    let dir = std::env::temp_dir().join(format!("routh-every-{}", std::process::id()));
    let mut count = 0;
    for name in bundled() {
        count += 1;
        let path = model(&name);
        // Every model's first shape coordinate is phi.
        let (code, out, err) = routh(&["gait", &path, "--sinusoid", "phi:0.2"]);
        assert_eq!(code, 0, "{name}: {err}");
        assert!(out.contains("net g(T) - g(0)"), "{name}: {out}");
        let (code, out, err) = routh(&["controllability", &path, "--depth", "3"]);
        assert_eq!(code, 0, "{name}: {err}");
        assert!(out.starts_with("controllability of"), "{name}: {out}");
        let (code, out, err) = routh(&[
            "curvature",
            &path,
            "--grid",
            "11",
            "--out",
            dir.to_str().unwrap(),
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

/// Runs `routh` with `args` in the directory `cwd`; returns (exit code,
/// stdout, stderr).
fn routh_in(cwd: &std::path::Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_routh"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("runs the binary");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).trim_end().to_string(),
        String::from_utf8_lossy(&out.stderr).trim_end().to_string(),
    )
}

/// A fresh, empty scratch directory for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("routh-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn exit_codes_tell_usage_and_model_errors_from_run_time_failures() {
    // Documented in --help.
    let (code, out, _) = routh(&["--help"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("Exit status:\n  0  success\n  1  run-time failure"),
        "{out}"
    );
    assert!(out.contains("  2  usage or model-file error"), "{out}");
    let swimmer = model("three_link_swimmer");
    // Usage errors: clap's own (an unknown flag, a bad flag value) and
    // routh's (a setting it cannot read).
    for args in [
        vec!["check", &swimmer, "--frobnicate"],
        vec!["check", &swimmer, "--format", "xml"],
        vec!["curvature", &swimmer, "--grid", "many"],
        vec!["gait", &swimmer, "--circle", "0,0"],
        vec!["controllability", &swimmer, "--param", "m"],
    ] {
        let (code, out, err) = routh(&args);
        assert_eq!((code, out.as_str()), (2, ""), "{args:?}: {err}");
    }
    // Model-file errors: a missing file, a model that does not check.
    let dir = scratch("codes");
    let broken = dir.join("broken.model");
    std::fs::write(
        &broken,
        "model broken\ngroup SO2(theta)\nlagrangian = 1/2*J*theta'^2\n",
    )
    .unwrap();
    for args in [
        vec!["derive", "no/such/file.model"],
        vec!["simulate", "no/such/file.model"],
        vec!["derive", broken.to_str().unwrap()],
        vec!["controllability", broken.to_str().unwrap()],
        vec!["gait", broken.to_str().unwrap(), "--sinusoid", "theta:1"],
    ] {
        let (code, _, err) = routh(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.starts_with("error: cannot read `no/such/file.model`")
                || err.contains("broken.model:3:"),
            "{args:?}: {err}"
        );
    }
    // --out names a directory: a file there is a usage error, a directory
    // that cannot be created a run-time failure.
    let file = dir.join("file");
    std::fs::write(&file, "").unwrap();
    let beanie = model("beanie");
    let (code, _, err) = routh(&["simulate", &beanie, "--out", file.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is not a directory"), "{err}");
    let under_file = file.join("sub");
    for args in [
        vec!["simulate", &beanie, "--out", under_file.to_str().unwrap()],
        vec![
            "curvature",
            &swimmer,
            "--grid",
            "5",
            "--out",
            under_file.to_str().unwrap(),
        ],
        vec!["reproduce", "8", "--out", under_file.to_str().unwrap()],
    ] {
        let (code, _, err) = routh(&args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.starts_with("error: cannot create `"), "{args:?}: {err}");
    }
    // Run-time failures: the solver (in `simulate_errors_name_the_setting`),
    // the reduction (in `derive_refuses_a_model_that_is_not_invariant`).
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn out_is_the_directory_files_are_written_into() {
    let dir = scratch("out");
    let swimmer = model("three_link_swimmer");
    // Without --out, into the current directory, named after the model.
    let (code, out, err) = routh_in(&dir, &["curvature", &swimmer, "--grid", "5"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.ends_with("wrote three_link_swimmer_curvature.png, three_link_swimmer_curvature.svg, three_link_swimmer_curvature.csv"),
        "{out}"
    );
    let (code, out, err) = routh_in(&dir, &["gait", &swimmer, "--circle", "0,0,0.5", "--plot"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.ends_with("wrote three_link_swimmer_gait.png, three_link_swimmer_gait.svg"),
        "{out}"
    );
    // With --out, into that directory (created), the CSV too.
    let (code, out, err) = routh_in(
        &dir,
        &[
            "gait", &swimmer, "--circle", "0,0,0.5", "--plot", "--out", "a/b",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        out.ends_with("wrote a/b/three_link_swimmer_gait.csv, a/b/three_link_swimmer_gait.png, a/b/three_link_swimmer_gait.svg"),
        "{out}"
    );
    // A dot in --out is part of the directory's name.
    let (code, out, err) = routh_in(
        &dir,
        &["curvature", &swimmer, "--grid", "5", "--out", "c.d"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(out.ends_with("wrote c.d/three_link_swimmer_curvature.png, c.d/three_link_swimmer_curvature.svg, c.d/three_link_swimmer_curvature.csv"), "{out}");
    let mut written: Vec<String> = Vec::new();
    let mut walk = vec![dir.clone()];
    while let Some(d) = walk.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk.push(p);
            } else {
                assert!(
                    std::fs::metadata(&p).unwrap().len() > 100,
                    "{}",
                    p.display()
                );
                written.push(p.strip_prefix(&dir).unwrap().display().to_string());
            }
        }
    }
    written.sort();
    assert_eq!(
        written,
        [
            "a/b/three_link_swimmer_gait.csv",
            "a/b/three_link_swimmer_gait.png",
            "a/b/three_link_swimmer_gait.svg",
            "c.d/three_link_swimmer_curvature.csv",
            "c.d/three_link_swimmer_curvature.png",
            "c.d/three_link_swimmer_curvature.svg",
            "three_link_swimmer_curvature.csv",
            "three_link_swimmer_curvature.png",
            "three_link_swimmer_curvature.svg",
            "three_link_swimmer_gait.png",
            "three_link_swimmer_gait.svg",
        ]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn completions_for_every_shell() {
    let (code, out, err) = routh(&["completions", "bash"]);
    assert_eq!(code, 0, "{err}");
    for sub in [
        "simplify",
        "diff",
        "check",
        "derive",
        "codegen",
        "simulate",
        "curvature",
        "gait",
        "controllability",
        "reproduce",
        "completions",
    ] {
        assert!(out.contains(sub), "bash: no `{sub}`");
    }
    assert!(out.contains("complete -F _routh"), "{out}");
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let (code, out, err) = routh(&["completions", shell]);
        assert_eq!(code, 0, "{shell}: {err}");
        assert!(out.contains("controllability"), "{shell}");
    }
    let (code, _, _) = routh(&["completions", "tcsh"]);
    assert_eq!(code, 2);
}

/// The JSON Schema `docs/schema/NAME.schema.json`, checked against the
/// 2020-12 meta-schema, as a validator.
fn schema(name: &str) -> jsonschema::Validator {
    let path = format!(
        "{}/../../docs/schema/{name}.schema.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let schema: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        schema["$schema"], "https://json-schema.org/draft/2020-12/schema",
        "{name}"
    );
    jsonschema::meta::validate(&schema).unwrap_or_else(|e| panic!("{name}: {e}"));
    jsonschema::draft202012::new(&schema).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Runs a `--format json` command; checks that the document is versioned
/// (`schema_version` first) and valid against `schema`; returns it.
fn json_of(schema: &jsonschema::Validator, args: &[&str]) -> serde_json::Value {
    let (code, out, err) = routh(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    assert!(
        out.starts_with("{\n  \"schema_version\": 1,\n"),
        "{args:?}: {out}"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}\n{out}"));
    let errors: Vec<String> = schema
        .iter_errors(&doc)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(errors.is_empty(), "{args:?}:\n{}", errors.join("\n"));
    doc
}

#[test]
fn json_documents_match_their_schemas_for_every_bundled_model() {
    let [derive, check, curvature, gait, controllability] =
        ["derive", "check", "curvature", "gait", "controllability"].map(schema);
    let dir = scratch("json");
    let out = dir.to_str().unwrap();
    let two_shapes = [
        "stokes_car",
        "car_on_ice",
        "kinematic_car",
        "three_link_swimmer",
    ];
    let mut paths = Vec::new();
    for name in bundled() {
        let name = name.as_str();
        let path = model(name);
        let doc = json_of(&derive, &["derive", &path, "--format", "json"]);
        assert_eq!(doc["model"], name);
        json_of(&check, &["check", &path, "--format", "json"]);
        let doc = json_of(
            &controllability,
            &["controllability", &path, "--depth", "3", "--format", "json"],
        );
        assert_eq!(doc["model"], name);
        json_of(
            &gait,
            &["gait", &path, "--sinusoid", "phi:0.2", "--format", "json"],
        );
        if two_shapes.contains(&name) {
            let doc = json_of(
                &curvature,
                &[
                    "curvature",
                    &path,
                    "--grid",
                    "9",
                    "--out",
                    out,
                    "--format",
                    "json",
                ],
            );
            assert_eq!(doc["files"].as_array().unwrap().len(), 3, "{name}");
        }
        paths.push(path);
    }
    // All models at once; the other kinds of gait; a singular point.
    let mut all = vec!["check", "--format", "json"];
    all.extend(paths.iter().map(String::as_str));
    let doc = json_of(&check, &all);
    assert_eq!(doc["models"].as_array().unwrap().len(), paths.len());
    let swimmer = model("three_link_swimmer");
    let doc = json_of(
        &gait,
        &[
            "gait",
            &swimmer,
            "--ellipse",
            "0.1,0,0.5,0.3,0.2",
            "--clockwise",
            "--plot",
            "--out",
            out,
            "--format",
            "json",
        ],
    );
    assert_eq!(doc["gait"]["direction"], "clockwise");
    assert_eq!(doc["files"].as_array().unwrap().len(), 3);
    let car = model("kinematic_car");
    let doc = json_of(
        &controllability,
        &[
            "controllability",
            &car,
            "--at",
            "phi=1.5707963267948966",
            "--format",
            "json",
        ],
    );
    assert_eq!(
        doc["horizontal"][0]["tower"]["levels"][0]["point_rank"],
        "singular"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn json_carries_the_text_numbers_in_full_precision() {
    let swimmer = model("three_link_swimmer");
    let (_, text, _) = routh(&[
        "gait",
        &swimmer,
        "--circle",
        "0,0,0.5",
        "--omega",
        "3.141592653589793",
    ]);
    let (code, out, err) = routh(&[
        "gait",
        &swimmer,
        "--circle",
        "0,0,0.5",
        "--omega",
        "3.141592653589793",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{err}");
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    let net = doc["displacement"][0].as_f64().unwrap();
    assert!(
        text.contains(&format!("net g(T) - g(0) (spatial)          ({net:+.9e})")),
        "{net} {text}"
    );
    assert_eq!(doc["period"], 2.0);
    assert_eq!(doc["gait"]["omega"], std::f64::consts::PI);
    let (_, out, _) = routh(&["check", &model("beanie"), "--format", "json"]);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    let m = &doc["models"][0];
    assert_eq!(m["parameters"][1]["name"], "l");
    assert_eq!(m["parameters"][1]["value"], 0.5);
    assert_eq!(m["drives"][0]["law"], serde_json::Value::Null);
    let (_, out, _) = routh(&[
        "controllability",
        &model("kinematic_car"),
        "--format",
        "json",
    ]);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    let tower = &doc["horizontal"][0]["tower"];
    assert_eq!(tower["verdict"]["result"], "yes");
    assert_eq!(tower["verdict"]["depth"], 4);
}

/// A change to a JSON document.
type Mutation = fn(&mut serde_json::Value);

#[test]
fn the_schemas_reject_what_routh_does_not_print() {
    let gait = schema("gait");
    let (_, out, _) = routh(&[
        "gait",
        &model("three_link_swimmer"),
        "--circle",
        "0,0,0.5",
        "--format",
        "json",
    ]);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(gait.is_valid(&doc));
    let mutations: [(&str, Mutation); 6] = [
        ("a missing key", |d| {
            d.as_object_mut().unwrap().remove("period");
        }),
        ("an extra key", |d| {
            d["extra"] = 1.into();
        }),
        ("another version", |d| d["schema_version"] = 2.into()),
        ("a number as a string", |d| d["period"] = "6.28".into()),
        ("a null where a number must be", |d| {
            d["displacement"][0] = serde_json::Value::Null
        }),
        ("an unknown gait", |d| d["gait"]["kind"] = "square".into()),
    ];
    for (what, mutate) in mutations {
        let mut bad = doc.clone();
        mutate(&mut bad);
        assert!(!gait.is_valid(&bad), "{what} passed");
    }
    // The derive report: a matrix entry that is neither an expression nor
    // (under --at) a number.
    let derive = schema("derive");
    let (_, out, _) = routh(&["derive", &model("beanie"), "--format", "json"]);
    let mut doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(derive.is_valid(&doc));
    doc["objects"]["locked_inertia"][0][0] = 1.into();
    assert!(derive.is_valid(&doc));
    doc["objects"]["locked_inertia"][0][0] = true.into();
    assert!(!derive.is_valid(&doc));
    doc["objects"]["locked_inertia"][0][0] = "".into();
    assert!(!derive.is_valid(&doc));
}

#[test]
fn new_chain_writes_a_model_that_derives() {
    let dir = std::env::temp_dir().join(format!("routh-new-chain-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (code, out, err) = routh(&[
        "new",
        "chain",
        "--links",
        "4",
        "--physics",
        "rft",
        "--base",
        "link:1",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("chain4_rft.model"), "{out}");
    let path = dir.join("chain4_rft.model");
    let (code, out, err) = routh(&["derive", "--verify", "5", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("implicit: V_hess A_Stokes = C"), "{out}");
    assert!(out.contains("max relative error"), "{out}");
    // The JSON names the implicit objects and their systems.
    let doc = json_of(
        &schema("derive"),
        &["derive", path.to_str().unwrap(), "--format", "json"],
    );
    let implicit = doc["implicit"].as_array().expect("implicit objects");
    assert_eq!(implicit[0]["name"], "A_Stokes");
    assert_eq!(implicit[0]["unknowns"][0][0], "As_x_a_1");
    assert_eq!(doc["objects"]["stokes_connection"][0][0], "As_x_a_1");
    assert_eq!(implicit[0]["matrix"].as_array().unwrap().len(), 3);
    // At a shape point the objects of the shape are numbers, the same in
    // every format; an unknown name is refused.
    let p = path.to_str().unwrap();
    let at = ["--at", "a_1=0.3", "--at", "a_2=-0.2", "--at", "a_3=0.1"];
    let doc = json_of(
        &schema("derive"),
        &[&["derive", p, "--format", "json"][..], &at[..]].concat(),
    );
    let a = doc["objects"]["stokes_connection"][2][0]
        .as_f64()
        .expect("a number");
    let (code, text, err) = routh(&[&["derive", p][..], &at[..]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(
        text.starts_with("at a_1 = 0.3, a_2 = -0.2, a_3 = 0.1"),
        "{text}"
    );
    assert!(text.contains(&format!("{a}")), "{a} in\n{text}");
    let (code, _, err) = routh(&["derive", p, "--at", "b=1"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("`b` is neither a shape coordinate nor a parameter"),
        "{err}"
    );
    // A setting that makes no chain is a usage error naming it.
    let (code, _, err) = routh(&["new", "chain", "--links", "3", "--base", "link:7"]);
    assert_eq!(code, 2);
    assert!(err.contains("link:7"), "{err}");
    let (code, _, err) = routh(&["new", "chain", "--links", "3", "--lengths", "1,2"]);
    assert_eq!(code, 2);
    assert!(err.contains("--lengths"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn derive_shows_a_large_implicit_metric_by_its_definition_and_its_entries_on_request() {
    let dir = std::env::temp_dir().join(format!("routh-implicit-metric-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let args = [
        "new",
        "chain",
        "--links",
        "5",
        "--physics",
        "ellipse",
        "--base",
        "com",
        "--out",
        d,
    ];
    let (code, _, err) = routh(&args);
    assert_eq!(code, 0, "{err}");
    let p = dir.join("chain5_ellipse.model");
    let p = p.to_str().unwrap();
    // The report's section on the metric.
    let metric = |args: &[&str]| {
        let (code, text, err) = routh(args);
        assert_eq!(code, 0, "{err}");
        text.split("\n\n")
            .find(|s| s.starts_with("reduced shape metric"))
            .expect("a reduced shape metric")
            .to_string()
    };
    // The text stands one line for the metric's entries.
    let section = metric(&["derive", p]);
    assert!(
        section.contains("implicit: a 4×4 matrix in the unknowns of A_mech"),
        "{section}"
    );
    // The JSON writes them: expressions in A_mech's unknowns, symmetric.
    let doc = json_of(&schema("derive"), &["derive", p, "--format", "json"]);
    let m = &doc["objects"]["reduced_shape_metric"];
    assert_eq!(m.as_array().map(Vec::len), Some(4), "{m}");
    let e = m[1][2].as_str().expect("an expression");
    assert!(e.contains("A_theta_a_"), "{e}");
    assert_eq!(m[1][2], m[2][1]);
    // At a point, every format shows their numbers, the same ones.
    let at = ["--at", "a_1=0.3", "--at", "a_3=-0.4"];
    let doc = json_of(
        &schema("derive"),
        &[&["derive", p, "--format", "json"][..], &at[..]].concat(),
    );
    let m13 = doc["objects"]["reduced_shape_metric"][0][2]
        .as_f64()
        .expect("a number");
    let m00 = doc["objects"]["reduced_shape_metric"][0][0]
        .as_f64()
        .expect("a number");
    assert!(m00 > 0.0, "a positive definite metric: {m00}");
    let section = metric(&[&["derive", p][..], &at[..]].concat());
    assert!(!section.contains("implicit"), "{section}");
    assert!(section.contains(&format!("{m13}")), "{m13} in\n{section}");
    let _ = std::fs::remove_dir_all(dir);
}

/// The trajectory streams as it is computed: to standard output or to
/// `--out`, the same text; a run refused before its first row writes
/// nothing; samples closer than floating point can tell apart are refused.
#[test]
fn simulate_streams_its_trajectory() {
    let beanie = model("beanie");
    let args = [
        "simulate",
        &beanie,
        "--input",
        "phi'=cos(t)",
        "--samples",
        "2001",
    ];
    let (code, stdout, err) = routh(&args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(stdout.lines().count(), 2002, "a header and 2001 rows");
    let dir = scratch("stream");
    let mut to_file = args.to_vec();
    to_file.extend(["--out", dir.to_str().unwrap()]);
    let (code, out, err) = routh(&to_file);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("wrote 2001 rows"), "{out}");
    let file = std::fs::read_to_string(dir.join("beanie.csv")).unwrap();
    assert_eq!(file.trim_end(), stdout.trim_end());

    let chaplygin = model("chaplygin_beanie");
    let refused = scratch("stream-refused");
    let (code, out, _) = routh(&[
        "simulate",
        &chaplygin,
        "--init",
        "y'=1",
        "--out",
        refused.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{out}");
    assert!(!refused.join("chaplygin_beanie.csv").exists());

    let (code, out, err) = routh(&["simulate", &beanie, "--samples", "100000000000000000"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.is_empty(), "{out}");
    assert!(err.contains("are more than routh writes"), "{err}");
}

#[test]
fn optimize_finds_a_stationary_gait_and_refuses_bad_settings() {
    let path = model("three_link_swimmer");
    let doc = json_of(
        &schema("optimize"),
        &[
            "optimize",
            &path,
            "--harmonics",
            "1",
            "--samples",
            "5",
            "--format",
            "json",
        ],
    );
    let out = doc.to_string();
    let eff = doc["efficiency"].as_f64().unwrap();
    assert!(
        eff > doc["start_efficiency"].as_f64().unwrap().abs(),
        "{out}"
    );
    assert!(doc["gradient_norm"].as_f64().unwrap() < 1e-6, "{out}");
    // Abelian: the efficiency is the displacement over the cost.
    let d = doc["displacement"][0].as_f64().unwrap();
    assert!(
        (d / doc["cost"].as_f64().unwrap() - eff).abs() < 1e-12,
        "{out}"
    );
    assert_eq!(doc["t"].as_array().unwrap().len(), 5);
    assert_eq!(doc["samples"][0].as_array().unwrap().len(), 2);
    assert_eq!(doc["coordinates"], "model");
    // In minimum-perturbation coordinates, on Purcell's swimmer: an
    // optimum there too, its displacement in that frame.
    let purcell = format!(
        "{}/../../models/classic/purcell_swimmer.model",
        env!("CARGO_MANIFEST_DIR")
    );
    let optimal = json_of(
        &schema("optimize"),
        &[
            "optimize",
            &purcell,
            "--harmonics",
            "1",
            "--coordinates",
            "optimal",
            "--format",
            "json",
        ],
    );
    assert_eq!(optimal["coordinates"], "optimal");
    assert!(
        optimal["gradient_norm"].as_f64().unwrap() < 1e-6,
        "{optimal}"
    );
    assert!(optimal["efficiency"].as_f64().unwrap() > 0.0, "{optimal}");
    // Over three shape coordinates there is no plane for the frame.
    let dir = std::env::temp_dir().join(format!("routh-opt-frame-{}", std::process::id()));
    let (code, _, err) = routh(&[
        "new",
        "chain",
        "--links",
        "4",
        "--physics",
        "rft",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let chain = std::fs::read_dir(&dir)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let (code, _, err) = routh(&[
        "optimize",
        chain.to_str().unwrap(),
        "--coordinates",
        "optimal",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("a plane of two shape coordinates, and --shape optimises 3"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    for (args, want) in [
        (&["--direction", "theta"][..], "not a group coordinate"),
        (&["--cost", "effort"][..], "unknown cost `effort`"),
        (&["--shape", "phi"][..], "two shape coordinates or more"),
        (&["--box", "phi=1:0"][..], "LO must be below HI"),
    ] {
        let mut a = vec!["optimize", path.as_str()];
        a.extend_from_slice(args);
        let (code, _, err) = routh(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn optimize_prices_torque_and_power_and_writes_the_torques() {
    let dir = scratch("optimize-torque");
    let out = dir.to_str().unwrap();
    // A free-floating snake at zero momentum keeps its centre of mass: it
    // can only turn (the falling cat), so it is optimised for θ.
    let snake = classic("floating_snake");
    let optimize = schema("optimize");
    for cost in ["torque", "power"] {
        let doc = json_of(
            &optimize,
            &[
                "optimize",
                &snake,
                "--harmonics",
                "1",
                "--cost",
                cost,
                "--samples",
                "9",
                "--direction",
                "theta",
                "--circle",
                "0.5,0.5,0.4",
                "--format",
                "json",
                "--out",
                out,
            ],
        );
        let text = doc.to_string();
        assert_eq!(doc["cost_kind"], cost);
        // |τ·ṙ| is not differentiable where the power changes sign: BFGS
        // stops there with the gradient it reports.
        if cost == "torque" {
            assert!(
                doc["gradient_norm"].as_f64().unwrap() < 1e-6,
                "{cost}: {text}"
            );
        }
        let eff = doc["efficiency"].as_f64().unwrap();
        assert!(
            eff > 2.0 * doc["start_efficiency"].as_f64().unwrap().abs(),
            "{cost}: {text}"
        );
        // The efficiency is the rotation over the cost.
        let d = doc["displacement"][2].as_f64().unwrap();
        assert!(
            (d / doc["cost"].as_f64().unwrap() - eff).abs() < 1e-12,
            "{text}"
        );
        let table = std::fs::read_to_string(dir.join("floating_snake_optimal_gait.csv")).unwrap();
        let mut lines = table.lines();
        assert_eq!(lines.next(), Some("t,a_1,a_2,tau_a_1,tau_a_2"));
        assert_eq!(lines.count(), 9);
    }
    // Drag: the Stokes connection's torques (τ = M ṙ).
    let (code, text, err) = routh(&[
        "optimize",
        &classic("purcell_swimmer"),
        "--harmonics",
        "1",
        "--cost",
        "torque",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("(∫ τᵀτ dt)^(1/2) at unit period, τ = M ṙ"),
        "{text}"
    );
    // No torques along a kinematic connection, nor for a potential.
    let (code, _, err) = routh(&[
        "optimize",
        &classic("kinematic_snake"),
        "--harmonics",
        "1",
        "--cost",
        "power",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not the nonholonomic connection"), "{err}");
    std::fs::copy(&snake, dir.join("floating_snake.model")).unwrap();
    let sprung = dir.join("sprung_snake.model");
    std::fs::write(
        &sprung,
        "model sprung_snake extends floating_snake\nlagrangian += -1/2*a_1^2\n",
    )
    .unwrap();
    let (code, _, err) = routh(&[
        "optimize",
        sprung.to_str().unwrap(),
        "--harmonics",
        "1",
        "--cost",
        "torque",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("has a shape potential"), "{err}");
    let (code, _, err) = routh(&["optimize", sprung.to_str().unwrap(), "--harmonics", "1"]);
    assert_eq!(code, 0, "the metric cost ignores no force: {err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn connection_draws_vector_fields_with_gaits_and_metric_ellipses() {
    let dir = scratch("connection");
    let out = dir.to_str().unwrap();
    let purcell = classic("purcell_swimmer");
    let doc = json_of(
        &schema("connection"),
        &[
            "connection",
            &purcell,
            "--grid",
            "7",
            "--gait",
            "0,0,0.8",
            "--metric",
            "--format",
            "json",
            "--out",
            out,
        ],
    );
    assert_eq!(doc["connection"], "stokes");
    assert_eq!(doc["components"].as_array().unwrap().len(), 3);
    let stem = dir.join("purcell_swimmer_connection");
    let table = std::fs::read_to_string(stem.with_extension("csv")).unwrap();
    let mut lines = table.lines();
    assert_eq!(
        lines.next(),
        Some("a_1,a_2,-A_x_a_1,-A_x_a_2,-A_y_a_1,-A_y_a_2,-A_theta_a_1,-A_theta_a_2")
    );
    assert_eq!(lines.count(), 49);
    // Purcell's swimmer is symmetric under renumbering its links from the
    // head, (a_1, a_2) → (−a_2, −a_1), which turns the middle link's frame
    // by π (ξ_x → −ξ_x, and ṙ → (−ȧ_2, −ȧ_1)): the x arrows at such points
    // are each other's swapped.
    let (_, rows) = csv(&table);
    let find = |x: f64, y: f64| {
        rows.iter()
            .find(|r| (r[0] - x).abs() < 1e-12 && (r[1] - y).abs() < 1e-12)
            .unwrap()
    };
    let (p, q) = (find(rows[8][0], rows[8][1]), find(-rows[8][1], -rows[8][0]));
    assert!(
        (p[2] - q[3]).abs() < 1e-9 && (p[3] - q[2]).abs() < 1e-9,
        "{p:?} {q:?}"
    );
    assert!(p[2].abs() > 1e-3, "{p:?}");
    for ext in ["png", "svg"] {
        assert!(std::fs::metadata(stem.with_extension(ext)).unwrap().len() > 1000);
    }
    // The ellipses are drawn: the figure has more paths with them.
    let with = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    let (code, _, err) = routh(&["curvature", &purcell, "--grid", "9", "--out", out]);
    assert_eq!(code, 0, "{err}");
    let plain = std::fs::read_to_string(dir.join("purcell_swimmer_curvature.svg")).unwrap();
    let (code, _, err) = routh(&[
        "curvature",
        &purcell,
        "--grid",
        "9",
        "--metric",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{err}");
    let metric = std::fs::read_to_string(dir.join("purcell_swimmer_curvature.svg")).unwrap();
    let paths = |s: &str| s.matches("<polyline").count() + s.matches("<path").count();
    assert!(
        paths(&metric) >= paths(&plain) + 3 * 81,
        "{} {}",
        paths(&metric),
        paths(&plain)
    );
    assert!(paths(&with) > 3 * 81);
    // Errors name the setting.
    for (args, want) in [
        (vec!["--shape", "a_1,b"], "`b` is not a shape coordinate"),
        (vec!["--connection", "mechanical"], "has no"),
        (vec!["--grid", "1"], "grid of 1 points"),
    ] {
        let mut a = vec!["connection", purcell.as_str(), "--out", out];
        a.extend(args.iter().copied());
        let (code, _, err) = routh(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn coordinates_shrink_the_connection_and_the_bvi_error() {
    let dir = scratch("coordinates");
    let out = dir.to_str().unwrap();
    // Purcell's swimmer framed on its tail link: a poor frame for the BVI.
    let (code, _, err) = routh(&[
        "new",
        "chain",
        "--links",
        "3",
        "--physics",
        "rft",
        "--base",
        "link:1",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{err}");
    let tail = dir.join("chain3_rft.model");
    let doc = json_of(
        &schema("coordinates"),
        &[
            "coordinates",
            tail.to_str().unwrap(),
            "--grid",
            "17",
            "--range-i",
            "-1:1",
            "--range-j",
            "-1:1",
            "--radius",
            "0.5",
            "--format",
            "json",
            "--out",
            out,
        ],
    );
    assert_eq!(doc["components"], serde_json::json!(["x", "y", "theta"]));
    let (before, after) = (&doc["mean_square_before"], &doc["mean_square_after"]);
    for k in 0..3 {
        assert!(
            after[k].as_f64().unwrap() < before[k].as_f64().unwrap(),
            "{doc}"
        );
    }
    let c = &doc["bvi"][0];
    assert!(
        c["error_optimal"].as_f64().unwrap() < 0.01 * c["error"].as_f64().unwrap(),
        "{doc}"
    );
    let stem = dir.join("chain3_rft_coordinates");
    let table = std::fs::read_to_string(stem.with_extension("csv")).unwrap();
    assert!(table.starts_with("a_1,a_2,b_x,b_y,beta\n"), "{table}");
    assert_eq!(table.lines().count(), 1 + 17 * 17);
    for ext in ["png", "svg"] {
        assert!(std::fs::metadata(stem.with_extension(ext)).unwrap().len() > 1000);
    }
    // routh gait in either frame: the same BVI error cut on a gait off the
    // box's centre, and the JSON's layout.
    let doc = json_of(
        &schema("gait"),
        &[
            "gait",
            tail.to_str().unwrap(),
            "--ellipse",
            "0.2,-0.1,0.5,0.3,0.4",
            "--coordinates",
            "optimal",
            "--format",
            "json",
        ],
    );
    let o = &doc["optimal_frame"];
    assert!(
        o["error"].as_f64().unwrap() < 0.02 * o["model_frame_error"].as_f64().unwrap(),
        "{doc}"
    );
    let (code, text, err) = routh(&[
        "gait",
        tail.to_str().unwrap(),
        "--circle",
        "0,0,0.5",
        "--coordinates",
        "optimal",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("minimum-perturbation frame over a_1 in [-0.7500, 0.7500]"),
        "{text}"
    );
    let plain = json_of(
        &schema("gait"),
        &[
            "gait",
            tail.to_str().unwrap(),
            "--format",
            "json",
            "--circle",
            "0,0,0.5",
        ],
    );
    assert!(plain["optimal_frame"].is_null());
    // routh curvature in the optimal frame: the height functions, which
    // are not the model frame's curvature.
    let curv = schema("curvature");
    let args = |c: &'static str| {
        vec![
            "curvature",
            tail.to_str().unwrap(),
            "--grid",
            "11",
            "--range-i",
            "-1:1",
            "--range-j",
            "-1:1",
            "--coordinates",
            c,
            "--format",
            "json",
            "--out",
            out,
        ]
    };
    let heights = json_of(&curv, &args("optimal"));
    assert_eq!(heights["coordinates"], "optimal");
    let table = std::fs::read_to_string(dir.join("chain3_rft_curvature.csv")).unwrap();
    assert!(
        table.starts_with("a_1,a_2,-dA'_x,-dA'_y,-dA'_theta\n"),
        "{table}"
    );
    let da = json_of(&curv, &args("model"));
    assert_eq!(da["coordinates"], "model");
    assert_ne!(heights["components"][0]["max"], da["components"][0]["max"]);
    // Abelian: one offset per component; the text summary.
    let (code, text, err) = routh(&[
        "coordinates",
        &model("three_link_swimmer"),
        "--grid",
        "9",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("x: ") && text.contains("optimal frame"),
        "{text}"
    );
    for (args, want) in [
        (vec!["--radius", "5"], "leaves the box"),
        (vec!["--radius", "-1"], "a positive number"),
        (vec!["--grid", "1"], "grid of 1 points"),
    ] {
        let mut a = vec!["coordinates", tail.to_str().unwrap(), "--out", out];
        a.extend(args.iter().copied());
        let (code, _, err) = routh(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The frames of a GIF, as RGBA pixels, and its size.
fn gif_frames(path: &std::path::Path) -> (u16, u16, Vec<Vec<u8>>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut d = options
        .read_info(std::fs::File::open(path).expect("the GIF exists"))
        .expect("a GIF");
    let (w, h) = (d.width(), d.height());
    let mut frames = Vec::new();
    while let Some(f) = d.read_next_frame().expect("a frame") {
        assert_eq!((f.width, f.height), (w, h), "full frames");
        frames.push(f.buffer.to_vec());
    }
    (w, h, frames)
}

#[test]
fn animate_draws_bodies_along_a_gait_and_a_trajectory() {
    let dir = std::env::temp_dir().join(format!("routh-animate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    // A Purcell swimmer from `routh new chain`: its links are drawn rods.
    let (code, _, err) = routh(&[
        "new",
        "chain",
        "--links",
        "3",
        "--physics",
        "rft",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    let chain = dir.join("chain3_rft.model");
    let gif = dir.join("purcell.gif");
    let (code, out, err) = routh(&[
        "animate",
        chain.to_str().unwrap(),
        "--gait",
        "circle:0,0,1",
        "--cycles",
        "2",
        "--frames",
        "12",
        "--size",
        "200",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("12 frames of 3 bodies (link_1, link_2, link_3) over t = 0…12.566 s"),
        "{out}"
    );
    let (w, h, frames) = gif_frames(&gif);
    assert_eq!((w, h, frames.len()), (200, 200, 12));
    // The bodies move: consecutive frames differ.
    assert!(frames.windows(2).all(|p| p[0] != p[1]));
    // A simulated trajectory of a model without bodies: its body frame.
    let (code, _, err) = routh(&[
        "simulate",
        &model("beanie"),
        "--t-end",
        "2",
        "--init",
        "x'=1",
        "--init",
        "theta'=0.5",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    let csv = dir.join("beanie.csv");
    let gif = dir.join("beanie.gif");
    let (code, out, err) = routh(&[
        "animate",
        &model("beanie"),
        "--csv",
        csv.to_str().unwrap(),
        "--frames",
        "5",
        "--size",
        "120",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("5 frames of 1 body (frame) over t = 0…2 s"),
        "{out}"
    );
    assert_eq!(gif_frames(&gif).2.len(), 5);
    // Still frames of the swimmer in one figure (Figs. 38, 56–58).
    let stills = dir.join("purcell_stills");
    let (code, out, err) = routh(&[
        "animate",
        chain.to_str().unwrap(),
        "--gait",
        "circle:0,0,1",
        "--stills",
        "6",
        "--out",
        stills.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("6 still frames of 3 bodies"), "{out}");
    for ext in ["png", "svg"] {
        let f = dir.join(format!("purcell_stills.{ext}"));
        assert!(std::fs::metadata(&f).is_ok_and(|m| m.len() > 1000), "{f:?}");
    }
    // A run of the fish in the vortex array (simulated unreduced): its
    // still frames mark the vortices.
    let fish = format!(
        "{}/../../models/fish/fish_vortices.model",
        env!("CARGO_MANIFEST_DIR")
    );
    let (code, csv, err) = routh(&[
        "simulate",
        &fish,
        "--t-end",
        "10",
        "--samples",
        "101",
        "--init",
        "x=0.5",
    ]);
    assert_eq!(code, 0, "{err}");
    let run = dir.join("fish.csv");
    std::fs::write(&run, csv).unwrap();
    let stills = dir.join("fish_stills");
    let (code, out, err) = routh(&[
        "animate",
        &fish,
        "--csv",
        run.to_str().unwrap(),
        "--stills",
        "4",
        "--out",
        stills.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("4 still frames of 3 bodies (front, mid, tail)"),
        "{out}"
    );
    let svg = std::fs::read_to_string(dir.join("fish_stills.svg")).unwrap();
    assert!(
        svg.contains("vortex centres"),
        "the legend names the vortices"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn animate_refuses_what_it_cannot_draw() {
    let dir = std::env::temp_dir().join(format!("routh-animate-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let swimmer = model("three_link_swimmer");
    // Nothing to animate.
    let (code, _, err) = routh(&["animate", &swimmer]);
    assert_eq!(code, 2);
    assert!(err.contains("give --csv FILE"), "{err}");
    // A trajectory without a coordinate's column, and one going back in time.
    let csv = dir.join("bad.csv");
    std::fs::write(&csv, "t,x,phi\n0,0,0\n").unwrap();
    let (code, _, err) = routh(&["animate", &swimmer, "--csv", csv.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("line 1: no column `beta`"), "{err}");
    std::fs::write(&csv, "t,x,phi,beta\n0,0,0,0\n1,0,0,0\n0.5,0,0,0\n").unwrap();
    let (code, _, err) = routh(&["animate", &swimmer, "--csv", csv.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("line 4: t = 0.5 does not increase"), "{err}");
    // Settings out of range, and an outline of no size.
    for (args, msg) in [
        (vec!["--frames", "1"], "--frames 1"),
        (vec!["--fps", "0"], "--fps 0"),
        (vec!["--size", "20"], "--size 20"),
        (vec!["--stills", "0"], "--stills 0"),
        (
            vec!["--param", "a=0"],
            "body `head`: its outline's size is 0",
        ),
    ] {
        let mut all = vec!["animate", swimmer.as_str(), "--circle", "0,0,0.5"];
        all.extend(args);
        let (code, _, err) = routh(&all);
        assert_eq!(code, 2, "{all:?}");
        assert!(err.contains(msg), "{all:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run with a sinusoidal tail `θ = amp sin(ω t)` sampled irregularly,
/// swimming forward at `speed` with a lateral wiggle, in degrees or not.
fn tail_run(path: &std::path::Path, amp: f64, omega: f64, speed: f64, degrees: bool) {
    let mut s = String::from("time,tail,px,py,psi\n");
    for k in 0..=600 {
        let t =
            20.0 * (k as f64 + 0.3 * (k as f64 * 2.39996).sin() * f64::from(k % 600 != 0)) / 600.0;
        let mut th = amp * (omega * t).sin();
        if degrees {
            th = th.to_degrees();
        }
        let y = 0.01 * (omega * t).sin();
        s.push_str(&format!("{t},{th},{},{y},{}\n", speed * t, 0.05 * t));
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn metrics_measure_tail_effort_and_speed_against_a_baseline() {
    let dir = std::env::temp_dir().join(format!("routh-metrics-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Free swimming: ±0.5 rad at ω = π (10 cycles in 20 s); guided: a
    // tenth of the amplitude, in degrees, twice as fast.
    let (free, guided) = (dir.join("free.csv"), dir.join("guided.csv"));
    let omega = std::f64::consts::PI;
    tail_run(&free, 0.5, omega, 0.01, false);
    tail_run(&guided, 0.05, omega, 0.02, true);
    let common = [
        "--tail",
        "tail",
        "--time",
        "time",
        "--position",
        "px,py",
        "--fit",
        "sinusoid",
    ];
    let mut args = vec!["metrics", free.to_str().unwrap()];
    args.extend(common);
    let figures = dir.join("figures");
    args.extend(["--heading", "psi", "--window", "2", "--plot", "--out"]);
    args.push(figures.to_str().unwrap());
    let (code, out, err) = routh(&args);
    assert_eq!(code, 0, "{err}");
    for ext in ["png", "svg"] {
        let f = figures.join(format!("free_metrics.{ext}"));
        assert!(std::fs::metadata(&f).is_ok_and(|m| m.len() > 1000), "{f:?}");
    }
    assert!(out.contains("wrote      "), "{out}");
    // ∫|θ̇| = 4 · 0.5 · 10 = 20 rad, ∫|θ̈| = 20 π rad/s.
    assert!(out.contains("∫|θ'| dt = 20.00 rad = 1146 deg"), "{out}");
    assert!(out.contains("∫|θ''| dt = 62.83 rad/s"), "{out}");
    assert!(out.contains("speed      final 0.01000"), "{out}");
    assert!(out.contains("heading    `psi` from 0 to 1.000"), "{out}");
    // Against the baseline, in JSON: Table 7's ratios (both runs in
    // degrees: the flags read both alike).
    let free = dir.join("free_deg.csv");
    tail_run(&free, 0.5, omega, 0.01, true);
    let mut args = vec!["metrics", guided.to_str().unwrap()];
    args.extend(common);
    args.extend([
        "--degrees",
        "--baseline",
        free.to_str().unwrap(),
        "--format",
        "json",
    ]);
    let doc = json_of(&schema("metrics"), &args);
    let close = |v: &serde_json::Value, x: f64| (v.as_f64().unwrap() - x).abs() < 1e-6 * x.max(1.0);
    let ratios = &doc["ratios"];
    assert!(
        close(&doc["angle_net"], 2f64.to_degrees()),
        "{}",
        doc["angle_net"]
    );
    assert_eq!(doc["units"], "deg");
    assert!(close(&ratios["angle_percent"], 10.0), "{ratios}");
    assert!(close(&ratios["rate_squared_percent"], 1.0), "{ratios}");
    assert!(close(&ratios["speed_ratio"], 2.0), "{ratios}");
    let base = &doc["baseline"]["angle_net"];
    assert!(close(base, 20f64.to_degrees()), "{base}");
    // The raw samples and a spline agree with the sinusoid on a clean run.
    let free = dir.join("free.csv");
    for fit in ["none", "spline"] {
        let (code, out, err) = routh(&[
            "metrics",
            free.to_str().unwrap(),
            "--tail",
            "tail",
            "--time",
            "time",
            "--fit",
            fit,
            "--format",
            "json",
        ]);
        assert_eq!(code, 0, "{err}");
        let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
        let a = doc["angle_net"].as_f64().unwrap();
        assert!((a / 20.0 - 1.0).abs() < 2e-3, "{fit}: {a}");
        // No x, y columns: no speed.
        assert!(doc["final_speed"].is_null());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn metrics_refuse_bad_runs_and_settings_by_name() {
    let dir = std::env::temp_dir().join(format!("routh-metrics-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = dir.join("run.csv");
    tail_run(&run, 0.5, 1.0, 0.01, false);
    let r = run.to_str().unwrap();
    for (args, msg) in [
        (
            vec!["--tail", "fin", "--time", "time"],
            "line 1: no column `fin`",
        ),
        (vec!["--tail", "tail"], "line 1: no column `t`"),
        (
            vec!["--tail", "tail", "--time", "time", "--knots", "4"],
            "--knots is the spline's",
        ),
        (
            vec![
                "--tail", "tail", "--time", "time", "--fit", "spline", "--knots", "700",
            ],
            "fewer intervals",
        ),
        (
            vec!["--tail", "tail", "--time", "time", "--position", "px"],
            "--position `px`: two column names",
        ),
        (
            vec![
                "--tail",
                "tail",
                "--time",
                "time",
                "--position",
                "px,py",
                "--window",
                "30",
            ],
            "--window 30: more than 0 and at most the run's length",
        ),
    ] {
        let mut all = vec!["metrics", r];
        all.extend(args);
        let (code, _, err) = routh(&all);
        assert_eq!(code, 2, "{all:?}");
        assert!(err.contains(msg), "{all:?}: {err}");
    }
    // A ramp is no sinusoid: the fit's residual is reported.
    std::fs::write(
        &run,
        "time,tail\n0,0\n1,1\n2,4\n3,9\n4,16\n5,25\n6,36\n7,49\n",
    )
    .unwrap();
    let (code, out, _) = routh(&[
        "metrics", r, "--tail", "tail", "--time", "time", "--fit", "sinusoid",
    ]);
    assert_eq!(code, 0);
    assert!(
        out.contains("note       the fit leaves an rms residual"),
        "{out}"
    );
    std::fs::write(&run, "time,tail\n0,0\n1,1\n1,2\n").unwrap();
    let (code, _, err) = routh(&["metrics", r, "--tail", "tail", "--time", "time"]);
    assert_eq!(code, 2);
    assert!(err.contains("line 4: time = 1 does not increase"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The CSV rows of `routh simulate` as columns by name.
fn csv_columns(text: &str) -> std::collections::BTreeMap<String, Vec<f64>> {
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let mut cols: std::collections::BTreeMap<String, Vec<f64>> =
        names.iter().map(|n| (n.clone(), Vec::new())).collect();
    for l in lines {
        for (n, v) in names.iter().zip(l.split(',')) {
            cols.get_mut(n).unwrap().push(v.parse().unwrap());
        }
    }
    cols
}

#[test]
fn laws_switch_at_a_time_and_saturate_within_a_range() {
    let beanie = model("beanie");
    // A set-point switched at t = 1 (`step`), approached at a rate held to
    // ±0.5 (`clamp`): φ' = clamp(4 (φ_d − φ), −0.5, 0.5), φ_d = step(t − 1).
    let (code, out, err) = routh(&[
        "simulate",
        &beanie,
        "--t-end",
        "4",
        "--samples",
        "81",
        "--rtol",
        "1e-10",
        "--atol",
        "1e-12",
        "--input",
        "phi'=clamp(4*(step(t - 1) - phi), -0.5, 0.5)",
    ]);
    assert_eq!(code, 0, "{err}");
    let c = csv_columns(&out);
    let (t, phi, rate) = (&c["t"], &c["phi"], &c["phi'"]);
    for k in 0..t.len() {
        if t[k] <= 1.0 {
            assert!(phi[k].abs() < 1e-9, "t = {}: {}", t[k], phi[k]);
        } else if t[k] <= 2.375 {
            // Saturated: φ = 0.5 (t − 1) until 4 (1 − φ) falls below 0.5,
            // at φ = 7/8 (t = 2.75).
            assert!((rate[k] - 0.5).abs() < 1e-6, "t = {}: {}", t[k], rate[k]);
            assert!(
                (phi[k] - 0.5 * (t[k] - 1.0)).abs() < 1e-6,
                "t = {}: {}",
                t[k],
                phi[k]
            );
        }
        assert!(phi[k] <= 1.0 + 1e-9 && rate[k] <= 0.5 + 1e-9);
    }
    // Then the exponential approach: φ = 1 − e^{−4 (t − 2.75)}/8.
    let last = t.len() - 1;
    let expected = 1.0 - (-4.0 * (t[last] - 2.75)).exp() / 8.0;
    assert!(
        (phi[last] - expected).abs() < 1e-6,
        "{} {expected}",
        phi[last]
    );
    // Bad bounds are refused where they are written.
    let (code, _, err) = routh(&["simulate", &beanie, "--input", "phi'=clamp(phi, 1, -1)"]);
    assert_eq!(code, 2);
    assert!(err.contains("lower bound below its upper bound"), "{err}");
    let (code, _, err) = routh(&["simulate", &beanie, "--input", "phi'=clamp(phi, 1)"]);
    assert_eq!(code, 2);
    assert!(err.contains("`clamp` takes 3 arguments, found 2"), "{err}");
}
