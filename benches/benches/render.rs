//! Overlay speed: one overlay (a 2484-triangle mesh over a 500 × 375 picture) against PNG
//! encoding alone, and the whole 200-photo `fit-dataset --outputs params,overlays` job on
//! 2 threads against a same-run baseline that only decodes the 200 JPEGs and encodes and
//! writes 200 PNGs of the same sizes (2 threads), plus the same job without overlays.
//!
//! Uses the released model (`CAFM_MODEL_DIR`) and the CAT photos (`CAFM_CAT9_PHOTOS_DIR`)
//! when set; without the model the one-overlay bench draws a sphere of 2484 triangles and
//! the 200-photo group is skipped. The ratios are printed after criterion's numbers.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use cafm::camera::{EulerAngles, ImageFrame, Rotation, WeakPerspective};
use cafm::dataset::{
    OverlayCaption, OverlayScene, RunOptions, draw_overlay, overlay_vertices, run,
};
use cafm::model::MorphableModel;
use cafm::render::{Image, Rgb};
use criterion::Criterion;
use rayon::prelude::*;

/// A sphere with `2·rings·segs` triangles (27 × 46 × 2 = 2484), y-up, outward CCW.
fn sphere(rings: usize, segs: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    for i in 0..=rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
            v.push([th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()]);
        }
    }
    let idx = |i: usize, j: usize| (i * segs + j % segs) as u32;
    let mut t = Vec::new();
    for i in 0..rings {
        for j in 0..segs {
            t.push([idx(i, j), idx(i, j + 1), idx(i + 1, j)]);
            t.push([idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)]);
        }
    }
    (v, t)
}

/// A photo-like 500 × 375 picture (a smooth gradient with texture).
fn photo() -> Image {
    let mut img = Image::new(500, 375, Rgb::BLACK).expect("picture");
    for y in 0..375 {
        for x in 0..500 {
            let n = ((x * 7919 + y * 104729) % 61) as u8;
            img.put(x, y, Rgb([(x / 2) as u8 ^ n, (y / 2) as u8, 128 + n]));
        }
    }
    img
}

fn photos_job(model: &MorphableModel, photos: &Path, out: &Path, outputs: &str) -> u64 {
    let mut o = RunOptions::new(photos);
    o.out = out.to_path_buf();
    o.outputs = outputs.parse().expect("outputs");
    o.threads = Some(2);
    run(model, o, &mut |_| {}).expect("run").fitted
}

fn jpegs(dir: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("photos folder") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "jpg") {
                v.push(p);
            }
        }
    }
    v.sort();
    v
}

/// The baseline: decode every JPEG, encode it as PNG and write it, on a 2-thread pool.
fn decode_encode(pool: &rayon::ThreadPool, files: &[PathBuf], out: &Path) -> usize {
    pool.install(|| {
        files
            .par_iter()
            .enumerate()
            .map(|(i, f)| {
                let img = Image::decode(&std::fs::read(f).expect("read")).expect("decode");
                let png = img.encode_png().expect("encode");
                cafm::atomic::write(&out.join(format!("{i}.png")), &png).expect("write");
                png.len()
            })
            .sum()
    })
}

fn mean_secs(n: usize, mut f: impl FnMut()) -> f64 {
    f();
    let start = Instant::now();
    for _ in 0..n {
        f();
    }
    start.elapsed().as_secs_f64() / n as f64
}

