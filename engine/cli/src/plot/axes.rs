//! Axes: ranges, ticks and their labels, the layout of a chart in its area,
//! the mesh, the frame, clipping, and the legend.

use std::ops::Range;

use plotters::chart::{ChartBuilder, ChartContext};
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::{Circle, DashedPathElement, PathElement, Polygon, Rectangle, Text};
use plotters::prelude::{Cartesian2d, DrawingBackend};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{IntoFont, ShapeStyle, TextStyle, WHITE};

use super::style::{Color, Theme, FONT_FAMILY, GRID, GRID_MINOR, INK};
use super::{Fail, Legend};

/// A chart whose axes are both [`Axis`].
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, Axis>>;

/// One axis: its range, scale, ticks and tick labels.
#[derive(Clone, Debug)]
pub(crate) struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    /// Labelled ticks (with grid lines).
    pub major: Vec<f64>,
    /// Unlabelled ticks (light grid lines only).
    pub minor: Vec<f64>,
    labels: Vec<String>,
    /// A linear axis' tick step (value, mantissa, exponent).
    step: Option<Step>,
}

/// A tick step: its value, mantissa (1, 2, 2.5 or 5) and power of ten.
type Step = (f64, f64, i32);

impl Axis {
    /// A linear axis over `[lo, hi]` with about `target` labelled ticks.
    pub fn linear(lo: f64, hi: f64, target: usize) -> Axis {
        Axis::with_step(lo, hi, nice_step(lo, hi, target))
    }

    /// A linear axis over `[lo, hi]` with ticks at multiples of `step`.
    fn with_step(lo: f64, hi: f64, step: Step) -> Axis {
        let (major, labels) = ticks_with_step(lo, hi, step);
        Axis {
            lo,
            hi,
            log: false,
            major,
            minor: Vec::new(),
            labels,
            step: Some(step),
        }
    }

    /// A logarithmic (base 10) axis over `[lo, hi]`, `0 < lo < hi`.
    pub fn log(lo: f64, hi: f64) -> Axis {
        let (major, minor, labels) = log_ticks(lo, hi);
        Axis {
            lo,
            hi,
            log: true,
            major,
            minor,
            labels,
            step: None,
        }
    }

    /// An axis of either scale.
    pub fn new(lo: f64, hi: f64, log: bool, target: usize) -> Axis {
        if log {
            Axis::log(lo, hi)
        } else {
            Axis::linear(lo, hi, target)
        }
    }

    /// The tick labels.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// `v` on the axis' scale (log10 for log axes).
    pub fn to_scale(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }

    /// The inverse of [`Axis::to_scale`].
    pub fn unscale(&self, s: f64) -> f64 {
        if self.log {
            10f64.powf(s)
        } else {
            s
        }
    }

    /// Whether `v` can be drawn on this axis (finite, and positive on a log
    /// axis).
    pub fn admits(&self, v: f64) -> bool {
        v.is_finite() && (!self.log || v > 0.0)
    }

