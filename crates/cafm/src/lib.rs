//! CAFM: a 3D morphable model of cat-like animal faces (lion, tiger, puma, house cats),
//! and what it takes to use one: load it, make shapes, fit 2D landmarks, export meshes.
//!
//! ```
//! use cafm::prelude::*;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // A model: the CAFM release (`MorphableModel::load(path_to_release)`) or, as here,
//! // the project's own demo model, generated procedurally (same frame and cat9 scheme).
//! let model = cafm::demo::demo_model()?;
//! let scheme = model.scheme("cat9").ok_or("the demo model carries cat9")?;
//!
//! // The 9 points of a real CAT-dataset photo (375 × 500 px, y down): left eye, right
//! // eye, mouth, left ear 1–3, right ear 1–3.
//! let pixels = [
//!     [175.0, 160.0], [239.0, 162.0], [199.0, 199.0],
//!     [149.0, 121.0], [137.0, 78.0], [166.0, 93.0],
//!     [281.0, 101.0], [312.0, 96.0], [296.0, 133.0],
//! ];
//! let frame = ImageFrame { height: Some(500.0) }; // y ↦ H − y into the model's y-up frame
//! let landmarks = Landmarks::new(pixels.iter().map(|&p| Some(frame.from_pixel(p))).collect());
//!
//! // Minimise eq. 8 (Method::Exact by default; λ suited to the model's σ).
//! let fitter = Fitter::new(&model, scheme, FitOptions::for_model(&model))?;
//! let fit = fitter.fit(&landmarks)?;
//! assert!(fit.converged() && fit.rmse < 10.0 && fit.angles.yaw.abs() < 45.0); // a frontal cat
//! println!("scale {:.1} px/unit, yaw {:.1}°, RMSE {:.2} px", fit.camera.scale, fit.angles.yaw, fit.rmse);
//!
//! // Export the fitted shape S(α) (eq. 2) as binary glTF; OBJ and PLY work the same way.
//! let dir = tempfile::tempdir()?;
//! let mesh = model.mesh(&fit.alpha)?;
//! cafm::mesh::write(&dir.path().join("cat.glb"), &mesh, MeshFormat::Glb)?;
//! // The fitted landmarks, missing ones included, back in pixels.
//! let fitted: Vec<[f64; 2]> = fit.landmarks(&model, scheme)?.into_iter().map(|p| frame.to_pixel(p)).collect();
//! assert!((fitted[2][1] - 199.0).abs() < 10.0); // the mouth
//! # Ok(())
//! # }
//! ```
//!
//! The crates behind it, one idea each, are re-exported as modules: [`model`] (eq. 2, the
//! release loader, model files, landmark schemes), [`camera`] (eq. 3 and the angle and
//! pixel conventions), [`affine`] (the Gold Standard affine camera), [`fit`] (eq. 8:
//! Algorithm 1 and the exact minimiser), [`mesh`] (OBJ, PLY, glTF), [`dataset`] (whole
//! landmark files in, parameters and meshes out), [`eval`] (leave-one-landmark-out
//! evaluation and scheme calibration), [`learn`] (models from meshes, quality
//! measures, glTF morph targets), [`atomic`] (the one way cafm writes a file: temporary
//! file, renamed into place), [`synth`] (procedural heads) and [`demo`] (the project's
//! own demo model and landmarks, built from those heads), [`uv`] (the model's UV atlas);
//! with the feature `render`, `render` (pictures of models and fits), `texture` (textures
//! of fitted heads from photos) and fit-dataset's `overlays` and `texture` outputs. The everyday types are
//! in [`prelude`] and at the crate root.
//!
//! The paper's Algorithm 1 does not minimise its own objective (eq. 8); it is kept as
//! [`Method::Paper`] to reproduce the paper, while the default [`Method::Exact`] reaches a
//! stationary point of eq. 8 and never ends above Algorithm 1. Being right beats being
//! faithful to a flaw.

pub use cafm_affine as affine;
pub use cafm_atomic as atomic;
pub use cafm_camera as camera;
pub use cafm_dataset as dataset;
pub use cafm_demo as demo;
pub use cafm_eval as eval;
pub use cafm_fit as fit;
pub use cafm_learn as learn;
pub use cafm_mesh as mesh;
pub use cafm_model as model;
/// Pictures: the rasteriser, landmarks and captions (feature `render`, off by default).
#[cfg(feature = "render")]
pub use cafm_render as render;
pub use cafm_synth as synth;
/// Textures of fitted heads from photos (feature `render`, off by default).
#[cfg(feature = "render")]
pub use cafm_texture as texture;
pub use cafm_uv as uv;
/// The run viewer behind `cargo xtask view` (feature `view`, off by default).
#[cfg(feature = "view")]
pub use cafm_view as view;

pub use prelude::*;

/// The everyday types: `use cafm::prelude::*;`.
pub mod prelude {
    pub use cafm_camera::{EulerAngles, ImageFrame, Rotation, WeakPerspective};
    pub use cafm_fit::{FitError, FitOptions, FitResult, Fitter, Landmarks, Method};
    pub use cafm_mesh::{MeshError, MeshFormat, TriMesh};
    pub use cafm_model::{
        Landmark, LandmarkScheme, ModelError, MorphableModel, Shape, SigmaMeaning, Spread,
    };
}
