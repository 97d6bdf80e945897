//! Numerical integration of first-order systems `x' = f(t, x)`.
//!
//! [`solve`] integrates a [`System`] forward from an initial state and
//! returns the state at requested output times; [`solve_with`] also calls an
//! observer after every accepted step, which may stop the integration. Both
//! drive a [`Stepper`], which can also be used directly, one step at a time.
//!
//! Three methods ([`Method`]):
//!
//! - `Rk4`: the classical fourth-order Runge–Kutta method with a fixed step;
//!   output between steps by the cubic Hermite interpolant of the step's end
//!   values and derivatives.
//! - `Dopri5`: the Dormand–Prince 5(4) pair (seven stages, first same as
//!   last, so six evaluations a step) with a PI step-size controller,
//!   Hairer's automatic initial step (which `Rodas4` uses too) and the
//!   pair's fourth-order continuous extension (Hairer, Nørsett & Wanner,
//!   *Solving Ordinary Differential Equations I*, 2nd ed., §II.4–II.6).
//! - `Rodas4`: Hairer and Wanner's stiffly accurate, L-stable Rosenbrock
//!   method of order 4 with an embedded solution of order 3 and a dense
//!   output of order 3 (*Solving Ordinary Differential Equations II*, 2nd
//!   ed., §IV.7 and §VI.4; the coefficients of their code `rodas.f`,
//!   `METH = 1`). It uses the system's Jacobian (analytic where the system
//!   has one, forward differences otherwise), ∂f/∂t by a forward difference
//!   (unless [`Options::autonomous`]), Gustafsson's predictive step-size
//!   controller, and nalgebra's LU factorisation of `I/(hγ) − J`.
//!
//! Local errors are measured in the root-mean-square norm of
//! `err_i / (atol + rtol·max(|x_i|, |x_new_i|))`; a step is accepted when
//! that is at most 1.
//!
//! All work vectors are allocated when a [`Stepper`] is made; a step
//! allocates nothing, except that each Rosenbrock factorisation builds its
//! matrix and pivots anew (nalgebra's LU takes its matrix by value).

// Numerical kernels index several vectors with one index.
#![allow(clippy::needless_range_loop)]

use crate::prelude::*;
use nalgebra::{DMatrix, DVectorViewMut};

/// A first-order system `x' = f(t, x)`.
pub trait System {
    /// The number of state components.
    fn dim(&self) -> usize;

    /// Writes `f(t, x)` into `dx`.
    ///
    /// Returns `Err(message)` for an evaluation failure (an input law that
    /// cannot be evaluated, say); the solver reports it as
    /// [`SolveError::Evaluation`] with the time.
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String>;

    /// Writes the Jacobian `∂f/∂x` at `(t, x)` into `jac` (`dim × dim`, row
    /// `i` the derivatives of component `i`; it comes zeroed) and returns
    /// `Ok(true)`.
    ///
    /// The default returns `Ok(false)`: the system has no analytic Jacobian,
    /// and the stiff solver approximates it by forward differences. It is
    /// asked once; a system that answers `Ok(false)` is not asked again.
    fn jacobian(&mut self, _t: f64, _x: &[f64], _jac: &mut DMatrix<f64>) -> Result<bool, String> {
        Ok(false)
    }
}

/// An integration method.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Method {
    /// The classical fourth-order Runge–Kutta method with a fixed step; the
    /// last step is shortened to end on the final time.
    Rk4 {
        /// The step.
        step: f64,
    },
    /// The explicit Dormand–Prince 5(4) pair with step-size control.
    #[default]
    Dopri5,
    /// The stiff solver: the Rosenbrock method RODAS4 with step-size
    /// control.
    Rodas4,
}

/// Integration options.
///
/// `Options { method: Method::Rodas4, rtol: 1e-6, ..Default::default() }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// The method (default [`Method::Dopri5`]).
    pub method: Method,
    /// The relative tolerance (default 1e-8); must be positive.
    pub rtol: f64,
    /// The absolute tolerance (default 1e-10); must not be negative.
    pub atol: f64,
    /// The first step of the adaptive methods; `None` (the default) chooses
    /// it automatically (Hairer's algorithm).
    pub first_step: Option<f64>,
    /// The largest step of the adaptive methods (default unbounded).
    pub max_step: f64,
    /// The most step attempts, accepted and rejected together (default
    /// 1 000 000); more is [`SolveError::TooManySteps`].
    pub max_steps: usize,
    /// A fixed step for `Dopri5` or `Rodas4`: every step is accepted, without
    /// error control (the last is shortened to end on the final time). For
    /// convergence studies; `Rk4` takes its step in [`Method::Rk4`] instead.
    pub fixed_step: Option<f64>,
    /// Whether `f` does not depend on `t`, so that `Rodas4` need not
    /// estimate `∂f/∂t` (default `false`; one evaluation a step saved).
    pub autonomous: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Dopri5,
            rtol: 1e-8,
            atol: 1e-10,
            first_step: None,
            max_step: f64::INFINITY,
            max_steps: 1_000_000,
            fixed_step: None,
            autonomous: false,
        }
    }
}

/// What the observer of [`solve_with`] wants after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// Stop here.
    Stop,
}

/// Work counts of an integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected step attempts.
    pub rejected: usize,
    /// Evaluations of the right-hand side (those of difference quotients
    /// included).
    pub rhs_evals: usize,
    /// Jacobians computed (analytic or by differences).
    pub jacobian_evals: usize,
    /// LU factorisations.
    pub factorizations: usize,
}

/// Why an integration failed.
#[derive(Clone, Debug, PartialEq)]
pub enum SolveError {
    /// The step size fell below what the time's precision resolves (the
    /// solution is singular there, or the right-hand side keeps producing
    /// non-finite values).
    StepSizeUnderflow {
        /// The time reached.
        t: f64,
        /// The step size that was too small.
        h: f64,
    },
    /// A state component became infinite or NaN after a step.
    NonFinite {
        /// The time of the step's end.
        t: f64,
        /// The component's index.
        component: usize,
    },
    /// The Rosenbrock matrix `I/(hγ) − J` could not be factorised.
    Singular {
        /// The time of the step's start.
        t: f64,
    },
    /// [`Options::max_steps`] attempts did not reach the end.
    TooManySteps {
        /// The time reached.
        t: f64,
        /// The attempts made.
        steps: usize,
    },
    /// The system's `rhs` or `jacobian` returned an error.
    Evaluation {
        /// The time of the evaluation.
        t: f64,
        /// The system's message.
        message: String,
    },
    /// Invalid arguments or options.
    BadInput(String),
}

impl core::fmt::Display for SolveError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SolveError::StepSizeUnderflow { t, h } => {
                write!(f, "step size underflow at t = {t} (h = {h:e})")
            }
            SolveError::NonFinite { t, component } => {
                write!(f, "state component {component} is not finite at t = {t}")
            }
            SolveError::Singular { t } => write!(f, "singular Rosenbrock matrix at t = {t}"),
            SolveError::TooManySteps { t, steps } => write!(
                f,
                "{steps} step attempts did not reach the end (stopped at t = {t})"
            ),
            SolveError::Evaluation { t, message } => {
                write!(f, "evaluation failed at t = {t}: {message}")
            }
            SolveError::BadInput(m) => write!(f, "bad input: {m}"),
        }
    }
}

impl core::error::Error for SolveError {}

/// The result of [`solve`] or [`solve_with`].
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// The output times reached (all of those asked for, unless stopped).
    pub t: Vec<f64>,
    /// The state at each output time.
    pub x: Vec<Vec<f64>>,
    /// Work counts.
    pub stats: Stats,
    /// The time at which the observer stopped the integration, if it did.
    pub stopped: Option<f64>,
}

/// Integrates `x' = f(t, x)` from `(t0, x0)` and returns the state at each of
/// `times` (strictly increasing, none before `t0`; the last is the final
/// time).
///
/// Between steps the state comes from the method's dense output (see the
/// module documentation), so output times do not constrain the steps.
pub fn solve<S: System>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &[f64],
    opts: &Options,
) -> Result<Solution, SolveError> {
    solve_with(sys, t0, x0, times, opts, |_, _| Control::Continue)
}

/// [`solve`], calling `observer(t, x)` after every accepted step.
///
/// When the observer returns [`Control::Stop`], the integration ends there:
/// the solution holds the output times up to that step's end and
/// `stopped = Some(t)`.
pub fn solve_with<S, F>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &[f64],
    opts: &Options,
    mut observer: F,
) -> Result<Solution, SolveError>
where
    S: System,
    F: FnMut(f64, &[f64]) -> Control,
{
    validate_times(t0, times)?;
    drive(sys, t0, x0, times, opts, &mut observer, None)
}

/// [`solve_with`], also stopping at the first time `event(t, x)` holds.
///
/// The event is tested at the end of every accepted step; when it holds
/// there, its first time within the step is found by bisection on the
/// dense output (to about 1e-13 of the step), the solution's samples end
/// with the state at that time, and [`Solution::stopped`] is that time. A
/// condition that holds only briefly inside one step may be missed: limit
/// [`Options::max_step`] when that matters.
pub fn solve_until<S, F, E>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &[f64],
    opts: &Options,
    mut observer: F,
    mut event: E,
) -> Result<Solution, SolveError>
where
    S: System,
    F: FnMut(f64, &[f64]) -> Control,
    E: FnMut(f64, &[f64]) -> bool,
{
    validate_times(t0, times)?;
    drive(sys, t0, x0, times, opts, &mut observer, Some(&mut event))
}