    fn fraction(&self, v: f64) -> f64 {
        let (a, b) = (self.to_scale(self.lo), self.to_scale(self.hi));
        let t = (self.to_scale(v) - a) / (b - a);
        if t.is_finite() {
            t.clamp(-100.0, 100.0)
        } else {
            0.0
        }
    }
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = self.fraction(*value);
        (f64::from(limit.0) + t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        // The mesh asks for light lines (any weight) and then for labelled
        // bold lines: the minor ticks and the major ones.
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format_ext(&self, value: &f64) -> String {
        self.major
            .iter()
            .position(|m| m == value)
            .map(|i| self.labels[i].clone())
            .unwrap_or_default()
    }
}

/// A step of 1, 2, 2.5 or 5 times a power of ten that puts the number of
/// ticks in `[lo, hi]` closest to `target` (at least two where possible;
/// 2.5 only when clearly better), and its mantissa and exponent.
fn nice_step(lo: f64, hi: f64, target: usize) -> (f64, f64, i32) {
    let target = target.max(2) as f64;
    let e0 = ((hi - lo) / target).log10().floor() as i32;
    let count = |step: f64| ((hi / step + 1e-9).floor() - (lo / step - 1e-9).ceil() + 1.0).max(0.0);
    let mut best = (f64::INFINITY, 1.0, 1.0, e0);
    for e in e0 - 1..=e0 + 1 {
        for m in [1.0, 2.0, 2.5, 5.0] {
            let step = m * 10f64.powi(e);
            let n = count(step);
            let mut score = (n - target).abs();
            if n < 2.0 {
                score += 100.0;
            }
            if m == 2.5 {
                score += 1.25;
            }
            // Ties go to the larger step (fewer labels).
            if score < best.0 - 1e-9 || (score <= best.0 + 1e-9 && step > best.1) {
                best = (score, step, m, e);
            }
        }
    }
    (best.1, best.2, best.3)
}

/// Ticks at multiples of a nice step inside `[lo, hi]`, with labels of one
/// common number of decimals.
pub(crate) fn linear_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, Vec<String>) {
    ticks_with_step(lo, hi, nice_step(lo, hi, target))
}

/// Ticks at multiples of `step` inside `[lo, hi]`.
fn ticks_with_step(lo: f64, hi: f64, (step, m, e): Step) -> (Vec<f64>, Vec<String>) {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 || !(step.is_finite() && step > 0.0) {
        return (Vec::new(), Vec::new());
    }
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let ticks: Vec<f64> = (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            if v.abs() < step * 1e-9 {
                0.0
            } else {
                v
            }
        })
        .collect();
    let extra = i32::from(m == 2.5);
    let biggest = ticks.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let labels = if biggest >= 1e5 || (biggest > 0.0 && biggest < 1e-3) {
        let big_e = biggest.log10().floor() as i32;
        let decimals = (big_e - e + extra).max(0) as usize;
        ticks
            .iter()
            .map(|&v| {
                if v == 0.0 {
                    "0".to_string()
                } else {
                    let mant = v / 10f64.powi(big_e);
                    format!(
                        "{}×10{}",
                        minus(&format!("{mant:.decimals$}")),
                        superscript(big_e)
                    )
                }
            })
            .collect()
    } else {
        let decimals = (extra - e).max(0) as usize;
        ticks
            .iter()
            .map(|&v| minus(&format!("{v:.decimals$}")))
            .collect()
    };
    (ticks, labels)
}

/// Ticks of a log axis: labelled powers of ten (every other one, or sparser,
/// over many decades) and unlabelled 2…9 multiples; over less than a
/// decade, 1, 2 and 5 multiples (or all of 1…9) are labelled.
pub(crate) fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>, Vec<String>) {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return (Vec::new(), Vec::new(), Vec::new());
    }
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let k0 = (lo.log10() - 1e-9).ceil() as i32;
    let k1 = (hi.log10() + 1e-9).floor() as i32;
    let decades = k1 - k0 + 1;
    let mut major = Vec::new();
    let mut minor = Vec::new();
    let mut labels = Vec::new();
    if decades >= 2 {
        let stride = if decades > 8 { (decades + 5) / 6 } else { 1 };
        for k in k0..=k1 {
            if k.rem_euclid(stride) == 0 {
                major.push(10f64.powi(k));
                labels.push(power_of_ten(k));
            } else {
                minor.push(10f64.powi(k));
            }
        }
        if decades <= 8 {
            for k in (k0 - 1)..=k1 {
                for m in 2..=9 {
                    let v = f64::from(m) * 10f64.powi(k);
                    if inside(v) {
                        minor.push(v);
                    }
                }
            }
        }
    } else {
        let lo_k = lo.log10().floor() as i32;
        let hi_k = hi.log10().floor() as i32;
        for choice in [&[1, 2, 5][..], &[1, 2, 3, 4, 5, 6, 7, 8, 9][..]] {
            major.clear();
            labels.clear();
            minor.clear();
            for k in lo_k..=hi_k {
                for m in 1..=9 {
                    let v = f64::from(m) * 10f64.powi(k);
                    if !inside(v) {
                        continue;
                    }
                    if choice.contains(&m) {
                        major.push(v);
                        labels.push(multiple_of_power(m, k));
                    } else {
                        minor.push(v);
                    }
                }
            }
            if major.len() >= 2 {
                break;
            }
        }
    }
    (major, minor, labels)
}

