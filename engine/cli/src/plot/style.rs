//! Colours, colour maps, colour ramps, the embedded font and the sizes of
//! every element of a figure.

use std::sync::OnceLock;

use plotters::style::{FontFamily, FontStyle, RGBAColor, RGBColor};

/// An opaque sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Color {
    /// Red, 0–255.
    pub r: u8,
    /// Green, 0–255.
    pub g: u8,
    /// Blue, 0–255.
    pub b: u8,
}

impl Color {
    /// The colour with these sRGB components.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Color {
        Color { r, g, b }
    }

    /// The colour written `0xRRGGBB`.
    pub const fn hex(rgb: u32) -> Color {
        Color::rgb((rgb >> 16) as u8, (rgb >> 8) as u8, rgb as u8)
    }

    /// The colour a fraction `t` (0 to 1) of the way from `self` to `other`,
    /// interpolated in sRGB.
    pub fn mix(self, other: Color, t: f64) -> Color {
        let t = t.clamp(0.0, 1.0);
        let f = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * t).round() as u8;
        Color::rgb(f(self.r, other.r), f(self.g, other.g), f(self.b, other.b))
    }

    pub(crate) fn solid(self) -> RGBColor {
        RGBColor(self.r, self.g, self.b)
    }

    pub(crate) fn alpha(self, alpha: f64) -> RGBAColor {
        RGBAColor(self.r, self.g, self.b, alpha)
    }
}

/// The qualitative palette series and curves cycle through: the Okabe–Ito
/// colours (distinguishable with the common colour-vision deficiencies),
/// without its yellow, which is unreadable on white.
pub const PALETTE: [Color; 7] = [
    Color::hex(0x0072B2), // blue
    Color::hex(0xD55E00), // vermillion
    Color::hex(0x009E73), // bluish green
    Color::hex(0xCC79A7), // reddish purple
    Color::hex(0xE69F00), // orange
    Color::hex(0x56B4E9), // sky blue
    Color::hex(0x000000), // black
];

/// The `i`th colour of [`PALETTE`], cycling.
pub fn palette(i: usize) -> Color {
    PALETTE[i % PALETTE.len()]
}

/// Ink: text, axes and frames.
pub(crate) const INK: Color = Color::hex(0x262626);
/// Grid lines at major ticks.
pub(crate) const GRID: Color = Color::hex(0xE5E5E5);
/// Grid lines at minor ticks (log axes).
pub(crate) const GRID_MINOR: Color = Color::hex(0xF2F2F2);
/// The hatching of heat-map cells without a finite value.
pub(crate) const NO_DATA: Color = Color::hex(0xB0B0B0);
/// Reference lines.
pub(crate) const REFERENCE: Color = Color::hex(0x555555);

/// A continuous colour map for scalar fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorMap {
    /// Viridis: sequential and perceptually uniform, dark violet (low) to
    /// yellow (high).
    Viridis,
    /// Moreland's smooth cool–warm: diverging, blue (negative) through a
    /// neutral grey (zero) to red (positive), interpolated in his Msh space so
    /// that lightness changes uniformly. Heat maps centre it on 0.
    CoolWarm,
}

impl ColorMap {
    /// The colour at `t` in [0, 1] (clamped; NaN gives the middle).
    pub fn sample(self, t: f64) -> Color {
        let table = match self {
            ColorMap::Viridis => viridis_table(),
            ColorMap::CoolWarm => coolwarm_table(),
        };
        lookup(table, t)
    }

    /// Whether the map is diverging (centred on zero).
    pub fn is_diverging(self) -> bool {
        matches!(self, ColorMap::CoolWarm)
    }
}

/// A light-to-dark ramp of one hue, for time: early frames are light, late
/// ones dark (ColorBrewer's sequential single-hue schemes, without their
/// lightest classes, which vanish on white).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ramp {
    /// Blues.
    Blues,
    /// Oranges.
    Oranges,
    /// Greens.
    Greens,
    /// Purples.
    Purples,
    /// Greys.
    Greys,
}

impl Ramp {
    /// The ramps in the order panels use them.
    pub const ALL: [Ramp; 5] = [
        Ramp::Blues,
        Ramp::Oranges,
        Ramp::Greens,
        Ramp::Purples,
        Ramp::Greys,
    ];