type Event<'e> = &'e mut dyn FnMut(f64, &[f64]) -> bool;

fn drive<S: System>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &[f64],
    opts: &Options,
    observer: &mut dyn FnMut(f64, &[f64]) -> Control,
    event: Option<Event<'_>>,
) -> Result<Solution, SolveError> {
    let mut out_t = Vec::with_capacity(times.len());
    let mut out_x = Vec::with_capacity(times.len());
    let (stats, stopped) = drive_each(
        sys,
        t0,
        x0,
        (times.len(), &|i| times[i]),
        opts,
        observer,
        event,
        &mut |t, x| {
            out_t.push(t);
            out_x.push(x.to_vec());
            Control::Continue
        },
    )?;
    Ok(Solution {
        t: out_t,
        x: out_x,
        stats,
        stopped,
    })
}

/// The output times of [`drive_each`]: how many, and the `i`-th (validated
/// by the caller: finite, strictly increasing, none before `t0`).
pub(crate) type Times<'t> = (usize, &'t dyn Fn(usize) -> f64);

/// The integration of [`drive`], handing each sample to `sample` as it is
/// reached instead of keeping it (memory bounded by the state's size);
/// `sample` returning [`Control::Stop`] ends the integration there. Returns
/// the statistics and the stopping time.
#[allow(clippy::too_many_arguments)]
pub(crate) fn drive_each<S: System>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    (count, time): Times<'_>,
    opts: &Options,
    observer: &mut dyn FnMut(f64, &[f64]) -> Control,
    mut event: Option<Event<'_>>,
    sample: &mut dyn FnMut(f64, &[f64]) -> Control,
) -> Result<(Stats, Option<f64>), SolveError> {
    let t_end = time(count - 1);
    let n = x0.len();
    let mut stepper = Stepper::new(sys, t0, x0, t_end, opts)?;
    let mut emitted = 0usize;
    let mut last: Option<f64> = None;
    let mut stop = None;
    let mut x = vec![0.0; n];
    loop {
        // The samples up to the step's end (or the event).
        let until = stop.unwrap_or(stepper.t());
        while emitted < count && time(emitted) <= until {
            let t = time(emitted);
            stepper.interpolate(t, &mut x);
            emitted += 1;
            last = Some(t);
            if sample(t, &x) == Control::Stop {
                return Ok((*stepper.stats(), Some(t)));
            }
        }
        if let Some(ts) = stop {
            if last != Some(ts) {
                stepper.interpolate(ts, &mut x);
                sample(ts, &x);
            }
            break;
        }
        if emitted == count {
            break;
        }
        stepper.step()?;
        if let Some(ev) = event.as_mut() {
            if ev(stepper.t(), stepper.x()) {
                // Bisect [previous_t, t] for the first time it holds.
                let (mut lo, mut hi) = (stepper.previous_t(), stepper.t());
                for _ in 0..60 {
                    if hi - lo <= 1e-13 * (hi - stepper.previous_t()).max(f64::MIN_POSITIVE) {
                        break;
                    }
                    let mid = 0.5 * (lo + hi);
                    stepper.interpolate(mid, &mut x);
                    if ev(mid, &x) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                stop = Some(hi);
                continue;
            }
        }
        if observer(stepper.t(), stepper.x()) == Control::Stop {
            stop = Some(stepper.t());
        }
    }
    Ok((*stepper.stats(), stop))
}

/// Output times: finite, strictly increasing, none before `t0`.
pub(crate) fn validate_times(t0: f64, times: &[f64]) -> Result<(), SolveError> {
    if times.is_empty() {
        return Err(SolveError::BadInput("no output times".into()));
    }
    if let Some(bad) = times.iter().find(|t| !t.is_finite()) {
        return Err(SolveError::BadInput(format!(
            "output time {bad} is not finite"
        )));
    }
    if times[0] < t0 {
        return Err(SolveError::BadInput(format!(
            "output time {} precedes the initial time {t0}",
            times[0]
        )));
    }
    if let Some(w) = times.windows(2).find(|w| w[1] <= w[0]) {
        return Err(SolveError::BadInput(format!(
            "output times must increase strictly ({} then {})",
            w[0], w[1]
        )));
    }
    Ok(())
}

/// The Dormand–Prince 5(4) tableau (Hairer, Nørsett & Wanner I, Table
/// II.5.2) and the coefficients of its continuous extension (ibid., §II.6).
mod dopri5 {
    /// Nodes.
    pub const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
    /// Stage coefficients; the last row is the fifth-order solution's
    /// weights (first same as last).
    pub const A: [[f64; 6]; 7] = [
        [0.0; 6],
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
            0.0,
            0.0,
        ],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
        ],
        [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ],
    ];
    /// Fifth-order minus fourth-order weights: the error estimate.
    pub const E: [f64; 7] = [
        71.0 / 57600.0,
        0.0,
        -71.0 / 16695.0,
        71.0 / 1920.0,
        -17253.0 / 339200.0,
        22.0 / 525.0,
        -1.0 / 40.0,
    ];
    /// The dense output's last coefficient (Hairer's `d1..d7`).
    pub const D: [f64; 7] = [
        -12715105075.0 / 11282082432.0,
        0.0,
        87487479700.0 / 32700410799.0,
        -10690763975.0 / 1880347072.0,
        701980252875.0 / 199316789632.0,
        -1453857185.0 / 822651844.0,
        69997945.0 / 29380423.0,
    ];
}

/// RODAS4 in the form of Hairer and Wanner's `rodas.f` (`METH = 1`). Stage
/// `i` solves
///
/// `(I/(hγ) − J) k_i = f(t + c_i h, x + Σ a_ij k_j) + Σ (c_ij / h) k_j + h d_i ∂f/∂t`;
///
/// the embedded solution is the sixth stage's argument (the fifth's plus
/// `k_5`), the solution that plus `k_6`, and `k_6` is the error estimate.
mod rodas4 {
    /// γ, the diagonal of the method.
    pub const GAMMA: f64 = 0.25;
    /// The stages' times (`c2, c3, c4`, then 1, 1).
    pub const C: [f64; 6] = [0.0, 0.386, 0.21, 0.63, 1.0, 1.0];
    /// The coefficients of `h ∂f/∂t` (Hairer's `d1..d4`).
    pub const D: [f64; 6] = [0.25, -0.1043, 0.1035, -0.3620000000000023e-01, 0.0, 0.0];
    /// The stages' arguments (`a_ij`); the last row is the embedded
    /// solution's (stiffly accurate: the fifth row plus `k_5`).
    pub const A: [[f64; 5]; 6] = [
        [0.0; 5],
        [1.544, 0.0, 0.0, 0.0, 0.0],
        [0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0],
        [
            3.314825187068521,
            2.896124015972201,
            0.9986419139977817,
            0.0,
            0.0,
        ],
        [
            1.221224509226641,
            6.019134481288629,
            12.53708332932087,
            -0.687886036105895,
            0.0,
        ],
        [
            1.221224509226641,
            6.019134481288629,
            12.53708332932087,
            -0.687886036105895,
            1.0,
        ],
    ];
    /// The coupling of the stages (`c_ij`, divided by `h` in use).
    pub const CC: [[f64; 5]; 6] = [
        [0.0; 5],
        [-5.6688, 0.0, 0.0, 0.0, 0.0],
        [-2.430093356833875, -0.2063599157091915, 0.0, 0.0, 0.0],
        [
            -0.1073529058151375,
            -9.594562251023355,
            -20.47028614809616,
            0.0,
            0.0,
        ],
        [
            7.496443313967647,
            -10.24680431464352,
            -33.99990352819905,
            11.7089089320616,
            0.0,
        ],
        [
            8.083246795921522,
            -7.981132988064893,
            -31.52159432874371,
            16.31930543123136,
            -6.058818238834054,
        ],
    ];
    /// The dense output's coefficients (Hairer's `d21..d25`, `d31..d35`).
    pub const DENSE: [[f64; 5]; 2] = [
        [
            10.12623508344586,
            -7.487995877610167,
            -34.80091861555747,
            -7.992771707568823,
            1.025137723295662,
        ],
        [
            -0.6762803392801253,
            6.087714651680015,
            16.43084320892478,
            24.76722511418386,
            -6.594389125716872,
        ],
    ];
}

/// Step-size control constants.
const SAFETY: f64 = 0.9;
/// The smallest ratio of successive steps.
const SHRINK_MIN: f64 = 0.2;
/// The ratio after a step with a non-finite error estimate.
const SHRINK_NON_FINITE: f64 = 0.1;
/// DOPRI5's largest ratio of successive steps.
const DOPRI5_GROW_MAX: f64 = 10.0;
/// DOPRI5's PI controller: `h_new = h · SAFETY · err^−α · err_prev^β`
/// (Hairer's β = 0.04, α = 1/5 − 0.75 β).
const DOPRI5_BETA: f64 = 0.04;
const DOPRI5_ALPHA: f64 = 0.2 - 0.75 * DOPRI5_BETA;
/// RODAS4's largest ratio of successive steps.
const RODAS4_GROW_MAX: f64 = 6.0;
/// Consecutive singular factorisations (each halving the step) before
/// giving up.
const SINGULAR_RETRIES: usize = 5;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scheme {
    Rk4,
    Dopri5,
    Rodas4,
}

