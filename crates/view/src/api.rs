//! The JSON of `/api/summary`, `/api/rows` and `/api/row`: built from one snapshot, so one
//! response never mixes two runs.

use serde_json::{Map, Value, json};

use crate::landmarks::Point;
use crate::query::{self, Query};
use crate::snapshot::Snapshot;

/// Bins of each histogram in `/api/summary`.
const BINS: usize = 24;

/// `/files/…` URL of a file of the run (each segment percent-encoded).
pub(crate) fn file_url(rel: &str) -> String {
    let segs: Vec<String> = rel
        .split('/')
        .map(|s| urlencoding::encode(s).into_owned())
        .collect();
    format!("/files/{}", segs.join("/"))
}

/// One row as `/api/rows` and `/api/row` give it: every `params.csv` field, then `row` (its
/// 0-based index), `lolo` (mean leave-one-landmark-out error, if evaluated), `flagged`,
/// `uncertainty` (largest angle sd, degrees, with the `uncertainty` output), and the URLs of
/// its `thumb`, `overlay`, `mesh` and `texture` (`null` where the run has none). Only the
/// keys in `only`, when it is not empty.
pub(crate) fn row_json(snap: &Snapshot, row: usize, only: &[String]) -> Value {
    let keep = |k: &str| only.is_empty() || only.iter().any(|f| f == k);
    let mut m = snap.table.fields(row, &keep);
    let num = |x: f64| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number);
    let url = |f: &Option<Box<str>>| {
        f.as_deref()
            .map_or(Value::Null, |r| Value::String(file_url(r)))
    };
    m.insert("row".into(), json!(row));
    m.insert("lolo".into(), num(snap.lolo(row)));
    m.insert("flagged".into(), Value::Bool(snap.flagged(row)));
    m.insert("uncertainty".into(), num(query::uncertainty(snap, row)));
    let thumb = snap.overlays[row]
        .as_ref()
        .map(|_| format!("/thumb/{row}?run={}", snap.generation.id));
    m.insert("thumb".into(), thumb.map_or(Value::Null, Value::String));
    m.insert("overlay".into(), url(&snap.overlays[row]));
    m.insert("mesh".into(), url(&snap.meshes[row]));
    m.insert("texture".into(), url(&snap.textures[row]));
    m.retain(|k, _| keep(k));
    Value::Object(m)
}

/// `/api/rows`: one page of the query's order.
pub(crate) fn rows(snap: &Snapshot, q: &Query) -> Value {
    let order = query::order(snap, q);
    let page: Vec<Value> = order
        .iter()
        .skip(q.offset)
        .take(q.limit)
        .map(|&r| row_json(snap, r as usize, &q.fields))
        .collect();
    json!({
        "run": snap.generation.id,
        "total": order.len(),
        "offset": q.offset,
        "rows": page,
    })
}

/// `/api/row`: one row with its place in the query's order, its fitted landmarks and its
/// files; `None` when the image is not in the run.
pub(crate) fn row(snap: &Snapshot, q: &Query, points: Option<Vec<Point>>) -> Option<Value> {
    let image = q.image.as_deref()?;
    let row = *snap.table.by_image.get(image)? as usize;
    let order = query::order(snap, q);
    let pos = order.iter().position(|&r| r as usize == row);
    let neighbour = |p: Option<usize>| {
        p.and_then(|p| order.get(p)).map_or(Value::Null, |&r| {
            Value::String(snap.table.image(r as usize).to_string())
        })
    };
    let landmarks: Vec<Value> = points
        .unwrap_or_default()
        .into_iter()
        .map(|p| json!({"name": p.name, "x": p.x, "y": p.y}))
        .collect();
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
    Some(json!({
        "run": snap.generation.id,
        "row": row_json(snap, row, &[]),
        "position": pos,
        "total": order.len(),
        "prev": neighbour(pos.and_then(|p| p.checked_sub(1))),
        "next": neighbour(pos.map(|p| p + 1)),
        "order": q.order_string(),
        "landmarks": landmarks,
        "files": files,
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
