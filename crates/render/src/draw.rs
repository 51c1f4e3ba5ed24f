//! 2D marks: discs, rings, thick segments and landmark sets, clipped to the picture.

use crate::image::{Image, Rgb};

fn finite(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// Pixels whose centre is within the box `[x0, x1] × [y0, y1]` (pixel coordinates), clipped.
fn pixel_range(img: &Image, x0: f64, x1: f64, y0: f64, y1: f64) -> (i64, i64, i64, i64) {
    let lim = |v: f64, n: u32| v.clamp(-1.0, n as f64) as i64;
    (
        lim((x0 - 0.5).ceil(), img.width()),
        lim((x1 - 0.5).floor(), img.width()),
        lim((y0 - 0.5).ceil(), img.height()),
        lim((y1 - 0.5).floor(), img.height()),
    )
}

/// A filled disc: every pixel whose centre is within `radius` of `center`, and always the
/// pixel containing `center`, so a mark is never lost however small.
pub fn fill_disc(img: &mut Image, center: [f64; 2], radius: f64, c: Rgb) {
    if !finite(center) || !radius.is_finite() {
        return;
    }
    let r = radius.max(0.0);
    let (x0, x1, y0, y1) = pixel_range(
        img,
        center[0] - r,
        center[0] + r,
        center[1] - r,
        center[1] + r,
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f64 + 0.5 - center[0], y as f64 + 0.5 - center[1]);
            if dx * dx + dy * dy <= r * r {
                img.put(x, y, c);
            }
        }
    }
    let (cx, cy) = (center[0].floor(), center[1].floor());
    if cx.abs() < 1e9 && cy.abs() < 1e9 {
        img.put(cx as i64, cy as i64, c);
    }
}

/// A ring: pixels whose centre is between `radius − width/2` and `radius + width/2` from
/// `center`.
pub fn ring(img: &mut Image, center: [f64; 2], radius: f64, width: f64, c: Rgb) {
    if !finite(center) || !radius.is_finite() || !width.is_finite() {
        return;
    }
    let (inner, outer) = ((radius - width / 2.0).max(0.0), radius + width / 2.0);
    let (x0, x1, y0, y1) = pixel_range(
        img,
        center[0] - outer,
        center[0] + outer,
        center[1] - outer,
        center[1] + outer,
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f64 + 0.5 - center[0], y as f64 + 0.5 - center[1]);
            let d2 = dx * dx + dy * dy;
            if d2 >= inner * inner && d2 <= outer * outer {
                img.put(x, y, c);
            }
        }
    }
}

/// A segment `a`–`b` of the given width: pixels whose centre is within `width/2` of it
/// (at least the pixels the segment passes through nearest their centres).
pub fn line(img: &mut Image, a: [f64; 2], b: [f64; 2], width: f64, c: Rgb) {
    if !finite(a) || !finite(b) || !width.is_finite() {
        return;
    }
    let hw = (width / 2.0).max(0.5);
    let (x0, x1, y0, y1) = pixel_range(
        img,
        a[0].min(b[0]) - hw,
        a[0].max(b[0]) + hw,
        a[1].min(b[1]) - hw,
        a[1].max(b[1]) + hw,
    );
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    for y in y0..=y1 {
        for x in x0..=x1 {
            let p = [x as f64 + 0.5 - a[0], y as f64 + 0.5 - a[1]];
            let t = if len2 > 0.0 {
                ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (ex, ey) = (p[0] - t * d[0], p[1] - t * d[1]);
            if ex * ex + ey * ey <= hw * hw {
                img.put(x, y, c);
            }
        }
    }
}

/// How [`draw_landmarks`] marks points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkStyle {
    /// Input (observed) landmarks: a ring of this colour.
    pub input: Rgb,
    /// Fitted landmarks: a filled disc of this colour, drawn last.
    pub fitted: Rgb,
    /// The residual segment from each input landmark to its fitted one.
    pub residual: Rgb,
    /// Mark radius in pixels.
    pub radius: f64,
}

impl Default for LandmarkStyle {
    /// Input green rings, fitted red discs, yellow residuals, radius 4 px.
    fn default() -> Self {
        LandmarkStyle {
            input: Rgb([40, 230, 60]),
            fitted: Rgb([255, 30, 30]),
            residual: Rgb([255, 230, 0]),
            radius: 4.0,
        }
    }
}

impl LandmarkStyle {
    /// The default style with marks scaled for a picture of `height` pixels (radius ≈ h/110,
    /// at least 2 px).
    pub fn for_height(height: u32) -> LandmarkStyle {
        LandmarkStyle {
            radius: (height as f64 / 110.0).max(2.0),
            ..LandmarkStyle::default()
        }
    }
}

/// Draws landmarks in pixels: residual segments first, then input rings, then fitted discs,
/// so the pixel under each fitted landmark has the fitted colour. `input[i]` is `None` for a
/// missing landmark (no ring, no residual); `input` and `fitted` pair up by index.
pub fn draw_landmarks(
    img: &mut Image,
    input: &[Option<[f64; 2]>],
    fitted: &[[f64; 2]],
    style: &LandmarkStyle,
) {
    let r = style.radius.max(1.0);
    let lw = (r / 2.5).max(1.0);
    for (i, f) in input.iter().zip(fitted) {
        if let Some(i) = i {
            line(img, *i, *f, lw, style.residual);
        }
    }
    for i in input.iter().flatten() {
        ring(img, *i, r * 1.4, lw, style.input);
    }
    for f in fitted {
        fill_disc(img, *f, r, style.fitted);
    }
}
