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
