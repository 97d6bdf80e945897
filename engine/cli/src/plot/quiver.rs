//! Vector fields: an arrow at each sample point.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::{Circle, PathElement, Polygon};
use plotters::prelude::DrawingBackend;

use super::axes::{self, Entry};
use super::overlay::{self, ColorBar, Curve};
use super::style::{palette, Color, ColorMap, Theme};
use super::{Fail, Panel};

/// A vector field: the arrow `vectors[k]` at `points[k]`, centred on it.
///
/// Arrows are scaled together so that the longest is 0.9 of the sample
/// spacing (the median distance from a point to its nearest neighbour),
/// unless `scale` is given. A sample with a non-finite coordinate or
/// component is skipped.
#[derive(Clone, Debug)]
pub struct Quiver {
    /// The sample points.
    pub points: Vec<(f64, f64)>,
    /// The vector at each point.
    pub vectors: Vec<(f64, f64)>,
    /// Arrows coloured by their length (with a colour bar labelled
    /// `magnitude_label`) rather than in one colour.
    pub color_by_magnitude: bool,
    /// The colour bar's label: the quantity and its unit.
    pub magnitude_label: String,
    /// The arrows' colour when not coloured by magnitude (`None`: the
    /// palette's first).
    pub color: Option<Color>,
    /// Plot units per unit of vector (`None`: automatic).
    pub scale: Option<f64>,
    /// Curves drawn over the field.
    pub curves: Vec<Curve>,
}

impl Quiver {
    /// The arrows `vectors[k]` at `points[k]`.
    pub fn new(points: Vec<(f64, f64)>, vectors: Vec<(f64, f64)>) -> Quiver {
        Quiver {
            points,
            vectors,
            color_by_magnitude: false,
            magnitude_label: String::new(),
            color: None,
            scale: None,
            curves: Vec::new(),
        }
    }

    /// The field `(u[i][j], v[i][j])` at the grid points `(xs[i], ys[j])`.
    pub fn grid(xs: &[f64], ys: &[f64], u: &[Vec<f64>], v: &[Vec<f64>]) -> Quiver {
        let mut points = Vec::new();
        let mut vectors = Vec::new();
        for (i, &x) in xs.iter().enumerate() {
            for (j, &y) in ys.iter().enumerate() {
                points.push((x, y));
                let get =
                    |a: &[Vec<f64>]| a.get(i).and_then(|r| r.get(j)).copied().unwrap_or(f64::NAN);
                vectors.push((get(u), get(v)));
            }
        }
        Quiver::new(points, vectors)
    }

    /// The field `f(x, y)` sampled on the grid `xs` × `ys`.
    pub fn sample(xs: &[f64], ys: &[f64], f: impl Fn(f64, f64) -> (f64, f64)) -> Quiver {
        let mut points = Vec::new();
        let mut vectors = Vec::new();
        for &x in xs {
            for &y in ys {
                points.push((x, y));
                vectors.push(f(x, y));
            }
        }
        Quiver::new(points, vectors)
    }

    /// Coloured by magnitude, with this colour-bar label.
    pub fn color_by_magnitude(mut self, label: impl Into<String>) -> Quiver {
        self.color_by_magnitude = true;
        self.magnitude_label = label.into();
        self
    }

    /// In one colour.
    pub fn color(mut self, color: Color) -> Quiver {
        self.color = Some(color);
        self
    }

    /// With a curve drawn over the field.
    pub fn curve(mut self, curve: Curve) -> Quiver {
        self.curves.push(curve);
        self
    }

    fn samples(&self) -> Vec<((f64, f64), (f64, f64))> {
        self.points
            .iter()
            .zip(&self.vectors)
            .filter(|(p, v)| {
                p.0.is_finite() && p.1.is_finite() && v.0.is_finite() && v.1.is_finite()
            })
            .map(|(p, v)| (*p, *v))
            .collect()
    }
}

/// The median nearest-neighbour distance of the points (0 for one point).
fn spacing(points: &[(f64, f64)]) -> f64 {
    let mut sorted: Vec<(f64, f64)> = points.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut nearest = Vec::with_capacity(sorted.len());
    for (k, p) in sorted.iter().enumerate() {
        let mut best = f64::INFINITY;
        // Scan outwards in x until the x gap alone exceeds the best.
        for q in sorted[k + 1..].iter() {
            if q.0 - p.0 >= best {
                break;
            }
            let d = (q.0 - p.0).hypot(q.1 - p.1);
            if d > 0.0 {
                best = best.min(d);
            }
        }
        for q in sorted[..k].iter().rev() {
            if p.0 - q.0 >= best {
                break;
            }
            let d = (q.0 - p.0).hypot(q.1 - p.1);
            if d > 0.0 {
                best = best.min(d);
            }
        }
        if best.is_finite() {
            nearest.push(best);
        }
    }
    if nearest.is_empty() {
        return 0.0;
    }
    nearest.sort_by(f64::total_cmp);
    nearest[nearest.len() / 2]
}

/// Checks the field.
pub(crate) fn check(q: &Quiver) -> Result<(), String> {
    if q.points.len() != q.vectors.len() {
        return Err(format!(
            "vector field: {} points but {} vectors",
            q.points.len(),
            q.vectors.len()
        ));
    }
    if q.samples().is_empty() {
        return Err("vector field: no sample with finite point and vector".to_string());
    }
    if let Some(s) = q.scale {
        if !(s.is_finite() && s > 0.0) {
            return Err(format!("vector field: bad arrow scale {s}"));
        }
    }
    Ok(())
}

/// The part of viridis arrows use: its yellow end is too light on white.
const ARROW_MAP_END: f64 = 0.88;

