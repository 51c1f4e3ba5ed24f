//! Photos stored in ways other than 8-bit RGB decode to the RGB picture they show, with a
//! note of what was converted: greyscale, 16-bit, CMYK, and an EXIF orientation (noted, not
//! applied). Each is compared with the RGB original it was made from.

use cafm_render::{Image, Photo, PhotoNote};
use image::{ExtendedColorType, ImageEncoder};

const W: u32 = 40;
const H: u32 = 30;

/// A smooth colour picture (JPEG-friendly), as RGB bytes.
fn original() -> Vec<u8> {
    let mut v = Vec::new();
    for y in 0..H {
        for x in 0..W {
            v.extend_from_slice(&[
                (40 + 4 * x) as u8,
                (60 + 5 * y) as u8,
                (200 - 2 * x - y) as u8,
            ]);
        }
    }
    v
}

fn luma(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3)
        .map(|p| ((u32::from(p[0]) * 3 + u32::from(p[1]) * 5 + u32::from(p[2]) * 2) / 10) as u8)
        .collect()
}

fn png(bytes: &[u8], colour: ExtendedColorType) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(bytes, W, H, colour)
        .expect("encoded");
    out
}

fn jpeg(rgb: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95)
        .write_image(rgb, W, H, ExtendedColorType::Rgb8)
        .expect("encoded");
    out
}

/// Largest per-channel difference between a decoded picture and RGB bytes.
fn max_diff(img: &Image, rgb: &[u8]) -> u8 {
    assert_eq!((img.width(), img.height()), (W, H));
    img.as_bytes()
        .iter()
        .zip(rgb)
        .map(|(a, b)| a.abs_diff(*b))
        .max()
        .unwrap_or(0)
}

fn mean_diff(img: &Image, rgb: &[u8]) -> f64 {
    let d: u64 = img
        .as_bytes()
        .iter()
        .zip(rgb)
        .map(|(a, b)| u64::from(a.abs_diff(*b)))
        .sum();
    d as f64 / rgb.len() as f64
}

#[test]
fn an_rgb_png_decodes_exactly_with_no_note() {
    let rgb = original();
    let photo = Photo::decode(&png(&rgb, ExtendedColorType::Rgb8)).expect("decoded");
    assert!(photo.notes.is_empty(), "{:?}", photo.notes);
    assert_eq!(max_diff(&photo.image, &rgb), 0);
}

#[test]
fn greyscale_is_copied_to_every_channel() {
    let grey = luma(&original());
    let photo = Photo::decode(&png(&grey, ExtendedColorType::L8)).expect("decoded");
    assert_eq!(photo.notes, vec![PhotoNote::Greyscale]);
    let expected: Vec<u8> = grey.iter().flat_map(|&g| [g, g, g]).collect();
    assert_eq!(max_diff(&photo.image, &expected), 0);
    // A greyscale JPEG too.
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95)
        .write_image(&grey, W, H, ExtendedColorType::L8)
        .expect("encoded");
    let photo = Photo::decode(&out).expect("decoded");
    assert_eq!(photo.notes, vec![PhotoNote::Greyscale]);
    assert!(mean_diff(&photo.image, &expected) < 2.0);
}

#[test]
fn sixteen_bit_rounds_to_the_eight_bit_values() {
    let rgb = original();
    // v · 257 is v in 16 bits exactly; +100 stays within rounding of v. The encoder takes
    // native-endian samples.
    let wide: Vec<u8> = rgb
        .iter()
        .flat_map(|&v| (u16::from(v) * 257 + if v < 255 { 100 } else { 0 }).to_ne_bytes())
        .collect();
    let photo = Photo::decode(&png(&wide, ExtendedColorType::Rgb16)).expect("decoded");
    assert_eq!(photo.notes, vec![PhotoNote::SixteenBit]);
    assert_eq!(max_diff(&photo.image, &rgb), 0);
    let grey = luma(&rgb);
    let wide: Vec<u8> = grey
        .iter()
        .flat_map(|&v| (u16::from(v) * 257).to_ne_bytes())
        .collect();
    let photo = Photo::decode(&png(&wide, ExtendedColorType::L16)).expect("decoded");
    assert_eq!(
        photo.notes,
        vec![PhotoNote::Greyscale, PhotoNote::SixteenBit]
    );
    let expected: Vec<u8> = grey.iter().flat_map(|&g| [g, g, g]).collect();
    assert_eq!(max_diff(&photo.image, &expected), 0);
}

