use ::image::codecs::png::{CompressionType, FilterType, PngEncoder};
use ::image::{ImageEncoder, RgbImage, imageops};

use crate::error::RenderError;

/// The largest picture this crate makes or decodes, in pixels (2²⁶, 8192 × 8192): larger
/// requests are errors, not allocations that take the machine down.
pub const MAX_PIXELS: u64 = 1 << 26;

/// An 8-bit RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb(pub [u8; 3]);

impl Rgb {
    /// Black.
    pub const BLACK: Rgb = Rgb([0, 0, 0]);
    /// White.
    pub const WHITE: Rgb = Rgb([255, 255, 255]);

    /// `self` blended over `dst` with opacity `alpha` in [0, 1] (integer arithmetic, so the
    /// result is the same on every machine).
    #[inline]
    pub fn over(self, dst: Rgb, alpha: f64) -> Rgb {
        let a = (alpha.clamp(0.0, 1.0) * 255.0).round() as u32;
        let mix = |s: u8, d: u8| ((s as u32 * a + d as u32 * (255 - a) + 127) / 255) as u8;
        Rgb([
            mix(self.0[0], dst.0[0]),
            mix(self.0[1], dst.0[1]),
            mix(self.0[2], dst.0[2]),
        ])
    }
}

/// Whether an end-of-image marker (FF D9) follows the last start-of-scan marker (FF DA). In
/// entropy-coded data every FF byte is followed by 00 or a restart marker, so neither marker
/// occurs inside a scan; a file cut anywhere after its headers has no EOI after its last SOS.
pub(crate) fn jpeg_is_complete(bytes: &[u8]) -> bool {
    let Some(sos) = bytes.windows(2).rposition(|w| w == [0xFF, 0xDA]) else {
        return false;
    };
    bytes[sos..].windows(2).any(|w| w == [0xFF, 0xD9])
}

/// An RGB picture, 8 bits per channel, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    inner: RgbImage,
}

pub(crate) fn check_size(width: u64, height: u64) -> Result<(), RenderError> {
    if width == 0 || height == 0 || width.saturating_mul(height) > MAX_PIXELS {
        return Err(RenderError::Size {
            width,
            height,
            limit: MAX_PIXELS,
        });
    }
    Ok(())
}

/// A reader of JPEG or PNG bytes (the format read from the bytes) with this crate's limits
/// (sides up to 2¹⁶, at most `max_alloc` bytes); a JPEG cut short is an error here, as the
/// decoder would fill its missing scan with grey.
pub(crate) fn open_reader(
    bytes: &[u8],
    max_alloc: u64,
) -> Result<::image::ImageReader<std::io::Cursor<&[u8]>>, RenderError> {
    let mut reader = ::image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| RenderError::Decode {
            message: e.to_string(),
        })?;
    let mut limits = ::image::Limits::default();
    limits.max_image_width = Some(1 << 16);
    limits.max_image_height = Some(1 << 16);
    limits.max_alloc = Some(max_alloc);
    reader.limits(limits);
    if reader.format() == Some(::image::ImageFormat::Jpeg) && !jpeg_is_complete(bytes) {
        return Err(RenderError::TruncatedJpeg);
    }
    Ok(reader)
}

impl Image {
    /// A `width × height` picture filled with `fill`.
    pub fn new(width: u32, height: u32, fill: Rgb) -> Result<Image, RenderError> {
        check_size(width.into(), height.into())?;
        Ok(Image {
            inner: RgbImage::from_pixel(width, height, ::image::Rgb(fill.0)),
        })
    }

    /// Decodes a JPEG or PNG (the format is read from the bytes, not a name). Truncated or
    /// corrupt data is an error, never a partial picture.
    pub fn decode(bytes: &[u8]) -> Result<Image, RenderError> {
        let decode_err = |e: ::image::ImageError| RenderError::Decode {
            message: e.to_string(),
        };
        let reader = open_reader(bytes, MAX_PIXELS * 4)?;
        let decoded = reader.decode().map_err(decode_err)?;
        check_size(decoded.width().into(), decoded.height().into())?;
        Ok(Image {
            inner: decoded.into_rgb8(),
        })
    }

    /// A `width × height` picture from raw pixels: `channels` (3, RGB, or 4, RGBA whose
    /// alpha is dropped) bytes per pixel, row-major from the top-left. `None` when the
    /// length is not `width · height · channels`; an error for a size [`Image::new`]
    /// refuses.
    pub fn from_raw(
        width: u32,
        height: u32,
        channels: usize,
        bytes: &[u8],
    ) -> Result<Option<Image>, RenderError> {
        check_size(width.into(), height.into())?;
        let n = width as usize * height as usize;
        if !(channels == 3 || channels == 4) || bytes.len() != n * channels {
            return Ok(None);
        }
        let rgb: Vec<u8> = if channels == 3 {
            bytes.to_vec()
        } else {
            bytes
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect()
        };
        Ok(RgbImage::from_raw(width, height, rgb).map(Image::from_rgb8))
    }

    /// Wraps decoded pixels (already checked against [`MAX_PIXELS`]).
    pub(crate) fn from_rgb8(inner: RgbImage) -> Image {
        Image { inner }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.inner.width()
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.inner.height()
    }