    /// The colour at `t` in [0, 1]: 0 is the lightest, 1 the darkest.
    pub fn sample(self, t: f64) -> Color {
        let stops: &[u32; 7] = match self {
            Ramp::Blues => &[
                0xC6DBEF, 0x9ECAE1, 0x6BAED6, 0x4292C6, 0x2171B5, 0x08519C, 0x08306B,
            ],
            Ramp::Oranges => &[
                0xFDD0A2, 0xFDAE6B, 0xFD8D3C, 0xF16913, 0xD94801, 0xA63603, 0x7F2704,
            ],
            Ramp::Greens => &[
                0xC7E9C0, 0xA1D99B, 0x74C476, 0x41AB5D, 0x238B45, 0x006D2C, 0x00441B,
            ],
            Ramp::Purples => &[
                0xDADAEB, 0xBCBDDC, 0x9E9AC8, 0x807DBA, 0x6A51A3, 0x54278F, 0x3F007D,
            ],
            Ramp::Greys => &[
                0xD9D9D9, 0xBDBDBD, 0x969696, 0x737373, 0x525252, 0x252525, 0x000000,
            ],
        };
        let colours: Vec<Color> = stops.iter().map(|&c| Color::hex(c)).collect();
        piecewise(&colours, t)
    }
}

fn piecewise(stops: &[Color], t: f64) -> Color {
    let t = if t.is_nan() { 0.5 } else { t.clamp(0.0, 1.0) };
    let n = stops.len() - 1;
    let x = t * n as f64;
    let i = (x.floor() as usize).min(n - 1);
    stops[i].mix(stops[i + 1], x - i as f64)
}

fn lookup(table: &[Color], t: f64) -> Color {
    let t = if t.is_nan() { 0.5 } else { t.clamp(0.0, 1.0) };
    table[(t * (table.len() - 1) as f64).round() as usize]
}

const TABLE_SIZE: usize = 256;

fn viridis_table() -> &'static [Color] {
    static TABLE: OnceLock<Vec<Color>> = OnceLock::new();
    TABLE.get_or_init(|| {
        // viridis at nine equally spaced points.
        let stops: Vec<Color> = [
            0x440154, 0x472D7B, 0x3B528B, 0x2C728E, 0x21908C, 0x27AD81, 0x5DC863, 0xAADC32,
            0xFDE725,
        ]
        .iter()
        .map(|&c| Color::hex(c))
        .collect();
        (0..TABLE_SIZE)
            .map(|k| piecewise(&stops, k as f64 / (TABLE_SIZE - 1) as f64))
            .collect()
    })
}

fn coolwarm_table() -> &'static [Color] {
    static TABLE: OnceLock<Vec<Color>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let cool = msh_of(Color::rgb(59, 76, 192));
        let warm = msh_of(Color::rgb(180, 4, 38));
        (0..TABLE_SIZE)
            .map(|k| {
                color_of_msh(interpolate_msh(
                    cool,
                    warm,
                    k as f64 / (TABLE_SIZE - 1) as f64,
                ))
            })
            .collect()
    })
}

// Moreland, "Diverging Color Maps for Scientific Visualization" (2009):
// sRGB → CIE L*a*b* (D65) → Msh, with a white point in the middle and the hue
// spun near it so that the path stays smooth.

const WHITE_POINT: [f64; 3] = [0.950_47, 1.0, 1.088_83];

