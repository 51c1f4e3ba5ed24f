//! `.gltf` bytes through `cafm_mesh::read_bytes` (`cafm_fuzz::mesh::read`, the entry
//! point the replay test uses): any result but a panic, abort or huge allocation is fine.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    cafm_fuzz::mesh::read("gltf", data);
});
