//! `.obj` bytes through the same entry point the replay test uses
//! (`cafm_mesh::read_bytes`, chosen by the extension): any result but a panic,
//! abort or huge allocation is fine.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = cafm_mesh::read_bytes(std::path::Path::new("fuzz.obj"), data);
});
