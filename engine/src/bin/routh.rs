//! The `routh` command line.

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use routh_engine::cas::{print::rust_symbol, Cas, ExprId, Symbol};
use routh_engine::syntax::parse_expr;

/// routh: a compiler for geometric mechanics.
#[derive(Parser)]
#[command(name = "routh", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the canonical form of an expression.
    Simplify {
        /// The expression, e.g. "sin(x)^2 + cos(x)^2".
        #[arg(allow_hyphen_values = true)]
        expr: String,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Print the partial derivative of an expression, in canonical form.
    Diff {
        /// The expression, e.g. "x^2*sin(theta)".
        #[arg(allow_hyphen_values = true)]
        expr: String,
        /// The variable, e.g. `theta` or `x'`.
        var: String,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Derive the reduced objects and equations of a model.
    Derive {
        /// The model file, e.g. `models/chaplygin_beanie.model`.
        model: std::path::PathBuf,
        /// Also check the reduction against the unreduced equations at this
        /// many random states.
        #[arg(long, value_name = "STATES")]
        verify: Option<usize>,
        /// Output format: a readable report, a LaTeX fragment, or JSON.
        #[arg(long, value_enum, default_value_t = ReportFormat::Text)]
        format: ReportFormat,
    },
    /// Print the Rust code `#[derive(Reduced)]` generates for a model,
    /// formatted, for vendoring.
    Codegen {
        /// The model file, e.g. `models/chaplygin_beanie.model`.
        model: std::path::PathBuf,
        /// The name of the parameter struct (default: the model's name in
        /// UpperCamelCase).
        #[arg(long = "type", value_name = "NAME")]
        type_name: Option<String>,
        /// Also emit `impl Default` from the parameters' defaults.
        #[arg(long)]
        default: bool,
        /// Print the operation count of each generated function instead.
        #[arg(long)]
        ops: bool,
    },
    /// Simulate a model file: integrate its reduced equations and write the
    /// trajectory as CSV (t, coordinates, velocities, momenta, outputs).
    Simulate {
        /// The model file, e.g. `models/chaplygin_beanie_heading_control.model`.
        model: std::path::PathBuf,
        /// End time.
        #[arg(
            long,
            default_value_t = 10.0,
            value_name = "T",
            allow_negative_numbers = true
        )]
        t_end: f64,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// An initial coordinate `NAME=VALUE` or velocity `NAME'=VALUE`
        /// (repeatable; unset ones are zero).
        #[arg(long = "init", value_name = "NAME=VALUE", allow_hyphen_values = true)]
        init: Vec<String>,
        /// A shape drive: `NAME'=EXPR` (velocity), `NAME''=EXPR`
        /// (acceleration) or `tau_NAME=EXPR` (torque), in t, the
        /// coordinates, their velocities and the parameters (repeatable).
        #[arg(long = "input", value_name = "DRIVE", allow_hyphen_values = true)]
        inputs: Vec<String>,
        /// The solver: rk4 (fixed step), dopri5 (adaptive), rodas4 (stiff).
        #[arg(long, default_value = "dopri5")]
        solver: String,
        /// Relative tolerance of the adaptive solvers.
        #[arg(long, default_value_t = 1e-8)]
        rtol: f64,
        /// Absolute tolerance of the adaptive solvers.
        #[arg(long, default_value_t = 1e-10)]
        atol: f64,
        /// RK4's step (default: a thousandth of the time span).
        #[arg(long)]
        step: Option<f64>,
        /// Number of samples from 0 to the end time.
        #[arg(long, default_value_t = 201)]
        samples: usize,
        /// Write the CSV here instead of to standard output.
        #[arg(long, value_name = "FILE.csv")]
        out: Option<std::path::PathBuf>,
    },
    /// The curvature DA of a model's connection over a box of shape space:
    /// heat maps with contours (PNG and SVG, one panel per Lie-algebra
    /// component) and the grid as CSV; prints the peaks.
    Curvature {
        /// The model file, e.g. `models/three_link_swimmer.model`.
        model: std::path::PathBuf,
        /// The connection: mechanical, stokes or nonholonomic (default: the
        /// model's own, nonholonomic before mechanical before stokes).
        #[arg(long)]
        connection: Option<String>,
        /// The two shape coordinates spanning the plane, `NAME,NAME`
        /// (default the first two).
        #[arg(long, value_name = "NAME,NAME")]
        shape: Option<String>,
        /// Grid points per side.
        #[arg(long, default_value_t = 61)]
        grid: usize,
        /// The range of the first shape coordinate, `LO:HI` (default: a
        /// quarter turn each way for angles, else ±1).
        #[arg(long, value_name = "LO:HI", allow_hyphen_values = true)]
        range_i: Option<String>,
        /// The range of the second shape coordinate.
        #[arg(long, value_name = "LO:HI", allow_hyphen_values = true)]
        range_j: Option<String>,
        /// Values of the other shape coordinates, `NAME=VALUE` (default 0).
        #[arg(long, value_name = "NAME=VALUE", allow_hyphen_values = true)]
        at: Vec<String>,
        /// Gaits to overlay: `CX,CY,R` (circle) or `CX,CY,A,B[,ROT]`
        /// (ellipse) in the plane (repeatable).
        #[arg(long = "gait", value_name = "SHAPE", allow_hyphen_values = true)]
        gaits: Vec<String>,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Where to write STEM.png, STEM.svg and STEM.csv (default:
        /// `<model>_curvature`).
        #[arg(long, value_name = "STEM")]
        out: Option<std::path::PathBuf>,
    },
    /// Evaluate a periodic shape motion: its exact net displacement per
    /// cycle along the connection, the area rule and the second-order
    /// series (thesis Eq. 274), and their differences.
    Gait {
        /// The model file, e.g. `models/three_link_swimmer.model`.
        model: std::path::PathBuf,
        /// The gait in one setting: `circle:CX,CY,R`,
        /// `ellipse:CX,CY,A,B[,ROT]` or `sinusoids:TERM;TERM…` (the same as
        /// --circle, --ellipse and --sinusoid).
        #[arg(long, value_name = "KIND:SPEC", allow_hyphen_values = true)]
        gait: Option<String>,
        /// A circle `CX,CY,R` in the shape plane.
        #[arg(long, value_name = "CX,CY,R", allow_hyphen_values = true)]
        circle: Option<String>,
        /// An ellipse `CX,CY,A,B[,ROT]` in the shape plane.
        #[arg(long, value_name = "CX,CY,A,B[,ROT]", allow_hyphen_values = true)]
        ellipse: Option<String>,
        /// A term `NAME:AMPLITUDE[:HARMONIC[:PHASE]]` of a sum of
        /// sinusoids, `r = mean + Σ a sin(kωt + phase)` (repeatable).
        #[arg(long = "sinusoid", value_name = "TERM", allow_hyphen_values = true)]
        sinusoids: Vec<String>,
        /// The mean shape of a sum of sinusoids, `NAME=VALUE` (repeatable).
        #[arg(long, value_name = "NAME=VALUE", allow_hyphen_values = true)]
        mean: Vec<String>,
        /// The frequency ω in rad/s (the period is 2π/ω).
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        omega: f64,
        /// Trace the circle or ellipse clockwise.
        #[arg(long)]
        clockwise: bool,
        /// The plane of a circle or ellipse, `NAME,NAME`.
        #[arg(long, value_name = "NAME,NAME")]
        shape: Option<String>,
        /// The connection: mechanical, stokes or nonholonomic.
        #[arg(long)]
        connection: Option<String>,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Write the trajectory over one cycle as CSV here.
        #[arg(long, value_name = "FILE.csv")]
        out: Option<std::path::PathBuf>,
        /// Draw the shape loop and the group motion to STEM.png/.svg.
        #[arg(long, value_name = "STEM")]
        plot: Option<std::path::PathBuf>,
    },
    /// Controllability: Lie bracket towers with their ranks, the 𝔥ₖ
    /// subspaces and Theorem 4.2.2's verdicts for driftless models, the
    /// accessibility rank and Lemma 4.2.1's test with drift.
    Controllability {
        /// The model file, e.g. `models/kinematic_car.model`.
        model: std::path::PathBuf,
        /// Deepest bracket level.
        #[arg(long, default_value_t = 5)]
        depth: usize,
        /// The point of the pointwise ranks, `NAME=VALUE` (repeatable;
        /// unset coordinates are 0).
        #[arg(long, value_name = "NAME=VALUE", allow_hyphen_values = true)]
        at: Vec<String>,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
    },
    /// Regenerate the thesis's figures and tables from the bundled models:
    /// per chapter, PNG and SVG figures, CSV tables and a report.md.
    Reproduce {
        /// The chapters (3, 4, 5, 6, 8; default: all).
        chapters: Vec<u32>,
        /// Where to write them.
        #[arg(long, default_value = "reproduction", value_name = "DIR")]
        out: std::path::PathBuf,
    },
    /// Parse and check a model file; print what it declares.
    Check {
        /// The model files, e.g. `models/chaplygin_beanie.model` or `models/*.model`.
        #[arg(required = true)]
        models: Vec<std::path::PathBuf>,
    },
}

