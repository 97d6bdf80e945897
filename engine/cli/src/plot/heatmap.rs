//! Heat maps of a scalar field on a rectangular grid, with a colour bar,
//! contour lines and overlaid curves.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::{PathElement, Rectangle};
use plotters::prelude::DrawingBackend;

use super::axes::{self, Entry};
use super::contour;
use super::overlay::{self, ColorBar, Curve};
use super::style::{Color, ColorMap, Theme, INK, NO_DATA};
use super::{Fail, Panel};

/// A scalar field on a rectangular grid: `values[i][j]` is the value at
/// `(xs[i], ys[j])`.
///
/// Each value fills the cell around its grid point (cell edges halfway
/// between grid lines). Non-finite values are drawn as "no data" cells
/// (white, hatched grey) and left out of the colour range and the contours. `xs` and `ys`
/// must be finite and strictly increasing, with at least two points each.
#[derive(Clone, Debug)]
pub struct HeatMap {
    /// Grid abscissae, increasing.
    pub xs: Vec<f64>,
    /// Grid ordinates, increasing.
    pub ys: Vec<f64>,
    /// `values[i][j]` at `(xs[i], ys[j])`: `xs.len()` rows of `ys.len()`.
    pub values: Vec<Vec<f64>>,
    /// The colour bar's label: the quantity and its unit.
    pub value_label: String,
    /// The colour map; `None` chooses: diverging (centred on 0) for a field
    /// of both signs, sequential otherwise.
    pub colormap: Option<ColorMap>,
    /// The values at the ends of the colour map (`None`: the data's range,
    /// made symmetric about 0 for a diverging map).
    pub value_range: Option<(f64, f64)>,
    /// Contour lines.
    pub contours: Contours,
    /// Curves drawn over the field (gaits in shape space).
    pub curves: Vec<Curve>,
}

/// Which contour lines a heat map draws.
#[derive(Clone, Debug, PartialEq)]
pub enum Contours {
    /// None.
    None,
    /// About this many round levels (symmetric about 0, with 0 itself, on a
    /// diverging map).
    Auto(usize),
    /// These levels.
    Levels(Vec<f64>),
}

impl HeatMap {
    /// The field `values[i][j]` at `(xs[i], ys[j])`, with automatic colours
    /// and about 8 contour levels.
    pub fn new(xs: Vec<f64>, ys: Vec<f64>, values: Vec<Vec<f64>>) -> HeatMap {
        HeatMap {
            xs,
            ys,
            values,
            value_label: String::new(),
            colormap: None,
            value_range: None,
            contours: Contours::Auto(8),
            curves: Vec::new(),
        }
    }

    /// The field `f(x, y)` sampled on the grid `xs` × `ys`.
    pub fn sample(xs: Vec<f64>, ys: Vec<f64>, f: impl Fn(f64, f64) -> f64) -> HeatMap {
        let values = xs
            .iter()
            .map(|&x| ys.iter().map(|&y| f(x, y)).collect())
            .collect();
        HeatMap::new(xs, ys, values)
    }

    /// With this colour-bar label (quantity and unit).
    pub fn value_label(mut self, label: impl Into<String>) -> HeatMap {
        self.value_label = label.into();
        self
    }

    /// With this colour map.
    pub fn colormap(mut self, map: ColorMap) -> HeatMap {
        self.colormap = Some(map);
        self
    }

    /// With these contours.
    pub fn contours(mut self, contours: Contours) -> HeatMap {
        self.contours = contours;
        self
    }

    /// With a curve drawn over the field.
    pub fn curve(mut self, curve: Curve) -> HeatMap {
        self.curves.push(curve);
        self
    }

    fn finite_extent(&self) -> Option<(f64, f64)> {
        axes::extent(
            self.values
                .iter()
                .flatten()
                .copied()
                .filter(|v| v.is_finite()),
        )
    }

