//! The `routh` command line.

mod commands;
mod json;
// The figure library: its whole API, of which the commands use a part.
#[allow(dead_code, unused_imports)]
mod plot;
mod reproduce;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand, ValueEnum};
use routh_compiler::cas::{print::rust_symbol, Cas, CasError, ExprId, Symbol};
use routh_compiler::codegen::CodegenError;
use routh_compiler::mechanics::implicit::Form;
use routh_compiler::syntax::parse_expr;
use routh_compiler::{CompileError, Compiled, Goal, Source};

/// routh: a compiler for geometric mechanics.
#[derive(Parser)]
#[command(
    name = "routh",
    version,
    about,
    after_help = "Exit status:\n  0  success\n  1  run-time failure (reduction, solver, verification, writing a file)\n  2  usage or model-file error"
)]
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
        model: PathBuf,
        /// Also check the reduction against the unreduced equations at this
        /// many random states.
        #[arg(long, value_name = "STATES")]
        verify: Option<usize>,
        /// Output format: a readable report, a LaTeX fragment, JSON, or a
        /// Python script of SymPy objects.
        #[arg(long, value_enum, default_value_t = ReportFormat::Text)]
        format: ReportFormat,
        /// Derive every connection in closed form, however large (by
        /// default a large one is implicit: `I_loc A = B`, solved
        /// numerically where it is used).
        #[arg(long)]
        full: bool,
        /// Evaluate every object at a shape point, `NAME=VALUE` for a shape
        /// coordinate (unset ones are 0) or a parameter (repeatable): the
        /// objects of the shape alone print as numbers, implicit ones
        /// solved there.
        #[arg(long, value_name = "NAME=VALUE")]
        at: Vec<String>,
    },
    /// Write a new model file.
    New {
        #[command(subcommand)]
        what: New,
    },
    /// Print the Rust code `#[derive(Reduced)]` generates for a model,
    /// formatted, for vendoring.
    Codegen {
        /// The model file, e.g. `models/chaplygin_beanie.model`.
        model: PathBuf,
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
        model: PathBuf,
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
        /// Write the CSV to DIR/<model>.csv (DIR is created if missing)
        /// instead of to standard output.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// The curvature DA of a model's connection over a box of shape space:
    /// heat maps with contours (PNG and SVG, one panel per Lie-algebra
    /// component) and the grid as CSV; prints the peaks.
    Curvature {
        /// The model file, e.g. `models/three_link_swimmer.model`.
        model: PathBuf,
        #[command(flatten)]
        plane: PlaneArgs,
        /// Grid points per side.
        #[arg(long, default_value_t = 61)]
        grid: usize,
        /// `optimal`: the height functions −dA' in minimum-perturbation
        /// coordinates over the box (sysplotter's plots in optimal
        /// coordinates; see `routh coordinates`) instead of the curvature
        /// DA in the model's frame.
        #[arg(long, value_enum, default_value_t = Coordinates::Model)]
        coordinates: Coordinates,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// The directory to write <model>_curvature.png, .svg and .csv
        /// into (created if missing; default: the current directory).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Output format of the summary.
        #[arg(long, value_enum, default_value_t = DataFormat::Text)]
        format: DataFormat,
    },
    /// Draw the connection's vector fields over a plane of shape space:
    /// for each group component, the row of −A (ξ = −A ṙ: moving the shape
    /// along an arrow moves the body forward in that component), with
    /// gaits and metric ellipses optionally overlaid (sysplotter's first
    /// plots).
    Connection {
        /// The model file, e.g. `models/classic/purcell_swimmer.model`.
        model: PathBuf,
        #[command(flatten)]
        plane: PlaneArgs,
        /// Arrows per side.
        #[arg(long, default_value_t = 15)]
        grid: usize,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// The directory to write <model>_connection.png, .svg and .csv
        /// into (created if missing; default: the current directory).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Output format of the summary.
        #[arg(long, value_enum, default_value_t = DataFormat::Text)]
        format: DataFormat,
    },
    /// Minimum-perturbation ("optimal") coordinates over a plane of shape
    /// space (Hatton and Choset; sysplotter's coordinate optimisation): the
    /// change of body frame, a rotation β(r) and a reference point b(r),
    /// that makes the connection smallest, how much it shrinks it, and the
    /// body-velocity integral's error on circles about the box's centre in
    /// either frame.
    Coordinates {
        /// The model file, e.g. `models/classic/purcell_swimmer.model`.
        model: PathBuf,
        #[command(flatten)]
        region: RegionArgs,
        /// Grid points per side.
        #[arg(long, default_value_t = 25)]
        grid: usize,
        /// Radii of the circles about the box's centre whose BVI errors are
        /// compared (default a quarter, a half and three quarters of the
        /// box's smaller half-width).
        #[arg(long = "radius", value_name = "R", allow_hyphen_values = true)]
        radii: Vec<f64>,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// The directory to write <model>_coordinates.png, .svg and .csv
        /// into (default: the current directory).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Output format of the summary.
        #[arg(long, value_enum, default_value_t = DataFormat::Text)]
        format: DataFormat,
    },
    /// Evaluate a periodic shape motion: its exact net displacement per
    /// cycle along the connection, the area rule and the second-order
    /// series (thesis Eq. 274), and their differences.
    Gait {
        /// The model file, e.g. `models/three_link_swimmer.model`.
        model: PathBuf,
        #[command(flatten)]
        gait: GaitArgs,
        /// `optimal`: also the displacement and the BVI in
        /// minimum-perturbation coordinates over the box the gait needs
        /// (its plane, padded by a quarter), with the BVI's error in both
        /// frames; `model` (the default): the model's frame alone.
        #[arg(long, value_enum, default_value_t = Coordinates::Model)]
        coordinates: Coordinates,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Write the trajectory over one cycle to DIR/<model>_gait.csv
        /// (DIR is created if missing).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Draw the shape loop and the group motion to
        /// <model>_gait.png and .svg, in the --out directory (default: the
        /// current directory).
        #[arg(long)]
        plot: bool,
        /// Output format of the report.
        #[arg(long, value_enum, default_value_t = DataFormat::Text)]
        format: DataFormat,
    },
    /// Animate a model's bodies along a trajectory or a gait, as a GIF:
    /// each `body` drawn by its `outline` (a marker where it has none; the
    /// body frame for a model without bodies), with the path of the body
    /// frame's origin.
    Animate {
        /// The model file, e.g. `models/three_link_swimmer.model`.
        model: PathBuf,
        /// A trajectory: a CSV with a `t` column and one per coordinate
        /// (`routh simulate`'s, `routh gait --out`'s).
        #[arg(long, value_name = "FILE", conflicts_with_all = ["gait", "circle", "ellipse", "sinusoids"])]
        csv: Option<PathBuf>,
        /// A gait instead, as `routh gait` takes it.
        #[command(flatten)]
        gait: GaitArgs,
        /// Cycles of the gait.
        #[arg(long, default_value_t = 3)]
        cycles: usize,
        /// Frames, equally spaced in time over the whole trajectory.
        #[arg(long, default_value_t = 60)]
        frames: usize,
        /// Frames per second of the GIF.
        #[arg(long, default_value_t = 15.0)]
        fps: f64,
        /// Width and height of the GIF in pixels.
        #[arg(long, default_value_t = 480)]
        size: u32,
        /// Instead of a GIF, N still frames in one time-lapse figure (PNG
        /// and SVG, light to dark, like the thesis's Figs. 38 and 56–58);
        /// --out is then the figure's stem (default `<model>_stills`).
        #[arg(long, value_name = "N")]
        stills: Option<usize>,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// The GIF to write (default `<model>_animation.gif`; its directory
        /// is created if missing).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Tail-effort metrics of a run, simulated or tracked (thesis §9.2.2,
    /// Eqs. 288–289, Table 7): the angle the tail sweeps `∫|θ̇| dt` and its
    /// rate's variation `∫|θ̈| dt` of a curve fitted to the tail angle, the
    /// ratios against a baseline run, and the moving-average and final
    /// speed.
    Metrics {
        /// The run: a CSV with a header line (`routh simulate`'s, or tracked
        /// data; samples may be irregular).
        run: PathBuf,
        /// The tail angle's column.
        #[arg(long, value_name = "COLUMN")]
        tail: String,
        /// The time column.
        #[arg(long, value_name = "COLUMN", default_value = "t")]
        time: String,
        /// The heading's column, reported at the start and the end.
        #[arg(long, value_name = "COLUMN")]
        heading: Option<String>,
        /// The position's columns, `X,Y`, for the speed (default `x,y` where
        /// the run has both).
        #[arg(long, value_name = "X,Y")]
        position: Option<String>,
        /// The fit of the tail angle: the samples joined linearly (`none`),
        /// one least-squares sinusoid, or a least-squares cubic spline.
        #[arg(long, value_enum, default_value_t = MetricsFit::None)]
        fit: MetricsFit,
        /// The spline's knot intervals, uniform over the run (default one
        /// per four samples, at most 400).
        #[arg(long)]
        knots: Option<usize>,
        /// The angles are in degrees (default radians).
        #[arg(long)]
        degrees: bool,
        /// A baseline run (the free-swimming one of Table 7), read and
        /// fitted alike: the ratios against it.
        #[arg(long, value_name = "FILE")]
        baseline: Option<PathBuf>,
        /// The moving average's window, in the run's time units (default a
        /// tenth of the run).
        #[arg(long, value_name = "SECONDS")]
        window: Option<f64>,
        /// Draw the tail angle with its fit and the moving-average speed
        /// (Fig. 37's) to <run>_metrics.png and .svg, in the --out
        /// directory (default: the current directory).
        #[arg(long)]
        plot: bool,
        /// The directory of the figure (created if missing).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Output format of the report.
        #[arg(long, value_enum, default_value_t = DataFormat::Text)]
        format: DataFormat,
    },
    /// Find an optimal gait: Fourier-series shape loops that maximise net
    /// displacement per cycle over cost (path length in the shape metric,
    /// sysplotter's efficiency), with exact gradients from the curvature
    /// along the loop, by BFGS. It starts from --circle, --ellipse or
    /// --sinusoid (default: a circle 0,0,0.5 in the plane of the first two
    /// optimised coordinates).
    Optimize {
        /// The model file, e.g. `models/classic/purcell_swimmer.model`.
        model: PathBuf,
        /// The group coordinate to move along, e.g. `x`, `y`, `theta`
        /// (prefix `-` for the negative sense).
        #[arg(long, default_value = "x", allow_hyphen_values = true)]
        direction: String,
        /// Harmonics of the Fourier series per shape coordinate.
        #[arg(long, default_value_t = 4)]
        harmonics: usize,
        /// The cost: `metric` (path length in the shape metric:
        /// dissipation for drag, kinetic for inertia), `euclidean`, or the
        /// efforts of the torques that drive the shape at unit period,
        /// `torque` (∫τᵀτ, to the 1/4 for inertia, 1/2 for drag) and
        /// `power` (∫|τ·ṙ|, to the 1/3 for inertia, 1/2 for drag).
        #[arg(long, default_value = "metric")]
        cost: String,
        /// The optimised shape coordinates, `NAME,NAME,…` (two or more;
        /// default all).
        #[arg(long, value_name = "NAME,NAME,…", value_delimiter = ',')]
        shape: Vec<String>,
        /// A bound on a shape coordinate along the gait, `NAME=LO:HI`
        /// (repeatable).
        #[arg(long = "box", value_name = "NAME=LO:HI", allow_hyphen_values = true)]
        boxes: Vec<String>,
        #[command(flatten)]
        start: LoopArgs,
        /// The connection: mechanical, stokes or nonholonomic.
        #[arg(long)]
        connection: Option<String>,
        /// Central differences of whole integrations instead of the exact
        /// gradient (slower; for comparison).
        #[arg(long)]
        finite_differences: bool,
        /// Optimise each coordinate's mean too (by default the loop keeps
        /// the start's centre).
        #[arg(long)]
        free_mean: bool,
        /// SE(2), direction x or y: let the gait turn (by default its net
        /// rotation per cycle is held at zero, so that it swims straight).
        #[arg(long)]
        allow_turning: bool,
        /// `optimal`: maximise the displacement in minimum-perturbation
        /// coordinates (two optimised shape coordinates; the frame over the
        /// start's box padded by its extent on each side), the frame in
        /// which sysplotter's optimiser measures it; `model` (the default):
        /// in the model's frame.
        #[arg(long, value_enum, default_value_t = Coordinates::Model)]
        coordinates: Coordinates,
        /// Samples of the gait over one cycle in the CSV and the JSON.
        #[arg(long, default_value_t = 101)]
        samples: usize,
        /// A parameter value, `NAME=VALUE` (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Write the gait's samples to DIR/<model>_optimal_gait.csv.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Draw the start and the optimum over the curvature to
        /// <model>_optimal_gait.png and .svg, in the --out directory
        /// (default: the current directory).
        #[arg(long)]
        plot: bool,
        /// Output format of the report.
        #[arg(long, value_enum, default_value_t = DataFormat::Text)]
        format: DataFormat,
    },
    /// Controllability: Lie bracket towers with their ranks, the 𝔥ₖ
    /// subspaces and Theorem 4.2.2's verdicts for driftless models, the
    /// accessibility rank and Lemma 4.2.1's test with drift.
    Controllability {
        /// The model file, e.g. `models/kinematic_car.model`.
        model: PathBuf,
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
        /// Output format of the report.
        #[arg(long, value_enum, default_value_t = DataFormat::Text)]
        format: DataFormat,
    },
    /// Regenerate the thesis's figures and tables from the bundled models:
    /// per chapter, PNG and SVG figures, CSV tables and a report.md.
    Reproduce {
        /// The chapters (3, 4, 5, 6, 7, 8, 9; default: all).
        chapters: Vec<u32>,
        /// The directory to write them into (created if missing).
        #[arg(long, default_value = "reproduction", value_name = "DIR")]
        out: PathBuf,
    },
    /// Parse and check a model file; print what it declares.
    Check {
        /// The model files, e.g. `models/chaplygin_beanie.model` or `models/*.model`.
        #[arg(required = true)]
        models: Vec<PathBuf>,
        /// Output format.
        #[arg(long, value_enum, default_value_t = DataFormat::Text)]
        format: DataFormat,
    },
    /// Print a shell completion script.
    ///
    /// For example `routh completions bash >
    /// ~/.local/share/bash-completion/completions/routh`.
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
}

/// The frame a gait or the curvature is reported in.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Coordinates {
    /// The model's body frame.
    Model,
    /// Minimum-perturbation coordinates too.
    Optimal,
}

