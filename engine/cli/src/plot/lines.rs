//! Line plots: named series, log scales, reference lines.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::{Circle, PathElement};
use plotters::prelude::DrawingBackend;

use super::axes::{self, Entry, Glyph};
use super::style::{palette, Color, Theme, REFERENCE};
use super::{Fail, Panel};

/// A line plot: several named series and reference lines.
#[derive(Clone, Debug, Default)]
pub struct LinePlot {
    /// The series, drawn in order (later on top).
    pub series: Vec<Series>,
    /// The axes' scales.
    pub scale: Scale,
    /// Reference lines (a fitted slope, a threshold), dashed, in the legend.
    pub references: Vec<Reference>,
}

impl LinePlot {
    /// An empty plot on linear axes.
    pub fn new() -> LinePlot {
        LinePlot::default()
    }

    /// With `series` added.
    pub fn series(mut self, series: Series) -> LinePlot {
        self.series.push(series);
        self
    }

    /// On these scales.
    pub fn scale(mut self, scale: Scale) -> LinePlot {
        self.scale = scale;
        self
    }

    /// With a reference line added.
    pub fn reference(mut self, reference: Reference) -> LinePlot {
        self.references.push(reference);
        self
    }
}

/// The scales of a line plot's axes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Scale {
    /// Both linear.
    #[default]
    Linear,
    /// Logarithmic x, linear y.
    LogX,
    /// Linear x, logarithmic y.
    LogY,
    /// Both logarithmic.
    LogLog,
}

impl Scale {
    /// Whether (x, y) are logarithmic.
    pub fn logs(self) -> (bool, bool) {
        match self {
            Scale::Linear => (false, false),
            Scale::LogX => (true, false),
            Scale::LogY => (false, true),
            Scale::LogLog => (true, true),
        }
    }
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SeriesStyle {
    /// A solid line.
    #[default]
    Line,
    /// A dashed line.
    Dashed,
    /// Markers only.
    Markers,
    /// A line with markers at the points.
    LineMarkers,
}

/// A named series of points.
///
/// Points with a non-finite coordinate (or a non-positive one on a log axis)
/// are skipped, and the line is broken there.
#[derive(Clone, Debug)]
pub struct Series {
    /// The legend's name (empty: not in the legend).
    pub name: String,
    /// The points, in order.
    pub points: Vec<(f64, f64)>,
    /// How the series is drawn.
    pub style: SeriesStyle,
    /// Its colour (`None`: the next colour of the palette).
    pub color: Option<Color>,
}

impl Series {
    /// A solid line through `points`.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            style: SeriesStyle::Line,
            color: None,
        }
    }

    /// Markers at `points`.
    pub fn markers(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            style: SeriesStyle::Markers,
            ..Series::line(name, points)
        }
    }

    /// In this style.
    pub fn style(mut self, style: SeriesStyle) -> Series {
        self.style = style;
        self
    }

    /// In this colour.
    pub fn color(mut self, color: Color) -> Series {
        self.color = Some(color);
        self
    }
}

/// A reference line: dashed, grey, labelled in the legend.
#[derive(Clone, Debug)]
pub struct Reference {
    /// The legend's label (say `"slope 2 (fit)"`).
    pub label: String,
    /// The line.
    pub kind: ReferenceKind,
}

/// The lines a [`Reference`] can be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReferenceKind {
    /// `y = coefficient · x^exponent` (straight on log–log axes).
    PowerLaw {
        /// The prefactor.
        coefficient: f64,
        /// The exponent (the slope on log–log axes).
        exponent: f64,
    },
    /// `y = slope · x + intercept`.
    Affine {
        /// The slope.
        slope: f64,
        /// The value at `x = 0`.
        intercept: f64,
    },
    /// `y = value`.
    Horizontal(f64),
    /// `x = value`.
    Vertical(f64),
}

impl Reference {
    /// `y = coefficient · x^exponent`.
    pub fn power_law(label: impl Into<String>, coefficient: f64, exponent: f64) -> Reference {
        Reference {
            label: label.into(),
            kind: ReferenceKind::PowerLaw {
                coefficient,
                exponent,
            },
        }
    }

