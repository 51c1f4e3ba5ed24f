//! The names in an output folder: the outputs a run publishes, the link that names the
//! current generation, the generations themselves and the lock.

use std::ffi::OsStr;

/// `params.csv`.
pub const PARAMS_FILE: &str = "params.csv";
/// `summary.json`.
pub const SUMMARY_FILE: &str = "summary.json";
/// `projected.npy`.
pub const PROJECTED_FILE: &str = "projected.npy";
/// `vertex_sigma.npy` (`uncertainty` output).
pub(crate) const VERTEX_SIGMA_FILE: &str = "vertex_sigma.npy";
/// `fitted_landmarks.csv`.
pub const LANDMARKS_FILE: &str = "fitted_landmarks.csv";
/// `swaps.csv`: the rows flagged by the label-swap check (`check_swaps`).
pub const SWAPS_FILE: &str = "swaps.csv";
/// The folder of per-row meshes.
pub const MESHES_DIR: &str = "meshes";
/// The folder of per-row overlays and the contact sheet (`overlays`, feature `overlays`).
pub const OVERLAYS_DIR: &str = "overlays";
/// The folder of per-row textures (`texture`, feature `texture`).
pub const TEXTURES_DIR: &str = "textures";
/// The file names of the reference's arrays (`cafm` output), in this order.
pub const CAFM_FILES: [&str; 6] = [
    "Scaler.npy",
    "Rotation.npy",
    "Angles.npy",
    "Translation.npy",
    "generated_Shape.npy",
    "transformed_Shape.npy",
];

/// The lock file in an output folder.
pub const LOCK_FILE: &str = ".cafm.lock";
/// The symlink naming the current generation.
pub const CURRENT_LINK: &str = "current";
/// Generation folders are named `.cafm-gen-RUN`.
pub const GENERATION_PREFIX: &str = ".cafm-gen-";

/// Every top-level name a run can publish.
pub(crate) fn is_output_name(name: &str) -> bool {
    [
        PARAMS_FILE,
        SUMMARY_FILE,
        PROJECTED_FILE,
        LANDMARKS_FILE,
        MESHES_DIR,
        OVERLAYS_DIR,
        TEXTURES_DIR,
        VERTEX_SIGMA_FILE,
        SWAPS_FILE,
    ]
    .contains(&name)
        || CAFM_FILES.contains(&name)
}

/// Outputs that are folders.
pub(crate) fn is_dir_output(name: &str) -> bool {
    name == MESHES_DIR || name == OVERLAYS_DIR || name == TEXTURES_DIR
}

fn is_run_id(s: &str) -> bool {
    !s.is_empty() && s.len() <= 20 && s.bytes().all(|b| b.is_ascii_digit())
}

/// The run id of a generation folder's name (complete, or `….cafm.partial` while being
/// written), if it is one.
pub(crate) fn generation_run(name: &OsStr) -> Option<&str> {
    let run = name.to_str()?.strip_prefix(GENERATION_PREFIX)?;
    let run = run.strip_suffix(cafm_atomic::TEMP_SUFFIX).unwrap_or(run);
    is_run_id(run).then_some(run)
}

/// Whether a run replaces (or may delete) what is at the top-level name `name` of its
/// output folder: an output, `current`, a generation, the lock, or a temporary name.
pub(crate) fn is_replaced_by_a_run(name: &OsStr) -> bool {
    name.to_str()
        .is_some_and(|n| is_output_name(n) || n == CURRENT_LINK || n == LOCK_FILE)
        || generation_run(name).is_some()
        || cafm_atomic::is_temp_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generation_names_are_recognised_and_nothing_else() {
        assert_eq!(generation_run(OsStr::new(".cafm-gen-17")), Some("17"));
        assert_eq!(
            generation_run(OsStr::new(".cafm-gen-3.cafm.partial")),
            Some("3")
        );
        assert!(generation_run(OsStr::new(".cafm-gen-3.partial")).is_none());
        assert!(generation_run(OsStr::new(".cafm-gen-1a")).is_none());
        assert!(generation_run(OsStr::new(".cafm-gen-")).is_none());
        assert!(generation_run(OsStr::new(".cafm-gen-x y")).is_none());
        assert!(generation_run(OsStr::new("cafm-gen-1")).is_none());
    }
}
