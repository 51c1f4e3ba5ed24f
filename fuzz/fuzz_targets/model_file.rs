//! Model-file bytes through `MorphableModel::from_model_file_bytes`. An input that
//! does not start with the magic is taken as a body and wrapped in a header with the
//! right length and SHA-256 (what a forger does), so the fuzzer reaches the bincode
//! decoder instead of stopping at the checksum.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = cafm_fuzz::model::model_file(data);
});
