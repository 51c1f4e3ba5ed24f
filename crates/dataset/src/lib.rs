//! Landmark datasets in, fitted meshes and camera parameters out (CAFM §3.2):
//! the engine behind `cargo xtask fit-dataset`.
