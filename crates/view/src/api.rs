//! The JSON of `/api/summary`, `/api/rows` and `/api/row`: built from one snapshot, so one
//! response never mixes two runs. A row's object keeps `params.csv`'s column order (then the
//! viewer's own keys): [`Ordered`] writes keys as pushed, where serde_json's map sorts them.

use serde::Serialize;
use serde::ser::SerializeMap;
use serde_json::{Map, Value, json};

use crate::given::Given;
use crate::landmarks::Point;
use crate::query::{self, Query};
use crate::snapshot::Snapshot;

/// Bins of each histogram in `/api/summary`.
const BINS: usize = 24;

/// A JSON object whose keys stay in the order they were pushed. (serde_json's `Map` is
/// sorted unless its `preserve_order` feature is on, and that feature would reorder every
/// other crate's JSON in the workspace build.)
#[derive(Debug, Default, Clone, PartialEq)]
pub(crate) struct Ordered(Vec<(String, Value)>);

impl Ordered {
    /// Sets `key` (in place when present, else last).
    fn insert(&mut self, key: &str, value: Value) {
        match self.0.iter_mut().find(|(k, _)| k == key) {
            Some(slot) => slot.1 = value,
            None => self.0.push((key.to_string(), value)),
        }
    }
}

impl Serialize for Ordered {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// `value` as JSON bytes (serializing values already built cannot fail).
pub(crate) fn to_bytes(value: &impl Serialize) -> Vec<u8> {
    serde_json::to_vec(value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}").into_bytes())
}

/// `/files/…` URL of a file of the run (each segment percent-encoded).
pub(crate) fn file_url(rel: &str) -> String {
    let segs: Vec<String> = rel
        .split('/')
        .map(|s| urlencoding::encode(s).into_owned())
        .collect();
    format!("/files/{}", segs.join("/"))
}

/// One row as `/api/rows` and `/api/row` give it: every `params.csv` field in the file's
/// order, then `row` (its 0-based index), `lolo` (mean leave-one-landmark-out error, if
/// evaluated), `flagged`, `uncertainty` (largest angle sd, degrees, with the `uncertainty`
/// output), and the URLs of its `thumb`, `overlay`, `mesh` and `texture` (`null` where the
/// run has none). Only the keys in `only`, when it is not empty.
pub(crate) fn row_json(snap: &Snapshot, row: usize, only: &[String]) -> Ordered {
    let keep = |k: &str| only.is_empty() || only.iter().any(|f| f == k);
    let mut m = Ordered(snap.table.fields(row, &keep));
    let num = |x: f64| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number);
    let url = |f: &Option<Box<str>>| {
        f.as_deref()
            .map_or(Value::Null, |r| Value::String(file_url(r)))
    };
    m.insert("row", json!(row));
    m.insert("lolo", num(snap.lolo(row)));
    m.insert("flagged", Value::Bool(snap.flagged(row)));
    m.insert("uncertainty", num(query::uncertainty(snap, row)));
    let thumb = snap.overlays[row]
        .as_ref()
        .map(|_| format!("/thumb/{row}?run={}", snap.generation.id));
    m.insert("thumb", thumb.map_or(Value::Null, Value::String));
    m.insert("overlay", url(&snap.overlays[row]));
    let made = (snap.makes_meshes && snap.table.text("status", row) == "ok")
        .then(|| Value::String(format!("/mesh/{row}.glb?run={}", snap.generation.id)));
    m.insert("mesh", made.unwrap_or_else(|| url(&snap.meshes[row])));
    m.insert("texture", url(&snap.textures[row]));
    m.0.retain(|(k, _)| keep(k));
    m
}

/// `/api/rows`'s answer.
#[derive(Serialize)]
struct RowsPage<'a> {
    run: &'a str,
    total: usize,
    offset: usize,
    rows: Vec<Ordered>,
}

/// `/api/rows`: one page of the query's order, as JSON bytes.
pub(crate) fn rows(snap: &Snapshot, q: &Query) -> Vec<u8> {
    let order = query::order(snap, q);
    let rows = order
        .iter()
        .skip(q.offset)
        .take(q.limit)
        .map(|&r| row_json(snap, r as usize, &q.fields))
        .collect();
    to_bytes(&RowsPage {
        run: &snap.generation.id,
        total: order.len(),
        offset: q.offset,
        rows,
    })
}

/// `/api/row`'s answer.
#[derive(Serialize)]
struct RowPage<'a> {
    run: &'a str,
    row: Ordered,
    position: Option<usize>,
    total: usize,
    prev: Value,
    next: Value,
    order: String,
    landmarks: Vec<Value>,
    residual: Value,
    files: Vec<Value>,
}

/// Each fitted landmark with its given position (the input's) and the residual between
/// them, and the summary of the residuals (`rmse_px` over the landmarks with both, and why
/// there are no given positions when there are none).
fn landmarks(
    points: Vec<Point>,
    given: Result<Vec<Option<[f64; 2]>>, String>,
) -> (Vec<Value>, Value) {
    let num = |x: f64| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number);
    let (given, why) = match given {
        Ok(g) => (g, Value::Null),
        Err(why) => (Vec::new(), Value::String(why)),
    };
    let (mut sum, mut n) = (0.0, 0usize);
    let list = points
        .into_iter()
        .enumerate()
        .map(|(k, p)| {
            let g = given.get(k).copied().flatten();
            let d = match (p.x, p.y, g) {
                (Some(x), Some(y), Some([gx, gy])) => Some((x - gx, y - gy)),
                _ => None,
            };
            if let Some((dx, dy)) = d {
                sum += dx * dx + dy * dy;
                n += 1;
            }
            json!({
                "name": p.name,
                "x": p.x,
                "y": p.y,
                "given_x": g.map_or(Value::Null, |g| num(g[0])),
                "given_y": g.map_or(Value::Null, |g| num(g[1])),
                "dx": d.map_or(Value::Null, |d| num(d.0)),
                "dy": d.map_or(Value::Null, |d| num(d.1)),
                "residual_px": d.map_or(Value::Null, |(dx, dy)| num(dx.hypot(dy))),
            })
        })
        .collect();
    let rmse = (n > 0).then(|| (sum / n as f64).sqrt());
    (
        list,
        json!({"landmarks": n, "rmse_px": rmse, "given_missing": why}),
    )
}

