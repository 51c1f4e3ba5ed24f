//! The project's own demo model and landmark file (`fixtures/demo`), generated from
//! code alone so that `cargo xtask fit-dataset` runs on a fresh clone; nothing here is
//! derived from the CAFM release.
//!
//! - [`demo_model`]: [`DEMO_HEADS`] procedural heads of `cafm-synth` through the same
//!   pipeline as `build-model` (`cafm-learn`: generalised Procrustes, thin-SVD PCA),
//!   carrying the template's `cat9` scheme.
//! - [`write_demo_landmarks`]: [`DEMO_LANDMARK_ROWS`] rows of `cafm-dataset`'s one
//!   synthetic-row generator ([`synthetic_rows`]: α ~ N(0, σ²), a weak-perspective pose
//!   with `R = Rz(roll)·Ry(yaw)·Rx(pitch)` from `cafm-camera`, eq. 3, pixel noise),
//!   written by [`write_synthetic`] in the project's CSV format.
//!
//! This crate sits above the pure ones: `cafm-synth` stays a generator of meshes and
//! `cafm-learn` a model builder, neither knows about the demo.
//!
//! ```no_run
//! # fn main() -> Result<(), cafm_demo::DemoError> {
//! let model = cafm_demo::demo_model()?;
//! model.write_model_file(std::path::Path::new("model.cafm"))?;
//! cafm_demo::write_demo_landmarks(&model, std::path::Path::new("landmarks.csv"))?;
//! # Ok(())
//! # }
//! ```

use std::path::{Path, PathBuf};

use cafm_dataset::{
    DatasetError, InputFormat, SyntheticRow, SyntheticSpec, synthetic_rows, write_synthetic,
};
use cafm_learn::{Alignment, BuildError, BuildOptions, Components, MeshSet, build_model};
use cafm_model::{Landmark, LandmarkScheme, ModelError, MorphableModel, Provenance, Spread};

/// Seed of the demo population (cafm-synth) and of the demo landmarks.
pub const DEMO_SEED: u64 = 2008;
/// Number of generated heads the demo model is built from.
pub const DEMO_HEADS: usize = 50;
/// Components of the demo model.
pub const DEMO_COMPONENTS: usize = 20;
/// Rows of the demo landmark file.
pub const DEMO_LANDMARK_ROWS: usize = 100;
/// Image height H of the demo landmark rows, in pixels.
pub const DEMO_IMAGE_HEIGHT: f64 = 480.0;
/// Standard deviation of the demo landmarks' pixel noise: 1 px, so the MAP weight of
/// eq. 8 for the demo model (σ = the data's spread) is λ = σ_noise² = 1.
pub const DEMO_NOISE_PX: f64 = 1.0;

/// What can go wrong while generating the demo.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DemoError {
    /// Building the model from the generated heads failed.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// Assembling the model or writing its file failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Generating or writing the landmark rows failed (the error names the file).
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The model given to [`write_demo_landmarks`] has no `cat9` scheme.
    #[error("the model has no cat9 landmark scheme (the demo landmarks are cat9 points)")]
    NoCat9Scheme,
}

/// The demo training set: [`DEMO_HEADS`] cafm-synth heads of seed [`DEMO_SEED`],
/// named `head_00.obj`, … (in memory; nothing is written).
pub fn demo_mesh_set() -> Result<MeshSet, DemoError> {
    let meshes = cafm_synth::heads(DEMO_SEED, DEMO_HEADS)
        .into_iter()
        .enumerate()
        .map(|(i, m)| (PathBuf::from(format!("head_{i:02}.obj")), m))
        .collect();
    Ok(MeshSet::new(meshes)?)
}

/// The demo model: [`demo_mesh_set`] built with similarity alignment and
/// [`DEMO_COMPONENTS`] components, carrying the template's `cat9` scheme (one
/// vertex per landmark).
///
/// Mean, basis and σ are rounded to `f32` precision (and stored as `f64`): the SVD's
/// last bits may differ between CPUs whose SIMD paths differ, and rounding makes the
/// committed fixture reproducible bit for bit everywhere (a relative change of
/// ~6·10⁻⁸, far below anything a demo needs).
pub fn demo_model() -> Result<MorphableModel, DemoError> {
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

/// How the demo landmark rows are drawn: [`DEMO_LANDMARK_ROWS`] rows of seed
/// [`DEMO_SEED`], `αᵢ ~ N(0, σᵢ²)` (the demo model's σ is the data's spread),
/// [`DEMO_NOISE_PX`] noise, [`DEMO_IMAGE_HEIGHT`] px images, 1 % of the landmarks
/// missing; the pose ranges are [`synthetic_rows`]'.
pub fn demo_landmark_spec() -> SyntheticSpec {
    SyntheticSpec {
        rows: DEMO_LANDMARK_ROWS,
        seed: DEMO_SEED,
        noise_px: DEMO_NOISE_PX,
        image_height: DEMO_IMAGE_HEIGHT,
        spread: Spread::Sigma,
        missing_probability: 0.01,
    }
}

/// Writes the demo landmark file to `path` (the project's CSV: `image,<name>_x,<name>_y,…,
/// image_height` for the cat9 names, pixels, origin top-left, y down, empty cells for
/// missing points) and returns the number of rows: [`demo_landmark_spec`]'s rows of
/// [`synthetic_rows`] for `model`'s `cat9` scheme, images named `demo_000.png`, … and
/// pixels rounded to 0.01 px (so the last bits of `sin`/`cos`, which differ between
/// maths libraries, do not reach the committed text).
pub fn write_demo_landmarks(model: &MorphableModel, path: &Path) -> Result<u64, DemoError> {
    let scheme = model.scheme("cat9").ok_or(DemoError::NoCat9Scheme)?;
    let rows = synthetic_rows(model, scheme, demo_landmark_spec())?;
    let round = |v: f64| (v * 100.0).round() / 100.0;
    let rows = rows.enumerate().map(|(i, row)| {
        row.map(|row| SyntheticRow {
            image: format!("demo_{i:03}.png"),
            pixels: row.pixels.iter().map(|p| p.map(|q| q.map(round))).collect(),
            ..row
        })
    });
    Ok(write_synthetic(path, InputFormat::Csv, scheme, rows)?)
}
