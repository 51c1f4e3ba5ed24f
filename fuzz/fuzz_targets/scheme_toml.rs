//! Landmark-scheme TOML through `LandmarkScheme::from_toml_str` (vertex count 1256,
//! the CAFM topology).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    cafm_fuzz::model::scheme_toml(data);
});