    /// The colour map and the values at its ends.
    fn colors(&self) -> (ColorMap, f64, f64) {
        let (lo, hi) = self.finite_extent().unwrap_or((0.0, 1.0));
        let map = self.colormap.unwrap_or(if lo < 0.0 && hi > 0.0 {
            ColorMap::CoolWarm
        } else {
            ColorMap::Viridis
        });
        let (lo, hi) = match self.value_range {
            Some(r) => r,
            None if map.is_diverging() => {
                let m = lo.abs().max(hi.abs());
                let m = if m > 0.0 { m } else { 1.0 };
                (-m, m)
            }
            None if hi > lo => (lo, hi),
            None => (lo - 0.5, hi + 0.5),
        };
        (map, lo, hi)
    }

    fn levels(&self, map: ColorMap, lo: f64, hi: f64) -> Vec<f64> {
        match &self.contours {
            Contours::None => Vec::new(),
            Contours::Auto(n) => contour::auto_levels(lo, hi, *n, map.is_diverging()),
            Contours::Levels(l) => l.iter().copied().filter(|v| v.is_finite()).collect(),
        }
    }
}

/// Cell edges around grid coordinates: halfway between them, and half a
/// spacing beyond the ends.
fn edges(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    let mut e = Vec::with_capacity(n + 1);
    e.push(c[0] - 0.5 * (c[1] - c[0]));
    for k in 0..n - 1 {
        e.push(0.5 * (c[k] + c[k + 1]));
    }
    e.push(c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]));
    e
}

/// A cell without data: white, hatched with light grey diagonals that
/// continue across neighbouring cells.
fn no_data<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    (x0, y0): (i32, i32),
    (x1, y1): (i32, i32),
) -> Result<(), Fail> {
    area.draw(&Rectangle::new(
        [(x0, y0), (x1, y1)],
        axes::fill(Color::rgb(255, 255, 255), 1.0),
    ))?;
    let gap = th.px(6.0).max(2);
    let style = axes::stroke(NO_DATA, 1.0, th.width(1.0));
    // Lines x + y = k·gap.
    let first = (x0 + y0).div_euclid(gap) + 1;
    let last = (x1 + y1).div_euclid(gap);
    for k in first..=last {
        let c = k * gap;
        let xa = x0.max(c - y1);
        let xb = x1.min(c - y0);
        if xa < xb {
            area.draw(&PathElement::new(vec![(xa, c - xa), (xb, c - xb)], style))?;
        }
    }
    Ok(())
}

/// Checks the field's shape and values.
pub(crate) fn check(h: &HeatMap) -> Result<(), String> {
    for (name, c) in [("xs", &h.xs), ("ys", &h.ys)] {
        if c.len() < 2 {
            return Err(format!(
                "heat map: `{name}` needs at least 2 points, has {}",
                c.len()
            ));
        }
        if c.iter().any(|v| !v.is_finite()) {
            return Err(format!("heat map: `{name}` has a non-finite coordinate"));
        }
        if c.windows(2).any(|w| w[1] <= w[0]) {
            return Err(format!("heat map: `{name}` is not strictly increasing"));
        }
    }
    if h.values.len() != h.xs.len() {
        return Err(format!(
            "heat map: {} rows of values for {} xs",
            h.values.len(),
            h.xs.len()
        ));
    }
    if let Some((i, row)) = h
        .values
        .iter()
        .enumerate()
        .find(|(_, r)| r.len() != h.ys.len())
    {
        return Err(format!(
            "heat map: values[{i}] has {} values for {} ys",
            row.len(),
            h.ys.len()
        ));
    }
    if h.finite_extent().is_none() {
        return Err("heat map: no finite value".to_string());
    }
    if let Some((lo, hi)) = h.value_range {
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(format!("heat map: bad value range ({lo}, {hi})"));
        }
    }
    Ok(())
}

