//! Fuzz target `jpeg`: the bytes through `cafm_fuzz::dataset::jpeg`, the entry point the
//! replay test (`crates/dataset/tests/fuzz_corpus.rs`) also uses.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    cafm_fuzz::dataset::jpeg(data);
});
