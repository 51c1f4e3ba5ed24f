//! RGBA pictures: textures, sampled bilinearly and written as PNG.

use ::image::ImageEncoder;
use ::image::codecs::png::{CompressionType, FilterType, PngEncoder};

use crate::error::RenderError;
use crate::image::{Image, MAX_PIXELS};

/// An 8-bit RGBA picture (straight alpha), row-major from the top-left: a texture.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbaImage {
    width: u32,
    height: u32,
    pixels: Vec<[u8; 4]>,
}

impl RgbaImage {
    /// A `width × height` picture filled with `fill`.
    pub fn new(width: u32, height: u32, fill: [u8; 4]) -> Result<RgbaImage, RenderError> {
        let n = u64::from(width) * u64::from(height);
        if width == 0 || height == 0 || n > MAX_PIXELS {
            return Err(RenderError::Size {
                width: width.into(),
                height: height.into(),
                limit: MAX_PIXELS,
            });
        }
        Ok(RgbaImage {
            width,
            height,
            pixels: vec![fill; n as usize],
        })
    }

    /// Decodes a PNG or JPEG as 8-bit RGBA (grey and RGB get alpha 255, 16 bits are
    /// rounded). Truncated or corrupt data is an error, never a partial picture.
    pub fn decode(bytes: &[u8]) -> Result<RgbaImage, RenderError> {
        let reader = crate::image::open_reader(bytes, MAX_PIXELS * 8)?;
        let decoded = reader.decode().map_err(|e| RenderError::Decode {
            message: e.to_string(),
        })?;
        let (width, height) = (decoded.width(), decoded.height());
        let mut out = RgbaImage::new(width, height, [0; 4])?;
        for (p, q) in out
            .pixels
            .iter_mut()
            .zip(decoded.into_rgba8().as_raw().chunks_exact(4))
        {
            *p = [q[0], q[1], q[2], q[3]];
        }
        Ok(out)
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The pixels, row-major.
    pub fn pixels(&self) -> &[[u8; 4]] {
        &self.pixels
    }

    /// The pixels, row-major, to write.
    pub fn pixels_mut(&mut self) -> &mut [[u8; 4]] {
        &mut self.pixels
    }

    /// The pixel at `(x, y)` (clamped to the picture).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let (x, y) = (x.min(self.width - 1), y.min(self.height - 1));
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Bilinear sample of the colour at texture coordinate `uv` (`[0, 1]²`, `(0, 0)` the
    /// top-left corner, glTF's convention), between pixel centres, clamped at the border;
    /// the interpolation is on the stored (sRGB-encoded) values.
    pub fn sample(&self, uv: [f64; 2]) -> [f64; 3] {
        let x = uv[0] * self.width as f64 - 0.5;
        let y = uv[1] * self.height as f64 - 0.5;
        bilinear(self.width, self.height, x, y, |i| {
            let p = self.pixels[i];
            [p[0], p[1], p[2]].map(f64::from)
        })
    }

    /// The picture as PNG bytes (8-bit RGBA): the same picture always gives the same bytes.
    pub fn encode_png(&self) -> Result<Vec<u8>, RenderError> {
        let raw: Vec<u8> = self.pixels.iter().flatten().copied().collect();
        let mut out = Vec::with_capacity(raw.len() / 2 + 1024);
        PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
            .write_image(
                &raw,
                self.width,
                self.height,
                ::image::ExtendedColorType::Rgba8,
            )
            .map_err(|e| RenderError::Encode {
                message: e.to_string(),
            })?;
        Ok(out)
    }

    /// The colour channels over a flat background colour (alpha ignored), as a picture.
    pub fn to_rgb(&self) -> Result<Image, RenderError> {
        let mut img = Image::new(self.width, self.height, crate::Rgb::BLACK)?;
        for (i, p) in self.pixels.iter().enumerate() {
            let (x, y) = (i % self.width as usize, i / self.width as usize);
            img.put(x as i64, y as i64, crate::Rgb([p[0], p[1], p[2]]));
        }
        Ok(img)
    }
}

/// Bilinear interpolation at `(x, y)` in pixel-centre coordinates (pixel `i`'s centre at
/// `i`), clamped to the border, of the colours `at(index)`.
pub(crate) fn bilinear(
    width: u32,
    height: u32,
    x: f64,
    y: f64,
    at: impl Fn(usize) -> [f64; 3],
) -> [f64; 3] {
    let (w, h) = (width as f64, height as f64);
    let x = x.clamp(0.0, w - 1.0);
    let y = y.clamp(0.0, h - 1.0);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as usize, y0 as usize);
    let x1 = (x0 + 1).min(width as usize - 1);
    let y1 = (y0 + 1).min(height as usize - 1);
    let row = width as usize;
    let (a, b) = (at(y0 * row + x0), at(y0 * row + x1));
    let (c, d) = (at(y1 * row + x0), at(y1 * row + x1));
    let mut out = [0.0; 3];
    for k in 0..3 {
        let top = a[k] + fx * (b[k] - a[k]);
        let bottom = c[k] + fx * (d[k] - c[k]);
        out[k] = top + fy * (bottom - top);
    }
    out
}

impl Image {
    /// Bilinear sample of the colour at pixel coordinates `p` (x right, y down, the origin
    /// at the top-left corner of the top-left pixel, centres at `i + 0.5`), clamped at the
    /// border; interpolated on the stored (sRGB-encoded) values.
    pub fn sample(&self, p: [f64; 2]) -> [f64; 3] {
        let raw = self.as_bytes();
        bilinear(self.width(), self.height(), p[0] - 0.5, p[1] - 0.5, |i| {
            [raw[3 * i], raw[3 * i + 1], raw[3 * i + 2]].map(f64::from)
        })
    }
}