/// Draws the field in `area`.
pub(crate) fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    panel: &Panel,
    q: &Quiver,
) -> Result<(), Fail> {
    let samples = q.samples();
    let pts: Vec<(f64, f64)> = samples.iter().map(|s| s.0).collect();
    let d = spacing(&pts);
    let max_len = samples
        .iter()
        .map(|s| s.1 .0.hypot(s.1 .1))
        .fold(0.0f64, f64::max);
    let scale = q.scale.unwrap_or(if max_len > 0.0 && d > 0.0 {
        0.9 * d / max_len
    } else {
        1.0
    });
    // Ranges: the points, the arrows' ends, half a spacing around.
    let ends = samples.iter().flat_map(|&(p, v)| {
        let h = (0.5 * scale * v.0, 0.5 * scale * v.1);
        [(p.0 - h.0, p.1 - h.1), (p.0 + h.0, p.1 + h.1)]
    });
    let all: Vec<(f64, f64)> = ends.chain(overlay::curve_points(&q.curves)).collect();
    let xe = axes::extent(all.iter().map(|p| p.0)).ok_or_else(|| Fail::Data("no data".into()))?;
    let ye = axes::extent(all.iter().map(|p| p.1)).ok_or_else(|| Fail::Data("no data".into()))?;
    let pad = if d > 0.0 { 0.5 * d } else { 0.0 };
    let grow = |(a, b): (f64, f64)| {
        if pad > 0.0 {
            (a - pad, b + pad)
        } else {
            axes::padded(a, b, false, 0.05)
        }
    };
    let xr = panel.x_range.unwrap_or_else(|| grow(xe));
    let yr = panel.y_range.unwrap_or_else(|| grow(ye));

    let lo_mag = samples
        .iter()
        .map(|s| s.1 .0.hypot(s.1 .1))
        .fold(f64::INFINITY, f64::min);
    // The colour bar spans the magnitudes (from 0 when they are all equal).
    let (mlo, mhi) = if max_len > lo_mag {
        (lo_mag, max_len)
    } else if max_len > 0.0 {
        (0.0, max_len)
    } else {
        (0.0, 1.0)
    };
    let color_of = |t: f64| ColorMap::Viridis.sample(t * ARROW_MAP_END);
    let bar = ColorBar {
        label: &q.magnitude_label,
        lo: mlo,
        hi: mhi,
        color: &color_of,
        marks: &[],
    };
    let (main, bar_area) = overlay::maybe_bar(area, th, &bar, q.color_by_magnitude)?;
    let (x, y, lay, chart) = axes::linear_chart(&main, th, xr, yr, panel)?;
    let plot = chart.plotting_area().strip_coord_spec();
    let one = q.color.unwrap_or_else(|| palette(0));
    let mut occupied = Vec::new();
    for &(p, v) in &samples {
        let h = (0.5 * scale * v.0, 0.5 * scale * v.1);
        let inside = |a: &axes::Axis, c: f64| c >= a.lo.min(a.hi) && c <= a.lo.max(a.hi);
        if !(inside(&x, p.0) && inside(&y, p.1)) {
            continue;
        }
        let ends = axes::to_pixels(&chart, &[(p.0 - h.0, p.1 - h.1), (p.0 + h.0, p.1 + h.1)]);
        let color = if q.color_by_magnitude {
            color_of((v.0.hypot(v.1) - mlo) / (mhi - mlo))
        } else {
            one
        };
        occupied.extend(axes::densify(std::slice::from_ref(&ends), th.scale * 4.0));
        arrow(&plot, th, ends[0], ends[1], color)?;
    }
    let mut entries: Vec<Entry> = Vec::new();
    overlay::draw_curves(&chart, th, &q.curves, &mut entries, &mut occupied)?;
    axes::draw_frame(&chart, th)?;
    axes::draw_legend(&chart, th, panel.legend, &entries, &occupied)?;
    if let Some((b, ticks)) = bar_area {
        overlay::draw_bar(&b, th, &lay, &bar, &ticks)?;
    }
    Ok(())
}

/// An arrow from `a` to `b` (backend pixels): a shaft and a filled head;
/// a dot when it is too short to show a direction.
fn arrow<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    a: (i32, i32),
    b: (i32, i32),
    color: Color,
) -> Result<(), Fail> {
    let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
    let len = dx.hypot(dy);
    if len < th.scale * 3.0 {
        let c = ((a.0 + b.0) / 2, (a.1 + b.1) / 2);
        area.draw(&Circle::new(c, th.px(1.4), axes::fill(color, 1.0)))?;
        return Ok(());
    }
    let (ux, uy) = (dx / len, dy / len);
    let head = (0.38 * len).min(th.scale * 9.0);
    let half = 0.42 * head;
    let base = (f64::from(b.0) - head * ux, f64::from(b.1) - head * uy);
    let r = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    // The shaft stops inside the head so that its end is not seen.
    let shaft_end = r((base.0 + 0.3 * head * ux, base.1 + 0.3 * head * uy));
    area.draw(&PathElement::new(
        vec![a, shaft_end],
        axes::stroke(color, 1.0, th.width(1.4)),
    ))?;
    area.draw(&Polygon::new(
        vec![
            b,
            r((base.0 - half * uy, base.1 + half * ux)),
            r((base.0 + half * uy, base.1 - half * ux)),
        ],
        axes::fill(color, 1.0),
    ))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spacing_of_a_grid() {
        let mut pts = Vec::new();
        for i in 0..5 {
            for j in 0..4 {
                pts.push((0.5 * i as f64, 0.25 * j as f64));
            }
        }
        assert!((spacing(&pts) - 0.25).abs() < 1e-12);
    }
}