/// The four blocks of `fixtures/cmyk.jpg` (see `fixtures/make_cmyk.py`).
fn cmyk_blocks() -> Vec<u8> {
    const BLOCKS: [[u8; 3]; 4] = [[200, 40, 30], [40, 180, 60], [30, 50, 190], [150, 130, 110]];
    let mut v = Vec::new();
    for y in 0..24 {
        for x in 0..32 {
            v.extend_from_slice(&BLOCKS[(y / 12) * 2 + x / 16]);
        }
    }
    v
}

#[test]
fn a_cmyk_jpeg_decodes_to_its_rgb_colours() {
    let bytes = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/cmyk.jpg"
    ))
    .expect("the fixture");
    let photo = Photo::decode(&bytes).expect("decoded");
    assert_eq!((photo.image.width(), photo.image.height()), (32, 24));
    let expected = cmyk_blocks();
    // Block centres (away from the JPEG's ringing at block edges) match the colours.
    for (bx, by) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
        let (x, y) = (bx * 16 + 8, by * 12 + 6);
        let got = photo.image.pixel(x, y).0;
        let i = 3 * (y as usize * 32 + x as usize);
        for k in 0..3 {
            assert!(
                got[k].abs_diff(expected[i + k]) <= 6,
                "block ({bx}, {by}): decoded {got:?}, expected {:?}",
                &expected[i..i + 3]
            );
        }
    }
}

/// A JPEG with an EXIF APP1 segment whose only tag is Orientation = `o`.
fn with_orientation(jpeg: &[u8], o: u16) -> Vec<u8> {
    let mut tiff = b"MM\x00\x2a\x00\x00\x00\x08".to_vec();
    tiff.extend_from_slice(&1u16.to_be_bytes()); // one entry
    tiff.extend_from_slice(&0x0112u16.to_be_bytes()); // Orientation
    tiff.extend_from_slice(&3u16.to_be_bytes()); // SHORT
    tiff.extend_from_slice(&1u32.to_be_bytes()); // count
    tiff.extend_from_slice(&o.to_be_bytes());
    tiff.extend_from_slice(&[0, 0]);
    tiff.extend_from_slice(&0u32.to_be_bytes()); // no next IFD
    let mut app1 = b"Exif\x00\x00".to_vec();
    app1.extend_from_slice(&tiff);
    let mut out = jpeg[..2].to_vec(); // SOI
    out.extend_from_slice(&[0xFF, 0xE1]);
    out.extend_from_slice(&((app1.len() + 2) as u16).to_be_bytes());
    out.extend_from_slice(&app1);
    out.extend_from_slice(&jpeg[2..]);
    out
}

#[test]
fn an_exif_orientation_is_noted_and_the_stored_pixels_kept() {
    let rgb = original();
    let plain = jpeg(&rgb);
    let reference = Photo::decode(&plain).expect("decoded");
    assert!(mean_diff(&reference.image, &rgb) < 2.0);
    for o in [3u16, 6, 8] {
        let photo = Photo::decode(&with_orientation(&plain, o)).expect("decoded");
        assert_eq!(photo.notes, vec![PhotoNote::ExifOrientation(o as u8)]);
        // Landmarks are annotated on the stored pixels: the same pixels, not rotated.
        assert_eq!(
            photo.image.as_bytes(),
            reference.image.as_bytes(),
            "orientation {o}"
        );
    }
    // Orientation 1 (upright) is no note.
    let photo = Photo::decode(&with_orientation(&plain, 1)).expect("decoded");
    assert!(photo.notes.is_empty());
}

#[test]
fn broken_photos_are_errors_never_panics() {
    let rgb = original();
    let good = jpeg(&rgb);
    for bad in [
        &good[..good.len() / 2],
        &good[..10],
        b"not a picture at all".as_slice(),
        &[],
    ] {
        assert!(Photo::decode(bad).is_err());
    }
    let mut garbled = good.clone();
    for b in garbled.iter_mut().skip(200).step_by(7) {
        *b ^= 0x5a;
    }
    // Garbled scan data decodes to some picture or an error; never a panic.
    let _ = Photo::decode(&garbled);
}
