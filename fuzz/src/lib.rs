//! The fuzz targets' entry points, one module per library crate. Each module is plain
//! Rust (no fuzzer dependency) and is also compiled into that crate's
//! `tests/fuzz_corpus.rs`, which replays `fuzz/corpus` and `fuzz/regressions` on stable
//! Rust: the fuzzer and the replay run the same code.

pub mod dataset;
pub mod mesh;
pub mod model;
