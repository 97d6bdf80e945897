//! What several kinds of panel share: overlaid curves and colour bars.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::{PathElement, Polygon, Rectangle};
use plotters::prelude::DrawingBackend;
use plotters::style::text_anchor::{HPos, VPos};
use plotters::style::FontTransform;

use super::axes::{self, Chart, Entry, Glyph, Layout};
use super::style::{Color, Theme, INK};
use super::Fail;

/// A curve drawn over a field (a gait in shape space): a line with a white
/// halo, optionally closed, optionally with an arrow giving its direction.
///
/// Points with a non-finite coordinate are skipped (the line breaks there).
#[derive(Clone, Debug)]
pub struct Curve {
    /// The legend's name (empty: not in the legend).
    pub name: String,
    /// The points, in order.
    pub points: Vec<(f64, f64)>,
    /// Whether the last point joins the first.
    pub closed: bool,
    /// Whether an arrowhead halfway along shows the direction.
    pub arrow: bool,
    /// Its colour (`None`: black, then green, orange, purple, sky blue).
    pub color: Option<Color>,
}

impl Curve {
    /// An open curve through `points`.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Curve {
        Curve {
            name: name.into(),
            points,
            closed: false,
            arrow: false,
            color: None,
        }
    }

    /// Closed (a loop).
    pub fn closed(mut self) -> Curve {
        self.closed = true;
        self
    }

    /// With an arrow showing its direction.
    pub fn arrow(mut self) -> Curve {
        self.arrow = true;
        self
    }

    /// In this colour.
    pub fn color(mut self, color: Color) -> Curve {
        self.color = Some(color);
        self
    }
}

const CURVE_COLORS: [Color; 5] = [
    INK,
    Color::hex(0x009E73),
    Color::hex(0xE69F00),
    Color::hex(0xCC79A7),
    Color::hex(0x56B4E9),
];

/// The finite points of curves, for ranges.
pub(crate) fn curve_points(curves: &[Curve]) -> impl Iterator<Item = (f64, f64)> + '_ {
    curves
        .iter()
        .flat_map(|c| c.points.iter().copied())
        .filter(|p| p.0.is_finite() && p.1.is_finite())
}

/// Draws the curves, adding their legend entries and the pixels they cover.
pub(crate) fn draw_curves<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    th: &Theme,
    curves: &[Curve],
    entries: &mut Vec<Entry>,
    occupied: &mut Vec<(i32, i32)>,
) -> Result<(), Fail> {
    let area = chart.plotting_area().strip_coord_spec();
    let (x, y) = (
        chart.as_coord_spec().x_spec().clone(),
        chart.as_coord_spec().y_spec().clone(),
    );
    for (k, c) in curves.iter().enumerate() {
        let color = c.color.unwrap_or(CURVE_COLORS[k % CURVE_COLORS.len()]);
        let mut pts = c.points.clone();
        if c.closed && pts.len() > 2 {
            pts.push(pts[0]);
        }
        let runs: Vec<Vec<(i32, i32)>> = axes::clip_polyline(&x, &y, &pts)
            .iter()
            .map(|r| axes::to_pixels(chart, r))
            .collect();
        for run in &runs {
            area.draw(&PathElement::new(
                run.clone(),
                axes::stroke(Color::rgb(255, 255, 255), 0.9, th.width(5.0)),
            ))?;
        }
        for run in &runs {
            area.draw(&PathElement::new(
                run.clone(),
                axes::stroke(color, 1.0, th.width(2.2)),
            ))?;
        }
        occupied.extend(axes::densify(&runs, th.scale * 6.0));
        if c.arrow {
            if let Some(run) = runs.iter().max_by_key(|r| r.len()) {
                draw_direction(&area, th, run, color)?;
            }
        }
        entries.push(Entry {
            name: c.name.clone(),
            glyph: Glyph::Line {
                color,
                width: 2.2,
                dashed: false,
            },
        });
    }
    Ok(())
}