/// A box of one plane of shape space, along a connection: what
/// `routh curvature`, `connection` and `coordinates` sample.
#[derive(clap::Args, Debug)]
struct RegionArgs {
    /// The connection: mechanical, stokes or nonholonomic (default: the
    /// model's own, nonholonomic before mechanical before stokes).
    #[arg(long)]
    connection: Option<String>,
    /// The two shape coordinates spanning the plane, `NAME,NAME`
    /// (default the first two).
    #[arg(long, value_name = "NAME,NAME")]
    shape: Option<String>,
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
}

impl RegionArgs {
    fn request(self, grid: usize) -> commands::CurvatureRequest {
        commands::CurvatureRequest {
            connection: self.connection,
            shape: self.shape,
            grid,
            range: [self.range_i, self.range_j],
            at: self.at,
            gaits: Vec::new(),
            metric: false,
            optimal: false,
        }
    }
}

/// A plane of shape space with what is drawn over it: `routh curvature`'s
/// and `routh connection`'s.
#[derive(clap::Args, Debug)]
struct PlaneArgs {
    #[command(flatten)]
    region: RegionArgs,
    /// Gaits to overlay: `CX,CY,R` (circle) or `CX,CY,A,B[,ROT]`
    /// (ellipse) in the plane (repeatable).
    #[arg(long = "gait", value_name = "SHAPE", allow_hyphen_values = true)]
    gaits: Vec<String>,
    /// Overlay the shape metric's ellipses on a 9 × 9 grid: shape changes
    /// of equal cost (the dissipation metric for drag, the kinetic one for
    /// inertia), largest where moving is cheapest.
    #[arg(long)]
    metric: bool,
}