/// One integration, advanced a step at a time.
///
/// ```
/// use routh_runtime::simulate::ode::{Options, Stepper, System};
///
/// struct Decay;
/// impl System for Decay {
///     fn dim(&self) -> usize {
///         1
///     }
///     fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
///         dx[0] = -x[0];
///         Ok(())
///     }
/// }
///
/// let mut sys = Decay;
/// let mut stepper = Stepper::new(&mut sys, 0.0, &[1.0], 2.0, &Options::default()).unwrap();
/// let mut mid = [0.0];
/// while !stepper.done() {
///     stepper.step().unwrap();
///     if stepper.previous_t() <= 1.0 && 1.0 <= stepper.t() {
///         stepper.interpolate(1.0, &mut mid);
///     }
/// }
/// assert!((stepper.x()[0] - (-2.0f64).exp()).abs() < 1e-9);
/// assert!((mid[0] - (-1.0f64).exp()).abs() < 1e-9);
/// ```
pub struct Stepper<'a, S: System> {
    sys: &'a mut S,
    scheme: Scheme,
    /// The step of a fixed-step integration.
    fixed: Option<f64>,
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps: usize,
    autonomous: bool,
    t_end: f64,
    /// `t_end − t0`, the scale of the smallest step near `t = 0`.
    span: f64,
    t: f64,
    t_prev: f64,
    /// The next step to try.
    h: f64,
    x: Vec<f64>,
    x_new: Vec<f64>,
    /// `f(t, x)`, when `f_ok`.
    f: Vec<f64>,
    f_ok: bool,
    /// Stage derivatives (DOPRI5: seven; RODAS4: six; RK4: five, the last
    /// `f` at the step's end).
    k: [Vec<f64>; 7],
    /// A stage's argument, the error estimate or a difference quotient's
    /// evaluation.
    work: Vec<f64>,
    arg: Vec<f64>,
    /// The last step's dense output (see `interpolate`).
    cont: [Vec<f64>; 5],
    /// RODAS4: `∂f/∂x` and `∂f/∂t` at `(t, x)`, when `jac_ok`.
    jac: DMatrix<f64>,
    ft: Vec<f64>,
    jac_ok: bool,
    /// Whether the system has an analytic Jacobian, once asked.
    analytic: Option<bool>,
    /// Whether the last attempt was rejected.
    rejecting: bool,
    /// DOPRI5: the last accepted error (at least 1e-4).
    err_prev: f64,
    /// RODAS4: the last accepted step and error, for the predictive
    /// controller.
    h_acc: Option<(f64, f64)>,
    stats: Stats,
}

impl<'a, S: System> Stepper<'a, S> {
    /// Prepares an integration of `sys` from `(t0, x0)` to `t_end ≥ t0`,
    /// evaluating `f(t0, x0)` (and, for an adaptive method without
    /// [`Options::first_step`], one more for the initial step).
    pub fn new(
        sys: &'a mut S,
        t0: f64,
        x0: &[f64],
        t_end: f64,
        opts: &Options,
    ) -> Result<Self, SolveError> {
        let n = sys.dim();
        validate(n, t0, x0, t_end, opts)?;
        let (scheme, fixed) = match opts.method {
            Method::Rk4 { step } => (Scheme::Rk4, Some(step)),
            Method::Dopri5 => (Scheme::Dopri5, opts.fixed_step),
            Method::Rodas4 => (Scheme::Rodas4, opts.fixed_step),
        };
        let span = t_end - t0;
        let vec = || vec![0.0; n];
        let jac_dim = if scheme == Scheme::Rodas4 { n } else { 0 };
        let mut stepper = Stepper {
            sys,
            scheme,
            fixed,
            rtol: opts.rtol,
            atol: opts.atol,
            max_step: if span > 0.0 {
                opts.max_step.min(span)
            } else {
                opts.max_step
            },
            max_steps: opts.max_steps,
            autonomous: opts.autonomous,
            t_end,
            span,
            t: t0,
            t_prev: t0,
            h: 0.0,
            x: x0.to_vec(),
            x_new: vec(),
            f: vec(),
            f_ok: false,
            k: core::array::from_fn(|_| vec()),
            work: vec(),
            arg: vec(),
            cont: core::array::from_fn(|_| vec()),
            jac: DMatrix::zeros(jac_dim, jac_dim),
            ft: vec(),
            jac_ok: false,
            analytic: None,
            rejecting: false,
            err_prev: 1e-4,
            h_acc: None,
            stats: Stats::default(),
        };
        if span == 0.0 {
            return Ok(stepper);
        }
        eval(
            stepper.sys,
            &mut stepper.stats,
            t0,
            &stepper.x,
            &mut stepper.f,
        )?;
        stepper.f_ok = true;
        stepper.h = match (fixed, opts.first_step) {
            (Some(h), _) => h,
            (None, Some(h)) => h.min(stepper.max_step),
            (None, None) => stepper.initial_step()?,
        };
        Ok(stepper)
    }

    /// The current time.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// The current state.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// The time at the start of the last step (the initial time before the
    /// first).
    pub fn previous_t(&self) -> f64 {
        self.t_prev
    }

    /// The step the next attempt will try (before shortening to the final
    /// time).
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// Whether the final time is reached.
    pub fn done(&self) -> bool {
        self.t >= self.t_end
    }

    /// Work counts so far.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// Takes one accepted step (rejected attempts included), ending on the
    /// final time exactly when it gets there. Does nothing when
    /// [`done`](Self::done).
    pub fn step(&mut self) -> Result<(), SolveError> {
        let mut singular = 0;
        while !self.done() {
            let attempts = self.stats.steps + self.stats.rejected;
            if attempts >= self.max_steps {
                return Err(SolveError::TooManySteps {
                    t: self.t,
                    steps: attempts,
                });
            }
            let remaining = self.t_end - self.t;
            let (h, last) = match self.fixed {
                Some(step) if remaining <= step * (1.0 + 1e-9) => (remaining, true),
                Some(step) => (step, false),
                None => {
                    let h = self.h.min(self.max_step);
                    if h.is_nan() || h < 1e-14 * self.t.abs().max(1e-10 * self.span) {
                        return Err(SolveError::StepSizeUnderflow { t: self.t, h });
                    }
                    if remaining <= 1.01 * h {
                        (remaining, true)
                    } else {
                        (h, false)
                    }
                }
            };
            let t_new = if last { self.t_end } else { self.t + h };
            let err = match self.scheme {
                Scheme::Rk4 => Some(self.attempt_rk4(h, t_new)?),
                Scheme::Dopri5 => Some(self.attempt_dopri5(h, t_new)?),
                Scheme::Rodas4 => self.attempt_rodas4(h, t_new)?,
            };
            let Some(err) = err else {
                // A singular Rosenbrock matrix: 1/(hγ) is an eigenvalue of J.
                if self.fixed.is_some() || singular == SINGULAR_RETRIES {
                    return Err(SolveError::Singular { t: self.t });
                }
                singular += 1;
                self.stats.rejected += 1;
                self.rejecting = true;
                self.h = 0.5 * h;
                continue;
            };
            if self.fixed.is_none() && (err.is_nan() || err > 1.0) {
                self.stats.rejected += 1;
                self.rejecting = true;
                self.h = h * self.reject_ratio(err);
                continue;
            }
            if let Some(component) = self.x_new.iter().position(|v| !v.is_finite()) {
                return Err(SolveError::NonFinite {
                    t: t_new,
                    component,
                });
            }
            if self.fixed.is_none() {
                self.h = h * self.accept_ratio(h, err);
            }
            self.rejecting = false;
            self.finish(h, t_new)?;
            self.t_prev = self.t;
            self.t = t_new;
            core::mem::swap(&mut self.x, &mut self.x_new);
            self.stats.steps += 1;
            return Ok(());
        }
        Ok(())
    }

    /// Writes the state at `t` into `out` by the last step's dense output.
    ///
    /// Meant for `t` in `[previous_t(), t()]` (outside, the interpolant is
    /// extrapolated); at `t()` it is the state itself.
    pub fn interpolate(&self, t: f64, out: &mut [f64]) {
        let h = self.t - self.t_prev;
        if t == self.t || h == 0.0 {
            out.copy_from_slice(&self.x);
            return;
        }
        let s = (t - self.t_prev) / h;
        let s1 = 1.0 - s;
        let [c0, c1, c2, c3, c4] = &self.cont;
        let x1 = &self.x;
        match self.scheme {
            Scheme::Rk4 => {
                // Cubic Hermite: c0 = x(t_prev), c1 = h·f there, c2 = h·f at t.
                let h00 = (1.0 + 2.0 * s) * s1 * s1;
                let h10 = s * s1 * s1;
                let h01 = s * s * (3.0 - 2.0 * s);
                let h11 = -s * s * s1;
                for i in 0..out.len() {
                    out[i] = h00 * c0[i] + h10 * c1[i] + h01 * x1[i] + h11 * c2[i];
                }
            }
            Scheme::Dopri5 => {
                for i in 0..out.len() {
                    out[i] = c0[i] + s * (c1[i] + s1 * (c2[i] + s * (c3[i] + s1 * c4[i])));
                }
            }
            Scheme::Rodas4 => {
                for i in 0..out.len() {
                    out[i] = s1 * c0[i] + s * (x1[i] + s1 * (c1[i] + s * c2[i]));
                }
            }
        }
    }