    /// `y = slope · x + intercept`.
    pub fn affine(label: impl Into<String>, slope: f64, intercept: f64) -> Reference {
        Reference {
            label: label.into(),
            kind: ReferenceKind::Affine { slope, intercept },
        }
    }

    /// `y = value`.
    pub fn horizontal(label: impl Into<String>, value: f64) -> Reference {
        Reference {
            label: label.into(),
            kind: ReferenceKind::Horizontal(value),
        }
    }

    /// `x = value`.
    pub fn vertical(label: impl Into<String>, value: f64) -> Reference {
        Reference {
            label: label.into(),
            kind: ReferenceKind::Vertical(value),
        }
    }

    fn parameters(&self) -> Vec<f64> {
        match self.kind {
            ReferenceKind::PowerLaw {
                coefficient,
                exponent,
            } => vec![coefficient, exponent],
            ReferenceKind::Affine { slope, intercept } => vec![slope, intercept],
            ReferenceKind::Horizontal(v) | ReferenceKind::Vertical(v) => vec![v],
        }
    }
}

/// The runs of drawable points of a series on axes of these scales.
fn runs(points: &[(f64, f64)], (xl, yl): (bool, bool)) -> Vec<Vec<(f64, f64)>> {
    let ok = |v: f64, log: bool| v.is_finite() && (!log || v > 0.0);
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for &p in points {
        if ok(p.0, xl) && ok(p.1, yl) {
            cur.push(p);
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Checks the plot's data.
pub(crate) fn check(plot: &LinePlot) -> Result<(), String> {
    let logs = plot.scale.logs();
    for r in &plot.references {
        if r.parameters().iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "reference line `{}` has a non-finite parameter",
                r.label
            ));
        }
    }
    let drawable = plot
        .series
        .iter()
        .any(|s| !runs(&s.points, logs).is_empty());
    if !drawable {
        return Err(if plot.series.is_empty() {
            "line plot without series".to_string()
        } else if logs.0 || logs.1 {
            "no series has a finite point (positive on the log axes)".to_string()
        } else {
            "no series has a finite point".to_string()
        });
    }
    Ok(())
}

