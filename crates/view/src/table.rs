//! `params.csv` read once per generation into columns: numbers as `f64` (empty cells as
//! NaN), other cells as text; plus each row's file stem, as fit-dataset names meshes and
//! overlays.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use serde_json::{Map, Value};

use crate::error::ViewError;

/// One column of `params.csv`.
#[derive(Debug)]
pub(crate) enum Column {
    /// Every non-empty cell is a number; empty cells are NaN.
    Num(Vec<f64>),
    /// Anything else, as written.
    Text(Vec<Box<str>>),
}

impl Column {
    fn push(&mut self, cell: &str) {
        match self {
            Column::Num(v) if cell.is_empty() => v.push(f64::NAN),
            Column::Num(v) => match cell.parse::<f64>() {
                Ok(x) => v.push(x),
                Err(_) => {
                    let mut t: Vec<Box<str>> = v.iter().map(|x| num_text(*x).into()).collect();
                    t.push(cell.into());
                    *self = Column::Text(t);
                }
            },
            Column::Text(v) => v.push(cell.into()),
        }
    }

    /// The cell as JSON: a number, `null` for an empty cell, `true`/`false`, or text.
    pub(crate) fn json(&self, row: usize) -> Value {
        match self {
            Column::Num(v) => {
                serde_json::Number::from_f64(v[row]).map_or(Value::Null, Value::Number)
            }
            Column::Text(v) => match &*v[row] {
                "" => Value::Null,
                "true" => Value::Bool(true),
                "false" => Value::Bool(false),
                s => Value::String(s.to_string()),
            },
        }
    }

    /// The cell as a number (NaN when empty or not a number).
    pub(crate) fn num(&self, row: usize) -> f64 {
        match self {
            Column::Num(v) => v[row],
            Column::Text(_) => f64::NAN,
        }
    }

    /// The cell as text (`""` for a number column).
    pub(crate) fn text(&self, row: usize) -> &str {
        match self {
            Column::Num(_) => "",
            Column::Text(v) => &v[row],
        }
    }
}

fn num_text(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else {
        format!("{x}")
    }
}

/// `params.csv` of one generation.
#[derive(Debug)]
pub(crate) struct Table {
    /// Column names, in file order.
    pub(crate) names: Vec<String>,
    /// Columns, parallel to `names`.
    pub(crate) columns: Vec<Column>,
    /// Row count.
    pub(crate) len: usize,
    /// Row of each image key (the first, if a key repeats).
    pub(crate) by_image: HashMap<Box<str>, u32>,
    /// Each row's file stem in `meshes/` and `overlays/` (fit-dataset's naming).
    pub(crate) stems: Vec<Box<str>>,
}

impl Table {
    /// Reads `path` (a `params.csv`).
    pub(crate) fn read(path: &Path) -> Result<Table, ViewError> {
        let file = std::fs::File::open(path).map_err(|e| ViewError::io(path, e))?;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(std::io::BufReader::with_capacity(1 << 20, file));
        let bad = |line: u64, reason: String| ViewError::Params {
            path: path.to_path_buf(),
            line,
            reason,
        };
        let names: Vec<String> = reader
            .headers()
            .map_err(|e| bad(1, e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        if names.first().map(String::as_str) != Some("image") {
            return Err(bad(1, "the first column is not `image`".into()));
        }
        let mut columns: Vec<Column> = names
            .iter()
            .map(|n| match n.as_str() {
                "image" | "status" | "reason" | "height_source" => Column::Text(Vec::new()),
                _ => Column::Num(Vec::new()),
            })
            .collect();
        let mut record = csv::StringRecord::new();
        let mut len = 0usize;
        loop {
            match reader.read_record(&mut record) {
                Ok(false) => break,
                Ok(true) => {}
                Err(e) => return Err(bad(len as u64 + 2, e.to_string())),
            }
            for (c, col) in columns.iter_mut().enumerate() {
                col.push(record.get(c).unwrap_or(""));
            }
            len += 1;
        }
        let mut by_image = HashMap::with_capacity(len);
        let mut namer = StemNamer::default();
        let mut stems = Vec::with_capacity(len);
        for row in 0..len {
            let image = columns[0].text(row);
            by_image.entry(image.into()).or_insert(row as u32);
            stems.push(namer.name(image, row as u64).into());
        }
        Ok(Table {
            names,
            columns,
            len,
            by_image,
            stems,
        })
    }

    /// The column named `name`.
    pub(crate) fn column(&self, name: &str) -> Option<&Column> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| &self.columns[i])
    }