/// How `routh derive` reports.
#[derive(Clone, Copy, ValueEnum)]
enum ReportFormat {
    /// A readable report.
    Text,
    /// A LaTeX fragment (needs amsmath).
    Latex,
    /// Machine-readable JSON.
    Json,
}

/// How expressions are printed.
#[derive(Clone, Copy, ValueEnum)]
enum Format {
    /// Human-readable text that parses back.
    Text,
    /// A LaTeX math fragment.
    Latex,
    /// A Rust `f64` expression.
    Rust,
}

/// Largest result printed, in tree nodes; beyond it the text would run to
/// many megabytes (sharing in the DAG can make it exponential).
const MAX_PRINT_NODES: u64 = 200_000;

fn render(cas: &Cas, e: ExprId, format: Format) -> Result<String, String> {
    let size = cas.tree_size(e);
    if size > MAX_PRINT_NODES {
        return Err(format!(
            "error: the result is too large to print: {} nodes written out ({} distinct); the limit is {MAX_PRINT_NODES}",
            if size == u64::MAX { "more than 2^64".to_string() } else { size.to_string() },
            cas.dag_size(&[e])
        ));
    }
    Ok(match format {
        Format::Text => cas.to_text(e),
        Format::Latex => cas.to_latex(e),
        Format::Rust => cas.to_rust(e, &rust_symbol),
    })
}

