//! Fuzz entry points for `cafm-dataset`'s landmark readers. Plain Rust with no fuzzer
//! dependency: the fuzz targets call it, and `crates/dataset/tests/fuzz_corpus.rs`
//! includes this very file to replay the corpus on stable Rust.

use std::path::Path;
use std::sync::OnceLock;

use cafm_dataset::{InputFormat, InputRow, LandmarkReader};
use cafm_model::LandmarkScheme;

/// Reads every row of `data` as `format` (`None`: detected) with `scheme`; returns the
/// format read and the number of rows read, or `None` when the input was refused at open
/// time.
fn rows(
    data: &[u8],
    format: Option<InputFormat>,
    scheme: &LandmarkScheme,
) -> Option<(InputFormat, usize)> {
    let reader =
        LandmarkReader::from_bytes(Path::new("fuzz.csv"), data.to_vec(), format, scheme, None)
            .ok()?;
    let format = reader.format();
    // A reader error ends the input (as it ends a run).
    Some((format, reader.take_while(Result::is_ok).count()))
}

/// A built-in scheme, made once per process: the readers only borrow it, and making it per
/// input would cost more than reading most inputs.
fn scheme(
    cell: &'static OnceLock<LandmarkScheme>,
    make: fn() -> LandmarkScheme,
) -> &'static LandmarkScheme {
    cell.get_or_init(make)
}

/// The project's CSV with the `cat9` scheme: detected, then forced as `csv` unless the
/// detection already chose `csv` (the same read again would add nothing).
pub fn csv(data: &[u8]) {
    static CAT9: OnceLock<LandmarkScheme> = OnceLock::new();
    let cat9 = scheme(&CAT9, LandmarkScheme::cat9);
    if rows(data, None, cat9).is_none_or(|(format, _)| format != InputFormat::Csv) {
        let _ = rows(data, Some(InputFormat::Csv), cat9);
    }
}

/// The released dataset's CSV, forced as `cafm15` with the `cafm13` scheme.
pub fn cafm15(data: &[u8]) {
    static CAFM13: OnceLock<LandmarkScheme> = OnceLock::new();
    let _ = rows(
        data,
        Some(InputFormat::Cafm15),
        scheme(&CAFM13, LandmarkScheme::cafm13),
    );
}

/// A CAT `.cat` file with no JPEG beside it.
pub fn cat(data: &[u8]) {
    let _ = InputRow::from_cat9_bytes(Path::new("fuzz.jpg.cat"), data, None, None);
}

/// A valid `.cat` file.
pub const VALID_CAT: &[u8] = b"9 10 20 30 20 20 30 5 5 8 3 12 6 28 6 32 3 35 5 \n";

/// The JPEG size reader, through a valid `.cat` file with `data` as its JPEG.
pub fn jpeg(data: &[u8]) {
    let _ = InputRow::from_cat9_bytes(Path::new("fuzz.jpg.cat"), VALID_CAT, Some(data), None);
}
