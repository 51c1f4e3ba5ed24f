//! The library speaks of a run's options by their field names (`threads`, `out`); here each
//! has its command-line flag, and a dataset error is shown with the flags it is about.

use cafm::dataset::{DatasetError, RunOption};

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
    }
}