    /// The colour at column `x`, row `y` (panics outside the picture, like slice indexing).
    pub fn pixel(&self, x: u32, y: u32) -> Rgb {
        Rgb(self.inner.get_pixel(x, y).0)
    }

    /// Sets one pixel; outside the picture nothing happens (drawing clips).
    #[inline]
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && x < self.width() as i64 && y < self.height() as i64 {
            self.inner.put_pixel(x as u32, y as u32, ::image::Rgb(c.0));
        }
    }

    /// Blends `c` over one pixel with opacity `alpha`; outside the picture nothing happens.
    #[inline]
    pub fn blend(&mut self, x: i64, y: i64, c: Rgb, alpha: f64) {
        if x >= 0 && y >= 0 && x < self.width() as i64 && y < self.height() as i64 {
            let p = self.inner.get_pixel_mut(x as u32, y as u32);
            p.0 = c.over(Rgb(p.0), alpha).0;
        }
    }

    /// Fills the rectangle `[x0, x1) × [y0, y1)` (clipped) with `c` at opacity `alpha`.
    pub fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb, alpha: f64) {
        let (w, h) = (self.width() as i64, self.height() as i64);
        for y in y0.max(0)..y1.min(h) {
            for x in x0.max(0)..x1.min(w) {
                self.blend(x, y, c, alpha);
            }
        }
    }

    /// The picture scaled to `width × height` with a triangle (bilinear) filter.
    pub fn resized(&self, width: u32, height: u32) -> Result<Image, RenderError> {
        check_size(width.into(), height.into())?;
        Ok(Image {
            inner: imageops::resize(&self.inner, width, height, imageops::FilterType::Triangle),
        })
    }

    /// The picture shrunk to `width × height` (each at most the current size) by averaging
    /// the source pixels that fall in each target pixel's box: a thumbnail in one pass, about
    /// ten times cheaper than [`Image::resized`]'s filter.
    pub fn downscaled(&self, width: u32, height: u32) -> Result<Image, RenderError> {
        check_size(width.into(), height.into())?;
        let (sw, sh) = (self.width() as usize, self.height() as usize);
        let (w, h) = ((width as usize).min(sw), (height as usize).min(sh));
        let src = self.inner.as_raw();
        let mut out = Vec::with_capacity(w * h * 3);
        let bounds =
            |i: usize, n: usize, m: usize| (i * n / m, ((i + 1) * n / m).max(i * n / m + 1));
        let mut acc = vec![[0u32; 3]; w];
        for ty in 0..h {
            let (y0, y1) = bounds(ty, sh, h);
            acc.iter_mut().for_each(|a| *a = [0; 3]);
            for y in y0..y1 {
                let row = &src[y * sw * 3..(y + 1) * sw * 3];
                for (tx, a) in acc.iter_mut().enumerate() {
                    let (x0, x1) = bounds(tx, sw, w);
                    for px in row[x0 * 3..x1 * 3].chunks_exact(3) {
                        a[0] += px[0] as u32;
                        a[1] += px[1] as u32;
                        a[2] += px[2] as u32;
                    }
                }
            }
            for (tx, a) in acc.iter().enumerate() {
                let (x0, x1) = bounds(tx, sw, w);
                let n = ((x1 - x0) * (y1 - y0)) as u32;
                out.extend(a.iter().map(|&c| ((c + n / 2) / n) as u8));
            }
        }
        Ok(Image {
            inner: RgbImage::from_raw(w as u32, h as u32, out).expect("w·h·3 bytes"),
        })
    }

    /// Copies `src` with its top-left corner at `(x, y)` (clipped).
    pub fn blit(&mut self, src: &Image, x: i64, y: i64) {
        for (sx, sy, p) in src.inner.enumerate_pixels() {
            self.put(x + sx as i64, y + sy as i64, Rgb(p.0));
        }
    }

    /// The raw RGB bytes, row-major, 3 per pixel.
    pub fn as_bytes(&self) -> &[u8] {
        self.inner.as_raw()
    }

    /// The picture as PNG bytes (8-bit RGB, fast deflate, adaptive filter): the same
    /// picture always gives the same bytes.
    pub fn encode_png(&self) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::with_capacity(self.inner.as_raw().len() / 2 + 1024);
        let encoder =
            PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive);
        self.encode_with(encoder)?;
        Ok(out)
    }

    /// The picture as baseline JPEG bytes at `quality` (1–100, clamped): small pictures of
    /// photos, such as thumbnails. Deterministic, like [`Image::encode_png`].
    pub fn encode_jpeg(&self, quality: u8) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::with_capacity(self.inner.as_raw().len() / 8 + 1024);
        let encoder =
            ::image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality.clamp(1, 100));
        self.encode_with(encoder)?;
        Ok(out)
    }

    /// The RGB bytes through `encoder`.
    fn encode_with(&self, encoder: impl ImageEncoder) -> Result<(), RenderError> {
        let (w, h) = (self.width(), self.height());
        encoder
            .write_image(self.inner.as_raw(), w, h, ::image::ExtendedColorType::Rgb8)
            .map_err(|e| RenderError::Encode {
                message: e.to_string(),
            })
    }
}