    /// Hairer's initial step (Hairer, Nørsett & Wanner I, §II.4): a step
    /// whose explicit Euler error would be about 1% of the tolerance, capped
    /// by an estimate of the second derivative.
    fn initial_step(&mut self) -> Result<f64, SolveError> {
        let order = match self.scheme {
            Scheme::Dopri5 => 5.0,
            _ => 4.0,
        };
        let n = self.x.len();
        let scale = |atol: f64, rtol: f64, v: f64| atol + rtol * v.abs();
        let (mut d0, mut d1) = (0.0, 0.0);
        for i in 0..n {
            let sk = scale(self.atol, self.rtol, self.x[i]);
            d0 += (self.x[i] / sk).powi(2);
            d1 += (self.f[i] / sk).powi(2);
        }
        let (d0, d1) = ((d0 / n as f64).sqrt(), (d1 / n as f64).sqrt());
        let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        if !h0.is_finite() {
            h0 = 1e-6;
        }
        h0 = h0.min(self.max_step);
        for i in 0..n {
            self.arg[i] = self.x[i] + h0 * self.f[i];
        }
        eval(
            self.sys,
            &mut self.stats,
            self.t + h0,
            &self.arg,
            &mut self.work,
        )?;
        let mut d2 = 0.0;
        for i in 0..n {
            let sk = scale(self.atol, self.rtol, self.x[i]);
            d2 += ((self.work[i] - self.f[i]) / sk).powi(2);
        }
        let d2 = (d2 / n as f64).sqrt() / h0;
        let d = d1.max(d2);
        let h1 = if d <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d).powf(1.0 / order)
        };
        let h = (100.0 * h0).min(h1).min(self.max_step);
        Ok(if h.is_finite() && h > 0.0 { h } else { h0 })
    }

    /// The ratio of the next step to an accepted one with error `err`.
    fn accept_ratio(&mut self, h: f64, err: f64) -> f64 {
        let ratio = match self.scheme {
            Scheme::Rodas4 => {
                // Gustafsson's predictive controller (Hairer & Wanner II,
                // §IV.8): the smaller of the plain and predicted ratios.
                let mut r = if err == 0.0 {
                    RODAS4_GROW_MAX
                } else {
                    SAFETY * err.powf(-0.25)
                };
                if let Some((h_acc, err_acc)) = self.h_acc {
                    if err > 0.0 {
                        r = r.min(SAFETY * (h / h_acc) * (err_acc / (err * err)).powf(0.25));
                    }
                }
                self.h_acc = Some((h, err.max(1e-2)));
                r.clamp(SHRINK_MIN, RODAS4_GROW_MAX)
            }
            _ => {
                let r = if err == 0.0 {
                    DOPRI5_GROW_MAX
                } else {
                    SAFETY * err.powf(-DOPRI5_ALPHA) * self.err_prev.powf(DOPRI5_BETA)
                };
                self.err_prev = err.max(1e-4);
                r.clamp(SHRINK_MIN, DOPRI5_GROW_MAX)
            }
        };
        if self.rejecting {
            ratio.min(1.0)
        } else {
            ratio
        }
    }

    /// The ratio of the next attempt to a rejected one with error `err`.
    fn reject_ratio(&self, err: f64) -> f64 {
        if !err.is_finite() {
            return SHRINK_NON_FINITE;
        }
        let exponent = match self.scheme {
            Scheme::Rodas4 => 0.25,
            _ => 0.2,
        };
        (SAFETY * err.powf(-exponent)).max(SHRINK_MIN)
    }

    /// RK4: the new state into `x_new`; no error estimate.
    fn attempt_rk4(&mut self, h: f64, t_new: f64) -> Result<f64, SolveError> {
        let n = self.x.len();
        let t_mid = self.t + 0.5 * h;
        for i in 0..n {
            self.arg[i] = self.x[i] + 0.5 * h * self.f[i];
        }
        eval(self.sys, &mut self.stats, t_mid, &self.arg, &mut self.k[1])?;
        for i in 0..n {
            self.arg[i] = self.x[i] + 0.5 * h * self.k[1][i];
        }
        eval(self.sys, &mut self.stats, t_mid, &self.arg, &mut self.k[2])?;
        for i in 0..n {
            self.arg[i] = self.x[i] + h * self.k[2][i];
        }
        eval(self.sys, &mut self.stats, t_new, &self.arg, &mut self.k[3])?;
        for i in 0..n {
            self.x_new[i] = self.x[i]
                + h / 6.0 * (self.f[i] + 2.0 * (self.k[1][i] + self.k[2][i]) + self.k[3][i]);
        }
        Ok(0.0)
    }

    /// DOPRI5: the new state into `x_new`, `f` there into `k[6]`; returns
    /// the error norm.
    fn attempt_dopri5(&mut self, h: f64, t_new: f64) -> Result<f64, SolveError> {
        use dopri5::{A, C, E};
        let n = self.x.len();
        self.k[0].copy_from_slice(&self.f);
        for s in 1..7 {
            let (done, rest) = self.k.split_at_mut(s);
            for i in 0..n {
                let mut acc = 0.0;
                for j in 0..s {
                    acc += A[s][j] * done[j][i];
                }
                // The last stage's argument is the solution.
                self.x_new[i] = self.x[i] + h * acc;
            }
            let ts = if C[s] == 1.0 {
                t_new
            } else {
                self.t + C[s] * h
            };
            eval(self.sys, &mut self.stats, ts, &self.x_new, &mut rest[0])?;
        }
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..7 {
                acc += E[j] * self.k[j][i];
            }
            self.work[i] = h * acc;
        }
        Ok(error_norm(
            &self.work,
            &self.x,
            &self.x_new,
            self.rtol,
            self.atol,
        ))
    }

    /// RODAS4: the new state into `x_new`; returns the error norm, or `None`
    /// when `I/(hγ) − J` is singular.
    fn attempt_rodas4(&mut self, h: f64, t_new: f64) -> Result<Option<f64>, SolveError> {
        use rodas4::{A, C, CC, D, GAMMA};
        let n = self.x.len();
        if !self.f_ok {
            eval(self.sys, &mut self.stats, self.t, &self.x, &mut self.f)?;
            self.f_ok = true;
        }
        if !self.jac_ok {
            self.update_jacobian()?;
            self.jac_ok = true;
        }
        let diag = 1.0 / (h * GAMMA);
        let jac = &self.jac;
        let m = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                diag - jac[(i, j)]
            } else {
                -jac[(i, j)]
            }
        });
        self.stats.factorizations += 1;
        let lu = m.lu();
        if !lu.is_invertible() {
            return Ok(None);
        }
        for s in 0..6 {
            let (done, rest) = self.k.split_at_mut(s);
            let ks = &mut rest[0];
            if s == 0 {
                ks.copy_from_slice(&self.f);
            } else {
                for i in 0..n {
                    let mut acc = self.x[i];
                    for j in 0..s {
                        acc += A[s][j] * done[j][i];
                    }
                    self.arg[i] = acc;
                }
                let ts = if C[s] == 1.0 {
                    t_new
                } else {
                    self.t + C[s] * h
                };
                eval(self.sys, &mut self.stats, ts, &self.arg, ks)?;
            }
            let hd = if self.autonomous { 0.0 } else { h * D[s] };
            for i in 0..n {
                let mut acc = 0.0;
                for j in 0..s {
                    acc += CC[s][j] * done[j][i];
                }
                ks[i] += acc / h + hd * self.ft[i];
            }
            if !lu.solve_mut(&mut DVectorViewMut::from_slice(ks, n)) {
                return Ok(None);
            }
        }
        // The last stage's argument is the embedded solution.
        for i in 0..n {
            self.x_new[i] = self.arg[i] + self.k[5][i];
        }
        Ok(Some(error_norm(
            &self.k[5],
            &self.x,
            &self.x_new,
            self.rtol,
            self.atol,
        )))
    }

    /// RODAS4: `∂f/∂x` (analytic, or forward differences with increments
    /// `√(ε·max(10⁻⁵, |x_j|))`) and `∂f/∂t` (a forward difference, unless
    /// autonomous) at `(t, x)`, where `f` is known.
    fn update_jacobian(&mut self) -> Result<(), SolveError> {
        let n = self.x.len();
        let t = self.t;
        self.stats.jacobian_evals += 1;
        let analytic = if self.analytic == Some(false) {
            false
        } else {
            self.jac.fill(0.0);
            let got = self
                .sys
                .jacobian(t, &self.x, &mut self.jac)
                .map_err(|message| SolveError::Evaluation { t, message })?;
            if self.jac.shape() != (n, n) {
                return Err(SolveError::Evaluation {
                    t,
                    message: format!(
                        "the Jacobian is {}×{}, not {n}×{n}",
                        self.jac.nrows(),
                        self.jac.ncols()
                    ),
                });
            }
            self.analytic = Some(got);
            got
        };
        if !analytic {
            self.arg.copy_from_slice(&self.x);
            for j in 0..n {
                let xj = self.x[j];
                self.arg[j] = xj + (f64::EPSILON * xj.abs().max(1e-5)).sqrt();
                let delta = self.arg[j] - xj;
                eval(self.sys, &mut self.stats, t, &self.arg, &mut self.work)?;
                for i in 0..n {
                    self.jac[(i, j)] = (self.work[i] - self.f[i]) / delta;
                }
                self.arg[j] = xj;
            }
        }
        if !self.autonomous {
            let t1 = t + (f64::EPSILON * t.abs().max(1e-5)).sqrt();
            let delta = t1 - t;
            eval(self.sys, &mut self.stats, t1, &self.x, &mut self.work)?;
            for i in 0..n {
                self.ft[i] = (self.work[i] - self.f[i]) / delta;
            }
        }
        Ok(())
    }

    /// After an accepted step from `(t, x)` to `(t_new, x_new)`: the dense
    /// output, and `f` at the new point where the method reuses it.
    fn finish(&mut self, h: f64, t_new: f64) -> Result<(), SolveError> {
        let n = self.x.len();
        match self.scheme {
            Scheme::Rk4 => {
                eval(
                    self.sys,
                    &mut self.stats,
                    t_new,
                    &self.x_new,
                    &mut self.k[4],
                )?;
                for i in 0..n {
                    self.cont[0][i] = self.x[i];
                    self.cont[1][i] = h * self.f[i];
                    self.cont[2][i] = h * self.k[4][i];
                }
                core::mem::swap(&mut self.f, &mut self.k[4]);
            }
            Scheme::Dopri5 => {
                use dopri5::D;
                for i in 0..n {
                    let dx = self.x_new[i] - self.x[i];
                    let b = h * self.f[i] - dx;
                    self.cont[0][i] = self.x[i];
                    self.cont[1][i] = dx;
                    self.cont[2][i] = b;
                    self.cont[3][i] = dx - h * self.k[6][i] - b;
                    let mut acc = 0.0;
                    for j in 0..7 {
                        acc += D[j] * self.k[j][i];
                    }
                    self.cont[4][i] = h * acc;
                }
                core::mem::swap(&mut self.f, &mut self.k[6]);
            }
            Scheme::Rodas4 => {
                use rodas4::DENSE;
                for i in 0..n {
                    self.cont[0][i] = self.x[i];
                    for (row, coef) in DENSE.iter().enumerate() {
                        let mut acc = 0.0;
                        for j in 0..5 {
                            acc += coef[j] * self.k[j][i];
                        }
                        self.cont[1 + row][i] = acc;
                    }
                }
                self.f_ok = false;
                self.jac_ok = false;
            }
        }
        Ok(())
    }
}