impl PlaneArgs {
    fn request(self, grid: usize) -> commands::CurvatureRequest {
        commands::CurvatureRequest {
            gaits: self.gaits,
            metric: self.metric,
            ..self.region.request(grid)
        }
    }
}

/// A gait: `routh gait`'s, `routh animate`'s.
#[derive(clap::Args, Debug)]
struct GaitArgs {
    /// The gait in one setting: `circle:CX,CY,R`,
    /// `ellipse:CX,CY,A,B[,ROT]` or `sinusoids:TERM;TERM…` (the same as
    /// --circle, --ellipse and --sinusoid).
    #[arg(long, value_name = "KIND:SPEC", allow_hyphen_values = true)]
    gait: Option<String>,
    #[command(flatten)]
    shape_loop: LoopArgs,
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
}

impl GaitArgs {
    /// The request (`--gait KIND:SPEC` as the loop settings it stands
    /// for), and whether a loop was given at all.
    fn request(self, optimal: bool) -> Result<(commands::GaitRequest, bool), Failure> {
        let LoopArgs {
            mut circle,
            mut ellipse,
            mut sinusoids,
            mean,
        } = self.shape_loop;
        if let Some(g) = &self.gait {
            match g.split_once(':') {
                Some(("circle", spec)) => circle = Some(spec.to_string()),
                Some(("ellipse", spec)) => ellipse = Some(spec.to_string()),
                Some(("sinusoids" | "sin", spec)) => {
                    sinusoids.extend(spec.split(';').map(str::to_string))
                }
                _ => {
                    return Err(Failure::Usage(format!(
                        "error: --gait `{g}`: write circle:CX,CY,R, ellipse:CX,CY,A,B[,ROT] or sinusoids:NAME:AMPLITUDE[:HARMONIC[:PHASE]];…"
                    )))
                }
            }
        }
        let given = circle.is_some() || ellipse.is_some() || !sinusoids.is_empty();
        Ok((
            commands::GaitRequest {
                circle,
                ellipse,
                sinusoids,
                mean,
                omega: self.omega,
                clockwise: self.clockwise,
                shape: self.shape,
                connection: self.connection,
                optimal,
            },
            given,
        ))
    }
}