/// Draws the plot in `area`.
pub(crate) fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    panel: &Panel,
    plot: &LinePlot,
) -> Result<(), Fail> {
    let logs = plot.scale.logs();
    let all_runs: Vec<Vec<Vec<(f64, f64)>>> =
        plot.series.iter().map(|s| runs(&s.points, logs)).collect();
    let pts = || all_runs.iter().flatten().flatten();
    let mut xe = axes::extent(pts().map(|p| p.0)).ok_or_else(|| Fail::Data("no data".into()))?;
    let mut ye = axes::extent(pts().map(|p| p.1)).ok_or_else(|| Fail::Data("no data".into()))?;
    for r in &plot.references {
        match r.kind {
            ReferenceKind::Horizontal(v) if !logs.1 || v > 0.0 => ye = (ye.0.min(v), ye.1.max(v)),
            ReferenceKind::Vertical(v) if !logs.0 || v > 0.0 => xe = (xe.0.min(v), xe.1.max(v)),
            _ => {}
        }
    }
    let xr = panel
        .x_range
        .unwrap_or_else(|| axes::padded(xe.0, xe.1, logs.0, 0.04));
    let yr = panel
        .y_range
        .unwrap_or_else(|| axes::padded(ye.0, ye.1, logs.1, 0.06));
    let (x, y, lay) = axes::fit_axes(
        area,
        th,
        xr,
        yr,
        logs,
        panel.equal_aspect,
        &panel.x_label,
        &panel.y_label,
    )?;
    let mut chart = axes::build(area, &lay, x.clone(), y.clone())?;
    axes::draw_mesh(&mut chart, th, &panel.x_label, &panel.y_label, true)?;
    let plot_area = chart.plotting_area().strip_coord_spec();

    let mut entries = Vec::new();
    let mut occupied = Vec::new();

    // Reference lines under the data.
    for r in &plot.references {
        let samples = reference_points(r.kind, &x, &y);
        for run in axes::clip_polyline(&x, &y, &samples) {
            let px = axes::to_pixels(&chart, &run);
            occupied.extend(axes::densify(std::slice::from_ref(&px), th.scale * 6.0));
            axes::dashed(
                &plot_area,
                th,
                px,
                axes::stroke(REFERENCE, 1.0, th.width(1.4)),
            )?;
        }
        entries.push(Entry {
            name: r.label.clone(),
            glyph: Glyph::Line {
                color: REFERENCE,
                width: 1.4,
                dashed: true,
            },
        });
    }

    for (k, (s, runs)) in plot.series.iter().zip(&all_runs).enumerate() {
        let color = s.color.unwrap_or_else(|| palette(k));
        let width = 1.8;
        let line = matches!(
            s.style,
            SeriesStyle::Line | SeriesStyle::Dashed | SeriesStyle::LineMarkers
        );
        let marks = matches!(s.style, SeriesStyle::Markers | SeriesStyle::LineMarkers);
        for run in runs {
            if line && !marks && run.len() == 1 {
                // A lone point of a line is drawn as a dot.
                let p = run[0];
                if in_range(&x, p.0) && in_range(&y, p.1) {
                    let px = axes::to_pixels(&chart, &[p])[0];
                    occupied.push(px);
                    plot_area.draw(&Circle::new(px, th.px(2.2), axes::fill(color, 1.0)))?;
                }
            }
            if line {
                for part in axes::clip_polyline(&x, &y, run) {
                    let px = axes::to_pixels(&chart, &part);
                    occupied.extend(axes::densify(std::slice::from_ref(&px), th.scale * 6.0));
                    let style = axes::stroke(color, 1.0, th.width(width));
                    if s.style == SeriesStyle::Dashed {
                        axes::dashed(&plot_area, th, px, style)?;
                    } else {
                        plot_area.draw(&PathElement::new(px, style))?;
                    }
                }
            }
            if marks {
                let inside: Vec<(f64, f64)> = run
                    .iter()
                    .copied()
                    .filter(|p| in_range(&x, p.0) && in_range(&y, p.1))
                    .collect();
                for p in axes::to_pixels(&chart, &inside) {
                    occupied.push(p);
                    axes::draw_marker(&plot_area, th, p, k, color)?;
                }
            }
        }
        let glyph = match s.style {
            SeriesStyle::Line => Glyph::Line {
                color,
                width,
                dashed: false,
            },
            SeriesStyle::Dashed => Glyph::Line {
                color,
                width,
                dashed: true,
            },
            SeriesStyle::Markers => Glyph::Marker { color, shape: k },
            SeriesStyle::LineMarkers => Glyph::LineMarker {
                color,
                width,
                shape: k,
            },
        };
        entries.push(Entry {
            name: s.name.clone(),
            glyph,
        });
    }
    axes::draw_frame(&chart, th)?;
    axes::draw_legend(&chart, th, panel.legend, &entries, &occupied)?;
    Ok(())
}

fn in_range(a: &axes::Axis, v: f64) -> bool {
    let (lo, hi) = (a.lo.min(a.hi), a.lo.max(a.hi));
    v >= lo && v <= hi
}

/// Points along a reference line across the axes' rectangle.
fn reference_points(kind: ReferenceKind, x: &axes::Axis, y: &axes::Axis) -> Vec<(f64, f64)> {
    let n = 256;
    let xs: Vec<f64> = (0..=n)
        .map(|k| {
            let (a, b) = (x.to_scale(x.lo), x.to_scale(x.hi));
            x.unscale(a + (b - a) * k as f64 / n as f64)
        })
        .collect();
    match kind {
        ReferenceKind::PowerLaw {
            coefficient,
            exponent,
        } => xs
            .iter()
            .map(|&v| (v, coefficient * v.powf(exponent)))
            .collect(),
        ReferenceKind::Affine { slope, intercept } => {
            xs.iter().map(|&v| (v, slope * v + intercept)).collect()
        }
        ReferenceKind::Horizontal(c) => vec![(x.lo, c), (x.hi, c)],
        ReferenceKind::Vertical(c) => vec![(c, y.lo), (c, y.hi)],
    }
}
