//! Tests of the plotting layer: every kind writes both files, the SVG has
//! the text, the PNG has the size and visible text, bad data is reported,
//! output is deterministic. `render_examples` (ignored) writes one figure of
//! each kind to /tmp/routh-plot-examples/ for looking at.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use super::*;

/// A fresh directory under the system's temporary directory.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("routh-plot-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
        .collect()
}

pub(super) fn line_example() -> Figure {
    let hs: Vec<f64> = (1..=8).map(|k| 0.5f64.powi(k)).collect();
    let euler: Vec<(f64, f64)> = hs.iter().map(|&h| (h, 0.8 * h * (1.0 + 0.1 * h))).collect();
    let rk4: Vec<(f64, f64)> = hs
        .iter()
        .map(|&h| (h, 0.05 * h.powi(4) * (1.0 + 0.3 * h)))
        .collect();
    let plot = LinePlot::new()
        .scale(Scale::LogLog)
        .series(Series::markers("explicit Euler", euler).style(SeriesStyle::LineMarkers))
        .series(Series::markers("Runge–Kutta 4", rk4).style(SeriesStyle::LineMarkers))
        .reference(Reference::power_law("slope 1", 0.8, 1.0))
        .reference(Reference::power_law("slope 4 (fit)", 0.05, 4.0));
    let t = linspace(0.0, 10.0, 400);
    let energy = LinePlot::new()
        .series(Series::line(
            "damped",
            t.iter()
                .map(|&t| (t, (-0.3 * t).exp() * (1.0 + 0.2 * (3.0 * t).cos())))
                .collect(),
        ))
        .series(
            Series::line(
                "constrained",
                t.iter()
                    .map(|&t| (t, 1.0 - 0.02 * t + 0.05 * (2.0 * t).sin()))
                    .collect(),
            )
            .style(SeriesStyle::Dashed),
        )
        .reference(Reference::horizontal("initial energy", 1.0));
    Figure::grid(
        2,
        vec![
            Panel::new(plot)
                .title("Convergence")
                .labels("step h [s]", "error at t = 1 s [m]"),
            Panel::new(energy)
                .title("Energy")
                .labels("time t [s]", "energy E [J]"),
        ],
    )
    .title("Line plots")
}

fn gait(r: f64) -> Vec<(f64, f64)> {
    (0..120)
        .map(|k| {
            let s = 2.0 * PI * k as f64 / 120.0;
            (r * s.cos(), r * s.sin())
        })
        .collect()
}

pub(super) fn heatmap_example() -> Figure {
    let a = linspace(-PI / 2.0, PI / 2.0, 61);
    let map = HeatMap::sample(a.clone(), a.clone(), |x, y| {
        (x.cos() * y.cos()) * (x - y).sin() * 1.4
    })
    .value_label("constraint curvature [1/rad²]")
    .curve(
        Curve::new("gait, amplitude 1 rad", gait(1.0))
            .closed()
            .arrow(),
    )
    .curve(
        Curve::new("gait, amplitude 0.5 rad", gait(0.5))
            .closed()
            .arrow(),
    );
    Figure::new(
        Panel::new(map)
            .title("Curvature of the connection in shape space")
            .labels("shape α₁ [rad]", "shape α₂ [rad]")
            .equal_aspect(true),
    )
    .size(760, 620)
}

pub(super) fn quiver_example() -> Figure {
    let a = linspace(-1.4, 1.4, 15);
    let q = Quiver::sample(&a, &a, |x, y| (-y - 0.3 * x, x - 0.3 * y + 0.2 * x * x))
        .color_by_magnitude("body velocity |ξ| [m/s per rad/s]")
        .curve(Curve::new("gait", gait(1.0)).closed().arrow());
    Figure::new(
        Panel::new(q)
            .title("Local connection, x component")
            .labels("shape α₁ [rad]", "shape α₂ [rad]"),
    )
    .size(760, 620)
}