/// An arrowhead halfway along a polyline (by length), pointing along it.
fn draw_direction<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    run: &[(i32, i32)],
    color: Color,
) -> Result<(), Fail> {
    let seg_len = |w: &[(i32, i32)]| f64::from(w[1].0 - w[0].0).hypot(f64::from(w[1].1 - w[0].1));
    let total: f64 = run.windows(2).map(seg_len).sum();
    if total < th.scale * 20.0 {
        return Ok(());
    }
    let mut walked = 0.0;
    for w in run.windows(2) {
        let d = seg_len(w);
        if d > 0.0 && walked + d >= total / 2.0 {
            let t = (total / 2.0 - walked) / d;
            let (ax, ay) = (f64::from(w[0].0), f64::from(w[0].1));
            let (dx, dy) = (f64::from(w[1].0) - ax, f64::from(w[1].1) - ay);
            let (ux, uy) = (dx / d, dy / d);
            let (cx, cy) = (ax + t * dx, ay + t * dy);
            let len = th.scale * 11.0;
            let half = th.scale * 5.5;
            let tip = (cx + 0.5 * len * ux, cy + 0.5 * len * uy);
            let base = (cx - 0.5 * len * ux, cy - 0.5 * len * uy);
            let pts = [
                tip,
                (base.0 - half * uy, base.1 + half * ux),
                (base.0 + half * uy, base.1 - half * ux),
            ];
            let px: Vec<(i32, i32)> = pts
                .iter()
                .map(|p| (p.0.round() as i32, p.1.round() as i32))
                .collect();
            let mut outline = px.clone();
            outline.push(px[0]);
            area.draw(&PathElement::new(
                outline,
                axes::stroke(Color::rgb(255, 255, 255), 0.9, th.width(2.0)),
            ))?;
            area.draw(&Polygon::new(px, axes::fill(color, 1.0)))?;
            return Ok(());
        }
        walked += d;
    }
    Ok(())
}

/// A colour bar: the colours of values from `lo` to `hi`.
pub(crate) struct ColorBar<'a> {
    /// The label (quantity and unit), along the bar.
    pub label: &'a str,
    /// The values at the bottom and the top.
    pub lo: f64,
    /// See `lo`.
    pub hi: f64,
    /// The colour at a fraction (0 bottom, 1 top).
    pub color: &'a dyn Fn(f64) -> Color,
    /// Values marked across the bar (contour levels, frame times).
    pub marks: &'a [f64],
}

const BAR_GAP: f64 = 16.0;
const BAR_WIDTH: f64 = 15.0;
const BAR_TICK: f64 = 4.0;

/// Two areas side by side.
pub(crate) type Split<DB> = (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>);

/// Splits `area` into the main part and, on the right, room for `bar`.
pub(crate) fn split_for_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    bar: &ColorBar<'_>,
    ticks: &[(f64, String)],
) -> Result<Split<DB>, Fail> {
    let style = axes::font(th, Theme::TICK, INK);
    let mut tick_w = 0;
    for (_, t) in ticks {
        tick_w = tick_w.max(axes::text_size(area, t, &style)?.0);
    }
    let label = if bar.label.is_empty() {
        0
    } else {
        th.px(8.0) + th.px(Theme::LABEL)
    };
    let width = th.px(BAR_GAP + BAR_WIDTH + 2.0 * BAR_TICK) + tick_w + label + th.px(8.0);
    let (w, _) = area.dim_in_pixel();
    Ok(area.split_horizontally(w as i32 - width))
}

/// The bar's ticks: round values about 70 pixels apart along `plot_h`.
/// `area` split for `bar` when `show`: the main area and, beside it, the
/// bar's area with its ticks; else `area` whole.
#[allow(clippy::type_complexity)]
pub(crate) fn maybe_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    bar: &ColorBar<'_>,
    show: bool,
) -> Result<
    (
        DrawingArea<DB, Shift>,
        Option<(DrawingArea<DB, Shift>, Vec<(f64, String)>)>,
    ),
    Fail,