/// Draws the heat map in `area`.
pub(crate) fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    panel: &Panel,
    h: &HeatMap,
) -> Result<(), Fail> {
    let (map, lo, hi) = h.colors();
    let levels = h.levels(map, lo, hi);
    let color_of = |t: f64| map.sample(t);
    let bar = ColorBar {
        label: &h.value_label,
        lo,
        hi,
        color: &color_of,
        marks: &levels,
    };
    let (_, area_h) = area.dim_in_pixel();
    let ticks = overlay::bar_ticks(&bar, area_h as i32 - th.px(80.0), th);
    let xe = edges(&h.xs);
    let ye = edges(&h.ys);
    let mut xr = (xe[0], xe[xe.len() - 1]);
    let mut yr = (ye[0], ye[ye.len() - 1]);
    for p in overlay::curve_points(&h.curves) {
        xr = (xr.0.min(p.0), xr.1.max(p.0));
        yr = (yr.0.min(p.1), yr.1.max(p.1));
    }
    let xr = panel.x_range.unwrap_or(xr);
    let yr = panel.y_range.unwrap_or(yr);
    let fit = |a: &DrawingArea<DB, Shift>, equal: bool| {
        let (main, bar_area) = overlay::split_for_bar(a, th, &bar, &ticks)?;
        let (x, y, lay) = axes::fit_axes(
            &main,
            th,
            xr,
            yr,
            (false, false),
            equal,
            &panel.x_label,
            &panel.y_label,
        )?;
        Ok::<_, Fail>((main, bar_area, x, y, lay))
    };
    // At equal aspect the plotting rectangle shrinks to the field's shape
    // (centred in the panel) rather than the ranges growing past it.
    let (main, bar_area, x, y, lay) = if panel.equal_aspect {
        let (.., lay) = fit(area, false)?;
        let (pw, ph) = (f64::from(lay.plot_w), f64::from(lay.plot_h));
        let (ux, uy) = ((xr.1 - xr.0) / pw, (yr.1 - yr.0) / ph);
        let shrunk = if ux < uy {
            let d = (pw - (xr.1 - xr.0) / uy).round() as i32;
            area.margin(0, 0, d / 2, d - d / 2)
        } else {
            let d = (ph - (yr.1 - yr.0) / ux).round() as i32;
            area.margin(d / 2, d - d / 2, 0, 0)
        };
        fit(&shrunk, true)?
    } else {
        fit(area, false)?
    };
    let mut chart = axes::build(&main, &lay, x.clone(), y.clone())?;
    axes::draw_mesh(&mut chart, th, &panel.x_label, &panel.y_label, false)?;
    let plot = chart.plotting_area().strip_coord_spec();
    let (pw, ph) = plot.dim_in_pixel();
    let clamp = |p: (i32, i32)| (p.0.clamp(0, pw as i32), p.1.clamp(0, ph as i32));

    // Cells: one pixel of overlap to the right and below hides the seams
    // between neighbours.
    for (i, row) in h.values.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            let corners = axes::to_pixels(&chart, &[(xe[i], ye[j + 1]), (xe[i + 1], ye[j])]);
            let a = clamp(corners[0]);
            let b = clamp((corners[1].0 + 1, corners[1].1 + 1));
            if a.0 >= b.0 || a.1 >= b.1 {
                continue;
            }
            if v.is_finite() {
                let c = map.sample((v - lo) / (hi - lo));
                plot.draw(&Rectangle::new([a, b], axes::fill(c, 1.0)))?;
            } else {
                no_data(&plot, th, a, b)?;
            }
        }
    }

    // Contours: thin dark lines; on a diverging map negative levels dashed
    // and the zero level heavier.
    for &level in &levels {
        let width = if map.is_diverging() && level == 0.0 {
            1.6
        } else {
            0.9
        };
        let style = axes::stroke(INK, 0.7, th.width(width));
        for line in contour::contour_lines(&h.xs, &h.ys, &h.values, level) {
            for run in axes::clip_polyline(&x, &y, &line) {
                let px = axes::to_pixels(&chart, &run);
                if map.is_diverging() && level < 0.0 {
                    axes::dashed(&plot, th, px, style)?;
                } else {
                    plot.draw(&PathElement::new(px, style))?;
                }
            }
        }
    }

    let mut entries: Vec<Entry> = Vec::new();
    let mut occupied = Vec::new();
    overlay::draw_curves(&chart, th, &h.curves, &mut entries, &mut occupied)?;
    axes::draw_frame(&chart, th)?;
    axes::draw_legend(&chart, th, panel.legend, &entries, &occupied)?;
    overlay::draw_bar(&bar_area, th, &lay, &bar, &ticks)?;
    Ok(())
}

/// The colour of a value on the heat map's scale (for tests).
#[cfg(test)]
pub(crate) fn color_at(h: &HeatMap, v: f64) -> Color {
    let (map, lo, hi) = h.colors();
    map.sample((v - lo) / (hi - lo))
}
