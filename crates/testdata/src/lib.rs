//! Test support: the one place tests find outside data, the one way they skip, and the one
//! configuration of the property tests ([`proptest_config`]).
//!
//! Outside data reaches tests only through environment variables ([`Data::var`]). When a
//! variable is unset, [`dir`] returns `None` after writing a `skipping: …` line straight to
//! the process's standard error — not through `eprintln!`, which the test harness captures
//! and hides for passing tests — so a skip is seen in every `cargo test` run. With
//! `CAFM_REQUIRE_DATA=1` (as `.ci/run` sets it) a missing variable is a test failure that
//! names it instead: CI cannot pass without using the data it provides.
//!
//! ```no_run
//! let Some(model_dir) = cafm_testdata::dir(cafm_testdata::Data::Model, "release_loads") else {
//!     return;
//! };
//! # let _ = model_dir;
//! ```

use std::io::Write;
use std::path::PathBuf;

/// The variable that turns a skip into a failure when set to `1`.
pub const REQUIRE_VAR: &str = "CAFM_REQUIRE_DATA";

/// A piece of outside data a test may need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Data {
    /// The released CAFM model folder (`meanFace.npy`, `PCA.npy`, `shapeEV.npy`, `mesh.npy`).
    Model,
    /// A folder of CAT `*.jpg.cat` annotations (sub-folders `CAT_00`, …).
    Cat9,
    /// CAT photos beside their annotations (`NAME.jpg` next to `NAME.jpg.cat`).
    Cat9Photos,
    /// A folder where `npm install gltf-validator` ran.
    GltfValidator,
}

impl Data {
    /// The environment variable naming the folder.
    pub fn var(self) -> &'static str {
        match self {
            Data::Model => "CAFM_MODEL_DIR",
            Data::Cat9 => "CAFM_CAT9_DIR",
            Data::Cat9Photos => "CAFM_CAT9_PHOTOS_DIR",
            Data::GltfValidator => "CAFM_GLTF_VALIDATOR_DIR",
        }
    }
}

/// Whether `CAFM_REQUIRE_DATA=1` is set (skips are failures).
pub fn required() -> bool {
    std::env::var_os(REQUIRE_VAR).is_some_and(|v| v == "1")
}

/// The folder for `data`, or `None` when its variable is unset or empty, after a visible
/// `skipping: TEST: VAR not set` line on standard error.
///
/// # Panics
/// When the variable is unset and `CAFM_REQUIRE_DATA=1`, or when it names something that
/// is not a folder: both are a misconfigured run, which must not pass as green.
pub fn dir(data: Data, test: &str) -> Option<PathBuf> {
    let var = data.var();
    match std::env::var_os(var).filter(|v| !v.is_empty()) {
        Some(v) => {
            let path = PathBuf::from(v);
            assert!(
                path.is_dir(),
                "{test}: {var} = {} is not a folder",
                path.display()
            );
            Some(path)
        }
        None => {
            assert!(
                !required(),
                "{test}: {var} is not set, and {REQUIRE_VAR}=1 makes a skip a failure"
            );
            skip(test, &format!("{var} not set"));
            None
        }
    }
}

/// Every folder in `needs`, or `None` (with one skip line naming the first missing one).
pub fn dirs<const N: usize>(needs: [Data; N], test: &str) -> Option<[PathBuf; N]> {
    let mut out = Vec::with_capacity(N);
    for d in needs {
        out.push(dir(d, test)?);
    }
    out.try_into().ok()
}

/// Writes `skipping: TEST: WHY` to the real standard error, past the harness's capture.
/// For skips for other reasons than a missing variable (a tmpfs that cannot be mounted, …).
pub fn skip(test: &str, why: &str) {
    // A closed or full stderr must not fail the test that only wanted to say it skipped.
    let _ = writeln!(std::io::stderr().lock(), "skipping: {test}: {why}");
}

/// The configuration of every property test in the project: `cases` cases drawn by ChaCha
/// from one fixed seed (the same cases on every machine and every run, so a failure
/// reproduces), and no failure-persistence files written into the source tree.
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases,
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6361_666d),
        failure_persistence: None,
        ..proptest::test_runner::Config::default()
    }
}
