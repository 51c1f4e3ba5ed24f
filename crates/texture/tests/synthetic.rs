//! Truth on synthetic data: a procedural texture painted in the demo model's atlas, rendered
//! by the rasteriser at known cameras into "photos", fitted from the true landmarks, then
//! extracted. PSNR is measured on the texels marked seen against the painted truth.

use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use cafm_fit::{FitOptions, Fitter, Landmarks};
use cafm_model::MorphableModel;
use cafm_render::{Image, Rgb, RgbaImage};
use cafm_texture::{Accumulator, Layout, PhotoView, SEEN, Texture, paint_procedural, photograph};
use cafm_trimesh::TriMesh;
use cafm_uv::UvAtlas;

const PHOTO: u32 = 512;
const SIZE: u32 = 512;

struct Setup {
    model: MorphableModel,
    layout: Layout,
    truth: RgbaImage,
    alpha: Vec<f64>,
    /// Texels of the face: mean-shape normal within 50° of +z.
    face: Vec<bool>,
}

fn setup() -> Setup {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/demo/model.cafm"
    );
    let model = MorphableModel::load(std::path::Path::new(path)).expect("the demo model");
    let mean = model.mean().to_vec();
    let atlas = UvAtlas::unwrap(&TriMesh {
        positions: mean.clone(),
        triangles: model.triangles().to_vec(),
    })
    .expect("an atlas");
    let layout = Layout::new(&atlas, &mean, SIZE).expect("a layout");
    let truth = paint_procedural(&layout, &mean).expect("a painting");
    // A head off the mean: half a σ on the first components, signs alternating.
    let alpha: Vec<f64> = model
        .sigma()
        .iter()
        .enumerate()
        .map(|(k, s)| {
            if k < 6 {
                0.5 * s * if k % 2 == 0 { 1.0 } else { -1.0 }
            } else {
                0.0
            }
        })
        .collect();
    let normals: Vec<[f64; 3]> = cafm_trimesh::vertex_normals(&TriMesh {
        positions: mean.clone(),
        triangles: model.triangles().to_vec(),
    });
    let n = (SIZE * SIZE) as usize;
    let face = (0..n)
        .map(|i| {
            layout
                .texels()
                .interpolate(layout.atlas(), i, &normals)
                .is_some_and(|v| v[2] / (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() > 0.64)
        })
        .collect();
    Setup {
        model,
        layout,
        truth,
        alpha,
        face,
    }
}

fn camera(yaw: f64) -> WeakPerspective {
    WeakPerspective {
        scale: 180.0,
        rotation: Rotation::from_angles(EulerAngles {
            pitch: 5.0,
            yaw,
            roll: 0.0,
        }),
        translation: [256.0, 250.0],
    }
}

/// The painted head drawn unlit at `camera` over grey: a photo whose colours are the truth.
fn photo(s: &Setup, shape: &[[f64; 3]], camera: &WeakPerspective) -> Image {
    photograph(
        &s.layout,
        shape,
        camera,
        &s.truth,
        [PHOTO, PHOTO],
        Rgb([90, 90, 90]),
    )
    .expect("a photo")
}

/// Fits the true landmarks of the photo at `yaw` and adds it to `acc`.
fn add_view(s: &Setup, yaw: f64, acc: &mut Accumulator) {
    let shape = s.model.shape(&s.alpha).expect("a shape").vertices;
    let cam = camera(yaw);
    let img = photo(s, &shape, &cam);
    let scheme = s.model.scheme("cat9").expect("cat9");
    let points = s
        .model
        .landmarks(scheme, &s.alpha)
        .expect("landmarks")
        .into_iter()
        .map(|p| Some(cam.project(p)))
        .collect();
    let fitter = Fitter::new(&s.model, scheme, FitOptions::for_model(&s.model)).expect("a fitter");
    let fit = fitter.fit(&Landmarks::new(points)).expect("a fit");
    let fitted = s.model.shape(&fit.alpha).expect("a shape").vertices;
    acc.add(
        &s.layout,
        &PhotoView {
            shape: &fitted,
            camera: &fit.camera,
            photo: &img,
        },
    )
    .expect("extracted");
}

/// PSNR against the truth and the count, over seen texels (of the face only, if asked).
fn psnr(s: &Setup, t: &Texture, face_only: bool) -> (f64, usize) {
    let (mut se, mut count) = (0.0, 0usize);
    for (i, (p, q)) in t.image.pixels().iter().zip(s.truth.pixels()).enumerate() {
        if p[3] == SEEN && (!face_only || s.face[i]) {
            for k in 0..3 {
                let d = f64::from(p[k]) - f64::from(q[k]);
                se += d * d;
            }
            count += 1;
        }
    }
    let mse = se / (3 * count.max(1)) as f64;
    (10.0 * (255.0f64 * 255.0 / mse).log10(), count)
}

fn single(s: &Setup, yaw: f64) -> Texture {
    let mut acc = Accumulator::new(&s.layout);
    add_view(s, yaw, &mut acc);
    acc.finish(&s.layout).expect("a texture")
}

#[test]
fn single_views_and_group_recover_the_painted_texture() {
    let s = setup();
    let face_total = s.face.iter().filter(|&&f| f).count();
    let mut best_single: f64 = 0.0;
    for yaw in [-40.0, -20.0, 0.0, 20.0, 40.0] {
        let t = single(&s, yaw);
        let (p, n) = psnr(&s, &t, false);
        let (pf, nf) = psnr(&s, &t, true);
        println!(
            "yaw {yaw:>5}: PSNR {p:.2} dB on {n} seen texels; face {pf:.2} dB on {nf} of \
             {face_total} face texels; {:?}",
            t.stats
        );
        if f64::abs(yaw) <= 20.0 {
            assert!(p >= 30.0, "yaw {yaw}: PSNR {p:.2} dB < 30");
        }
        best_single = best_single.max(pf);
        // No texel in the charts is left without a colour.
        assert_eq!(
            t.stats.seen + t.stats.mirrored + t.stats.filled,
            t.stats.inside
        );
    }
    let mut acc = Accumulator::new(&s.layout);
    for yaw in [-40.0, -20.0, 0.0, 20.0, 40.0] {
        add_view(&s, yaw, &mut acc);
    }
    let group = acc.finish(&s.layout).expect("a texture");
    let (pg, ng) = psnr(&s, &group, true);
    let coverage = ng as f64 / face_total as f64;
    println!(
        "group of 5: face PSNR {pg:.2} dB on {ng} texels ({:.1} % of the face); best single \
         view on its own face texels {best_single:.2} dB",
        100.0 * coverage
    );
    assert!(coverage >= 0.95, "group covers {:.3} of the face", coverage);
    assert!(
        pg >= best_single,
        "group {pg:.2} dB < best single {best_single:.2} dB"
    );
}