fn power_of_ten(k: i32) -> String {
    format!("10{}", superscript(k))
}

fn multiple_of_power(m: i32, k: i32) -> String {
    if (-3..=4).contains(&k) {
        let v = f64::from(m) * 10f64.powi(k);
        let decimals = (-k).max(0) as usize;
        format!("{v:.decimals$}")
    } else if m == 1 {
        power_of_ten(k)
    } else {
        format!("{m}×10{}", superscript(k))
    }
}

/// `n` in superscript digits.
pub(crate) fn superscript(n: i32) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

/// A typographic minus sign, and no negative zero.
fn minus(s: &str) -> String {
    let s = if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        &s[1..]
    } else {
        s
    };
    s.replacen('-', "−", 1)
}

/// A short label for a value (colour-bar ends, legend times).
pub(crate) fn short_number(v: f64) -> String {
    if v == 0.0 {
        return "0".to_string();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{v:.decimals$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        minus(&s)
    } else {
        let e = a.log10().floor() as i32;
        format!(
            "{}×10{}",
            minus(&format!("{:.2}", v / 10f64.powi(e))),
            superscript(e)
        )
    }
}

/// The range `[lo, hi]` of data widened by `frac` of its span each side (on
/// the axis' scale), or by a unit if it is a single value.
pub(crate) fn padded(lo: f64, hi: f64, log: bool, frac: f64) -> (f64, f64) {
    let (a, b) = if log {
        (lo.log10(), hi.log10())
    } else {
        (lo, hi)
    };
    let span = b - a;
    let (a, b) = if span > 1e-12 * a.abs().max(b.abs()).max(1e-300) {
        (a - frac * span, b + frac * span)
    } else if log {
        (a - 0.5, b + 0.5)
    } else {
        let d = if a == 0.0 { 1.0 } else { 0.1 * a.abs() };
        (a - d, b + d)
    };
    if log {
        (10f64.powf(a), 10f64.powf(b))
    } else {
        (a, b)
    }
}

/// The smallest and largest of some values (NaN-free input assumed).
pub(crate) fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((a, b)) => Some((a.min(v), b.max(v))),
    })
}

/// Font helpers.
pub(crate) fn font(th: &Theme, size: f64, color: Color) -> TextStyle<'static> {
    (FONT_FAMILY, th.font(size))
        .into_font()
        .color(&color.solid())
}

/// The size of `text` in backend pixels.
pub(crate) fn text_size<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    style: &TextStyle<'_>,
) -> Result<(i32, i32), Fail> {
    if text.is_empty() {
        return Ok((0, 0));
    }
    let (w, h) = area.estimate_text_size(text, style)?;
    Ok((w as i32, h as i32))
}

/// Where the plotting rectangle lies in an area: margins and label areas,
/// in backend pixels.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Layout {
    pub top: i32,
    pub right: i32,
    pub bottom: i32,
    pub left: i32,
    pub x_area: i32,
    pub y_area: i32,
    /// The plotting rectangle's size.
    pub plot_w: i32,
    pub plot_h: i32,
}

/// The tick length, in output pixels.
const TICK: f64 = 4.5;