/// A loop in shape space: `routh gait`'s gait, `routh optimize`'s start.
#[derive(clap::Args, Debug)]
struct LoopArgs {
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
}

#[derive(Subcommand, Debug)]
enum New {
    /// An n-link chain in SE(2) (sysplotter's conventions: joint angles
    /// `a_i = θ_{i+1} − θ_i` from tail to head), as a readable model file.
    Chain(commands::ChainArgs),
}

/// Why a command failed: the message, and the exit status it gives.
#[derive(Debug)]
pub enum Failure {
    /// A bad argument or flag value (exit 2).
    Usage(String),
    /// A model file that cannot be read or does not check (exit 2).
    Model(String),
    /// A run-time failure: the reduction, the solver or the verification
    /// failed, or a file cannot be written (exit 1).
    Runtime(String),
}

impl Failure {
    /// The exit status.
    fn code(&self) -> u8 {
        match self {
            Failure::Usage(_) | Failure::Model(_) => 2,
            Failure::Runtime(_) => 1,
        }
    }

    /// The message.
    fn message(&self) -> &str {
        match self {
            Failure::Usage(m) | Failure::Model(m) | Failure::Runtime(m) => m,
        }
    }
}

impl From<routh_analysis::simulate::command::Error> for Failure {
    fn from(e: routh_analysis::simulate::command::Error) -> Failure {
        use routh_analysis::simulate::command::Error;
        match e {
            Error::Setting(m) => Failure::Usage(m),
            Error::Model(m) => Failure::Model(m),
            Error::Run(m) => Failure::Runtime(m),
        }
    }
}

/// How `check`, `curvature`, `gait` and `controllability` report.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum DataFormat {
    /// A readable report.
    Text,
    /// Machine-readable JSON (layouts in `docs/schema/`).
    Json,
}

/// `routh metrics --fit`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MetricsFit {
    /// The samples joined by straight lines.
    None,
    /// One sinusoid and a mean, by least squares.
    Sinusoid,
    /// A least-squares cubic spline on uniform knots (`--knots`).
    Spline,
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
    /// A Python script of SymPy objects, one variable per object.
    Sympy,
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
    /// Text SymPy parses exactly (`sympify`): `phi'` is `phi_d`, `^` is
    /// `**`, and a name SymPy would read as its own (`beta`, `E`, `I`) is
    /// `Symbol('beta')`.
    Sympy,
}

/// Largest result printed, in tree nodes; beyond it the text would run to
/// many megabytes (sharing in the DAG can make it exponential).
const MAX_PRINT_NODES: u64 = 200_000;

fn render(cas: &Cas, e: ExprId, format: Format) -> Result<String, Failure> {
    let size = cas.tree_size(e);
    if size > MAX_PRINT_NODES {
        return Err(Failure::Runtime(format!(
            "error: the result is too large to print: {} nodes written out ({} distinct); the limit is {MAX_PRINT_NODES}",
            if size == u64::MAX { "more than 2^64".to_string() } else { size.to_string() },
            cas.dag_size(&[e])
        )));
    }
    Ok(match format {
        Format::Text => cas.to_text(e),
        Format::Latex => cas.to_latex(e),
        Format::Rust => cas.to_rust(e, &rust_symbol),
        Format::Sympy => cas.to_sympy(e),
    })
}

/// A failure of `simplify` or `diff` on the expression given: an undefined
/// expression is the argument's fault, a budget exceeded a run-time
/// failure.
fn cas_failure(e: CasError) -> Failure {
    let message = format!("error: {e}");
    match e {
        CasError::DivisionByZero | CasError::NotReal(_) => Failure::Usage(message),
        CasError::TooLarge(_) | CasError::Shape(_) | CasError::Singular => {
            Failure::Runtime(message)
        }
    }
}