> {
    if !show {
        return Ok((area.clone(), None));
    }
    let (_, area_h) = area.dim_in_pixel();
    let ticks = bar_ticks(bar, area_h as i32 - th.px(80.0), th);
    let (m, b) = split_for_bar(area, th, bar, &ticks)?;
    Ok((m, Some((b, ticks))))
}

pub(crate) fn bar_ticks(bar: &ColorBar<'_>, plot_h: i32, th: &Theme) -> Vec<(f64, String)> {
    let axis = axes::Axis::linear(bar.lo, bar.hi, axes::tick_target(plot_h, th, 70.0));
    axis.major
        .iter()
        .copied()
        .zip(axis.labels().iter().cloned())
        .collect()
}

/// Draws `bar` in `area`, level with the plotting rectangle of a chart laid
/// out by `lay` in an area of the same height.
pub(crate) fn draw_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    lay: &Layout,
    bar: &ColorBar<'_>,
    ticks: &[(f64, String)],
) -> Result<(), Fail> {
    let (w, h) = area.dim_in_pixel();
    let x0 = th.px(BAR_GAP);
    let x1 = x0 + th.px(BAR_WIDTH);
    let top = lay.top;
    let bottom = h as i32 - lay.bottom - lay.x_area;
    let bar_h = (bottom - top).max(1);
    let n = (bar_h / th.px(2.0)).clamp(1, 200);
    for k in 0..n {
        let ya = bottom - (f64::from(bar_h) * f64::from(k + 1) / f64::from(n)).round() as i32;
        let yb = bottom - (f64::from(bar_h) * f64::from(k) / f64::from(n)).round() as i32;
        let c = (bar.color)((f64::from(k) + 0.5) / f64::from(n));
        // One pixel of overlap hides seams between strips.
        area.draw(&Rectangle::new(
            [(x0, ya), (x1, yb + 1)],
            axes::fill(c, 1.0),
        ))?;
    }
    let span = bar.hi - bar.lo;
    let at = |v: f64| bottom - (f64::from(bar_h) * (v - bar.lo) / span).round() as i32;
    for &m in bar.marks {
        if m >= bar.lo && m <= bar.hi {
            let py = at(m);
            area.draw(&PathElement::new(
                vec![(x0, py), (x1, py)],
                axes::stroke(INK, 0.75, th.width(1.0)),
            ))?;
        }
    }
    axes::outline(
        area,
        (x0, top - 1),
        (x1, bottom),
        axes::stroke(INK, 1.0, th.width(1.0)),
    )?;
    let style = axes::font(th, Theme::TICK, INK);
    let tick = th.px(BAR_TICK);
    let mut tick_w = 0;
    for (v, t) in ticks {
        if *v < bar.lo.min(bar.hi) - 1e-9 * span.abs()
            || *v > bar.lo.max(bar.hi) + 1e-9 * span.abs()
        {
            continue;
        }
        let py = at(*v);
        area.draw(&PathElement::new(
            vec![(x1, py), (x1 + tick, py)],
            axes::stroke(INK, 1.0, th.width(1.0)),
        ))?;
        axes::draw_text(
            area,
            t,
            (x1 + 2 * tick, py),
            &style,
            (HPos::Left, VPos::Center),
        )?;
        tick_w = tick_w.max(axes::text_size(area, t, &style)?.0);
    }
    if !bar.label.is_empty() {
        let style = axes::font(th, Theme::LABEL, INK).transform(FontTransform::Rotate270);
        let lx = (x1 + 2 * tick + tick_w + th.px(8.0)).min(w as i32 - th.px(Theme::LABEL));
        axes::draw_text(
            area,
            bar.label,
            (lx, (top + bottom) / 2),
            &style,
            (HPos::Center, VPos::Top),
        )?;
    }
    Ok(())
}