fn to_linear(c: u8) -> f64 {
    let c = f64::from(c) / 255.0;
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn from_linear(c: f64) -> u8 {
    let c = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (c.clamp(0.0, 1.0) * 255.0).round() as u8
}

fn lab_f(t: f64) -> f64 {
    let d: f64 = 6.0 / 29.0;
    if t > d * d * d {
        t.cbrt()
    } else {
        t / (3.0 * d * d) + 4.0 / 29.0
    }
}

fn lab_finv(t: f64) -> f64 {
    let d: f64 = 6.0 / 29.0;
    if t > d {
        t * t * t
    } else {
        3.0 * d * d * (t - 4.0 / 29.0)
    }
}

fn msh_of(c: Color) -> [f64; 3] {
    let (r, g, b) = (to_linear(c.r), to_linear(c.g), to_linear(c.b));
    let x = 0.412_456_4 * r + 0.357_576_1 * g + 0.180_437_5 * b;
    let y = 0.212_672_9 * r + 0.715_152_2 * g + 0.072_175_0 * b;
    let z = 0.019_333_9 * r + 0.119_192_0 * g + 0.950_304_1 * b;
    let (fx, fy, fz) = (
        lab_f(x / WHITE_POINT[0]),
        lab_f(y / WHITE_POINT[1]),
        lab_f(z / WHITE_POINT[2]),
    );
    let l = 116.0 * fy - 16.0;
    let a = 500.0 * (fx - fy);
    let bb = 200.0 * (fy - fz);
    let m = (l * l + a * a + bb * bb).sqrt();
    [m, (l / m).acos(), bb.atan2(a)]
}

fn color_of_msh([m, s, h]: [f64; 3]) -> Color {
    let l = m * s.cos();
    let a = m * s.sin() * h.cos();
    let bb = m * s.sin() * h.sin();
    let fy = (l + 16.0) / 116.0;
    let x = WHITE_POINT[0] * lab_finv(fy + a / 500.0);
    let y = WHITE_POINT[1] * lab_finv(fy);
    let z = WHITE_POINT[2] * lab_finv(fy - bb / 200.0);
    let r = 3.240_454_2 * x - 1.537_138_5 * y - 0.498_531_4 * z;
    let g = -0.969_266_0 * x + 1.876_010_8 * y + 0.041_556_0 * z;
    let b = 0.055_643_4 * x - 0.204_025_9 * y + 1.057_225_2 * z;
    Color::rgb(from_linear(r), from_linear(g), from_linear(b))
}

fn adjust_hue([m, s, h]: [f64; 3], m_unsat: f64) -> f64 {
    if m >= m_unsat {
        return h;
    }
    let spin = s * (m_unsat * m_unsat - m * m).sqrt() / (m * s.sin());
    if h > -std::f64::consts::FRAC_PI_3 {
        h + spin
    } else {
        h - spin
    }
}

fn interpolate_msh(mut a: [f64; 3], mut b: [f64; 3], mut t: f64) -> [f64; 3] {
    use std::f64::consts::FRAC_PI_3;
    if a[1] > 0.05 && b[1] > 0.05 && (a[2] - b[2]).abs() > FRAC_PI_3 {
        let mid = a[0].max(b[0]).max(88.0);
        if t < 0.5 {
            b = [mid, 0.0, 0.0];
            t *= 2.0;
        } else {
            a = [mid, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if a[1] < 0.05 && b[1] > 0.05 {
        a[2] = adjust_hue(b, a[0]);
    } else if b[1] < 0.05 && a[1] > 0.05 {
        b[2] = adjust_hue(a, b[0]);
    }
    [
        (1.0 - t) * a[0] + t * b[0],
        (1.0 - t) * a[1] + t * b[1],
        (1.0 - t) * a[2] + t * b[2],
    ]
}

/// The font family every text of a figure is set in.
pub(crate) const FONT_FAMILY: FontFamily<'static> = FontFamily::SansSerif;

/// DejaVu Sans, embedded: PNG text is rasterised from it with no system font
/// (engine/assets/README.md has its licence).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the embedded font with plotters (once per process).
pub(crate) fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT_FAMILY.as_str(), FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err("the embedded font DejaVu Sans could not be loaded".to_string())
    }
}

/// Sizes (in output pixels, before the drawing's supersampling scale).
pub(crate) struct Theme {
    /// Backend pixels per output pixel.
    pub scale: f64,
}

impl Theme {
    pub const TITLE: f64 = 20.0;
    pub const PANEL_TITLE: f64 = 16.5;
    pub const LABEL: f64 = 15.0;
    pub const TICK: f64 = 13.0;
    pub const LEGEND: f64 = 13.0;

    /// `v` output pixels in backend pixels.
    pub fn px(&self, v: f64) -> i32 {
        (v * self.scale).round() as i32
    }

    /// A font size in backend pixels (plotters' font size unit).
    pub fn font(&self, v: f64) -> f64 {
        v * self.scale
    }

    /// A line width in backend pixels, at least 1.
    pub fn width(&self, v: f64) -> u32 {
        (v * self.scale).round().max(1.0) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coolwarm_is_blue_grey_red() {
        let lo = ColorMap::CoolWarm.sample(0.0);
        let mid = ColorMap::CoolWarm.sample(0.5);
        let hi = ColorMap::CoolWarm.sample(1.0);
        assert!(lo.b > lo.r && hi.r > hi.b, "{lo:?} {hi:?}");
        // The neutral middle is a light grey.
        assert!(
            mid.r.abs_diff(mid.g) < 12 && mid.g.abs_diff(mid.b) < 12,
            "{mid:?}"
        );
        assert!(mid.g > 200, "{mid:?}");
    }

    #[test]
    fn ramps_go_light_to_dark() {
        for ramp in Ramp::ALL {
            let (a, b) = (ramp.sample(0.0), ramp.sample(1.0));
            let lum = |c: Color| u32::from(c.r) + u32::from(c.g) + u32::from(c.b);
            assert!(lum(a) > lum(b), "{ramp:?}");
        }
    }
}