/// Formats generated items as a Rust file (prettyplease).
fn format_rust(tokens: &proc_macro2::TokenStream) -> String {
    match syn::parse2::<syn::File>(tokens.clone()) {
        Ok(file) => prettyplease::unparse(&file),
        // Generated code always parses; fall back to the raw tokens.
        Err(_) => tokens.to_string(),
    }
}

fn parse_var(s: &str) -> Result<Symbol, String> {
    s.parse()
        .map_err(|e: routh_compiler::cas::ParseSymbolError| e.to_string())
}

/// A model file, checked.
fn load(path: &Path) -> Result<routh_compiler::model::Model, Failure> {
    routh_compiler::compile::check(Source::File(path)).map_err(|e| Failure::Model(e.to_string()))
}

/// The pipeline on a model file, up to `goal`.
fn compile(path: &Path, goal: Goal) -> Result<Compiled, CompileError> {
    compile_with(path, goal, Form::Auto)
}

fn compile_with(path: &Path, goal: Goal, form: Form) -> Result<Compiled, CompileError> {
    routh_compiler::compile(
        Source::File(path),
        &routh_compiler::compile::Options { goal, form },
    )
}

/// The name files written for a model are derived from: the model file's
/// stem.
fn stem(model: &Path) -> &str {
    model
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("model")
}

/// The path of the file `name` in the `--out` directory, which is created
/// if missing (`None`: the current directory, and the path is `name`).
fn out_file(dir: Option<&Path>, name: &str) -> Result<PathBuf, Failure> {
    match dir {
        None => Ok(PathBuf::from(name)),
        Some(dir) => {
            out_dir(dir)?;
            Ok(dir.join(name))
        }
    }
}