fn parse_var(s: &str) -> Result<Symbol, String> {
    let name = s.trim().trim_end_matches('\'');
    let primes = s.trim().len() - name.len();
    let valid = name
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid || name == "pi" || primes > 8 {
        return Err(format!(
            "`{s}` is not a variable name (write e.g. `x`, `theta` or `x'`)"
        ));
    }
    Ok(Symbol::new(name, primes as u8))
}

fn run(cli: Cli) -> Result<String, String> {
    let mut cas = Cas::new();
    match cli.command {
        Command::Derive {
            model,
            verify,
            format,
        } => {
            let m = routh_engine::model::load(&model).map_err(|d| d.to_string())?;
            let mut red = routh_engine::mechanics::reduce(&m).map_err(|e| e.to_string())?;
            let mut out = match format {
                ReportFormat::Text => routh_engine::mechanics::report::text(&m, &red),
                ReportFormat::Latex => routh_engine::mechanics::report::latex(&m, &red),
                ReportFormat::Json => routh_engine::mechanics::report::json(&m, &red),
            };
            if let Some(states) = verify {
                let v = routh_engine::mechanics::verify::verify(&m, &mut red, states, 1)
                    .map_err(|e| format!("error: verification failed: {e}"))?;
                out.push_str(&format!(
                    "\nverified against the unreduced equations at {} states: max relative error {:.1e}",
                    v.states, v.max_relative_error
                ));
                if let Some(r) = v.max_noether_rate {
                    out.push_str(&format!("; spatial momentum rate {r:.1e}"));
                }
            }
            Ok(out)
        }
        Command::Codegen {
            model,
            type_name,
            default,
            ops,
        } => {
            let m = routh_engine::model::load(&model).map_err(|d| d.to_string())?;
            let mut opts = routh_engine::codegen::Options::new(
                &type_name.unwrap_or_else(|| routh_engine::codegen::type_name(&m.name)),
            );
            opts.default = default;
            let g = routh_engine::codegen::generate_model(&m, &opts)
                .map_err(|e| format!("error: {}: {e}", m.file))?;
            if ops {
                let rows: Vec<String> = g
                    .ops
                    .iter()
                    .map(|(f, c)| {
                        format!(
                            "{f:24} {:5} ops ({} add/sub, {} mul, {} div, {} neg, {} functions)",
                            c.total(),
                            c.add,
                            c.mul,
                            c.div,
                            c.neg,
                            c.func
                        )
                    })
                    .collect();
                return Ok(rows.join("\n"));
            }
            let header = format!(
                "// Generated by `routh codegen {}`: the implementation of\n// `routh::Reduced` for the parameter struct `{}`.\n\n",
                m.file, opts.type_name
            );
            Ok(header + routh_engine::codegen::format(&g.tokens).trim_end())
        }
        Command::Simulate {
            model,
            t_end,
            params,
            init,
            inputs,
            solver,
            rtol,
            atol,
            step,
            samples,
            out,
        } => simulate(
            &model,
            routh_engine::simulate::command::Request {
                params,
                init,
                inputs,
                t_end,
                samples,
                options: routh_engine::simulate::Options {
                    method: routh_engine::simulate::command::method(&solver, step, t_end)?,
                    rtol,
                    atol,
                    ..Default::default()
                },
            },
            out.as_deref(),
        ),
        Command::Reproduce { chapters, out } => reproduce(&chapters, &out),
        Command::Curvature {
            model,
            connection,
            shape,
            grid,
            range_i,
            range_j,
            at,
            gaits,
            params,
            out,
        } => {
            let stem = out.unwrap_or_else(|| {
                let name = model
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("model");
                std::path::PathBuf::from(format!("{name}_curvature"))
            });
            let req = routh_engine::analysis::command::CurvatureRequest {
                connection,
                shape,
                grid,
                range: [range_i, range_j],
                at,
                gaits,
            };
            let (files, summary) =
                routh_engine::analysis::command::curvature(&model, &params, &req, &stem)?;
            let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
            Ok(format!(
                "{}\nwrote {}",
                summary.trim_end(),
                names.join(", ")
            ))
        }
        Command::Gait {
            model,
            gait,
            mut circle,
            mut ellipse,
            mut sinusoids,
            mean,
            omega,
            clockwise,
            shape,
            connection,
            params,
            out,
            plot,
        } => {
            if let Some(g) = gait {
                match g.split_once(':') {
                    Some(("circle", spec)) => circle = Some(spec.to_string()),
                    Some(("ellipse", spec)) => ellipse = Some(spec.to_string()),
                    Some(("sinusoids" | "sin", spec)) => {
                        sinusoids.extend(spec.split(';').map(str::to_string))
                    }
                    _ => {
                        return Err(format!(
                            "error: --gait `{g}`: write circle:CX,CY,R, ellipse:CX,CY,A,B[,ROT] or sinusoids:NAME:AMPLITUDE[:HARMONIC[:PHASE]];…"
                        ))
                    }
                }
            }
            let req = routh_engine::analysis::command::GaitRequest {
                circle,
                ellipse,
                sinusoids,
                mean,
                omega,
                clockwise,
                shape,
                connection,
            };
            let (rep, files) = routh_engine::analysis::command::gait(
                &model,
                &params,
                &req,
                out.as_deref(),
                plot.as_deref(),
            )?;
            let mut s = rep.report().trim_end().to_string();
            if !files.is_empty() {
                let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
                s.push_str(&format!("\nwrote {}", names.join(", ")));
            }
            Ok(s)
        }
        Command::Controllability {
            model,
            depth,
            at,
            params,
        } => {
            let m = routh_engine::model::load(&model).map_err(|d| d.to_string())?;
            let pair = |flag: &str, s: &String| -> Result<(String, f64), String> {
                let (n, v) = s
                    .split_once('=')
                    .ok_or_else(|| format!("error: {flag} `{s}` is not of the form NAME=VALUE"))?;
                let x: f64 = v
                    .trim()
                    .parse()
                    .map_err(|_| format!("error: {flag} `{s}`: `{}` is not a number", v.trim()))?;
                Ok((n.trim().to_string(), x))
            };
            let opts = routh_engine::analysis::controllability::Options {
                depth,
                algebra_depth: depth,
                point: at
                    .iter()
                    .map(|s| pair("--at", s))
                    .collect::<Result<_, _>>()?,
                params: params
                    .iter()
                    .map(|s| pair("--param", s))
                    .collect::<Result<_, _>>()?,
                ..Default::default()
            };
            let c = routh_engine::analysis::controllability::analyze(&m, &opts)
                .map_err(|e| format!("error: {e}"))?;
            Ok(c.report().trim_end().to_string())
        }
        Command::Check { models } => {
            // Every file is checked; the problems of all of them are shown.
            let mut out = Vec::new();
            let mut errors = Vec::new();
            for path in &models {
                match routh_engine::model::load(path) {
                    Ok(m) => out.push(format!("{}ok: {} checks", m.summary(), m.file)),
                    Err(d) => errors.push(d.to_string()),
                }
            }
            if errors.is_empty() {
                Ok(out.join("\n\n"))
            } else {
                Err(errors.join("\n\n"))
            }
        }
        Command::Simplify { expr, format } => {
            let e = parse_expr(&mut cas, &expr).map_err(|e| e.to_string())?;
            let s = cas.simplify(e).map_err(|e| format!("error: {e}"))?;
            render(&cas, s, format)
        }
        Command::Diff { expr, var, format } => {
            let x = parse_var(&var).map_err(|e| format!("error: {e}"))?;
            let e = parse_expr(&mut cas, &expr).map_err(|e| e.to_string())?;
            let d = cas.diff(e, &x);
            let s = cas.simplify(d).map_err(|e| format!("error: {e}"))?;
            render(&cas, s, format)
        }
    }
}