/// Checks what [`Stepper::new`] is given.
fn validate(n: usize, t0: f64, x0: &[f64], t_end: f64, opts: &Options) -> Result<(), SolveError> {
    let bad = |m: String| Err(SolveError::BadInput(m));
    if x0.len() != n {
        return bad(format!(
            "the initial state has {} components, the system {n}",
            x0.len()
        ));
    }
    if !t0.is_finite() || !t_end.is_finite() {
        return bad(format!("times must be finite (from {t0} to {t_end})"));
    }
    if t_end < t0 {
        return bad(format!(
            "the final time {t_end} precedes the initial time {t0} (integration runs forward)"
        ));
    }
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        return bad(format!(
            "initial state component {i} is not finite ({})",
            x0[i]
        ));
    }
    if !(opts.rtol > 0.0 && opts.rtol.is_finite()) {
        return bad(format!("rtol must be positive (it is {})", opts.rtol));
    }
    if !(opts.atol >= 0.0 && opts.atol.is_finite()) {
        return bad(format!("atol must not be negative (it is {})", opts.atol));
    }
    if opts.max_step.is_nan() || opts.max_step <= 0.0 {
        return bad(format!(
            "max_step must be positive (it is {})",
            opts.max_step
        ));
    }
    let positive = |name: &str, h: Option<f64>| match h {
        Some(h) if !(h > 0.0 && h.is_finite()) => {
            bad(format!("{name} must be positive (it is {h})"))
        }
        _ => Ok(()),
    };
    positive("first_step", opts.first_step)?;
    positive("fixed_step", opts.fixed_step)?;
    if let Method::Rk4 { step } = opts.method {
        positive("the Rk4 step", Some(step))?;
        if opts.fixed_step.is_some() {
            return bad(
                "fixed_step is for Dopri5 and Rodas4; Rk4 takes its step in Method::Rk4".into(),
            );
        }
    }
    Ok(())
}

/// Evaluates `f(t, x)` into `dx`, counting it.
fn eval<S: System>(
    sys: &mut S,
    stats: &mut Stats,
    t: f64,
    x: &[f64],
    dx: &mut [f64],
) -> Result<(), SolveError> {
    stats.rhs_evals += 1;
    sys.rhs(t, x, dx)
        .map_err(|message| SolveError::Evaluation { t, message })
}