/// `/api/row`: one row with its place in the query's order, its fitted landmarks (with
/// their given positions and residuals, from `given`) and its files, as JSON bytes; `None`
/// when the image is not in the run.
pub(crate) fn row(
    snap: &Snapshot,
    q: &Query,
    points: Option<Vec<Point>>,
    given: Result<&Given, String>,
) -> Option<Vec<u8>> {
    let image = q.image.as_deref()?;
    let row = *snap.table.by_image.get(image)? as usize;
    let order = query::order(snap, q);
    let pos = order.iter().position(|&r| r as usize == row);
    let neighbour = |p: Option<usize>| {
        p.and_then(|p| order.get(p)).map_or(Value::Null, |&r| {
            Value::String(snap.table.image(r as usize).to_string())
        })
    };
    let (landmarks, residual) = landmarks(points.unwrap_or_default(), given.map(|g| g.row(row)));
    let mut files = Vec::new();
    for (what, f) in [
        ("overlay", &snap.overlays[row]),
        ("mesh", &snap.meshes[row]),
        ("texture", &snap.textures[row]),
    ] {
        if let Some(rel) = f {
            files.push(json!({"what": what, "name": rel, "url": file_url(rel)}));
        }
    }
    for name in [
        "params.csv",
        "fitted_landmarks.csv",
        "summary.json",
        "projected.npy",
        "vertex_sigma.npy",
    ] {
        if snap.generation.dir.join(name).is_file() {
            files.push(json!({"what": "run", "name": name, "url": file_url(name)}));
        }
    }
    Some(to_bytes(&RowPage {
        run: &snap.generation.id,
        row: row_json(snap, row, &[]),
        position: pos,
        total: order.len(),
        prev: neighbour(pos.and_then(|p| p.checked_sub(1))),
        next: neighbour(pos.map(|p| p + 1)),
        order: q.order_string(),
        landmarks,
        residual,
        files,
    }))
}

/// A histogram of the finite values: `{lo, hi, counts}` over [`BINS`] equal bins, or
/// `null` when there are none.
fn histogram(values: impl Iterator<Item = f64>) -> Value {
    let v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    let Some(lo) = v.iter().copied().reduce(f64::min) else {
        return Value::Null;
    };
    let hi = v.iter().copied().fold(lo, f64::max);
    let mut counts = vec![0u64; BINS];
    let width = (hi - lo) / BINS as f64;
    for x in &v {
        let b = if width > 0.0 {
            ((x - lo) / width) as usize
        } else {
            0
        };
        counts[b.min(BINS - 1)] += 1;
    }
    json!({"lo": lo, "hi": hi, "counts": counts})
}

/// `/api/summary`'s bytes, made once per snapshot.
pub(crate) fn summary_bytes(snap: &Snapshot) -> std::sync::Arc<Vec<u8>> {
    std::sync::Arc::clone(
        snap.summary_json
            .get_or_init(|| std::sync::Arc::new(summary(snap).to_string().into_bytes())),
    )
}

/// `/api/summary`: the run's `summary.json`, counts, what the run holds, and histograms
/// of RMSE, the three angles and the scale over the fitted rows.
pub(crate) fn summary(snap: &Snapshot) -> Value {
    let t = &snap.table;
    let n = t.len;
    let failed: Vec<bool> = (0..n).map(|r| query::failed(snap, r)).collect();
    let ok: Vec<usize> = (0..n).filter(|&r| !failed[r]).collect();
    let mut hist = Map::new();
    for col in ["rmse_px", "pitch", "yaw", "roll", "scale"] {
        let values = t
            .column(col)
            .map(|c| ok.iter().map(|&r| c.num(r)).collect::<Vec<f64>>());
        hist.insert(
            col.into(),
            histogram(values.unwrap_or_default().into_iter()),
        );
    }
    let rmse: Vec<f64> = t
        .column("rmse_px")
        .map(|c| {
            ok.iter()
                .map(|&r| c.num(r))
                .filter(|x| x.is_finite())
                .collect()
        })
        .unwrap_or_default();
    let mean_rmse = (!rmse.is_empty()).then(|| rmse.iter().sum::<f64>() / rmse.len() as f64);
    let unconverged = t
        .column("converged")
        .map_or(0, |c| ok.iter().filter(|&&r| c.text(r) == "false").count());
    let flagged = (0..n).filter(|&r| snap.flagged(r)).count();
    json!({
        "run": snap.generation.id,
        "rows": n,
        "fitted": ok.len(),
        "failed": n - ok.len(),
        "unconverged": unconverged,
        "flagged": flagged,
        "mean_rmse_px": mean_rmse,
        "columns": t.names,
        "has": {
            "overlays": snap.overlays.iter().any(Option::is_some),
            "meshes": snap.meshes.iter().any(Option::is_some),
            "textures": snap.textures.iter().any(Option::is_some),
            "uncertainty": t.column("sd_yaw").is_some(),
            "lolo": !snap.eval.lolo.is_empty(),
            "landmarks": snap.generation.dir.join(cafm_dataset::LANDMARKS_FILE).is_file(),
        },
        "evaluation": snap.eval.file,
        "histograms": hist,
        "summary": snap.summary,
    })
}
