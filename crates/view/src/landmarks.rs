//! One row of `fitted_landmarks.csv` (the fitted model's landmarks projected into the photo,
//! pixels, y down), found by an index of record offsets built once per generation.

use std::fs::File;
use std::io::{BufReader, Seek, SeekFrom};
use std::path::Path;

use cafm_dataset::LANDMARKS_FILE;

/// Where each record of a `fitted_landmarks.csv` starts.
#[derive(Debug)]
pub(crate) struct Index {
    /// The header: `image`, `NAME_x`, `NAME_y`, …, `image_height`.
    header: Vec<String>,
    /// Byte offset of each data record.
    offsets: Vec<u64>,
}

/// One fitted landmark of a row.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Point {
    /// The landmark's name.
    pub(crate) name: String,
    /// Pixel column, or `None` where the row has no value.
    pub(crate) x: Option<f64>,
    /// Pixel row (y down).
    pub(crate) y: Option<f64>,
}

impl Index {
    /// Indexes the file in `gen_dir`, or `None` when the run has none.
    pub(crate) fn build(gen_dir: &Path) -> Option<Index> {
        let file = File::open(gen_dir.join(LANDMARKS_FILE)).ok()?;
        let mut reader = csv::Reader::from_reader(BufReader::with_capacity(1 << 20, file));
        let header = reader.headers().ok()?.iter().map(str::to_string).collect();
        let mut offsets = Vec::new();
        let mut record = csv::ByteRecord::new();
        loop {
            let at = reader.position().byte();
            match reader.read_byte_record(&mut record) {
                Ok(true) => offsets.push(at),
                Ok(false) => break,
                Err(_) => return None,
            }
        }
        Some(Index { header, offsets })
    }

    /// The fitted landmarks of `row` (`None` if the file has no such row or `image` does
    /// not match it).
    pub(crate) fn points(&self, gen_dir: &Path, row: usize, image: &str) -> Option<Vec<Point>> {
        let mut file = File::open(gen_dir.join(LANDMARKS_FILE)).ok()?;
        file.seek(SeekFrom::Start(*self.offsets.get(row)?)).ok()?;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(BufReader::new(file));
        let record = reader.records().next()?.ok()?;
        if record.get(0)? != image {
            return None;
        }
        let num = |i: usize| record.get(i).and_then(|s| s.parse::<f64>().ok());
        let mut points = Vec::new();
        let mut i = 1;
        while i + 1 < self.header.len() {
            let Some(name) = self.header[i].strip_suffix("_x") else {
                break;
            };
            points.push(Point {
                name: name.to_string(),
                x: num(i),
                y: num(i + 1),
            });
            i += 2;
        }
        Some(points)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_row_by_its_offset() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(
            tmp.path().join(LANDMARKS_FILE),
            "image,eye_x,eye_y,nose_x,nose_y,image_height\na.jpg,1,2,3,4,10\n\"b,c.jpg\",5,6,,,10\n",
        )
        .unwrap();
        let index = Index::build(tmp.path()).unwrap();
        let p = index.points(tmp.path(), 1, "b,c.jpg").unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(
            (p[0].name.as_str(), p[0].x, p[0].y),
            ("eye", Some(5.0), Some(6.0))
        );
        assert_eq!(p[1].x, None);
        assert!(index.points(tmp.path(), 1, "a.jpg").is_none());
        assert!(index.points(tmp.path(), 2, "a.jpg").is_none());
    }
}