/// The RMS norm of `err_i / (atol + rtol·max(|x_i|, |x_new_i|))` (NaN when
/// anything is).
fn error_norm(err: &[f64], x: &[f64], x_new: &[f64], rtol: f64, atol: f64) -> f64 {
    if err.is_empty() {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..err.len() {
        let sk = atol + rtol * x[i].abs().max(x_new[i].abs());
        let r = if sk > 0.0 {
            err[i] / sk
        } else if err[i] == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        sum += r * r;
    }
    (sum / err.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A system from a closure, without a Jacobian.
    struct Fun<F>(usize, F);

    impl<F: FnMut(f64, &[f64], &mut [f64])> System for Fun<F> {
        fn dim(&self) -> usize {
            self.0
        }
        fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            (self.1)(t, x, dx);
            Ok(())
        }
    }

    /// `y' = y cos t`, `y(0) = 1`: `y = exp(sin t)` (non-autonomous).
    struct ExpSin;

    impl System for ExpSin {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = x[0] * t.cos();
            Ok(())
        }
        fn jacobian(&mut self, t: f64, _x: &[f64], jac: &mut DMatrix<f64>) -> Result<bool, String> {
            jac[(0, 0)] = t.cos();
            Ok(true)
        }
    }

    fn exp_sin(t: f64) -> f64 {
        t.sin().exp()
    }

    /// The logistic equation `y' = y (1 − y)`, `y(0) = 1/10`:
    /// `y = 1 / (1 + 9 e^−t)` (autonomous, nonlinear).
    struct Logistic;

    impl System for Logistic {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = x[0] * (1.0 - x[0]);
            Ok(())
        }
        fn jacobian(&mut self, _t: f64, x: &[f64], jac: &mut DMatrix<f64>) -> Result<bool, String> {
            jac[(0, 0)] = 1.0 - 2.0 * x[0];
            Ok(true)
        }
    }

    fn logistic(t: f64) -> f64 {
        1.0 / (1.0 + 9.0 * (-t).exp())
    }

    /// The harmonic oscillator `x'' = −x` as `(x, x')`, from `(1, 0)`.
    fn oscillator() -> Fun<impl FnMut(f64, &[f64], &mut [f64])> {
        Fun(2, |_t, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = -x[0];
        })
    }

    /// Robertson's chemical kinetics (Hairer & Wanner II, §IV.1).
    struct Robertson {
        analytic: bool,
    }

    impl System for Robertson {
        fn dim(&self) -> usize {
            3
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), String> {
            dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
            dy[2] = 3e7 * y[1] * y[1];
            dy[1] = -dy[0] - dy[2];
            Ok(())
        }
        fn jacobian(&mut self, _t: f64, y: &[f64], j: &mut DMatrix<f64>) -> Result<bool, String> {
            if !self.analytic {
                return Ok(false);
            }
            j[(0, 0)] = -0.04;
            j[(0, 1)] = 1e4 * y[2];
            j[(0, 2)] = 1e4 * y[1];
            j[(1, 0)] = 0.04;
            j[(1, 1)] = -1e4 * y[2] - 6e7 * y[1];
            j[(1, 2)] = -1e4 * y[1];
            j[(2, 1)] = 6e7 * y[1];
            Ok(true)
        }
    }

    /// Van der Pol's equation in Hairer's stiff scaling:
    /// `y1' = y2`, `y2' = ((1 − y1²) y2 − y1) / ε`.
    struct VanDerPol {
        eps: f64,
    }

    impl System for VanDerPol {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), String> {
            dy[0] = y[1];
            dy[1] = ((1.0 - y[0] * y[0]) * y[1] - y[0]) / self.eps;
            Ok(())
        }
        fn jacobian(&mut self, _t: f64, y: &[f64], j: &mut DMatrix<f64>) -> Result<bool, String> {
            j[(0, 1)] = 1.0;
            j[(1, 0)] = (-2.0 * y[0] * y[1] - 1.0) / self.eps;
            j[(1, 1)] = (1.0 - y[0] * y[0]) / self.eps;
            Ok(true)
        }
    }

    /// Robertson at t = 40: y1 and y2 as commonly quoted from Hairer &
    /// Wanner's test problems, y3 = 1 − y1 − y2. Reproduced by our DOPRI5
    /// and RODAS4 at rtol 1e-13, atol 1e-20 to 1e-13 and 2e-12 (see
    /// `reference_values_are_reproduced_at_tight_tolerances`).
    const ROBERTSON_40: [f64; 3] = [0.7158270687193687, 9.185534764557333e-6, 0.2841637457458667];

    /// Robertson at t = 1e11: Mazzia & Magherini, *Test Set for IVP
    /// Solvers* (University of Bari, release 2.4), problem ROBER; our RODAS4
    /// at rtol 1e-11, atol 1e-20 agrees to 1e-12.
    const ROBERTSON_1E11: [f64; 3] = [
        0.2083340149701255e-07,
        0.8333360770334713e-13,
        0.999999979166505,
    ];

    /// Van der Pol, ε = 1e-6, y(0) = (2, 0), at t = 2: Mazzia & Magherini,
    /// *Test Set for IVP Solvers* (University of Bari, release 2.4),
    /// problem VDPOL (computed there by RADAU in extended precision); our
    /// RODAS4 at rtol = atol = 1e-12 agrees to 2e-12.
    const VDPOL_2: [f64; 2] = [1.706167732170483, -0.8928097010247975];

    fn opts(method: Method, rtol: f64, atol: f64) -> Options {
        Options {
            method,
            rtol,
            atol,
            ..Options::default()
        }
    }

    /// Observed orders `log2(e_k / e_k+1)` of errors at halving steps.
    fn orders(errors: &[f64]) -> Vec<f64> {
        errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
    }

    fn final_state<S: System>(
        sys: &mut S,
        x0: &[f64],
        t_end: f64,
        o: &Options,
    ) -> (Vec<f64>, Stats) {
        let sol = solve(sys, 0.0, x0, &[t_end], o).unwrap();
        (sol.x[0].clone(), sol.stats)
    }

    /// `[1.2e-3, 4.5e-5]`.
    fn sci(v: &[f64]) -> String {
        let parts: Vec<String> = v.iter().map(|x| format!("{x:.2e}")).collect();
        format!("[{}]", parts.join(", "))
    }

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn tableaus_are_consistent() {
        for s in 0..7 {
            let row: f64 = dopri5::A[s].iter().sum();
            assert!((row - dopri5::C[s]).abs() < 1e-15, "DOPRI5 row {s}");
        }
        assert!(dopri5::E.iter().sum::<f64>().abs() < 1e-16);
        assert!((dopri5::A[6].iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn rk4_has_order_four() {
        let errors: Vec<f64> = [0.2, 0.1, 0.05, 0.025]
            .iter()
            .map(|&step| {
                let (x, stats) = final_state(
                    &mut ExpSin,
                    &[1.0],
                    2.0,
                    &opts(Method::Rk4 { step }, 1e-8, 1e-10),
                );
                assert_eq!(stats.steps, (2.0 / step).round() as usize);
                (x[0] - exp_sin(2.0)).abs()
            })
            .collect();
        let p = orders(&errors);
        let errors_s = sci(&errors);
        eprintln!("rk4 errors {errors_s} orders {p:.3?}");
        assert!(p.iter().all(|p| (3.8..4.2).contains(p)), "{p:?}");
    }

    /// The largest error against `exact` at `t = 0.2, 0.4, …, t_end`.
    fn grid_error<S: System>(
        sys: &mut S,
        x0: f64,
        t_end: f64,
        o: &Options,
        exact: fn(f64) -> f64,
    ) -> f64 {
        let times: Vec<f64> = (1..=(t_end / 0.2).round() as usize)
            .map(|i| 0.2 * i as f64)
            .collect();
        let sol = solve(sys, 0.0, &[x0], &times, o).unwrap();
        sol.t
            .iter()
            .zip(&sol.x)
            .map(|(&t, x)| (x[0] - exact(t)).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn dopri5_has_order_five_with_a_fixed_step() {
        let errors: Vec<f64> = [0.2, 0.1, 0.05, 0.025]
            .iter()
            .map(|&h| {
                let o = Options {
                    fixed_step: Some(h),
                    ..Options::default()
                };
                grid_error(&mut ExpSin, 1.0, 4.0, &o, exp_sin)
            })
            .collect();
        let p = orders(&errors);
        let errors_s = sci(&errors);
        eprintln!("dopri5 errors {errors_s} orders {p:.3?}");
        assert!(p.iter().all(|p| (4.5..5.5).contains(p)), "{p:?}");
    }

    #[test]
    fn dopri5_error_follows_the_tolerance() {
        let mut points = Vec::new();
        for k in [4, 6, 8, 10, 12] {
            let tol = 10f64.powi(-k);
            let (x, stats) = final_state(
                &mut oscillator(),
                &[1.0, 0.0],
                10.0,
                &opts(Method::Dopri5, tol, tol),
            );
            let err = (x[0] - 10f64.cos()).abs().max((x[1] + 10f64.sin()).abs());
            eprintln!(
                "dopri5 tol {tol:.0e}: error {err:.3e}, {} steps, {} rejected",
                stats.steps, stats.rejected
            );
            assert!(err < 20.0 * tol, "tol {tol:e}: error {err:e}");
            points.push(((stats.steps as f64).ln(), err.ln()));
        }
        // Least-squares slope of log error against log steps: −5 for a
        // fifth-order method whose steps follow tol^(1/5).
        let m = points.len() as f64;
        let (sx, sy) = points
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
        let (mx, my) = (sx / m, sy / m);
        let num: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let den: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let slope = -num / den;
        eprintln!("dopri5 error-against-steps order {slope:.3}");
        assert!((4.5..5.5).contains(&slope), "{slope}");
    }

    #[test]
    fn rodas4_has_order_four_with_a_fixed_step() {
        let fixed = |h: f64, autonomous: bool| Options {
            method: Method::Rodas4,
            fixed_step: Some(h),
            autonomous,
            ..Options::default()
        };
        // Non-autonomous (∂f/∂t by differences), analytic Jacobian.
        let errors: Vec<f64> = [0.2, 0.1, 0.05, 0.025]
            .iter()
            .map(|&h| grid_error(&mut ExpSin, 1.0, 4.0, &fixed(h, false), exp_sin))
            .collect();
        let p = orders(&errors);
        let errors_s = sci(&errors);
        eprintln!("rodas4 y' = y cos t: errors {errors_s} orders {p:.3?}");
        assert!(p.iter().all(|p| (3.7..4.3).contains(p)), "{p:?}");
        // Autonomous and nonlinear, analytic Jacobian.
        let errors: Vec<f64> = [0.2, 0.1, 0.05, 0.025]
            .iter()
            .map(|&h| grid_error(&mut Logistic, 0.1, 4.0, &fixed(h, true), logistic))
            .collect();
        let p = orders(&errors);
        let errors_s = sci(&errors);
        eprintln!("rodas4 logistic: errors {errors_s} orders {p:.3?}");
        assert!(p.iter().all(|p| (3.7..4.3).contains(p)), "{p:?}");
        // The same with the Jacobian by differences.
        let mut fd = Fun(1, |_t, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[0] * (1.0 - x[0])
        });
        let errors: Vec<f64> = [0.2, 0.1, 0.05, 0.025]
            .iter()
            .map(|&h| grid_error(&mut fd, 0.1, 4.0, &fixed(h, true), logistic))
            .collect();
        let p = orders(&errors);
        assert!(p.iter().all(|p| (3.7..4.3).contains(p)), "{p:?}");
    }

    #[test]
    fn rodas4_error_follows_the_tolerance() {
        for k in [4, 6, 8, 10] {
            let tol = 10f64.powi(-k);
            let (x, stats) =
                final_state(&mut ExpSin, &[1.0], 10.0, &opts(Method::Rodas4, tol, tol));
            let err = (x[0] - exp_sin(10.0)).abs();
            eprintln!(
                "rodas4 tol {tol:.0e}: error {err:.3e}, {} steps",
                stats.steps
            );
            assert!(err < 20.0 * tol, "tol {tol:e}: error {err:e}");
        }
    }

    #[test]
    fn robertson_matches_the_reference_at_40() {
        for analytic in [true, false] {
            let o = opts(Method::Rodas4, 1e-8, 1e-14);
            let (y, stats) = final_state(&mut Robertson { analytic }, &[1.0, 0.0, 0.0], 40.0, &o);
            let errs: Vec<f64> = (0..3).map(|i| rel(y[i], ROBERTSON_40[i])).collect();
            let sum = y.iter().sum::<f64>() - 1.0;
            let errs_s = sci(&errs);
            eprintln!("robertson (analytic {analytic}): rel errors {errs_s}, sum − 1 = {sum:.1e}, {stats:?}");
            assert!(errs.iter().all(|&e| e < 1e-5), "{errs:?}");
            assert!(sum.abs() < 1e-10);
            assert!(stats.steps < 500, "{stats:?}");
            assert_eq!(stats.jacobian_evals, stats.steps);
            if !analytic {
                // A step: f, three columns, ∂f/∂t and five stages (the
                // first step's f from the start, which also tried one for
                // the initial step); a rejected attempt: five stages.
                assert_eq!(stats.rhs_evals, 1 + 10 * stats.steps + 5 * stats.rejected);
            }
        }
    }

    #[test]
    fn robertson_to_1e11_matches_the_test_set() {
        let o = opts(Method::Rodas4, 1e-7, 1e-14);
        let (y, stats) = final_state(
            &mut Robertson { analytic: true },
            &[1.0, 0.0, 0.0],
            1e11,
            &o,
        );
        let errs: Vec<f64> = (0..3).map(|i| rel(y[i], ROBERTSON_1E11[i])).collect();
        let errs_s = sci(&errs);
        eprintln!("robertson 1e11: rel errors {errs_s} {stats:?}");
        assert!(errs.iter().all(|&e| e < 1e-5), "{errs:?}");
        assert!((y.iter().sum::<f64>() - 1.0).abs() < 1e-10);
        assert!(stats.steps < 1000, "{stats:?}");
    }

    #[test]
    fn stiff_van_der_pol_matches_the_reference() {
        let o = opts(Method::Rodas4, 1e-6, 1e-6);
        let (y, stats) = final_state(&mut VanDerPol { eps: 1e-6 }, &[2.0, 0.0], 2.0, &o);
        let errs = [rel(y[0], VDPOL_2[0]), rel(y[1], VDPOL_2[1])];
        let errs_s = sci(&errs);
        eprintln!("vdpol rodas4: {y:?}, rel errors {errs_s}, {stats:?}");
        assert!(errs.iter().all(|&e| e < 1e-5), "{errs:?}");
        assert!(stats.steps < 2000, "{stats:?}");
        // The explicit method is held to its stability limit (h ≈ 3.3 ε / 3):
        // after 50 000 attempts it has barely begun.
        let o = Options {
            max_steps: 50_000,
            ..opts(Method::Dopri5, 1e-6, 1e-6)
        };
        match solve(&mut VanDerPol { eps: 1e-6 }, 0.0, &[2.0, 0.0], &[2.0], &o) {
            Err(SolveError::TooManySteps { t, steps }) => {
                eprintln!("vdpol dopri5: {steps} attempts reached t = {t:.3e}");
                assert_eq!(steps, 50_000);
                assert!(t < 0.1, "{t}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn stiff_van_der_pol_explicit_work_grows_as_one_over_epsilon() {
        // On a short span both succeed; DOPRI5's steps scale with 1/ε,
        // RODAS4's hardly at all.
        let mut counts = Vec::new();
        for eps in [1e-3, 1e-4] {
            let run = |method| {
                final_state(
                    &mut VanDerPol { eps },
                    &[2.0, 0.0],
                    0.5,
                    &opts(method, 1e-6, 1e-6),
                )
                .1
            };
            let (r, d) = (run(Method::Rodas4), run(Method::Dopri5));
            eprintln!(
                "vdpol ε {eps:e} to 0.5: rodas4 {} steps, dopri5 {} steps",
                r.steps, d.steps
            );
            counts.push((r.steps, d.steps));
        }
        assert!(counts[1].1 > 5 * counts[0].1, "{counts:?}");
        assert!(counts[1].0 < 2 * counts[0].0, "{counts:?}");
        assert!(counts[1].1 > 20 * counts[1].0, "{counts:?}");
    }

    #[test]
    fn rodas4_follows_a_stiff_non_autonomous_solution() {
        // Prothero–Robinson: y' = λ (y − cos t) − sin t, y = cos t; the
        // forcing's time derivative matters.
        let mut sys = Fun(1, |t: f64, x: &[f64], dx: &mut [f64]| {
            dx[0] = -1e6 * (x[0] - t.cos()) - t.sin();
        });
        // The steps' ends are exact in the stiff limit, so the error
        // estimate allows long steps; between them the dense output is of
        // order 3 (measured: 1.4e-5 at h = 0.1, 1.1e-4 at h = 0.2), and
        // max_step keeps it accurate.
        let times: Vec<f64> = (1..=100).map(|i| 0.1 * i as f64).collect();
        let o = Options {
            max_step: 0.1,
            ..opts(Method::Rodas4, 1e-6, 1e-8)
        };
        let sol = solve(&mut sys, 0.0, &[1.0], &times, &o).unwrap();
        let err = sol
            .t
            .iter()
            .zip(&sol.x)
            .map(|(t, x)| (x[0] - t.cos()).abs())
            .fold(0.0, f64::max);
        eprintln!("prothero-robinson: max error {err:.2e}, {:?}", sol.stats);
        assert!(err < 5e-5, "{err:e}");
        assert!(sol.stats.steps < 200, "{:?}", sol.stats);
    }

    #[test]
    fn dense_output_agrees_with_the_solution() {
        let times: Vec<f64> = (0..=1000).map(|i| 0.02 * i as f64).collect();
        for (method, tol, bound) in [
            (Method::Dopri5, 1e-9f64, 1e-7),
            (Method::Rodas4, 1e-9, 1e-7),
            (Method::Rk4 { step: 0.01 }, 0.0, 1e-8),
        ] {
            let o = opts(method, tol.max(1e-12), tol);
            let sol = solve(&mut oscillator(), 0.0, &[1.0, 0.0], &times, &o).unwrap();
            assert_eq!(sol.t, times);
            let err = sol
                .t
                .iter()
                .zip(&sol.x)
                .map(|(t, x)| (x[0] - t.cos()).abs().max((x[1] + t.sin()).abs()))
                .fold(0.0, f64::max);
            eprintln!(
                "dense {method:?}: max error {err:.2e} over {} samples, {} steps",
                times.len(),
                sol.stats.steps
            );
            assert!(err < bound, "{method:?}: {err:e}");
        }
    }

    #[test]
    fn dense_output_between_steps_is_accurate_to_tolerance() {
        // Few, long steps: a wide test of the interpolants themselves.
        let times: Vec<f64> = (0..=400).map(|i| 0.01 * i as f64).collect();
        for method in [Method::Dopri5, Method::Rodas4] {
            let o = opts(method, 1e-6, 1e-6);
            let sol = solve(&mut ExpSin, 0.0, &[1.0], &times, &o).unwrap();
            let err = sol
                .t
                .iter()
                .zip(&sol.x)
                .map(|(t, x)| (x[0] - exp_sin(*t)).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "dense between steps {method:?}: max error {err:.2e}, {} steps",
                sol.stats.steps
            );
            assert!(err < 2e-5, "{method:?}: {err:e}");
        }
    }

    #[test]
    fn events_are_located_within_the_step() {
        // cos t first falls below 0 at π/2, inside a long step.
        let times: Vec<f64> = (0..=10).map(|i| i as f64).collect();
        for method in [Method::Dopri5, Method::Rodas4, Method::Rk4 { step: 0.01 }] {
            let opts = Options {
                method,
                ..Options::default()
            };
            let sol = solve_until(
                &mut oscillator(),
                0.0,
                &[1.0, 0.0],
                &times,
                &opts,
                |_, _| Control::Continue,
                |_, x| x[0] < 0.0,
            )
            .unwrap();
            let stop = sol.stopped.expect("cos t changes sign");
            let half_pi = core::f64::consts::FRAC_PI_2;
            assert!((stop - half_pi).abs() < 1e-7, "{method:?}: {stop}");
            assert_eq!(sol.t, [0.0, 1.0, stop]);
            assert!(sol.x[2][0].abs() < 1e-7);
        }
    }

    #[test]
    fn the_observer_can_stop_the_integration() {
        let times: Vec<f64> = (0..=100).map(|i| 0.1 * i as f64).collect();
        let mut calls = 0;
        let sol = solve_with(
            &mut oscillator(),
            0.0,
            &[1.0, 0.0],
            &times,
            &Options::default(),
            |_t, x| {
                calls += 1;
                if x[0] < 0.0 {
                    Control::Stop
                } else {
                    Control::Continue
                }
            },
        )
        .unwrap();
        let stop = sol.stopped.expect("stopped");
        eprintln!(
            "stopped at {stop} after {calls} steps; {} samples",
            sol.t.len()
        );
        assert_eq!(calls, sol.stats.steps);
        // The first step ending past the zero of cos t at π/2.
        let half_pi = core::f64::consts::FRAC_PI_2;
        assert!(stop > half_pi && stop < half_pi + 0.5, "{stop}");
        // The samples before the stop, then the state at it.
        assert_eq!(sol.t.len(), times.iter().filter(|&&t| t < stop).count() + 1);
        assert_eq!(sol.t.last(), Some(&stop));
        for (t, x) in sol.t.iter().zip(&sol.x) {
            assert!((x[0] - t.cos()).abs() < 1e-8, "{t}: {x:?}");
        }
        // Without the observer, every output time comes back.
        let sol = solve(
            &mut oscillator(),
            0.0,
            &[1.0, 0.0],
            &times,
            &Options::default(),
        )
        .unwrap();
        assert_eq!(sol.stopped, None);
        assert_eq!(sol.t.len(), times.len());
    }

    #[test]
    fn output_at_the_initial_time_is_the_initial_state() {
        let sol = solve(
            &mut oscillator(),
            1.0,
            &[0.25, 0.5],
            &[1.0],
            &Options::default(),
        )
        .unwrap();
        assert_eq!(sol.x, vec![vec![0.25, 0.5]]);
        assert_eq!(sol.stats.steps, 0);
        let sol = solve(
            &mut oscillator(),
            1.0,
            &[0.25, 0.5],
            &[1.0, 2.0],
            &Options::default(),
        )
        .unwrap();
        assert_eq!(sol.x[0], vec![0.25, 0.5]);
    }

    #[test]
    fn nan_from_the_right_hand_side_is_reported_with_its_time() {
        // f is NaN from t = 0.5 on.
        let nan_after = |t: f64, x: &[f64], dx: &mut [f64]| {
            dx[0] = if t > 0.5 { f64::NAN } else { -x[0] };
        };
        for method in [Method::Dopri5, Method::Rodas4] {
            match solve(
                &mut Fun(1, nan_after),
                0.0,
                &[1.0],
                &[1.0],
                &opts(method, 1e-8, 1e-10),
            ) {
                Err(SolveError::StepSizeUnderflow { t, h }) => {
                    eprintln!("{method:?}: underflow at t = {t}, h = {h:e}");
                    assert!((0.5 - 1e-9..=0.5).contains(&t), "{t}");
                }
                other => panic!("{method:?}: {other:?}"),
            }
        }
        // Without error control, the state itself goes NaN.
        let step = 0.01;
        match solve(
            &mut Fun(1, nan_after),
            0.0,
            &[1.0],
            &[1.0],
            &opts(Method::Rk4 { step }, 1e-8, 1e-10),
        ) {
            Err(SolveError::NonFinite { t, component: 0 }) => {
                assert!((0.5..0.5 + 2.0 * step).contains(&t), "{t}")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn evaluation_errors_are_wrapped_with_their_time() {
        struct Failing;
        impl System for Failing {
            fn dim(&self) -> usize {
                1
            }
            fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
                if t > 0.3 {
                    return Err("the input law is undefined".into());
                }
                dx[0] = -x[0];
                Ok(())
            }
        }
        for method in [Method::Rk4 { step: 0.01 }, Method::Dopri5, Method::Rodas4] {
            match solve(
                &mut Failing,
                0.0,
                &[1.0],
                &[1.0],
                &opts(method, 1e-8, 1e-10),
            ) {
                Err(SolveError::Evaluation { t, message }) => {
                    assert_eq!(message, "the input law is undefined");
                    assert!(t > 0.3 && t < 0.5, "{method:?}: {t}");
                }
                other => panic!("{method:?}: {other:?}"),
            }
        }
        let err = SolveError::Evaluation {
            t: 0.5,
            message: "boom".into(),
        };
        assert_eq!(err.to_string(), "evaluation failed at t = 0.5: boom");
    }

    #[test]
    fn blow_up_stops_at_the_singularity() {
        // y' = y², y(0) = 1: y = 1 / (1 − t), infinite at t = 1.
        let square = |_t: f64, x: &[f64], dx: &mut [f64]| dx[0] = x[0] * x[0];
        for method in [Method::Dopri5, Method::Rodas4] {
            match solve(
                &mut Fun(1, square),
                0.0,
                &[1.0],
                &[0.5, 2.0],
                &opts(method, 1e-8, 1e-10),
            ) {
                Err(SolveError::StepSizeUnderflow { t, h }) => {
                    eprintln!("{method:?}: blow-up underflow at t = {t}, h = {h:e}");
                    assert!((t - 1.0).abs() < 1e-6, "{method:?}: {t}");
                }
                other => panic!("{method:?}: {other:?}"),
            }
        }
        match solve(
            &mut Fun(1, square),
            0.0,
            &[1.0],
            &[2.0],
            &opts(Method::Rk4 { step: 0.01 }, 1e-8, 1e-10),
        ) {
            Err(SolveError::NonFinite { t, component: 0 }) => assert!(t > 1.0 && t < 1.2, "{t}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_singular_rosenbrock_matrix_is_reported() {
        // y' = 4 y with h = 1: I/(hγ) − J = 4 − 4 = 0.
        struct Growth;
        impl System for Growth {
            fn dim(&self) -> usize {
                1
            }
            fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
                dx[0] = 4.0 * x[0];
                Ok(())
            }
            fn jacobian(
                &mut self,
                _t: f64,
                _x: &[f64],
                j: &mut DMatrix<f64>,
            ) -> Result<bool, String> {
                j[(0, 0)] = 4.0;
                Ok(true)
            }
        }
        let fixed = Options {
            method: Method::Rodas4,
            fixed_step: Some(1.0),
            ..Options::default()
        };
        assert_eq!(
            solve(&mut Growth, 0.0, &[1.0], &[2.0], &fixed),
            Err(SolveError::Singular { t: 0.0 })
        );
        // With step control the step is halved and the integration goes on.
        let adaptive = Options {
            method: Method::Rodas4,
            first_step: Some(1.0),
            rtol: 1e-6,
            atol: 1e-6,
            ..Options::default()
        };
        let sol = solve(&mut Growth, 0.0, &[1.0], &[2.0], &adaptive).unwrap();
        assert!(rel(sol.x[0][0], 8f64.exp()) < 1e-4, "{:?}", sol.x);
        assert!(sol.stats.rejected >= 1);
    }

    #[test]
    fn too_many_steps_is_reported() {
        let o = Options {
            max_steps: 10,
            ..opts(Method::Rk4 { step: 0.01 }, 1e-8, 1e-10)
        };
        assert!(matches!(
            solve(&mut oscillator(), 0.0, &[1.0, 0.0], &[1.0], &o),
            Err(SolveError::TooManySteps { steps: 10, t }) if (t - 0.1).abs() < 1e-12
        ));
    }

    #[test]
    fn bad_input_is_refused() {
        let ok = Options::default();
        let bad = |o: &Options, x0: &[f64], t0: f64, times: &[f64]| {
            matches!(
                solve(&mut oscillator(), t0, x0, times, o),
                Err(SolveError::BadInput(_))
            )
        };
        let x0 = [1.0, 0.0];
        assert!(bad(&ok, &[1.0], 0.0, &[1.0]), "wrong dimension");
        assert!(bad(&ok, &[f64::NAN, 0.0], 0.0, &[1.0]), "NaN initial state");
        assert!(bad(&ok, &x0, f64::NAN, &[1.0]), "NaN initial time");
        assert!(bad(&ok, &x0, 0.0, &[]), "no output times");
        assert!(bad(&ok, &x0, 0.0, &[-1.0, 1.0]), "output before t0");
        assert!(bad(&ok, &x0, 0.0, &[0.5, 0.5, 1.0]), "repeated output time");
        assert!(bad(&ok, &x0, 0.0, &[0.5, 0.25]), "decreasing output times");
        assert!(
            bad(&ok, &x0, 0.0, &[0.5, f64::INFINITY]),
            "infinite output time"
        );
        for o in [
            Options {
                rtol: 0.0,
                ..ok.clone()
            },
            Options {
                rtol: -1e-6,
                ..ok.clone()
            },
            Options {
                rtol: f64::NAN,
                ..ok.clone()
            },
            Options {
                atol: -1.0,
                ..ok.clone()
            },
            Options {
                max_step: 0.0,
                ..ok.clone()
            },
            Options {
                first_step: Some(0.0),
                ..ok.clone()
            },
            Options {
                fixed_step: Some(-0.1),
                ..ok.clone()
            },
            Options {
                method: Method::Rk4 { step: 0.0 },
                ..ok.clone()
            },
            Options {
                method: Method::Rk4 { step: f64::NAN },
                ..ok.clone()
            },
            Options {
                method: Method::Rk4 { step: 0.1 },
                fixed_step: Some(0.1),
                ..ok.clone()
            },
        ] {
            assert!(bad(&o, &x0, 0.0, &[1.0]), "{o:?}");
        }
        let mut sys = oscillator();
        assert!(matches!(
            Stepper::new(&mut sys, 1.0, &x0, 0.0, &ok),
            Err(SolveError::BadInput(m)) if m.contains("forward")
        ));
    }

    #[test]
    fn max_step_bounds_the_steps() {
        let o = Options {
            max_step: 0.1,
            ..Options::default()
        };
        let mut sys = oscillator();
        let mut stepper = Stepper::new(&mut sys, 0.0, &[1.0, 0.0], 3.0, &o).unwrap();
        while !stepper.done() {
            stepper.step().unwrap();
            assert!(stepper.t() - stepper.previous_t() <= 0.1 * 1.01 + 1e-15);
        }
        assert_eq!(stepper.t(), 3.0);
        assert!(stepper.stats().steps >= 30);
    }

    /// The reference values, reproduced at tight tolerances (about 0.3 s).
    #[test]
    fn reference_values_are_reproduced_at_tight_tolerances() {
        let tight = |method, rtol| Options {
            max_steps: 10_000_000,
            ..opts(method, rtol, 1e-20)
        };
        let robertson = |t_end, o: &Options| {
            final_state(
                &mut Robertson { analytic: true },
                &[1.0, 0.0, 0.0],
                t_end,
                o,
            )
        };
        for (method, bound) in [(Method::Dopri5, 5e-13), (Method::Rodas4, 5e-12)] {
            let (y, stats) = robertson(40.0, &tight(method, 1e-13));
            let d: Vec<f64> = (0..3).map(|i| rel(y[i], ROBERTSON_40[i])).collect();
            let d_s = sci(&d);
            eprintln!(
                "robertson 40 {method:?}: {y:?}, rel diff {d_s}, {} steps",
                stats.steps
            );
            assert!(d.iter().all(|&d| d < bound), "{d:?}");
        }
        let (y, stats) = robertson(1e11, &tight(Method::Rodas4, 1e-11));
        let d: Vec<f64> = (0..3).map(|i| rel(y[i], ROBERTSON_1E11[i])).collect();
        let d_s = sci(&d);
        eprintln!(
            "robertson 1e11 Rodas4: {y:?}, rel diff {d_s}, {} steps",
            stats.steps
        );
        assert!(d.iter().all(|&d| d < 1e-9), "{d:?}");
        let o = Options {
            max_steps: 10_000_000,
            ..opts(Method::Rodas4, 1e-12, 1e-12)
        };
        let (y, stats) = final_state(&mut VanDerPol { eps: 1e-6 }, &[2.0, 0.0], 2.0, &o);
        let d = [rel(y[0], VDPOL_2[0]), rel(y[1], VDPOL_2[1])];
        let d_s = sci(&d);
        eprintln!("vdpol Rodas4: {y:?}, rel diff {d_s}, {} steps", stats.steps);
        assert!(d.iter().all(|&d| d < 1e-10), "{d:?}");
    }
}