/// The layout that fits the tick labels and axis labels of `x` and `y` in
/// `area`.
pub(crate) fn layout<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    x: &Axis,
    y: &Axis,
    x_label: &str,
    y_label: &str,
) -> Result<Layout, Fail> {
    let (w, h) = area.dim_in_pixel();
    let tick_font = font(th, Theme::TICK, INK);
    let tick = th.px(TICK);
    let label_dist = 2 * tick;
    let mut y_tick_w = 0;
    for l in y.labels() {
        y_tick_w = y_tick_w.max(text_size(area, l, &tick_font)?.0);
    }
    let tick_h = th.px(Theme::TICK);
    let label_h = th.px(Theme::LABEL);
    let x_area = label_dist
        + if x.labels().is_empty() { 0 } else { tick_h }
        + if x_label.is_empty() {
            th.px(4.0)
        } else {
            th.px(9.0) + label_h
        };
    let y_area = label_dist
        + y_tick_w
        + if y_label.is_empty() {
            th.px(4.0)
        } else {
            th.px(10.0) + label_h
        };
    // Room for half of the last x tick label past the right end.
    let last_w = match x.labels().last() {
        Some(l) => text_size(area, l, &tick_font)?.0,
        None => 0,
    };
    let top = th.px(12.0);
    let right = th.px(14.0).max(last_w / 2 + th.px(4.0));
    let left = th.px(6.0);
    let bottom = th.px(4.0);
    Ok(Layout {
        top,
        right,
        bottom,
        left,
        x_area,
        y_area,
        plot_w: (w as i32 - left - right - y_area).max(1),
        plot_h: (h as i32 - top - bottom - x_area).max(1),
    })
}

/// The number of labelled ticks to aim for along `pixels` backend pixels.
pub(crate) fn tick_target(pixels: i32, th: &Theme, spacing: f64) -> usize {
    ((f64::from(pixels) / (spacing * th.scale)).round() as usize).clamp(2, 10)
}

/// Widens the linear range that is too short so that a data unit has the
/// same length on both axes of a `plot_w` × `plot_h` rectangle.
pub(crate) fn equalise(
    x: (f64, f64),
    y: (f64, f64),
    plot_w: i32,
    plot_h: i32,
) -> ((f64, f64), (f64, f64)) {
    let ux = (x.1 - x.0) / f64::from(plot_w.max(1));
    let uy = (y.1 - y.0) / f64::from(plot_h.max(1));
    if ux > uy {
        let c = 0.5 * (y.0 + y.1);
        let half = 0.5 * ux * f64::from(plot_h);
        (x, (c - half, c + half))
    } else {
        let c = 0.5 * (x.0 + x.1);
        let half = 0.5 * uy * f64::from(plot_w);
        ((c - half, c + half), y)
    }
}

/// Axes for a chart in `area`: the data ranges (already padded), the scales,
/// equal aspect if asked for, and the layout that fits their labels.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_axes<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    x_range: (f64, f64),
    y_range: (f64, f64),
    (x_log, y_log): (bool, bool),
    equal: bool,
    x_label: &str,
    y_label: &str,
) -> Result<(Axis, Axis, Layout), Fail> {
    let (w, h) = area.dim_in_pixel();
    let (mut xr, mut yr) = (x_range, y_range);
    let guess_w = w as i32 - th.px(90.0);
    let guess_h = h as i32 - th.px(70.0);
    let mut x = Axis::new(xr.0, xr.1, x_log, tick_target(guess_w, th, 90.0));
    let mut y = Axis::new(yr.0, yr.1, y_log, tick_target(guess_h, th, 50.0));
    let mut lay = layout(area, th, &x, &y, x_label, y_label)?;
    let equal = equal && !x_log && !y_log;
    for _ in 0..2 {
        if equal {
            (xr, yr) = equalise(x_range, y_range, lay.plot_w, lay.plot_h);
        }
        x = Axis::new(xr.0, xr.1, x_log, tick_target(lay.plot_w, th, 90.0));
        y = Axis::new(yr.0, yr.1, y_log, tick_target(lay.plot_h, th, 50.0));
        lay = layout(area, th, &x, &y, x_label, y_label)?;
    }
    if equal {
        // The final rectangle decides the ranges; the label areas were sized
        // for ticks of nearly the same ranges.
        (xr, yr) = equalise(x_range, y_range, lay.plot_w, lay.plot_h);
        x = Axis::new(xr.0, xr.1, false, tick_target(lay.plot_w, th, 90.0));
        y = Axis::new(yr.0, yr.1, false, tick_target(lay.plot_h, th, 50.0));
        // One tick step on both axes, the larger, where it leaves each at
        // least three ticks.
        if let (Some(sx), Some(sy)) = (x.step, y.step) {
            let step = if sx.0 >= sy.0 { sx } else { sy };
            let (xs, ys) = (
                Axis::with_step(xr.0, xr.1, step),
                Axis::with_step(yr.0, yr.1, step),
            );
            if xs.major.len() >= 3 && ys.major.len() >= 3 {
                (x, y) = (xs, ys);
            }
        }
    }
    Ok((x, y, lay))
}