/// A three-link snake at time `t`: links as slim polygons, joints as
/// markers, a head ellipse.
fn snake(t: f64, speed: f64, amplitude: f64) -> (Vec<Shape>, (f64, f64)) {
    let x0 = speed * t;
    let phase = 2.0 * t;
    let angles = [
        amplitude * phase.sin(),
        amplitude * (phase - 1.2).sin(),
        amplitude * (phase - 2.4).sin(),
    ];
    let mut shapes = Vec::new();
    let mut p = (x0, 0.05 * phase.cos());
    let len = 0.3;
    let half_w = 0.025;
    for a in angles {
        let q = (p.0 + len * a.cos(), p.1 + len * a.sin());
        let n = (-a.sin() * half_w, a.cos() * half_w);
        shapes.push(Shape::Polygon(vec![
            (p.0 + n.0, p.1 + n.1),
            (q.0 + n.0, q.1 + n.1),
            (q.0 - n.0, q.1 - n.1),
            (p.0 - n.0, p.1 - n.1),
        ]));
        shapes.push(Shape::Marker(p));
        p = q;
    }
    shapes.push(Shape::Ellipse {
        centre: p,
        semi_axes: (0.05, 0.035),
        angle: angles[2],
    });
    let centre = (x0 + 0.45, 0.05 * phase.cos());
    (shapes, centre)
}

fn snake_lapse(speed: f64, amplitude: f64, ramp: Ramp) -> TimeLapse {
    let frames: Vec<Frame> = (0..7)
        .map(|k| {
            let t = k as f64 * 0.8;
            Frame::new(t, snake(t, speed, amplitude).0)
        })
        .collect();
    let path: Vec<(f64, f64)> = linspace(0.0, 4.8, 200)
        .iter()
        .map(|&t| snake(t, speed, amplitude).1)
        .collect();
    TimeLapse::new(frames)
        .trajectory("centre of mass", path)
        .ramp(ramp)
}

pub(super) fn timelapse_example() -> Figure {
    Figure::grid(
        1,
        vec![
            Panel::new(snake_lapse(0.25, 0.7, Ramp::Blues))
                .title("Damped")
                .labels("x [m]", "y [m]"),
            Panel::new(snake_lapse(0.4, 0.7, Ramp::Oranges))
                .title("Constrained")
                .labels("x [m]", "y [m]"),
        ],
    )
    .size(900, 700)
    .title("Three-link snake, time lapse")
}

pub(super) fn panels_example() -> Figure {
    let line = line_example().panels.remove(0);
    let heat = heatmap_example().panels.remove(0).title("Curvature");
    let quiver = quiver_example().panels.remove(0).title("Connection");
    let lapse = Panel::new(snake_lapse(0.4, 0.7, Ramp::Greens))
        .title("Time lapse")
        .labels("x [m]", "y [m]");
    Figure::grid(2, vec![line, heat, quiver, lapse]).title("Four kinds of panel")
}

fn svg_text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

/// The contents of the SVG's `<text>` elements.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let start = t.find('>')? + 1;
            let end = t.find("</text>")?;
            Some(t[start..end].trim().to_string())
        })
        .collect()
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&b[12..16], b"IHDR");
    let be = |s: &[u8]| u32::from_be_bytes([s[0], s[1], s[2], s[3]]);
    (be(&b[16..20]), be(&b[20..24]))
}

