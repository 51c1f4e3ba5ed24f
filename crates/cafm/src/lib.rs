//! CAFM: a 3D morphable model of cat-like animal faces.

pub use cafm_affine as affine;
pub use cafm_build as build;
pub use cafm_camera as camera;
pub use cafm_dataset as dataset;
pub use cafm_fit as fit;
pub use cafm_mesh as mesh;
pub use cafm_model as model;
pub use cafm_synth as synth;
