//! Photos to texture from: decoded to 8-bit sRGB RGB whatever they were stored as, with a
//! note of what was converted, so a caller can warn about it.

use ::image::{ColorType, ImageDecoder, metadata::Orientation};

use crate::error::RenderError;
use crate::image::{Image, MAX_PIXELS, check_size, open_reader};

/// Something about a photo's encoding that its decoding changed or left as it was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PhotoNote {
    /// One channel of grey: its value is copied to R, G and B.
    Greyscale,
    /// 16 bits per channel: rounded to 8.
    SixteenBit,
    /// The photo carries an EXIF orientation other than "upright" (its value, 2–8). It is
    /// not applied: landmarks are annotated on the stored pixels (as the overlays draw
    /// them), so textures sample the stored pixels too.
    ExifOrientation(u8),
}

impl PhotoNote {
    /// The note in words, for a warning.
    pub fn describe(self) -> String {
        match self {
            PhotoNote::Greyscale => "greyscale photo: grey copied to R, G and B".into(),
            PhotoNote::SixteenBit => "16-bit photo: rounded to 8 bits per channel".into(),
            PhotoNote::ExifOrientation(o) => {
                format!("EXIF orientation {o} not applied: landmarks are on the stored pixels")
            }
        }
    }
}

/// A decoded photo and what its decoding noted.
#[derive(Debug, Clone)]
pub struct Photo {
    /// The pixels, 8-bit RGB as stored (sRGB-encoded; no colour management).
    pub image: Image,
    /// What was converted or left (empty for an upright 8-bit colour photo). A CMYK JPEG is
    /// converted to RGB by the decoder and noted as nothing.
    pub notes: Vec<PhotoNote>,
}

impl Photo {
    /// Decodes a JPEG or PNG photo. Truncated or corrupt data is an error (never a panic,
    /// never a partial picture); so is a picture beyond [`MAX_PIXELS`].
    pub fn decode(bytes: &[u8]) -> Result<Photo, RenderError> {
        let err = |e: ::image::ImageError| RenderError::Decode {
            message: e.to_string(),
        };
        let reader = open_reader(bytes, MAX_PIXELS * 8)?;
        let mut decoder = reader.into_decoder().map_err(err)?;
        let (w, h) = decoder.dimensions();
        check_size(w.into(), h.into())?;
        let mut notes = Vec::new();
        match decoder.color_type() {
            ColorType::L8 | ColorType::La8 => notes.push(PhotoNote::Greyscale),
            ColorType::L16 | ColorType::La16 => {
                notes.push(PhotoNote::Greyscale);
                notes.push(PhotoNote::SixteenBit);
            }
            ColorType::Rgb16 | ColorType::Rgba16 => notes.push(PhotoNote::SixteenBit),
            _ => {}
        }
        let orientation = decoder.orientation().unwrap_or(Orientation::NoTransforms);
        let exif = match orientation {
            Orientation::NoTransforms => None,
            Orientation::FlipHorizontal => Some(2),
            Orientation::Rotate180 => Some(3),
            Orientation::FlipVertical => Some(4),
            Orientation::Rotate90FlipH => Some(5),
            Orientation::Rotate90 => Some(6),
            Orientation::Rotate270FlipH => Some(7),
            Orientation::Rotate270 => Some(8),
        };
        if let Some(o) = exif {
            notes.push(PhotoNote::ExifOrientation(o));
        }
        let decoded = ::image::DynamicImage::from_decoder(decoder).map_err(err)?;
        Ok(Photo {
            image: Image::from_rgb8(decoded.into_rgb8()),
            notes,
        })
    }
}