/// A panel's linear chart in `area`: axes fitted to the ranges (equal
/// aspect as the panel says), their layout, and the chart built with grid,
/// ticks and labels drawn.
pub(crate) fn linear_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    th: &Theme,
    x_range: (f64, f64),
    y_range: (f64, f64),
    panel: &super::Panel,
) -> Result<(Axis, Axis, Layout, Chart<'a, DB>), Fail> {
    let (x, y, lay) = fit_axes(
        area,
        th,
        x_range,
        y_range,
        (false, false),
        panel.equal_aspect,
        &panel.x_label,
        &panel.y_label,
    )?;
    let mut chart = build(area, &lay, x.clone(), y.clone())?;
    draw_mesh(&mut chart, th, &panel.x_label, &panel.y_label, true)?;
    Ok((x, y, lay, chart))
}

/// The chart of `x` × `y` laid out by `lay` in `area`.
pub(crate) fn build<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    lay: &Layout,
    x: Axis,
    y: Axis,
) -> Result<Chart<'a, DB>, Fail> {
    let chart = ChartBuilder::on(area)
        .margin_top(lay.top)
        .margin_right(lay.right)
        .margin_bottom(lay.bottom)
        .margin_left(lay.left)
        .x_label_area_size(lay.x_area)
        .y_label_area_size(lay.y_area)
        .build_cartesian_2d(x, y)?;
    Ok(chart)
}

/// Grid lines (if `grid`), ticks, tick labels and axis labels.
pub(crate) fn draw_mesh<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    th: &Theme,
    x_label: &str,
    y_label: &str,
    grid: bool,
) -> Result<(), Fail> {
    let tick_font = font(th, Theme::TICK, INK);
    let label_font = font(th, Theme::LABEL, INK);
    let mut mesh = chart.configure_mesh();
    mesh.label_style(tick_font)
        .axis_desc_style(label_font)
        .axis_style(ShapeStyle {
            color: INK.alpha(1.0),
            filled: false,
            stroke_width: th.width(1.0),
        })
        .bold_line_style(ShapeStyle {
            color: GRID.alpha(1.0),
            filled: false,
            stroke_width: th.width(1.0),
        })
        .light_line_style(ShapeStyle {
            color: GRID_MINOR.alpha(1.0),
            filled: false,
            stroke_width: th.width(1.0),
        })
        .set_all_tick_mark_size(th.px(TICK));
    if !x_label.is_empty() {
        mesh.x_desc(x_label);
    }
    if !y_label.is_empty() {
        mesh.y_desc(y_label);
    }
    if !grid {
        mesh.disable_mesh();
    }
    mesh.draw()?;
    Ok(())
}

/// The frame around the plotting rectangle.
pub(crate) fn draw_frame<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    th: &Theme,
) -> Result<(), Fail> {
    let area = chart.plotting_area().strip_coord_spec();
    let (w, h) = area.dim_in_pixel();
    // On the axis lines the mesh draws just outside the rectangle.
    outline(
        &area,
        (-2, -1),
        (w as i32, h as i32),
        stroke(INK, 1.0, th.width(1.0)),
    )
}

