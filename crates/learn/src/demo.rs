//! The project's own demo model: cafm-synth heads through the same pipeline as
//! `build-model`, plus a synthetic cat9 landmark file fitted by `fit-dataset`.

use std::fmt::Write as _;
use std::path::PathBuf;

use cafm_model::{Landmark, LandmarkScheme, MorphableModel, Provenance};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

use crate::{Alignment, BuildError, BuildOptions, Components, MeshSet, build_model};

/// Seed of the demo population (cafm-synth) and of the demo landmarks.
pub const DEMO_SEED: u64 = 2008;
/// Number of generated heads the demo model is built from.
pub const DEMO_HEADS: usize = 50;
/// Components of the demo model.
pub const DEMO_COMPONENTS: usize = 20;
/// Rows of the demo landmark file.
pub const DEMO_LANDMARK_ROWS: usize = 100;

/// The demo training set: [`DEMO_HEADS`] cafm-synth heads of seed [`DEMO_SEED`],
/// named `head_00.obj`, … (in memory; nothing is written).
pub fn demo_mesh_set() -> Result<MeshSet, BuildError> {
    let meshes = cafm_synth::heads(DEMO_SEED, DEMO_HEADS)
        .into_iter()
        .enumerate()
        .map(|(i, m)| (PathBuf::from(format!("head_{i:02}.obj")), m))
        .collect();
    MeshSet::new(meshes)
}

/// The demo model: [`demo_mesh_set`] built with similarity alignment and
/// [`DEMO_COMPONENTS`] components, carrying the template's `cat9` scheme (one
/// vertex per landmark).
///
/// Mean, basis and σ are rounded to `f32` precision (and stored as `f64`): the SVD's
/// last bits may differ between CPUs whose SIMD paths differ, and rounding makes the
/// committed fixture reproducible bit for bit everywhere (a relative change of
/// ~6·10⁻⁸, far below anything a demo needs).
pub fn demo_model() -> Result<MorphableModel, BuildError> {
    let set = demo_mesh_set()?;
    let options = BuildOptions {
        alignment: Alignment::Similarity,
        components: Components::Count(DEMO_COMPONENTS),
    };
    let (model, summary) = build_model(&set, &options)?;
    let round = |x: &f64| f64::from(*x as f32);
    let mean = model
        .mean()
        .iter()
        .map(|p| [round(&p[0]), round(&p[1]), round(&p[2])])
        .collect();
    let basis = (0..model.component_count())
        .flat_map(|i| model.component(i).iter().map(round))
        .collect();
    let sigma = model.sigma().iter().map(round).collect();
    let description = format!(
        "cafm demo model: {DEMO_HEADS} procedural cat-like heads from cafm-synth (seed {DEMO_SEED}), \
         values rounded to f32; {}",
        summary.description()
    );
    let mut demo = MorphableModel::new(
        mean,
        basis,
        sigma,
        model.triangles().to_vec(),
        Provenance {
            description,
            path: None,
            sha256: None,
        },
    )?;
    let template = cafm_synth::Template::new();
    demo.add_scheme(LandmarkScheme {
        name: "cat9".into(),
        landmarks: template
            .cat9()
            .iter()
            .map(|&(name, v)| Landmark {
                name: name.into(),
                weights: vec![(v, 1.0)],
            })
            .collect(),
    })?;
    Ok(demo)
}

/// A rotation `R = R_z(roll)·R_x(pitch)·R_y(yaw)` (radians), row-major.
fn rotation(yaw: f64, pitch: f64, roll: f64) -> [[f64; 3]; 3] {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    let ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]];
    let rz = [[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]];
    let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| -> [[f64; 3]; 3] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
    };
    mul(rz, mul(rx, ry))
}

/// The demo landmark file (the project's CSV: `image,image_height,<name>_x,<name>_y,…`
/// for the cat9 names, pixels, origin top-left, y down): [`DEMO_LANDMARK_ROWS`] rows,
/// each the cat9 landmarks of a random shape `αᵢ ~ N(0, σᵢ²)` of `model` under a
/// random weak-perspective pose (eq. 3: `u = f·Pr·R·X + t`, then `y ↦ H − y`), with
/// N(0, 1 px²) noise per coordinate; every 20th row (from row 7) has one landmark
/// missing (empty cells). Seeded with [`DEMO_SEED`], so the text is reproducible.
pub fn demo_landmarks_csv(model: &MorphableModel) -> Result<String, BuildError> {
    let scheme = model
        .scheme("cat9")
        .ok_or_else(|| BuildError::InvalidOption {
            option: "model",
            message: "has no cat9 landmark scheme".into(),
        })?;
    let mut rng = ChaCha8Rng::seed_from_u64(DEMO_SEED);
    let mut out = String::from("image,image_height");
    for l in &scheme.landmarks {
        let _ = write!(out, ",{0}_x,{0}_y", l.name);
    }
    out.push('\n');
    let deg = std::f64::consts::PI / 180.0;
    let normal = |sd: f64| {
        Normal::new(0.0, sd).map_err(|e| BuildError::InvalidOption {
            option: "sigma",
            message: e.to_string(),
        })
    };
    let (pitch_d, roll_d) = (normal(8.0 * deg)?, normal(10.0 * deg)?);
    for row in 0..DEMO_LANDMARK_ROWS {
        let alpha: Vec<f64> = model
            .sigma()
            .iter()
            .map(|s| s * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng))
            .collect();
        let points = model.landmarks(scheme, &alpha)?;
        let height = [360.0, 480.0, 600.0][rng.random_range(0..3)];
        let width = height * 4.0 / 3.0;
        let r = rotation(
            rng.random_range(-35.0..35.0) * deg,
            pitch_d.sample(&mut rng),
            roll_d.sample(&mut rng),
        );
        let f = height * rng.random_range(0.22..0.32);
        let t = [
            width / 2.0 + rng.random_range(-0.05..0.05) * width,
            height / 2.0 + rng.random_range(-0.05..0.05) * height,
        ];
        let missing = (row % 20 == 7).then(|| rng.random_range(0..points.len()));
        let _ = write!(out, "demo_{row:03}.png,{height}");
        for (j, x) in points.iter().enumerate() {
            let u = [0, 1].map(|c| f * (r[c][0] * x[0] + r[c][1] * x[1] + r[c][2] * x[2]) + t[c]);
            let noise: [f64; 2] = [
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
            ];
            if missing == Some(j) {
                out.push_str(",,");
            } else {
                let _ = write!(
                    out,
                    ",{:.2},{:.2}",
                    u[0] + noise[0],
                    height - (u[1] + noise[1])
                );
            }
        }
        out.push('\n');
    }
    Ok(out)
}
