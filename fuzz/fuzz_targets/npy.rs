//! `.npy` bytes through the release loader (`MorphableModel::from_cafm_release_bytes`,
//! the entry point the replay test uses). The first byte picks which of the four
//! release files the rest replaces; the other three are a valid tiny release, so the
//! input reaches both the float64 and the integer reader and the cross-file checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = cafm_fuzz::model::release_with(data);
});
