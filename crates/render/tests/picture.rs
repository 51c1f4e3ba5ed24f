//! Pictures in and out, marks and text.

use cafm_render::{
    Image, LandmarkStyle, MeshStyle, RenderError, Rgb, View, draw_caption, draw_landmarks,
    draw_text, render_mesh, text_width,
};

#[test]
fn png_round_trips_and_is_deterministic() {
    let mut img = Image::new(37, 21, Rgb([10, 20, 30])).unwrap();
    img.put(3, 4, Rgb([255, 0, 7]));
    let png = img.encode_png().unwrap();
    assert_eq!(png, img.encode_png().unwrap());
    let back = Image::decode(&png).unwrap();
    assert_eq!(back, img);
}

#[test]
fn corrupt_and_truncated_pictures_are_errors() {
    assert!(matches!(
        Image::decode(b"not a picture at all"),
        Err(RenderError::Decode { .. })
    ));
    let png = Image::new(50, 50, Rgb::WHITE)
        .unwrap()
        .encode_png()
        .unwrap();
    assert!(Image::decode(&png[..png.len() / 2]).is_err());
    assert!(Image::decode(&[]).is_err());
    assert!(matches!(
        Image::new(0, 10, Rgb::BLACK),
        Err(RenderError::Size { .. })
    ));
    assert!(Image::new(100_000, 100_000, Rgb::BLACK).is_err());
}

#[test]
fn fitted_landmark_pixels_have_the_fitted_colour() {
    let mut img = Image::new(100, 80, Rgb::BLACK).unwrap();
    let style = LandmarkStyle::default();
    let input = [
        Some([10.2, 10.7]),
        None,
        Some([90.0, 70.0]),
        Some([-5.0, 3.0]),
    ];
    let fitted = [[14.0, 12.0], [50.5, 40.5], [85.1, 66.3], [1.0, 3.0]];
    draw_landmarks(&mut img, &input, &fitted, &style);
    for f in fitted {
        assert_eq!(img.pixel(f[0] as u32, f[1] as u32), style.fitted);
    }
    // Input rings are drawn in their own colour, centred on the input point.
    assert_eq!(img.pixel(90 + 5, 70), style.input);
    // The residual runs between input and fitted.
    assert_eq!(img.pixel(88, 68), style.residual);
}

#[test]
fn text_is_drawn_inside_its_advance() {
    let mut img = Image::new(200, 40, Rgb::BLACK).unwrap();
    let w = text_width("RMSE 1.25 px", 16.0);
    assert!(w > 50.0 && w < 150.0, "{w}");
    draw_text(&mut img, 10.0, 10.0, 16.0, "RMSE 1.25 px", Rgb::WHITE);
    let lit: Vec<(u32, u32)> = (0..40)
        .flat_map(|y| (0..200).map(move |x| (x, y)))
        .filter(|&(x, y)| img.pixel(x, y) != Rgb::BLACK)
        .collect();
    assert!(lit.len() > 100);
    assert!(
        lit.iter()
            .all(|&(x, y)| x >= 10 && (x as f64) <= 10.0 + w + 1.0 && (10..30).contains(&y))
    );
    let box_size = draw_caption(&mut img, 0.0, 0.0, 12.0, &["a", "two lines"]);
    assert!(box_size[1] > 24.0);
}

#[test]
fn views_render_the_mesh_inside_the_frame() {
    // A tetrahedron, outward counter-clockwise.
    let p = [
        [0.0, 0.0, 1.0],
        [1.0, 0.0, -1.0],
        [-1.0, 0.0, -1.0],
        [0.0, 1.5, 0.0],
    ];
    let t = [[0, 1, 3], [1, 2, 3], [2, 0, 3], [0, 2, 1]];
    for name in ["front", "side", "top", "three-quarter"] {
        let view = View::from_name(name).unwrap();
        assert_eq!(view.name(), name);
        let img = render_mesh(&p, &t, view, 64, 48, &MeshStyle::default(), Rgb::BLACK).unwrap();
        let drawn = img.as_bytes().chunks(3).filter(|c| c != &[0, 0, 0]).count();
        assert!(drawn > 200, "{name}: {drawn} pixels");
        // 5 % margins stay empty.
        for x in 0..64 {
            assert_eq!(img.pixel(x, 0), Rgb::BLACK, "{name}");
        }
    }
    assert!(View::from_name("back").is_none());
}

/// A JPEG cut short after its headers decodes "successfully" in lenient decoders (grey
/// fill); here it is an error.
#[test]
fn truncated_jpegs_are_errors() {
    use image::ImageEncoder;
    let mut rgb = Vec::new();
    for y in 0..64u32 {
        for x in 0..64u32 {
            rgb.extend_from_slice(&[(x * 4) as u8, (y * 4) as u8, 90]);
        }
    }
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
        .write_image(&rgb, 64, 64, image::ExtendedColorType::Rgb8)
        .unwrap();
    let whole = Image::decode(&jpeg).unwrap();
    assert_eq!((whole.width(), whole.height()), (64, 64));
    // Trailing bytes after the end marker are tolerated.
    let mut padded = jpeg.clone();
    padded.extend_from_slice(b"trailing");
    assert!(Image::decode(&padded).is_ok());
    for cut in [jpeg.len() - 2, jpeg.len() * 2 / 3, jpeg.len() / 2] {
        let e = Image::decode(&jpeg[..cut]).unwrap_err();
        assert!(
            matches!(e, RenderError::TruncatedJpeg | RenderError::Decode { .. }),
            "cut at {cut}: {e}"
        );
    }
    // Cut just before its end-of-image marker, the scan is whole but the file is not.
    let e = Image::decode(&jpeg[..jpeg.len() - 2]).unwrap_err();
    assert!(matches!(e, RenderError::TruncatedJpeg), "{e:?}");
    assert!(e.to_string().contains("truncated JPEG"), "{e}");
}

/// Box averaging: a 2×2 checkerboard of 0 and 255 per 2×2 block averages to 128 (rounded);
/// a uniform picture stays uniform at any ratio.
#[test]
fn downscaling_averages_boxes() {
    let mut img = Image::new(8, 6, Rgb::BLACK).unwrap();
    for y in 0..6 {
        for x in 0..8 {
            if (x + y) % 2 == 0 {
                img.put(x, y, Rgb::WHITE);
            }
        }
    }
    let small = img.downscaled(4, 3).unwrap();
    assert_eq!((small.width(), small.height()), (4, 3));
    assert!(small.as_bytes().iter().all(|&b| b == 128));
    let flat = Image::new(37, 23, Rgb([9, 99, 199]))
        .unwrap()
        .downscaled(10, 7)
        .unwrap();
    assert!(flat.as_bytes().chunks(3).all(|c| c == [9, 99, 199]));
    // Never larger than the source.
    let same = flat.downscaled(100, 100).unwrap();
    assert_eq!((same.width(), same.height()), (10, 7));
}