/// Saves `fig` under a fresh directory; checks both files and the SVG's text.
fn check_kind(name: &str, fig: &Figure, texts: &[&str]) -> String {
    let dir = temp_dir(name);
    let written = fig.save(&dir.join("sub").join(name)).unwrap();
    let (png, svg) = (&written[0], &written[1]);
    assert_eq!(png.extension().unwrap(), "png");
    assert_eq!(svg.extension().unwrap(), "svg");
    assert!(std::fs::metadata(png).unwrap().len() > 1000);
    assert_eq!(png_size(png), (fig.width, fig.height));
    let text = svg_text(svg);
    assert!(text.starts_with("<svg"), "{}", &text[..60]);
    let found = svg_texts(&text);
    assert!(text.contains(&format!(
        "width=\"{}\" height=\"{}\"",
        fig.width, fig.height
    )));
    for t in texts {
        assert!(
            found.iter().any(|f| f == t),
            "no text `{t}` in {name}.svg: {found:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    text
}

#[test]
fn line_plot_writes_both_files_with_text() {
    let svg = check_kind(
        "lines",
        &line_example(),
        &[
            "Line plots",
            "Convergence",
            "step h [s]",
            "error at t = 1 s [m]",
            "explicit Euler",
            "Runge–Kutta 4",
            "slope 4 (fit)",
            "time t [s]",
            "constrained",
            "10⁻²",
        ],
    );
    assert!(svg.contains("rotate(270"), "y label not rotated");
}

#[test]
fn heat_map_writes_both_files_with_text() {
    check_kind(
        "heat",
        &heatmap_example(),
        &[
            "Curvature of the connection in shape space",
            "shape α₁ [rad]",
            "shape α₂ [rad]",
            "constraint curvature [1/rad²]",
            "gait, amplitude 1 rad",
        ],
    );
}

#[test]
fn quiver_writes_both_files_with_text() {
    check_kind(
        "quiver",
        &quiver_example(),
        &[
            "Local connection, x component",
            "shape α₁ [rad]",
            "body velocity |ξ| [m/s per rad/s]",
            "gait",
        ],
    );
}

#[test]
fn time_lapse_writes_both_files_with_text() {
    check_kind(
        "lapse",
        &timelapse_example(),
        &[
            "Three-link snake, time lapse",
            "Damped",
            "Constrained",
            "x [m]",
            "y [m]",
            "time t [s]",
            "centre of mass",
            "body at t = 0 s",
            "body at t = 4.8 s",
        ],
    );
}

#[test]
fn panels_write_both_files_with_text() {
    check_kind(
        "panels",
        &panels_example(),
        &[
            "Four kinds of panel",
            "Convergence",
            "Curvature",
            "Connection",
            "Time lapse",
        ],
    );
}

#[test]
fn svg_is_deterministic() {
    for fig in [line_example(), heatmap_example(), timelapse_example()] {
        assert_eq!(fig.to_svg().unwrap(), fig.to_svg().unwrap());
    }
    let dir = temp_dir("determinism");
    let fig = quiver_example();
    fig.save(&dir.join("a")).unwrap();
    fig.save(&dir.join("b")).unwrap();
    let read = |n: &str| std::fs::read(dir.join(n)).unwrap();
    assert_eq!(read("a.svg"), read("b.svg"));
    assert_eq!(read("a.png"), read("b.png"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn png_has_visible_text() {
    // A title alone on white: the PNG must have dark pixels where it is.
    let fig = Figure::new(Panel::new(
        LinePlot::new().series(Series::line("s", vec![(0.0, 0.0), (1.0, 1.0)])),
    ))
    .title("TITLE TEXT");
    let pixels = fig.png_pixels().unwrap();
    let w = fig.width as usize;
    // The title's band: the top 40 rows, the middle third.
    let mut dark = 0;
    for y in 0..40 {
        for x in w / 3..2 * w / 3 {
            let p = &pixels[(y * w + x) * 3..][..3];
            if p.iter().all(|&c| c < 100) {
                dark += 1;
            }
        }
    }
    assert!(dark > 100, "only {dark} dark pixels in the title band");
}

#[test]
fn non_finite_points_are_skipped() {
    let pts = vec![
        (0.0, 1.0),
        (1.0, f64::NAN),
        (2.0, 3.0),
        (f64::INFINITY, 1.0),
        (3.0, 2.0),
    ];
    let fig = Figure::new(Panel::new(
        LinePlot::new().series(Series::line("gappy", pts)),
    ));
    assert!(svg_texts(&fig.to_svg().unwrap()).contains(&"gappy".to_string()));
    // On a log axis non-positive values are skipped too.
    let fig = Figure::new(Panel::new(LinePlot::new().scale(Scale::LogY).series(
        Series::markers(
            "m",
            vec![(0.0, -1.0), (1.0, 0.0), (2.0, 10.0), (3.0, 100.0)],
        ),
    )));
    fig.to_svg().unwrap();
    // Heat maps draw non-finite cells as no data.
    let mut h = heatmap_example();
    if let Content::HeatMap(m) = &mut h.panels[0].content {
        m.values[3][4] = f64::NAN;
        m.values[10][1] = f64::NEG_INFINITY;
    }
    h.to_svg().unwrap();
}

#[test]
fn bad_data_is_a_clear_error() {
    let dir = temp_dir("bad");
    let stem = dir.join("bad");
    let all_nan = Figure::new(
        Panel::new(
            LinePlot::new().series(Series::line("x", vec![(f64::NAN, 1.0), (1.0, f64::NAN)])),
        )
        .title("Broken"),
    );
    let e = all_nan.save(&stem).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, PlotError::Data { .. }), "{msg}");
    assert!(
        msg.contains("bad.svg") && msg.contains("panel 1 (Broken)") && msg.contains("finite"),
        "{msg}"
    );
    assert!(!dir.exists(), "nothing is written for bad data");

    let empty = Figure::new(Panel::new(LinePlot::new()));
    assert!(empty
        .save(&stem)
        .unwrap_err()
        .to_string()
        .contains("without series"));

    let ragged = Figure::new(Panel::new(HeatMap::new(
        vec![0.0, 1.0],
        vec![0.0, 1.0, 2.0],
        vec![vec![0.0; 3], vec![0.0; 2]],
    )));
    let msg = ragged.save(&stem).unwrap_err().to_string();
    assert!(msg.contains("values[1] has 2 values for 3 ys"), "{msg}");

    let unsorted = Figure::new(Panel::new(HeatMap::new(
        vec![1.0, 0.0],
        vec![0.0, 1.0],
        vec![vec![0.0; 2]; 2],
    )));
    assert!(unsorted
        .save(&stem)
        .unwrap_err()
        .to_string()
        .contains("strictly increasing"));

    let all_nan_field = Figure::new(Panel::new(HeatMap::new(
        vec![0.0, 1.0],
        vec![0.0, 1.0],
        vec![vec![f64::NAN; 2]; 2],
    )));
    assert!(all_nan_field
        .save(&stem)
        .unwrap_err()
        .to_string()
        .contains("no finite value"));

    let mismatched = Figure::new(Panel::new(Quiver::new(vec![(0.0, 0.0)], vec![])));
    assert!(mismatched
        .save(&stem)
        .unwrap_err()
        .to_string()
        .contains("1 points but 0 vectors"));

    let lapse = Figure::new(Panel::new(TimeLapse::new(vec![Frame::new(
        0.0,
        vec![Shape::Circle {
            centre: (f64::NAN, 0.0),
            radius: 1.0,
        }],
    )])));
    assert!(lapse
        .save(&stem)
        .unwrap_err()
        .to_string()
        .contains("no shape with finite"));

    let bad_ref = Figure::new(Panel::new(
        LinePlot::new()
            .series(Series::line("s", vec![(1.0, 1.0), (2.0, 2.0)]))
            .reference(Reference::power_law("fit", f64::NAN, 2.0)),
    ));
    assert!(bad_ref
        .save(&stem)
        .unwrap_err()
        .to_string()
        .contains("non-finite parameter"));

    let tiny = line_example().size(10, 10);
    assert!(tiny
        .save(&stem)
        .unwrap_err()
        .to_string()
        .contains("figure size"));
    assert!(!dir.exists());
}

#[test]
fn unwritable_path_is_reported_with_the_path() {
    let dir = temp_dir("unwritable");
    std::fs::create_dir_all(&dir).unwrap();
    let blocker = dir.join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let e = line_example().save(&blocker.join("fig")).unwrap_err();
    assert!(matches!(e, PlotError::CreateDir { .. }), "{e}");
    assert!(e.to_string().contains("file"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stem_extension_is_replaced() {
    let dir = temp_dir("stem");
    let written = Figure::new(Panel::new(
        LinePlot::new().series(Series::line("s", vec![(0.0, 0.0), (1.0, 1.0)])),
    ))
    .save(&dir.join("fig.3.png"))
    .unwrap();
    assert_eq!(written, vec![dir.join("fig.3.png"), dir.join("fig.3.svg")]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ticks_are_round_and_consistent() {
    let (t, l) = axes::linear_ticks(-0.13, 1.07, 6);
    assert_eq!(l, vec!["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"], "{t:?}");
    let (_, l) = axes::linear_ticks(-3.3, 3.3, 7);
    assert_eq!(l, vec!["−3", "−2", "−1", "0", "1", "2", "3"]);
    let (maj, _, l) = axes::log_ticks(1e-6, 2.0);
    assert_eq!(maj.len(), l.len());
    assert!(l.contains(&"10⁻⁴".to_string()), "{l:?}");
    let (_, _, l) = axes::log_ticks(0.3, 4.0);
    assert_eq!(l, vec!["0.5", "1", "2"]);
}

#[test]
fn heat_map_colors_are_centred_on_zero_for_signed_fields() {
    let h = HeatMap::new(
        vec![0.0, 1.0],
        vec![0.0, 1.0],
        vec![vec![-1.0, 0.5], vec![0.2, 0.3]],
    );
    assert_eq!(heatmap::color_at(&h, 0.0), ColorMap::CoolWarm.sample(0.5));
    let h = HeatMap::new(
        vec![0.0, 1.0],
        vec![0.0, 1.0],
        vec![vec![1.0, 2.0], vec![3.0, 4.0]],
    );
    assert_eq!(heatmap::color_at(&h, 1.0), ColorMap::Viridis.sample(0.0));
}

/// Writes one figure of each kind to /tmp/routh-plot-examples/ (or
/// `$ROUTH_PLOT_EXAMPLES`): `cargo test -p routh-engine --lib
/// plot::tests::render_examples -- --ignored`.
#[test]
#[ignore]
fn render_examples() {
    let dir = std::env::var_os("ROUTH_PLOT_EXAMPLES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/tmp/routh-plot-examples"));
    for (name, fig) in [
        ("lines", line_example()),
        ("heatmap", heatmap_example()),
        ("quiver", quiver_example()),
        ("timelapse", timelapse_example()),
        ("panels", panels_example()),
    ] {
        for p in fig.save(&dir.join(name)).unwrap() {
            println!("{}", p.display());
        }
    }
}

#[test]
fn degenerate_data_still_draws() {
    let line = |pts: Vec<(f64, f64)>, scale: Scale| {
        Panel::new(LinePlot::new().scale(scale).series(Series::line("s", pts)))
            .labels("x [m]", "y [m]")
    };
    let panels = vec![
        line(vec![(1.0, 2.0)], Scale::Linear),
        line(vec![(0.0, 5.0), (1.0, 5.0), (2.0, 5.0)], Scale::Linear),
        line(vec![(1e-7, 3e8), (2e-7, 4e8), (3e-7, 1e9)], Scale::Linear),
        line(vec![(1.0, 0.3), (2.0, 0.5)], Scale::LogLog),
        line(vec![(3.0, 7.0)], Scale::LogY),
        line(
            (0..5000)
                .map(|k| (k as f64, (k as f64 * 0.01).sin()))
                .collect(),
            Scale::Linear,
        )
        .x_range(100.0, 200.0)
        .y_range(-0.5, 0.5),
        Panel::new(HeatMap::new(
            vec![0.0, 1.0],
            vec![0.0, 1.0],
            vec![vec![2.0; 2]; 2],
        )),
        Panel::new(HeatMap::new(
            vec![0.0, 1.0, 2.0],
            vec![0.0, 1.0],
            vec![vec![-1.0, 1.0], vec![f64::NAN, 0.0], vec![0.0, 0.0]],
        ))
        .equal_aspect(true),
        Panel::new(Quiver::new(vec![(0.0, 0.0)], vec![(1.0, 0.0)])),
        Panel::new(
            Quiver::new(vec![(0.0, 0.0), (1.0, 0.0)], vec![(0.0, 0.0); 2]).color_by_magnitude("m"),
        ),
        Panel::new(TimeLapse::new(vec![Frame::new(
            1.0,
            vec![
                Shape::Segment((0.0, 0.0), (1.0, 0.0)),
                Shape::Marker((0.5, 0.0)),
            ],
        )])),
        Panel::new(TimeLapse::new(Vec::new()).trajectory(
            "path",
            vec![(0.0, 0.0), (1.0, 1.0), (f64::NAN, 0.0), (2.0, 0.0)],
        )),
    ];
    let fig = Figure::grid(4, panels).title("Degenerate");
    fig.to_svg().unwrap();
    fig.png_pixels().unwrap();
}
