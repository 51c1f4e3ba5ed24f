//! `params.csv` read once per generation into columns: numbers as `f64` (empty cells as
//! NaN), other cells as text; plus each row's file stem, as fit-dataset names meshes and
//! overlays.

use std::collections::HashMap;
use std::path::Path;

use cafm_dataset::MeshNamer;
use serde_json::Value;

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
        // fit-dataset's own namer, given the rows in params.csv order, yields each row's stem.
        let mut namer = MeshNamer::default();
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

    /// The fields of the row whose names `keep` accepts, as `params.csv` names and orders
    /// them.
    pub(crate) fn fields(&self, row: usize, keep: &dyn Fn(&str) -> bool) -> Vec<(String, Value)> {
        self.names
            .iter()
            .zip(&self.columns)
            .filter(|(n, _)| keep(n))
            .map(|(n, c)| (n.clone(), c.json(row)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_follow_fit_datasets_rules() {
        let mut n = MeshNamer::default();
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
        let f1 = t.fields(1, &|_| true);
        let names: Vec<&str> = f1.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            ["image", "status", "rmse_px", "odd"],
            "the file's order"
        );
        assert_eq!(f1[2].1, Value::Null);
        assert_eq!(t.fields(0, &|_| true)[3].1, Value::String("2".into()));
        assert_eq!(t.by_image["b,1.jpg"], 1);
        assert!(matches!(
            Table::read(&tmp.path().join("none.csv")),
            Err(ViewError::Io { .. })
        ));
    }
}
