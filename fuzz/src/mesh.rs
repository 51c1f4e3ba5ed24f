//! Fuzz entry points for `cafm-mesh`'s readers. Plain Rust with no fuzzer dependency:
//! the fuzz targets call it, and `crates/mesh/tests/fuzz_corpus.rs` includes this very
//! file to replay the corpus on stable Rust.

use std::path::Path;

/// Reads `data` as a mesh of the format `ext` names (`obj`, `ply`, `glb`, `gltf`)
/// through `cafm_mesh::read_bytes`; returns whether it parsed.
pub fn read(ext: &str, data: &[u8]) -> bool {
    cafm_mesh::read_bytes(Path::new(&format!("fuzz.{ext}")), data).is_ok()
}