/// The outline of a rectangle, drawn as a path (which, unlike plotters'
/// rectangles, has the style's width).
pub(crate) fn outline<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x0, y0): (i32, i32),
    (x1, y1): (i32, i32),
    style: ShapeStyle,
) -> Result<(), Fail> {
    area.draw(&PathElement::new(
        vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)],
        style,
    ))?;
    Ok(())
}

/// A line style.
pub(crate) fn stroke(color: Color, alpha: f64, width: u32) -> ShapeStyle {
    ShapeStyle {
        color: color.alpha(alpha),
        filled: false,
        stroke_width: width,
    }
}

/// A fill style.
pub(crate) fn fill(color: Color, alpha: f64) -> ShapeStyle {
    ShapeStyle {
        color: color.alpha(alpha),
        filled: true,
        stroke_width: 0,
    }
}

/// The parts of a polyline inside the axes' rectangle (clipped on the axes'
/// scales), each a run of at least two points.
pub(crate) fn clip_polyline(x: &Axis, y: &Axis, points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let (x0, x1) = (x.to_scale(x.lo), x.to_scale(x.hi));
    let (y0, y1) = (y.to_scale(y.lo), y.to_scale(y.hi));
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let to = |p: (f64, f64)| (x.to_scale(p.0), y.to_scale(p.1));
    let back = |p: (f64, f64)| (x.unscale(p.0), y.unscale(p.1));
    let flush = |current: &mut Vec<(f64, f64)>, runs: &mut Vec<Vec<(f64, f64)>>| {
        if current.len() >= 2 {
            runs.push(std::mem::take(current));
        } else {
            current.clear();
        }
    };
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        if !(x.admits(a.0) && y.admits(a.1) && x.admits(b.0) && y.admits(b.1)) {
            flush(&mut current, &mut runs);
            continue;
        }
        let (pa, pb) = (to(a), to(b));
        match clip_segment(pa, pb, (x0.min(x1), x0.max(x1)), (y0.min(y1), y0.max(y1))) {
            Some((ca, cb, a_kept, b_kept)) => {
                if current.is_empty() || !a_kept {
                    flush(&mut current, &mut runs);
                    current.push(back(ca));
                }
                current.push(back(cb));
                if !b_kept {
                    flush(&mut current, &mut runs);
                }
            }
            None => flush(&mut current, &mut runs),
        }
    }
    flush(&mut current, &mut runs);
    runs
}

/// A clipped segment: its ends, and whether each is an original end.
type Clipped = ((f64, f64), (f64, f64), bool, bool);