    /// The row's image key.
    pub(crate) fn image(&self, row: usize) -> &str {
        self.columns[0].text(row)
    }

    /// A text cell of `name` (`""` when absent).
    pub(crate) fn text(&self, name: &str, row: usize) -> &str {
        self.column(name).map_or("", |c| c.text(row))
    }

    /// A numeric cell of `name` (NaN when absent or empty).
    pub(crate) fn num(&self, name: &str, row: usize) -> f64 {
        self.column(name).map_or(f64::NAN, |c| c.num(row))
    }

    /// The fields of the row whose names `keep` accepts, as `params.csv` names them.
    pub(crate) fn fields(&self, row: usize, keep: &dyn Fn(&str) -> bool) -> Map<String, Value> {
        self.names
            .iter()
            .zip(&self.columns)
            .filter(|(n, _)| keep(n))
            .map(|(n, c)| (n.clone(), c.json(row)))
            .collect()
    }
}

/// fit-dataset's file stems for meshes and overlays, given to every row in `params.csv`
/// order: the image key without its last extension, every character outside
/// `[A-Za-z0-9._-]` as `_`, no leading dot, at most 120 characters, `rowN` when nothing is
/// left, and `-2`, `-3`, … for a stem already taken (compared case-insensitively). The
/// writer is `cafm_dataset`'s `MeshNamer` (private there); the xtask tests check that every
/// file this predicts exists in a real run.
#[derive(Debug, Default)]
struct StemNamer {
    taken: HashSet<String>,
}

impl StemNamer {
    fn name(&mut self, image: &str, row: u64) -> String {
        let stem = image
            .rsplit_once('.')
            .filter(|(s, ext)| !s.is_empty() && !ext.contains(['/', '\\']))
            .map_or(image, |(s, _)| s);
        let safe: String = stem
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .take(120)
            .collect();
        let base = match safe.trim_start_matches('.') {
            "" => format!("row{row}"),
            s => s.to_string(),
        };
        let mut candidate = base.clone();
        let mut k = 2u64;
        while !self.taken.insert(candidate.to_ascii_lowercase()) {
            candidate = format!("{base}-{k}");
            k += 1;
        }
        candidate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_follow_fit_datasets_rules() {
        let mut n = StemNamer::default();
        assert_eq!(n.name("CAT_00/00000001_000.jpg", 0), "CAT_00_00000001_000");
        assert_eq!(
            n.name("cat_00/00000001_000.png", 1),
            "cat_00_00000001_000-2"
        );
        assert_eq!(n.name(".hidden", 2), "hidden");
        assert_eq!(n.name("...", 5), "row5");
        assert_eq!(n.name("a b,c.jpg", 3), "a_b_c");
        assert_eq!(n.name("dir.v2/x", 4), "dir.v2_x");
    }

    #[test]
    fn columns_become_text_when_a_cell_is_not_a_number() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("params.csv");
        std::fs::write(
            &p,
            "image,status,rmse_px,odd\na.jpg,ok,1.5,2\n\"b,1.jpg\",failed,,x\n",
        )
        .unwrap();
        let t = Table::read(&p).unwrap();
        assert_eq!(t.len, 2);
        assert_eq!(t.image(1), "b,1.jpg");
        assert_eq!(t.num("rmse_px", 0), 1.5);
        assert!(t.num("rmse_px", 1).is_nan());
        assert_eq!(t.fields(1, &|_| true)["rmse_px"], Value::Null);
        assert_eq!(t.fields(0, &|_| true)["odd"], Value::String("2".into()));
        assert_eq!(t.by_image["b,1.jpg"], 1);
        assert!(matches!(
            Table::read(&tmp.path().join("none.csv")),
            Err(ViewError::Io { .. })
        ));
    }
}
