//! Text in the embedded DejaVu Sans Mono (Bitstream Vera licence, `fonts/LICENSE-DejaVu.txt`).

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};

use crate::image::{Image, Rgb};

static FONT_BYTES: &[u8] = include_bytes!("../fonts/DejaVuSansMono.ttf");

fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    // The font is compiled in and known to parse; a test checks it.
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).expect("the embedded font parses"))
}

/// The advance width in pixels of `text` at `size` px.
pub fn text_width(text: &str, size: f64) -> f64 {
    let f = font().as_scaled(PxScale::from(size as f32));
    text.chars()
        .map(|c| f.h_advance(f.glyph_id(c)) as f64)
        .sum()
}

/// Draws one line of `text` with its top-left corner at `(x, y)` pixels and a line height
/// of `size` px, anti-aliased by glyph coverage, clipped to the picture.
pub fn draw_text(img: &mut Image, x: f64, y: f64, size: f64, text: &str, c: Rgb) {
    if !(x.is_finite() && y.is_finite() && size.is_finite() && size > 0.0) {
        return;
    }
    let f = font().as_scaled(PxScale::from(size as f32));
    let baseline = y as f32 + f.ascent();
    let mut pen = x as f32;
    for ch in text.chars() {
        let id = f.glyph_id(ch);
        let glyph = id.with_scale_and_position(size as f32, point(pen, baseline));
        pen += f.h_advance(id);
        if let Some(outlined) = font().outline_glyph(glyph) {
            let bb = outlined.px_bounds();
            outlined.draw(|gx, gy, cov| {
                if cov > 0.0 {
                    img.blend(
                        bb.min.x as i64 + gx as i64,
                        bb.min.y as i64 + gy as i64,
                        c,
                        cov as f64,
                    );
                }
            });
        }
    }
}

/// Draws `lines` in a dark translucent box with its top-left corner at `(x, y)`, text
/// `size` px, white: a caption readable over any photo. Returns the box's `[width, height]`.
pub fn draw_caption(img: &mut Image, x: f64, y: f64, size: f64, lines: &[&str]) -> [f64; 2] {
    let pad = (size * 0.3).round();
    let lh = (size * 1.2).round();
    let w = lines
        .iter()
        .map(|l| text_width(l, size))
        .fold(0.0, f64::max)
        + 2.0 * pad;
    let h = lh * lines.len() as f64 + 2.0 * pad;
    img.fill_rect(
        x as i64,
        y as i64,
        (x + w).ceil() as i64,
        (y + h).ceil() as i64,
        Rgb::BLACK,
        0.6,
    );
    for (i, l) in lines.iter().enumerate() {
        draw_text(img, x + pad, y + pad + lh * i as f64, size, l, Rgb::WHITE);
    }
    [w, h]
}
