//! Everything read from one generation, once: `params.csv`, `summary.json`, the
//! `evaluate --json` report found beside the run, and which per-row files exist. A snapshot
//! is shared by every request that resolved the same generation, and replaced (never
//! mutated) when `current` moves.

use std::collections::{HashMap, HashSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use cafm_dataset::{MESHES_DIR, OVERLAYS_DIR, PARAMS_FILE, SUMMARY_FILE};
use serde_json::Value;

use crate::error::ViewError;
use crate::generation::Generation;
use crate::table::Table;

/// The most a report file may weigh to be read as `evaluate --json` output.
const MAX_REPORT_BYTES: u64 = 1 << 30;
/// Orders kept per snapshot (one per sort, filter and search asked for recently).
const MAX_ORDERS: usize = 64;

/// Per-row results of `evaluate --json` found in the run.
#[derive(Debug, Default)]
pub(crate) struct Evaluation {
    /// The report's file name (relative to `OUT`).
    pub(crate) file: Option<String>,
    /// Mean leave-one-landmark-out error of each evaluated row, by image key.
    pub(crate) lolo: HashMap<Box<str>, f64>,
    /// Images the report flags (annotation QC).
    pub(crate) flagged: HashSet<Box<str>>,
}

/// One generation, read.
#[derive(Debug)]
pub(crate) struct Snapshot {
    /// Which generation.
    pub(crate) generation: Generation,
    /// `params.csv`.
    pub(crate) table: Table,
    /// `summary.json` (`Null` when absent or unreadable).
    pub(crate) summary: Value,
    /// `evaluate --json` results.
    pub(crate) eval: Evaluation,
    /// Rows `summary.json` warns about.
    pub(crate) warned: HashSet<Box<str>>,
    /// The file of each row's mesh (relative to the generation), when it has one.
    pub(crate) meshes: Vec<Option<Box<str>>>,
    /// The file of each row's overlay (relative to the generation), when it has one.
    pub(crate) overlays: Vec<Option<Box<str>>>,
    /// The file of each row's texture, when the run has `textures/`.
    pub(crate) textures: Vec<Option<Box<str>>>,
    /// Orders computed for queries, by query key.
    pub(crate) orders: Mutex<HashMap<String, Arc<Vec<u32>>>>,
    /// Byte offsets of `fitted_landmarks.csv`'s records (built on first use).
    pub(crate) landmark_index: Mutex<Option<Arc<crate::landmarks::Index>>>,
    /// Whether the run wrote no meshes (or textures but no GLBs) and names a model that
    /// exists: its meshes are made on request (`/mesh/ROW.glb`, textured where it can).
    pub(crate) makes_meshes: bool,
    /// The model that makes them, or why it cannot (read on first use).
    pub(crate) maker: std::sync::OnceLock<Result<Arc<crate::made::Maker>, String>>,
    /// The landmarks the run was fitted to, or why they cannot be read (on first use).
    pub(crate) given: std::sync::OnceLock<Result<Arc<crate::given::Given>, String>>,
    /// `/api/summary`'s answer (made on first use: it does not change within a generation).
    pub(crate) summary_json: std::sync::OnceLock<Arc<Vec<u8>>>,
}

/// The `image` of every object in the JSON list `list` (none when it is not a list).
fn images_of(list: &Value) -> HashSet<Box<str>> {
    let items = list.as_array().map_or(&[][..], Vec::as_slice);
    items
        .iter()
        .filter_map(|w| w["image"].as_str().map(Box::from))
        .collect()
}

/// The names in `dir` (a folder of the run), for cheap existence checks.
fn names_in(dir: &Path) -> HashSet<String> {
    fs::read_dir(dir)
        .map(|es| {
            es.flatten()
                .filter_map(|e| e.file_name().into_string().ok())
                .collect()
        })
        .unwrap_or_default()
}

/// Per row, `folder/STEM.EXT` for the first of `exts` that exists.
fn per_row_files(
    gen_dir: &Path,
    folder: &str,
    stems: &[Box<str>],
    exts: &[&str],
) -> Vec<Option<Box<str>>> {
    let present = names_in(&gen_dir.join(folder));
    stems
        .iter()
        .map(|stem| {
            exts.iter()
                .map(|ext| format!("{stem}.{ext}"))
                .find(|n| present.contains(n))
                .map(|n| format!("{folder}/{n}").into())
        })
        .collect()
}

impl Snapshot {
    /// Reads generation `generation` of the run in `out`.
    pub(crate) fn load(out: &Path, generation: Generation) -> Result<Snapshot, ViewError> {
        let dir = &generation.dir;
        let table = Table::read(&dir.join(PARAMS_FILE))?;
        let summary = fs::read(dir.join(SUMMARY_FILE))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or(Value::Null);
        let warned = images_of(&summary["warnings"]);
        let meshes = per_row_files(dir, MESHES_DIR, &table.stems, &["glb", "ply", "obj"]);
        let overlays = per_row_files(dir, OVERLAYS_DIR, &table.stems, &["jpg", "jpeg", "png"]);
        let textures = per_row_files(dir, "textures", &table.stems, &["png", "jpg", "jpeg"]);
        // Made when the run wrote none, or wrote textures but no GLBs to carry them.
        let wrote_glb = summary["options"]["outputs"]
            .as_str()
            .is_some_and(|o| o.split(',').any(|x| x == "meshes-glb"));
        let untextured = textures.iter().any(Option::is_some) && !wrote_glb;
        let makes_meshes = (meshes.iter().all(Option::is_none) || untextured)
            && summary["model"]["path"]
                .as_str()
                .is_some_and(|p| Path::new(p).exists());
        Ok(Snapshot {
            eval: find_evaluation(out, dir),
            generation,
            table,
            summary,
            warned,
            meshes,
            overlays,
            textures,
            orders: Mutex::new(HashMap::new()),
            landmark_index: Mutex::new(None),
            makes_meshes,
            maker: std::sync::OnceLock::new(),
            given: std::sync::OnceLock::new(),
            summary_json: std::sync::OnceLock::new(),
        })
    }

    /// The order for `key`, computed by `make` unless cached.
    pub(crate) fn order(&self, key: &str, make: impl FnOnce() -> Vec<u32>) -> Arc<Vec<u32>> {
        if let Some(o) = self.lock_orders().get(key) {
            return Arc::clone(o);
        }
        let order = Arc::new(make());
        let mut orders = self.lock_orders();
        if orders.len() >= MAX_ORDERS {
            orders.clear();
        }
        orders.insert(key.to_string(), Arc::clone(&order));
        order
    }

    fn lock_orders(&self) -> std::sync::MutexGuard<'_, HashMap<String, Arc<Vec<u32>>>> {
        // A panic elsewhere cannot leave a half-inserted order: the map stays usable.
        self.orders.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether the row is flagged: by the evaluation's QC or by a `summary.json` warning.
    pub(crate) fn flagged(&self, row: usize) -> bool {
        if self.eval.flagged.is_empty() && self.warned.is_empty() {
            return false;
        }
        let image = self.table.image(row);
        self.eval.flagged.contains(image) || self.warned.contains(image)
    }

    /// The row's mean leave-one-landmark-out error (NaN when not evaluated).
    pub(crate) fn lolo(&self, row: usize) -> f64 {
        self.eval
            .lolo
            .get(self.table.image(row))
            .copied()
            .unwrap_or(f64::NAN)
    }
}

/// The first `*.json` beside the run (in `OUT`, then in the generation) that is an
/// `evaluate --json` report: an object with `per_row` rows of `image` and `errors`.
fn find_evaluation(out: &Path, gen_dir: &Path) -> Evaluation {
    let mut candidates: Vec<PathBuf> = [out, gen_dir]
        .iter()
        .flat_map(|d| fs::read_dir(d).into_iter().flatten().flatten())
        .map(|e| e.path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "json")
                && p.file_name().is_some_and(|n| n != SUMMARY_FILE)
                && fs::symlink_metadata(p).is_ok_and(|m| m.is_file() && m.len() <= MAX_REPORT_BYTES)
        })
        .collect();
    candidates.sort();
    candidates.dedup();
    for path in candidates {
        let Some(report) = fs::read(&path)
            .ok()
            .and_then(|b| serde_json::from_slice::<Value>(&b).ok())
        else {
            continue;
        };
        let Some(rows) = report["per_row"].as_array() else {
            continue;
        };
        let mut lolo = HashMap::with_capacity(rows.len());
        for r in rows {
            let (Some(image), Some(errors)) = (r["image"].as_str(), r["errors"].as_array()) else {
                continue;
            };
            let e: Vec<f64> = errors.iter().filter_map(Value::as_f64).collect();
            if !e.is_empty() {
                lolo.insert(image.into(), e.iter().sum::<f64>() / e.len() as f64);
            }
        }
        let flagged = images_of(&report["flags"]);
        let file = path
            .strip_prefix(out)
            .ok()
            .map(|p| p.to_string_lossy().into_owned());
        return Evaluation {
            file,
            lolo,
            flagged,
        };
    }
    Evaluation::default()
}
