//! Drawings of the thesis's robots at a configuration, for time lapses:
//! the beanie's two bodies, the car, the swimmer's three ellipses.

use crate::plot::{Frame, Shape};
use routh_analysis::simulate::Trajectory;

/// How to draw one configuration `q` (the coordinates, in model order).
pub type Drawing = dyn Fn(&[f64]) -> Vec<Shape>;

/// The beanie: the carrying body from the joint `(x, y)` to the mass at
/// `p_f`, a distance `l` ahead along `θ`; the spinning body on the joint
/// at `θ + φ`; the mass as a disc.
pub fn beanie(l: f64) -> impl Fn(&[f64]) -> Vec<Shape> {
    move |q: &[f64]| {
        let (x, y, th, phi) = (q[0], q[1], q[2], q[3]);
        let (s, c) = th.sin_cos();
        let pf = (x + l * c, y + l * s);
        vec![
            Shape::Ellipse {
                centre: (x + 0.5 * l * c, y + 0.5 * l * s),
                semi_axes: (0.62 * l, 0.12 * l),
                angle: th,
            },
            Shape::Ellipse {
                centre: (x, y),
                semi_axes: (0.4 * l, 0.08 * l),
                angle: th + phi,
            },
            Shape::Circle {
                centre: pf,
                radius: 0.1 * l,
            },
            Shape::Marker((x, y)),
        ]
    }
}

/// The car: a body from the rear axle centre `(x, y)` to the front axle at
/// `l` ahead, rear wheels along `θ`, front wheels steered to `θ + φ`.
pub fn car(l: f64) -> impl Fn(&[f64]) -> Vec<Shape> {
    move |q: &[f64]| {
        let (x, y, th, phi) = (q[0], q[1], q[2], q[3]);
        let w = 0.45 * l; // track width
        let r = 0.16 * l; // wheel radius
        let at = |px: f64, py: f64, a: f64, along: f64, across: f64| {
            let (s, c) = a.sin_cos();
            (px + along * c - across * s, py + along * s + across * c)
        };
        let body = vec![
            at(x, y, th, -0.15 * l, -0.3 * w),
            at(x, y, th, 1.15 * l, -0.3 * w),
            at(x, y, th, 1.15 * l, 0.3 * w),
            at(x, y, th, -0.15 * l, 0.3 * w),
        ];
        let front = at(x, y, th, l, 0.0);
        let mut shapes = vec![Shape::Polygon(body)];
        for side in [-0.5, 0.5] {
            let rc = at(x, y, th, 0.0, side * w);
            shapes.push(Shape::Segment(
                at(rc.0, rc.1, th, -r, 0.0),
                at(rc.0, rc.1, th, r, 0.0),
            ));
            let fc = at(front.0, front.1, th, 0.0, side * w);
            shapes.push(Shape::Segment(
                at(fc.0, fc.1, th + phi, -r, 0.0),
                at(fc.0, fc.1, th + phi, r, 0.0),
            ));
        }
        shapes.push(Shape::Segment(
            at(x, y, th, 0.0, -0.5 * w),
            at(x, y, th, 0.0, 0.5 * w),
        ));
        shapes
    }
}

/// The three-link swimmer: ellipses of semi-axes `(L, L/5)` at the links'
/// centres `p_1 = (x, 0)`, `p_2`, `p_3` (model file), at angles 0, `φ` and
/// `φ + β`.
pub fn swimmer(a: f64, b: f64, c: f64) -> impl Fn(&[f64]) -> Vec<Shape> {
    move |q: &[f64]| {
        let (x, phi, beta) = (q[0], q[1], q[2]);
        let p2 = (x + a + b * phi.cos(), b * phi.sin());
        let p3 = (
            x + a + 2.0 * b * phi.cos() + c * (phi + beta).cos(),
            2.0 * b * phi.sin() + c * (phi + beta).sin(),
        );
        vec![
            Shape::Ellipse {
                centre: (x, 0.0),
                semi_axes: (a, a / 5.0),
                angle: 0.0,
            },
            Shape::Ellipse {
                centre: p2,
                semi_axes: (b, b / 5.0),
                angle: phi,
            },
            Shape::Ellipse {
                centre: p3,
                semi_axes: (c, c / 5.0),
                angle: phi + beta,
            },
        ]
    }
}

/// Frames of a trajectory at `every` time units (from its first sample),
/// drawn by `draw` from the coordinates.
pub fn frames(traj: &Trajectory, nq: usize, every: f64, draw: &Drawing) -> Vec<Frame> {
    let mut out = Vec::new();
    let mut next = traj.rows.first().map_or(0.0, |r| r[0]);
    for row in &traj.rows {
        if row[0] + 1e-9 >= next {
            out.push(Frame::new(row[0], draw(&row[1..=nq])));
            next += every;
        }
    }
    out
}

/// The path of a column pair, e.g. `("x", "y")`.
pub fn path(traj: &Trajectory, x: &str, y: &str) -> Vec<(f64, f64)> {
    let xs = traj.column(x).unwrap_or_default();
    let ys = traj.column(y).unwrap_or_default();
    xs.into_iter().zip(ys).collect()
}

/// The path of the beanie's mass `p_f = (x + l cos θ, y + l sin θ)`.
pub fn mass_path(traj: &Trajectory, l: f64) -> Vec<(f64, f64)> {
    let xs = traj.column("x").unwrap_or_default();
    let ys = traj.column("y").unwrap_or_default();
    let th = traj.column("theta").unwrap_or_default();
    (0..xs.len())
        .map(|i| (xs[i] + l * th[i].cos(), ys[i] + l * th[i].sin()))
        .collect()
}
