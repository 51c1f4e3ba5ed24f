//! The library speaks of a run's options by their field names (`threads`, `out`); here each
//! has its command-line flag, and a dataset error is shown with the flags it is about.

use cafm::dataset::{DatasetError, RunOption};
use cafm::learn::BuildError;

/// The flag of an option of `fit-dataset` (and of `evaluate`, which shares the input's).
pub fn flag(option: RunOption) -> &'static str {
    match option {
        RunOption::Landmarks => "--landmarks",
        RunOption::Format => "--format",
        RunOption::Scheme => "--scheme",
        RunOption::Out => "--out",
        RunOption::Method => "--method",
        RunOption::Loss => "--loss",
        RunOption::Threads => "--threads",
        RunOption::Outputs => "--outputs",
        RunOption::ImageHeight => "--image-height",
        RunOption::GroupBy => "--group-by",
        RunOption::TextureSize => "--texture-size",
        RunOption::AutoLossScale => "--loss-scale auto",
        RunOption::CheckSwaps => "--check-swaps",
        RunOption::OverlayFormat => "--overlay-format",
        _ => "an option",
    }
}

/// `e` for the command line: led by the flags it is about (`--out: out: another run is
/// writing to this folder …`), the error itself kept as the cause.
pub fn dataset_error(e: DatasetError) -> anyhow::Error {
    let flags: Vec<&str> = e.options().iter().map(|o| flag(*o)).collect();
    let e = anyhow::Error::new(e);
    if flags.is_empty() {
        e
    } else {
        e.context(flags.join(", "))
    }
}

/// The flag a model-building error is about, if one (`build-model`, `model-report`).
fn learn_flag(e: &BuildError) -> Option<&'static str> {
    match e {
        BuildError::TooManyComponents { .. } | BuildError::NoComponents => Some("--components"),
        BuildError::UnknownAlignment { .. } => Some("--align"),
        BuildError::VarianceRange { .. } => Some("--variance"),
        BuildError::MeshVertexCount { .. } => Some("--meshes"),
        _ => None,
    }
}

/// `e` for the command line, led by the flag it is about (`--align: alignment "x": …`).
pub fn learn_error(e: BuildError) -> anyhow::Error {
    let flag = learn_flag(&e);
    let e = anyhow::Error::new(e);
    match flag {
        Some(flag) => e.context(flag),
        None => e,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_led_by_their_flags() {
        let e = dataset_error(DatasetError::NoThreads);
        assert_eq!(
            crate::ui::chain_message(&e),
            "--threads: invalid options: threads must be at least 1"
        );
        let e = dataset_error(DatasetError::Locked { path: "o".into() });
        assert!(
            crate::ui::chain_message(&e).starts_with("--out: o: another run is writing"),
            "{e:#}"
        );
        let e = dataset_error(DatasetError::IsAFolder { path: "d".into() });
        assert!(crate::ui::chain_message(&e).starts_with("d: is a folder"));
        let e = learn_error(BuildError::VarianceRange { value: 2.0 });
        assert_eq!(
            crate::ui::chain_message(&e),
            "--variance: the variance fraction 2 must be in (0, 1]"
        );
    }
}