/// A progress bar on standard error, drawn only on a terminal.
fn bar(label: &str, frac: f64) {
    use std::io::Write;
    let filled = (frac.clamp(0.0, 1.0) * 30.0) as usize;
    let mut e = std::io::stderr().lock();
    let _ = write!(
        e,
        "\r[{}{}] {:3.0}%  {:40}",
        "#".repeat(filled),
        " ".repeat(30 - filled),
        frac * 100.0,
        label.chars().take(40).collect::<String>()
    );
    let _ = e.flush();
}

/// `routh reproduce`.
fn reproduce(chapters: &[u32], out: &std::path::Path) -> Result<String, String> {
    use std::io::IsTerminal;
    let start = std::time::Instant::now();
    let tty = std::io::stderr().is_terminal();
    let files = routh_engine::reproduce::reproduce(out, chapters, &mut |what, done, total| {
        if tty {
            bar(what, done as f64 / total.max(1) as f64);
        }
    });
    if tty {
        eprint!("\r{:90}\r", "");
    }
    let files = files?;
    Ok(format!(
        "wrote {} files to {} in {:.1} s; open {}",
        files.len(),
        out.display(),
        start.elapsed().as_secs_f64(),
        out.join("report.md").display()
    ))
}

/// `routh simulate`: the CSV goes to `out` (then a summary is printed) or
/// is the output; a progress bar shows on a terminal.
fn simulate(
    model: &std::path::Path,
    request: routh_engine::simulate::command::Request,
    out: Option<&std::path::Path>,
) -> Result<String, String> {
    use std::io::{IsTerminal, Write};
    let start = std::time::Instant::now();
    let t_end = request.t_end;
    let tty = std::io::stderr().is_terminal();
    let mut last = start;
    let mut shown = false;
    let progress = |t: f64| {
        // After half a second, at most ten updates a second.
        if !tty || last.elapsed().as_millis() < 100 || start.elapsed().as_millis() < 500 {
            return;
        }
        last = std::time::Instant::now();
        shown = true;
        let frac = (t / t_end).clamp(0.0, 1.0);
        let filled = (frac * 30.0) as usize;
        let mut e = std::io::stderr().lock();
        let _ = write!(
            e,
            "\r[{}{}] {:3.0}%  t = {t:.4}",
            "#".repeat(filled),
            " ".repeat(30 - filled),
            frac * 100.0
        );
        let _ = e.flush();
    };
    let result = routh_engine::simulate::command::simulate(model, &request, progress);
    if tty {
        // Clear the bar (it is only drawn on a terminal).
        eprint!("\r{:60}\r", "");
    }
    let outcome = result?;
    for u in &outcome.zero_inputs {
        eprintln!("note: input {u} not given (--input): held at 0");
    }
    let traj = &outcome.trajectory;
    let csv = traj.to_csv();
    let s = &traj.stats;
    let summary = format!(
        "simulated {} to t = {}{}: {} steps ({} rejected), {} right-hand sides, {} Jacobians, in {:.1} ms",
        outcome.model.name,
        traj.last().map_or(0.0, |r| r[0]),
        traj.stopped.map_or(String::new(), |t| format!(" (stopped at {t})")),
        s.steps,
        s.rejected,
        s.rhs_evals,
        s.jacobian_evals,
        start.elapsed().as_secs_f64() * 1e3
    );
    match out {
        Some(path) => {
            std::fs::write(path, csv)
                .map_err(|e| format!("error: cannot write `{}`: {e}", path.display()))?;
            Ok(format!(
                "{summary}\nwrote {} rows to {}",
                traj.rows.len(),
                path.display()
            ))
        }
        None => {
            eprintln!("{summary}");
            Ok(csv.trim_end().to_string())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(out) => {
            use std::io::Write as _;
            // A closed pipe (`routh derive ... | head`) is not an error.
            let mut stdout = std::io::stdout().lock();
            let _ = writeln!(stdout, "{out}");
            ExitCode::SUCCESS
        }
        Err(msg) => {
            eprintln!("{msg}");
            ExitCode::from(2)
        }
    }
}
