//! Texture speed: extracting one 1024² texture from one photo (projection, z-buffer,
//! sampling, mirror fill, pull-push, dilation) against the same run's baseline, decoding
//! that photo (a 500 × 375 JPEG) and encoding the 1024² RGBA PNG, which every texture
//! needs anyway. The bar: the texture adds at most a few times that baseline.
//!
//! The photo is the demo model's head, painted with the procedural texture and drawn by
//! the rasteriser at a three-quarter view (no outside data). Preparing the layout (texel
//! map, mirror texels) happens once per model and run, and is measured apart.
//! The ratios are printed after criterion's numbers.

use std::hint::black_box;
use std::time::Duration;

use cafm::camera::{EulerAngles, Rotation, WeakPerspective};
use cafm::render::{Image, Photo, Rgb};
use cafm::texture::{Accumulator, Layout, PhotoView, paint_procedural, photograph};
use cafm::uv::UvAtlas;
use criterion::Criterion;

const SIZE: u32 = 1024;
const PHOTO_W: u32 = 500;
const PHOTO_H: u32 = 375;

fn main() {
    let model = cafm::demo::demo_model().expect("the demo model");
    let mean_mesh = model.mesh(&[]).expect("the mean shape");
    let atlas = UvAtlas::unwrap(&mean_mesh).expect("an atlas");
    let mean = mean_mesh.positions;
    let layout = Layout::new(&atlas, &mean, SIZE).expect("a layout");
    let painted = paint_procedural(&layout, &mean).expect("a painting");
    // The head fills most of the photo's height, turned 20°.
    let (lo, hi) = mean.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p[1]), hi.max(p[1]))
    });
    let camera = WeakPerspective {
        scale: 300.0 / (hi - lo),
        rotation: Rotation::from_angles(EulerAngles {
            pitch: 5.0,
            yaw: 20.0,
            roll: 0.0,
        }),
        translation: [250.0, 187.5],
    };
    let drawn = photograph(
        &layout,
        &mean,
        &camera,
        &painted,
        [PHOTO_W, PHOTO_H],
        Rgb([90, 90, 90]),
    )
    .expect("a photo");
    let jpeg = drawn.encode_jpeg(90).expect("a JPEG");
    let photo = Photo::decode(&jpeg).expect("decoded").image;
    let texture = |photo: &Image| {
        let mut acc = Accumulator::new(&layout);
        acc.add(
            &layout,
            &PhotoView {
                shape: &mean,
                camera: &camera,
                photo,
            },
        )
        .expect("extracted");
        acc.finish(&layout).expect("a texture")
    };
    let done = texture(&photo);
    println!(
        "demo head, {SIZE}² texture from a {PHOTO_W} × {PHOTO_H} JPEG ({} bytes): {:?}",
        jpeg.len(),
        done.stats
    );

    let mut c = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(4))
        .configure_from_args();
    let mut g = c.benchmark_group("texture_1024");
    g.sample_size(20);
    g.bench_function("baseline_decode_jpeg", |b| {
        b.iter(|| Photo::decode(black_box(&jpeg)).expect("decoded"))
    });
    g.bench_function("baseline_encode_png", |b| {
        b.iter(|| black_box(&done.image).encode_png().expect("encoded"))
    });
    g.bench_function("extract", |b| b.iter(|| texture(black_box(&photo))));
    g.finish();

    let budget = Duration::from_secs(1);
    let decode = 1e-6
        * cafm_benches::time_per(budget, 10, |_| {
            black_box(Photo::decode(&jpeg).expect("decoded"));
        });
    let encode = 1e-6
        * cafm_benches::time_per(budget, 4, |_| {
            black_box(done.image.encode_png().expect("encoded"));
        });
    let extract = 1e-6
        * cafm_benches::time_per(budget, 4, |_| {
            black_box(texture(&photo));
        });
    let once = Duration::from_millis(1);
    let layout_once = 1e-6
        * cafm_benches::time_per(once, 1, |_| {
            black_box(Layout::new(&atlas, &mean, SIZE).expect("a layout"));
        });
    println!(
        "layout (once per model and size): {:.0} ms",
        layout_once * 1e3
    );
    println!(
        "ratio: decode {:.2} ms + encode {:.2} ms = baseline {:.2} ms; extract {:.2} ms = \
         {:.2}× the baseline (means over 1 s each)",
        decode * 1e3,
        encode * 1e3,
        (decode + encode) * 1e3,
        extract * 1e3,
        extract / (decode + encode)
    );
}