/// Liang–Barsky: the part of segment `a`–`b` inside the rectangle, and
/// whether each end was kept unchanged.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (xmin, xmax): (f64, f64),
    (ymin, ymax): (f64, f64),
) -> Option<Clipped> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (p, q) in [
        (-dx, a.0 - xmin),
        (dx, xmax - a.0),
        (-dy, a.1 - ymin),
        (dy, ymax - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
    Some((at(t0), at(t1), t0 == 0.0, t1 == 1.0))
}

/// How a legend entry is drawn.
#[derive(Clone, Debug)]
pub(crate) enum Glyph {
    /// A line.
    Line {
        color: Color,
        width: f64,
        dashed: bool,
    },
    /// A marker.
    Marker { color: Color, shape: usize },
    /// A line through a marker.
    LineMarker {
        color: Color,
        width: f64,
        shape: usize,
    },
    /// A filled patch with an outline.
    Patch { color: Color },
}

/// A legend entry.
#[derive(Clone, Debug)]
pub(crate) struct Entry {
    pub name: String,
    pub glyph: Glyph,
}

/// A marker of shape `shape` (circle, square, triangle, diamond, cycling)
/// centred at `at`.
pub(crate) fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    at: (i32, i32),
    shape: usize,
    color: Color,
) -> Result<(), Fail> {
    let r = th.scale * 3.6;
    let edge = stroke(Color::rgb(255, 255, 255), 1.0, th.width(0.8));
    let ring = |r: f64, n: usize, phase: f64| -> Vec<(i32, i32)> {
        (0..n)
            .map(|k| {
                let a = phase + std::f64::consts::TAU * k as f64 / n as f64;
                (
                    at.0 + (r * a.cos()).round() as i32,
                    at.1 - (r * a.sin()).round() as i32,
                )
            })
            .collect()
    };
    let pts = match shape % 4 {
        0 => {
            area.draw(&Circle::new(at, r.round() as i32, fill(color, 1.0)))?;
            area.draw(&Circle::new(at, r.round() as i32, edge))?;
            return Ok(());
        }
        1 => ring(r * 1.2, 4, std::f64::consts::FRAC_PI_4),
        2 => ring(r * 1.3, 3, std::f64::consts::FRAC_PI_2),
        _ => ring(r * 1.3, 4, 0.0),
    };
    area.draw(&Polygon::new(pts.clone(), fill(color, 1.0)))?;
    let mut closed = pts;
    closed.push(closed[0]);
    area.draw(&PathElement::new(closed, edge))?;
    Ok(())
}

/// A dashed polyline in backend pixels.
pub(crate) fn dashed<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    points: Vec<(i32, i32)>,
    style: ShapeStyle,
) -> Result<(), Fail> {
    area.draw(&DashedPathElement::new(
        points,
        th.px(6.0),
        th.px(4.0),
        style,
    ))?;
    Ok(())
}

/// Backend pixels of data points, relative to the plotting rectangle.
pub(crate) fn to_pixels<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    points: &[(f64, f64)],
) -> Vec<(i32, i32)> {
    let (bx, by) = chart.plotting_area().get_base_pixel();
    points
        .iter()
        .map(|p| {
            let (px, py) = chart.backend_coord(p);
            (px - bx, py - by)
        })
        .collect()
}

/// Where the legend goes.
fn legend_corner(
    legend: Legend,
    occupied: &[(i32, i32)],
    (w, h): (i32, i32),
    (bw, bh): (i32, i32),
    pad: i32,
) -> (i32, i32) {
    let corners = [
        (w - bw - pad, pad),          // upper right
        (pad, pad),                   // upper left
        (w - bw - pad, h - bh - pad), // lower right
        (pad, h - bh - pad),          // lower left
    ];
    let i = match legend {
        Legend::UpperRight => 0,
        Legend::UpperLeft => 1,
        Legend::LowerRight => 2,
        Legend::LowerLeft => 3,
        Legend::Auto | Legend::Hidden => {
            let mut best = (usize::MAX, 0);
            for (i, &(x0, y0)) in corners.iter().enumerate() {
                let n = occupied
                    .iter()
                    .filter(|&&(x, y)| {
                        x >= x0 - pad && x <= x0 + bw + pad && y >= y0 - pad && y <= y0 + bh + pad
                    })
                    .count();
                if n < best.0 {
                    best = (n, i);
                }
            }
            best.1
        }
    };
    corners[i]
}

/// Samples along polylines (backend pixels), every few pixels, for the
/// choice of the legend's corner.
pub(crate) fn densify(runs: &[Vec<(i32, i32)>], step: f64) -> Vec<(i32, i32)> {
    let mut out = Vec::new();
    for run in runs {
        if let Some(&p) = run.first() {
            out.push(p);
        }
        for w in run.windows(2) {
            let (a, b) = (w[0], w[1]);
            let d = f64::from(b.0 - a.0).hypot(f64::from(b.1 - a.1));
            let n = (d / step).ceil().max(1.0) as i32;
            for k in 1..=n {
                let t = f64::from(k) / f64::from(n);
                out.push((
                    a.0 + (t * f64::from(b.0 - a.0)).round() as i32,
                    a.1 + (t * f64::from(b.1 - a.1)).round() as i32,
                ));
            }
        }
    }
    out
}

