//! Outputs that would replace an input are refused, and output extensions must say what is
//! written: `model-report --json m.cafm` must not replace the model it reports on.
//!
//! The check itself is the library's (`cafm::atomic::guard`, the one that `fit-dataset`'s
//! engine uses too); here a command lists what it reads and names the flag of each output
//! it asks about.

use std::path::Path;

use anyhow::bail;
use cafm::atomic::Inputs;

/// The inputs of a command that reads a model: a model file, or the release folder's `.npy`
/// files.
pub fn with_model(path: &Path) -> Inputs {
    let mut inputs = Inputs::new();
    add_model(&mut inputs, path);
    inputs
}

/// Adds a model as [`cafm::model::MorphableModel::load`] reads it.
pub fn add_model<'a>(inputs: &'a mut Inputs, path: &Path) -> &'a mut Inputs {
    if path.is_dir() {
        inputs.dir("model", path, false, &|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| cafm::model::CAFM_RELEASE_FILES.contains(&n))
        })
    } else {
        inputs.file("model", path)
    }
}

/// Refuses the output file `out` (given with `flag`, e.g. `--out`) when it is one of the
/// inputs or an existing folder.
pub fn check_output(inputs: &Inputs, flag: &str, out: &Path) -> anyhow::Result<()> {
    inputs
        .check_file(out)
        .map_err(|e| anyhow::anyhow!("{flag} {e}"))
}

/// Refuses `out` unless its extension is one of `extensions` (lower case, without the dot;
/// compared case-insensitively): the file's name must say what is in it.
pub fn check_extension(what: &str, out: &Path, extensions: &[&str]) -> anyhow::Result<()> {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if ext.as_deref().is_some_and(|e| extensions.contains(&e)) {
        return Ok(());
    }
    let expected = extensions
        .iter()
        .map(|e| format!(".{e}"))
        .collect::<Vec<_>>()
        .join(" or ");
    bail!(
        "{what} {}: the file written is {expected}; name it so",
        out.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_name_the_flag_the_output_and_the_input() {
        let tmp = tempfile::tempdir().unwrap();
        let model = tmp.path().join("m.cafm");
        std::fs::write(&model, "model").unwrap();
        let link = tmp.path().join("hard.glb");
        std::fs::hard_link(&model, &link).unwrap();
        let inputs = with_model(&model);
        let err = check_output(&inputs, "--out", &link)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("--out ") && err.contains("hard.glb: that is the model"),
            "{err}"
        );
        assert!(err.contains("m.cafm"), "{err}");
        assert!(check_output(&inputs, "--out", &tmp.path().join("new.glb")).is_ok());
    }

    #[test]
    fn extensions_are_checked_case_insensitively() {
        assert!(check_extension("--out", Path::new("x.GLB"), &["glb"]).is_ok());
        let err = check_extension("--out", Path::new("m.cafm"), &["glb"]).unwrap_err();
        assert!(
            err.to_string().contains("m.cafm: the file written is .glb"),
            "{err}"
        );
        assert!(check_extension("--out", Path::new("noext"), &["obj", "ply"]).is_err());
    }
}