/// Makes sure `--out DIR` is a directory, creating it if missing.
fn out_dir(dir: &Path) -> Result<(), Failure> {
    if dir.exists() && !dir.is_dir() {
        return Err(Failure::Usage(format!(
            "error: --out `{}` is not a directory (--out names the directory the files are written into)",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| Failure::Runtime(format!("error: cannot create `{}`: {e}", dir.display())))
}

/// "wrote A, B, C".
fn wrote(files: &[PathBuf]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    format!("wrote {}", names.join(", "))
}

/// A `NAME=VALUE` setting of `routh controllability`.
fn pair(flag: &str, s: &str) -> Result<(String, f64), Failure> {
    let (n, v) = s.split_once('=').ok_or_else(|| {
        Failure::Usage(format!("error: {flag} `{s}` is not of the form NAME=VALUE"))
    })?;
    let x: f64 = v.trim().parse().map_err(|_| {
        Failure::Usage(format!(
            "error: {flag} `{s}`: `{}` is not a number",
            v.trim()
        ))
    })?;
    Ok((n.trim().to_string(), x))
}

fn run(cli: Cli) -> Result<String, Failure> {
    let mut cas = Cas::new();
    match cli.command {
        Command::Derive {
            model,
            verify,
            format,
            full,
            at,
        } => {
            let form = if full { Form::Closed } else { Form::Auto };
            let mut point = Vec::new();
            for a in &at {
                let (name, value) = a.split_once('=').ok_or_else(|| {
                    Failure::Usage(format!("error: --at `{a}` is not of the form NAME=VALUE"))
                })?;
                let v: f64 = value
                    .trim()
                    .parse()
                    .ok()
                    .filter(|v: &f64| v.is_finite())
                    .ok_or_else(|| {
                        Failure::Usage(format!(
                            "error: --at `{a}`: `{}` is not a finite number",
                            value.trim()
                        ))
                    })?;
                point.push((name.trim().to_string(), v));
            }
            // The reduction unpresented, then what the report adds: the
            // point's numbers first, so that what prints as a number is
            // never presented (`mechanics::reduce_with` in steps).
            let c = compile_with(&model, Goal::Interpret, form).map_err(|e| match e {
                CompileError::Model(d) => Failure::Model(d.to_string()),
                e => Failure::Runtime(e.to_string()),
            })?;
            let (m, mut red) = (c.model, c.reduction);
            let failure = |e: routh_compiler::mechanics::ReduceError| match m.diagnose(&e) {
                Some(d) => Failure::Model(d.to_string()),
                None => Failure::Runtime(e.to_string()),
            };
            // Text and LaTeX show a metric along an implicit connection
            // built from large objects by its definition, unless it is
            // evaluated at a point (`Reduction::complete_metrics_with`).
            let entries =
                matches!(format, ReportFormat::Json | ReportFormat::Sympy) || !at.is_empty();
            red.prepare_report(&m, entries).map_err(failure)?;
            let evaluated = match at.is_empty() {
                true => None,
                false => Some(
                    red.evaluate_at(&m, &point)
                        .map_err(|e| Failure::Usage(format!("error: --at: {e}")))?,
                ),
            };
            red.present().map_err(failure)?;
            // The point evaluated at, as a comment line of the format.
            let at_comment = |mark: &str, t: String| match &evaluated {
                Some(values) => format!(
                    "{mark} at {}\n{t}",
                    routh_compiler::mechanics::report::at_text(values)
                ),
                None => t,
            };
            let mut out = match format {
                ReportFormat::Text => {
                    let mut t = routh_compiler::mechanics::report::text(&m, &red);
                    if let Some(values) = &evaluated {
                        t = format!(
                            "at {} (objects of the shape alone as numbers)\n{t}",
                            routh_compiler::mechanics::report::at_text(values)
                        );
                    }
                    t
                }
                ReportFormat::Latex => {
                    at_comment("%", routh_compiler::mechanics::report::latex(&m, &red))
                }
                ReportFormat::Json => routh_compiler::mechanics::report::json(&m, &red),
                ReportFormat::Sympy => {
                    at_comment("#", routh_compiler::mechanics::report::sympy(&m, &red))
                }
            };
            if let Some(states) = verify {
                let v = routh_compiler::mechanics::verify::verify(&m, &mut red, states, 1)
                    .map_err(|e| Failure::Runtime(format!("error: verification failed: {e}")))?;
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
            // Errors past checking name the file, as the derive does.
            let failure = |e: CompileError| match e {
                CompileError::Model(d) => Failure::Model(d.to_string()),
                // The --type given, or a name of the model.
                CompileError::Codegen(CodegenError::Name(..)) => {
                    Failure::Usage(format!("error: {}: {e}", model.display()))
                }
                e => Failure::Runtime(format!("error: {}: {e}", model.display())),
            };
            let c = compile(&model, Goal::Code).map_err(failure)?;
            let m = &c.model;
            let mut opts = routh_compiler::codegen::Options::new(
                &type_name.unwrap_or_else(|| routh_compiler::codegen::type_name(&m.name)),
            );
            opts.default = default;
            let g = routh_compiler::codegen::Generated {
                tokens: c
                    .emit(&opts)
                    .map_err(|e| failure(CompileError::Codegen(e)))?,
                programs: c.programs.clone().expect("the code goal lowers"),
            };
            if ops {
                let rows: Vec<String> = g
                    .programs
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
            Ok(header + format_rust(&g.tokens).trim_end())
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
        } => {
            let method = routh_analysis::simulate::command::method(&solver, step, t_end)
                .map_err(Failure::Usage)?;
            let csv = out
                .as_deref()
                .map(|dir| out_file(Some(dir), &format!("{}.csv", stem(&model))))
                .transpose()?;
            simulate(
                &model,
                routh_analysis::simulate::command::Request {
                    params,
                    init,
                    inputs,
                    t_end,
                    samples,
                    options: routh_analysis::simulate::Options {
                        method,
                        rtol,
                        atol,
                        ..Default::default()
                    },
                    room: csv.as_deref().and_then(free_space),
                    ..Default::default()
                },
                csv.as_deref(),
            )
        }
        Command::Reproduce { chapters, out } => reproduce(&chapters, &out),
        Command::Curvature {
            model,
            plane,
            grid,
            coordinates,
            params,
            out,
            format,
        } => {
            let stem = out_file(out.as_deref(), &format!("{}_curvature", stem(&model)))?;
            let req = commands::CurvatureRequest {
                optimal: coordinates == Coordinates::Optimal,
                ..plane.request(grid)
            };
            let (grid, files) = crate::commands::curvature(&model, &params, &req, &stem)?;
            match format {
                DataFormat::Text => Ok(format!("{}\n{}", grid.summary().trim_end(), wrote(&files))),
                DataFormat::Json => json::render(&json::curvature(&grid, &files)),
            }
        }
        Command::Coordinates {
            model,
            region,
            grid,
            radii,
            params,
            out,
            format,
        } => {
            let stem = out_file(out.as_deref(), &format!("{}_coordinates", stem(&model)))?;
            let req = region.request(grid);
            let (frame, cmp, files) = commands::coordinates(&model, &params, &req, &radii, &stem)?;
            match format {
                DataFormat::Text => Ok(format!(
                    "{}\n{}",
                    routh_analysis::coordinates::summary(&frame, &cmp).trim_end(),
                    wrote(&files)
                )),
                DataFormat::Json => json::render(&json::coordinates(&frame, &cmp, &files)),
            }
        }
        Command::Connection {
            model,
            plane,
            grid,
            params,
            out,
            format,
        } => {
            let stem = out_file(out.as_deref(), &format!("{}_connection", stem(&model)))?;
            let req = plane.request(grid);
            let (field, files) = crate::commands::connection_field(&model, &params, &req, &stem)?;
            match format {
                DataFormat::Text => {
                    Ok(format!("{}\n{}", field.summary().trim_end(), wrote(&files)))
                }
                DataFormat::Json => json::render(&json::connection(&field, &files)),
            }
        }
        Command::Animate {
            model,
            csv,
            gait,
            cycles,
            frames,
            fps,
            size,
            stills,
            params,
            out,
        } => {
            let (req, given) = gait.request(false)?;
            let source = match csv {
                Some(path) => commands::AnimationSource::Csv(path),
                None if !given => {
                    return Err(Failure::Usage(
                        "error: animate what? give --csv FILE (a `routh simulate` or `routh gait --out` trajectory) or a gait (--gait, --circle, --ellipse or --sinusoid)".into(),
                    ))
                }
                None => commands::AnimationSource::Gait(req, cycles),
            };
            let out = match out {
                Some(p) => {
                    if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                        out_dir(dir)?;
                    }
                    p
                }
                None if stills.is_some() => PathBuf::from(format!("{}_stills", stem(&model))),
                None => PathBuf::from(format!("{}_animation.gif", stem(&model))),
            };
            let req = commands::AnimateRequest {
                source,
                frames,
                fps,
                size,
                stills,
            };
            let a = commands::animate(&model, &params, &req, &out)?;
            Ok(a.report())
        }
        Command::Gait {
            model,
            gait,
            coordinates,
            params,
            out,
            plot,
            format,
        } => {
            let (req, _) = gait.request(coordinates == Coordinates::Optimal)?;
            let name = format!("{}_gait", stem(&model));
            let csv = out
                .as_deref()
                .map(|dir| out_file(Some(dir), &format!("{name}.csv")))
                .transpose()?;
            let figure = plot.then(|| out_file(out.as_deref(), &name)).transpose()?;
            let (rep, optimal, files) =
                crate::commands::gait(&model, &params, &req, csv.as_deref(), figure.as_deref())?;
            match format {
                DataFormat::Text => {
                    let mut s = rep.report().trim_end().to_string();
                    if let Some(o) = &optimal {
                        s.push('\n');
                        s.push_str(commands::optimal_bvi_report(o).trim_end());
                    }
                    if !files.is_empty() {
                        s.push('\n');
                        s.push_str(&wrote(&files));
                    }
                    Ok(s)
                }
                DataFormat::Json => json::render(&json::gait(&rep, optimal.as_ref(), &files)),
            }
        }
        Command::Optimize {
            model,
            direction,
            harmonics,
            cost,
            shape,
            boxes,
            start:
                LoopArgs {
                    circle,
                    ellipse,
                    sinusoids,
                    mean,
                },
            connection,
            finite_differences,
            free_mean,
            allow_turning,
            coordinates,
            samples,
            params,
            out,
            plot,
            format,
        } => {
            if samples < 2 {
                return Err(Failure::Usage("error: --samples: at least 2".into()));
            }
            let req = crate::commands::OptimizeRequest {
                start: crate::commands::GaitRequest {
                    circle,
                    ellipse,
                    sinusoids,
                    mean,
                    omega: 1.0,
                    clockwise: false,
                    shape: None,
                    connection,
                    optimal: false,
                },
                shape,
                direction,
                harmonics,
                cost,
                boxes,
                finite_differences,
                free_mean,
                allow_turning,
                optimal: coordinates == Coordinates::Optimal,
                progress: format == DataFormat::Text,
            };
            let name = format!("{}_optimal_gait", stem(&model));
            let csv = out
                .as_deref()
                .map(|dir| out_file(Some(dir), &format!("{name}.csv")))
                .transpose()?;
            let figure = plot.then(|| out_file(out.as_deref(), &name)).transpose()?;
            let (o, files) = crate::commands::optimize(
                &model,
                &params,
                &req,
                csv.as_deref(),
                figure.as_deref(),
                samples,
            )?;
            match format {
                DataFormat::Text => {
                    let mut s = crate::commands::optimum_report(&o).trim_end().to_string();
                    if !files.is_empty() {
                        s.push('\n');
                        s.push_str(&wrote(&files));
                    }
                    Ok(s)
                }
                DataFormat::Json => json::render(&json::optimum(&o, samples, &files)),
            }
        }
        Command::Metrics {
            run,
            tail,
            time,
            heading,
            position,
            fit,
            knots,
            degrees,
            baseline,
            window,
            plot,
            out,
            format,
        } => {
            let plot = plot
                .then(|| out_file(out.as_deref(), &format!("{}_metrics", stem(&run))))
                .transpose()?;
            let req = commands::MetricsRequest {
                tail,
                time,
                heading,
                position,
                fit: match fit {
                    MetricsFit::None => commands::FitKind::None,
                    MetricsFit::Sinusoid => commands::FitKind::Sinusoid,
                    MetricsFit::Spline => commands::FitKind::Spline(knots),
                },
                degrees,
                window,
                plot,
            };
            if knots.is_some() && fit != MetricsFit::Spline {
                return Err(Failure::Usage(
                    "error: --knots is the spline's: give --fit spline".into(),
                ));
            }
            let m = commands::metrics(&run, baseline.as_deref(), &req)?;
            match format {
                DataFormat::Text => Ok(m.report()),
                DataFormat::Json => json::render(&json::metrics(&m)),
            }
        }
        Command::Controllability {
            model,
            depth,
            at,
            params,
            format,
        } => {
            let m = load(&model)?;
            let point = at
                .iter()
                .map(|s| pair("--at", s))
                .collect::<Result<_, _>>()?;
            let params = params
                .iter()
                .map(|s| pair("--param", s))
                .collect::<Result<Vec<_>, _>>()?;
            // The analysis refuses an unknown parameter too, but as any
            // other failure: this one is the setting's.
            if let Some((name, _)) = params.iter().find(|(n, _)| m.param(n).is_none()) {
                return Err(Failure::Usage(format!(
                    "error: `{name}` is not a parameter of {}",
                    m.name
                )));
            }
            let opts = routh_analysis::controllability::Options {
                depth,
                algebra_depth: depth,
                point,
                params,
                ..Default::default()
            };
            let c = routh_analysis::controllability::analyze(&m, &opts)
                .map_err(|e| Failure::Runtime(format!("error: {e}")))?;
            match format {
                DataFormat::Text => Ok(c.report().trim_end().to_string()),
                DataFormat::Json => json::render(&json::controllability(&c)),
            }
        }
        Command::Check { models, format } => {
            // Every file is checked; the problems of all of them are shown.
            let mut checked = Vec::new();
            let mut errors = Vec::new();
            for path in &models {
                match routh_compiler::compile::check(Source::File(path)) {
                    Ok(mut m) => match m.normalise_energies() {
                        Ok(()) => checked.push(m),
                        Err(e) => errors.push(format!("{}: {e}", m.file)),
                    },
                    Err(e) => errors.push(e.to_string()),
                }
            }
            if !errors.is_empty() {
                return Err(Failure::Model(errors.join("\n\n")));
            }
            match format {
                DataFormat::Text => Ok(checked
                    .iter()
                    .map(|m| format!("{}ok: {} checks", m.summary(), m.file))
                    .collect::<Vec<_>>()
                    .join("\n\n")),
                DataFormat::Json => json::render(&json::check(&checked)),
            }
        }
        Command::Simplify { expr, format } => {
            let e = parse_expr(&mut cas, &expr).map_err(|e| Failure::Usage(e.to_string()))?;
            let s = cas.simplify(e).map_err(cas_failure)?;
            render(&cas, s, format)
        }
        Command::Diff { expr, var, format } => {
            let x = parse_var(&var).map_err(|e| Failure::Usage(format!("error: {e}")))?;
            let e = parse_expr(&mut cas, &expr).map_err(|e| Failure::Usage(e.to_string()))?;
            let d = cas.diff(e, &x);
            let s = cas.simplify(d).map_err(cas_failure)?;
            render(&cas, s, format)
        }
        Command::New {
            what: New::Chain(args),
        } => commands::new_chain(args),
        Command::Completions { shell } => {
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "routh", &mut script);
            Ok(String::from_utf8_lossy(&script).trim_end().to_string())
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
fn reproduce(chapters: &[u32], out: &Path) -> Result<String, Failure> {
    use std::io::IsTerminal;
    crate::reproduce::chosen(chapters).map_err(Failure::Usage)?;
    out_dir(out)?;
    let start = std::time::Instant::now();
    let tty = std::io::stderr().is_terminal();
    let files = crate::reproduce::reproduce(out, chapters, &mut |what, done, total| {
        if tty {
            bar(what, done as f64 / total.max(1) as f64);
        }
    });
    if tty {
        eprint!("\r{:90}\r", "");
    }
    let files = files.map_err(Failure::Runtime)?;
    Ok(format!(
        "wrote {} files to {} in {:.1} s; open {}",
        files.len(),
        out.display(),
        start.elapsed().as_secs_f64(),
        out.join("report.md").display()
    ))
}

/// The bytes free to an unprivileged writer on the disk that `file` (not
/// yet created) goes to, where the system says.
fn free_space(file: &Path) -> Option<u64> {
    #[cfg(unix)]
    {
        let dir = match file.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let s = rustix::fs::statvfs(dir).ok()?;
        Some(s.f_bavail.saturating_mul(s.f_frsize))
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        None
    }
}

/// A file created (or truncated) at the first write.
struct FileOnWrite {
    path: PathBuf,
    file: Option<std::io::BufWriter<std::fs::File>>,
}

impl std::io::Write for FileOnWrite {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.file {
            Some(f) => f.write(buf),
            None => {
                let f = std::fs::File::create(&self.path).map_err(|e| {
                    std::io::Error::new(e.kind(), format!("{}: {e}", self.path.display()))
                })?;
                self.file.insert(std::io::BufWriter::new(f)).write(buf)
            }
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.file {
            Some(f) => f.flush(),
            None => Ok(()),
        }
    }
}

/// `routh simulate`: the CSV goes to `out` (then a summary is printed) or
/// is the output; a progress bar shows on a terminal.
fn simulate(
    model: &Path,
    request: routh_analysis::simulate::command::Request,
    out: Option<&Path>,
) -> Result<String, Failure> {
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
    // The CSV streams to the file or to standard output as the run goes.
    // The file is created at the first row, so a run refused before it
    // leaves none behind.
    let mut sink: Box<dyn Write> = match out {
        Some(path) => Box::new(FileOnWrite {
            path: path.to_path_buf(),
            file: None,
        }),
        None => Box::new(std::io::BufWriter::new(std::io::stdout().lock())),
    };
    let result = routh_analysis::simulate::command::simulate(model, &request, progress, &mut sink);
    drop(sink);
    if tty {
        // Clear the bar (it is only drawn on a terminal).
        eprint!("\r{:60}\r", "");
    }
    let outcome = result?;
    for u in &outcome.zero_inputs {
        eprintln!("note: input {u} not given (--input): held at 0");
    }
    if !outcome.solved.is_empty() {
        let list: Vec<String> = outcome
            .solved
            .iter()
            .map(|(name, v)| format!("{name} = {v:.6}"))
            .collect();
        eprintln!(
            "note: {} from the constraints (give --init to set them)",
            list.join(", ")
        );
    }
    if !outcome.free.is_empty() {
        let (verb, them) = match outcome.free.len() {
            1 => ("is", "it"),
            _ => ("are", "them"),
        };
        eprintln!(
            "note: {} {verb} free under the constraints and started at 0 (give --init to set {them})",
            outcome.free.join(", ")
        );
    }
    let run = &outcome.run;
    let s = &run.stats;
    let summary = format!(
        "simulated {} to t = {}{}: {} steps ({} rejected), {} right-hand sides, {} Jacobians, in {:.1} ms",
        outcome.model.name,
        run.last.as_ref().map_or(0.0, |r| r[0]),
        run.stopped.map_or(String::new(), |t| format!(" (stopped at {t})")),
        s.steps,
        s.rejected,
        s.rhs_evals,
        s.jacobian_evals,
        start.elapsed().as_secs_f64() * 1e3
    );
    match out {
        Some(path) => Ok(format!(
            "{summary}\nwrote {} rows to {}",
            run.rows,
            path.display()
        )),
        None => {
            eprintln!("{summary}");
            // The CSV is out already.
            Ok(String::new())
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
            if !out.is_empty() {
                let _ = writeln!(stdout, "{out}");
            }
            ExitCode::SUCCESS
        }
        Err(failure) => {
            eprintln!("{}", failure.message());
            ExitCode::from(failure.code())
        }
    }
}