/// The legend inside the plotting rectangle, in the corner `legend` names
/// (or the emptiest of `occupied`, backend pixels relative to the
/// rectangle).
pub(crate) fn draw_legend<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    th: &Theme,
    legend: Legend,
    entries: &[Entry],
    occupied: &[(i32, i32)],
) -> Result<(), Fail> {
    let entries: Vec<&Entry> = entries.iter().filter(|e| !e.name.is_empty()).collect();
    if entries.is_empty() || legend == Legend::Hidden {
        return Ok(());
    }
    let area = chart.plotting_area().strip_coord_spec();
    let (w, h) = area.dim_in_pixel();
    let style = font(th, Theme::LEGEND, INK);
    let row = th.px(Theme::LEGEND * 1.55);
    let glyph_w = th.px(26.0);
    let pad = th.px(7.0);
    let gap = th.px(7.0);
    let mut text_w = 0;
    for e in &entries {
        text_w = text_w.max(text_size(&area, &e.name, &style)?.0);
    }
    let bw = pad + glyph_w + gap + text_w + pad;
    let bh = pad + row * entries.len() as i32 + pad - th.px(3.0);
    let (x0, y0) = legend_corner(legend, occupied, (w as i32, h as i32), (bw, bh), th.px(8.0));
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + bw, y0 + bh)],
        fill(Color::rgb(255, 255, 255), 0.88),
    ))?;
    outline(
        &area,
        (x0, y0),
        (x0 + bw, y0 + bh),
        stroke(Color::hex(0xBBBBBB), 1.0, th.width(1.0)),
    )?;
    for (k, e) in entries.iter().enumerate() {
        let cy = y0 + pad + row * k as i32 + (row - th.px(3.0)) / 2;
        let gx0 = x0 + pad;
        let gx1 = gx0 + glyph_w;
        match e.glyph {
            Glyph::Line {
                color,
                width,
                dashed: d,
            } => {
                let s = stroke(color, 1.0, th.width(width));
                if d {
                    dashed(&area, th, vec![(gx0, cy), (gx1, cy)], s)?;
                } else {
                    area.draw(&PathElement::new(vec![(gx0, cy), (gx1, cy)], s))?;
                }
            }
            Glyph::Marker { color, shape } => {
                draw_marker(&area, th, ((gx0 + gx1) / 2, cy), shape, color)?;
            }
            Glyph::LineMarker {
                color,
                width,
                shape,
            } => {
                area.draw(&PathElement::new(
                    vec![(gx0, cy), (gx1, cy)],
                    stroke(color, 1.0, th.width(width)),
                ))?;
                draw_marker(&area, th, ((gx0 + gx1) / 2, cy), shape, color)?;
            }
            Glyph::Patch { color } => {
                let r = th.px(5.0);
                let rect = [(gx0 + th.px(4.0), cy - r), (gx1 - th.px(4.0), cy + r)];
                area.draw(&Rectangle::new(rect, fill(color, 0.35)))?;
                outline(&area, rect[0], rect[1], stroke(color, 1.0, th.width(1.2)))?;
            }
        }
        area.draw(&Text::new(
            e.name.clone(),
            (gx1 + gap, cy),
            style.pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
    }
    Ok(())
}

/// Draws `text` with the given anchor.
pub(crate) fn draw_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    at: (i32, i32),
    style: &TextStyle<'_>,
    anchor: (HPos, VPos),
) -> Result<(), Fail> {
    if text.is_empty() {
        return Ok(());
    }
    area.draw(&Text::new(
        text.to_string(),
        at,
        style.pos(Pos::new(anchor.0, anchor.1)),
    ))?;
    Ok(())
}

/// White, for backgrounds.
pub(crate) const BACKGROUND: plotters::style::RGBColor = WHITE;