fn main() {
    let model = std::env::var_os("CAFM_MODEL_DIR")
        .map(|d| MorphableModel::load(Path::new(&d)).expect("CAFM_MODEL_DIR model"));
    let (positions, triangles) = match &model {
        Some(m) => (m.mean().to_vec(), m.triangles().to_vec()),
        None => sphere(27, 46),
    };
    println!(
        "overlay mesh: {} ({} triangles)",
        if model.is_some() {
            "released CAFM mean"
        } else {
            "sphere (CAFM_MODEL_DIR not set)"
        },
        triangles.len()
    );
    // Pose it to fill most of a 500 × 375 picture, turned a little.
    let (lo, hi) = positions.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    let scale = 300.0 / (hi[1] - lo[1]).max(hi[0] - lo[0]);
    let camera = WeakPerspective {
        scale,
        rotation: Rotation::from_angles(EulerAngles {
            pitch: 8.0,
            yaw: 20.0,
            roll: 5.0,
        }),
        translation: [250.0, 187.5],
    };
    let frame = ImageFrame {
        height: Some(375.0),
    };
    let vertices = overlay_vertices(&positions, &camera, &frame);
    let input: Vec<Option<[f64; 2]>> = vertices
        .iter()
        .step_by(vertices.len() / 9)
        .take(9)
        .map(|v| Some([v[0] + 3.0, v[1] - 2.0]))
        .collect();
    let fitted: Vec<[f64; 2]> = vertices
        .iter()
        .step_by(vertices.len() / 9)
        .take(9)
        .map(|v| [v[0], v[1]])
        .collect();
    let scene = OverlayScene {
        caption: OverlayCaption {
            image: "CAT_00/00000001_000.jpg",
            scale,
            angles: camera.rotation.to_angles(),
            rmse: 3.6,
        },
        height: Some(375.0),
        input: &input,
        fitted: &fitted,
        vertices: &vertices,
        triangles: &triangles,
    };
    let background = photo();

    let mut c = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    let mut g = c.benchmark_group("overlay_500x375");
    g.bench_function("draw", |b| {
        b.iter(|| draw_overlay(Some(background.clone()), black_box(&scene)).expect("draw"))
    });
    let drawn = draw_overlay(Some(background.clone()), &scene).expect("draw");
    g.bench_function("draw_and_encode_png", |b| {
        b.iter(|| {
            draw_overlay(Some(background.clone()), black_box(&scene))
                .expect("draw")
                .encode_png()
                .expect("encode")
        })
    });
    g.bench_function("baseline_encode_png", |b| {
        b.iter(|| black_box(&drawn).encode_png().expect("encode"))
    });
    g.finish();

    let photos = std::env::var_os("CAFM_CAT9_PHOTOS_DIR").map(PathBuf::from);
    let (Some(model), Some(photos)) = (model, photos) else {
        println!("200-photo job skipped: set CAFM_MODEL_DIR and CAFM_CAT9_PHOTOS_DIR");
        return;
    };
    let tmp = tempfile::tempdir().expect("temp folder");
    let files = jpegs(&photos);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    let base_dir = tmp.path().join("baseline");
    std::fs::create_dir_all(&base_dir).expect("baseline folder");
    let mut g = c.benchmark_group("photos_200_2threads");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(20));
    g.bench_function("fit_dataset_params", |b| {
        b.iter(|| photos_job(&model, &photos, &tmp.path().join("p"), "params"))
    });
    g.bench_function("fit_dataset_params_overlays", |b| {
        b.iter(|| photos_job(&model, &photos, &tmp.path().join("o"), "params,overlays"))
    });
    g.bench_function("baseline_decode_jpeg_encode_png", |b| {
        b.iter(|| decode_encode(&pool, &files, &base_dir))
    });
    g.finish();

    // Same-run ratios (means of 5 runs each, interleaved with nothing else).
    let t_params = mean_secs(5, || {
        photos_job(&model, &photos, &tmp.path().join("p"), "params");
    });
    let t_overlays = mean_secs(5, || {
        photos_job(&model, &photos, &tmp.path().join("o"), "params,overlays");
    });
    let t_base = mean_secs(5, || {
        decode_encode(&pool, &files, &base_dir);
    });
    println!(
        "{} photos, 2 threads: params {:.3} s, params+overlays {:.3} s, decode+encode baseline {:.3} s; \
         overlay cost (difference) / baseline = {:.2}, whole job / baseline = {:.2}",
        files.len(),
        t_params,
        t_overlays,
        t_base,
        (t_overlays - t_params) / t_base,
        t_overlays / t_base
    );
}
