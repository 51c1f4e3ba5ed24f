//! Which answer each request gets. Every page and API answer is built from the generation
//! resolved once for that request ([`crate::state::State::snapshot`]).

use std::fs::File;
use std::sync::Arc;

use crate::assets;
use crate::files::{self, Found, Refused};
use crate::query::{self, Query};
use crate::state::State;

/// A response body.
#[derive(Debug)]
pub(crate) enum Body {
    /// Bytes made for this response.
    Bytes(Vec<u8>),
    /// A cached thumbnail.
    Shared(Arc<Vec<u8>>),
    /// An embedded file.
    Static(&'static [u8]),
    /// A file of the run, opened, and its length.
    File(File, u64),
}

/// A response.
#[derive(Debug)]
pub(crate) struct Reply {
    /// HTTP status.
    pub(crate) status: u16,
    /// `Content-Type`.
    pub(crate) mime: &'static str,
    /// `Cache-Control`.
    pub(crate) cache: &'static str,
    /// The body.
    pub(crate) body: Body,
    /// The run id it was read from, as `X-Cafm-Run` (`None` for what no run holds).
    pub(crate) run: Option<String>,
    /// `Allow`, for a 405.
    pub(crate) allow: bool,
}

const NO_STORE: &str = "no-store";
const HTML: &str = "text/html; charset=utf-8";
const JSON: &str = "application/json";

impl Reply {
    fn new(status: u16, mime: &'static str, body: Body) -> Reply {
        Reply {
            status,
            mime,
            cache: NO_STORE,
            body,
            run: None,
            allow: false,
        }
    }

    fn json(bytes: Vec<u8>, run: &str) -> Reply {
        let mut r = Reply::new(200, JSON, Body::Bytes(bytes));
        r.run = Some(run.to_string());
        r
    }

    /// A short plain-text error (4xx, 5xx).
    pub(crate) fn error(status: u16, text: &str) -> Reply {
        Reply::new(
            status,
            "text/plain; charset=utf-8",
            Body::Bytes(format!("{text}\n").into_bytes()),
        )
    }
}

/// The answer to `method url` (`url` as the request line has it: path and query, encoded).
pub(crate) fn route(state: &State, method: &str, url: &str) -> Reply {
    if method != "GET" && method != "HEAD" {
        let mut r = Reply::error(405, "only GET and HEAD are served");
        r.allow = true;
        return r;
    }
    if !url.starts_with('/') || url.contains(['\0', '#']) {
        return Reply::error(400, "the request target must be a path");
    }
    let (path, qs) = url.split_once('?').unwrap_or((url, ""));
    if let Some(name) = path.strip_prefix("/assets/") {
        return match assets::find(name) {
            Some(a) => {
                let mut r = Reply::new(200, a.mime, Body::Static(a.bytes));
                r.cache = "max-age=3600";
                r
            }
            None => Reply::error(404, "no such asset"),
        };
    }
    if path == "/favicon.ico" {
        let a = assets::find("favicon.svg").expect("embedded");
        return Reply::new(200, a.mime, Body::Static(a.bytes));
    }
    let snap = match state.snapshot() {
        Ok(s) => s,
        Err(e) => return Reply::error(503, &format!("the run cannot be read now: {e}")),
    };
    let run = snap.generation.id.clone();
    let q = match Query::parse(qs) {
        Ok(q) => q,
        Err(query::BadQuery(why)) => return Reply::error(400, &why),
    };
    let page = |html: &'static [u8]| {
        let mut r = Reply::new(200, HTML, Body::Static(html));
        r.run = Some(run.clone());
        r
    };
    match path {
        "/" | "/index.html" => page(assets::INDEX_HTML),
        "/api/summary" => {
            let mut r = Reply::new(200, JSON, Body::Shared(crate::api::summary_bytes(&snap)));
            r.run = Some(run);
            r
        }
        "/api/rows" if !query::sortable(&snap, &q.sort) => {
            Reply::error(400, &format!("cannot sort by `{}`", q.sort))
        }
        "/api/rows" => Reply::json(crate::api::rows(&snap, &q), &run),
        "/api/row" => {
            let Some(image) = q.image.as_deref() else {
                return Reply::error(400, "/api/row needs ?image=KEY");
            };
            let Some(&row) = snap.table.by_image.get(image) else {
                return Reply::error(404, "no such image in the run");
            };
            if !query::sortable(&snap, &q.sort) {
                return Reply::error(400, &format!("cannot sort by `{}`", q.sort));
            }
            let points = state
                .landmark_index(&snap)
                .and_then(|ix| ix.points(&snap.generation.dir, row as usize, image));
            let given = state.given(&snap);
            let given = given.as_deref().map_err(Clone::clone);
            match crate::api::row(&snap, &q, points, given) {
                Some(v) => Reply::json(v, &run),
                None => Reply::error(404, "no such image in the run"),
            }
        }
        _ => {
            if let Some(seg) = path.strip_prefix("/row/") {
                return match urlencoding::decode(seg) {
                    Ok(image) if snap.table.by_image.contains_key(&*image) => {
                        page(assets::ROW_HTML)
                    }
                    Ok(_) => Reply::error(404, "no such image in the run"),
                    Err(_) => Reply::error(400, "the image key is not UTF-8"),
                };
            }
            if let Some(rest) = path.strip_prefix("/thumb/") {
                return thumb(state, &snap, rest, qs);
            }
            if let Some(rest) = path.strip_prefix("/mesh/") {
                return made_mesh(state, &snap, rest);
            }
            if path == "/files" || path.starts_with("/files/") {
                return file(state, &snap, path.strip_prefix("/files").unwrap_or(""));
            }
            Reply::error(404, "no such page")
        }
    }
}

fn thumb(state: &State, snap: &crate::snapshot::Snapshot, rest: &str, qs: &str) -> Reply {
    let Ok(row) = rest.parse::<u32>() else {
        return Reply::error(400, "/thumb/ needs a row number");
    };
    let Some(Some(rel)) = snap.overlays.get(row as usize) else {
        return Reply::error(404, "the row has no overlay");
    };
    match state
        .thumbs
        .get(&snap.generation.id, row, &snap.generation.dir.join(&**rel))
    {
        Some(bytes) => {
            let mut r = Reply::new(200, "image/jpeg", Body::Shared(bytes));
            // A URL naming the run it was made from never changes content.
            if qs == format!("run={}", snap.generation.id) {
                r.cache = "max-age=86400";
            }
            r.run = Some(snap.generation.id.clone());
            r
        }
        None => Reply::error(404, "the overlay is not a readable picture"),
    }
}

/// `/mesh/ROW.glb`: the row's mesh made from its α and the run's model.
fn made_mesh(state: &State, snap: &crate::snapshot::Snapshot, rest: &str) -> Reply {
    let Some(Ok(row)) = rest.strip_suffix(".glb").map(str::parse::<u32>) else {
        return Reply::error(400, "/mesh/ needs ROW.glb");
    };
    if !snap.makes_meshes || row as usize >= snap.table.len {
        return Reply::error(404, "the run has no mesh to make for this row");
    }
    let maker = match state.maker(snap) {
        Ok(m) => m,
        Err(why) => return Reply::error(404, &why),
    };
    // The row's texture, when the run has one, goes on the mesh.
    let texture = snap.textures[row as usize]
        .as_deref()
        .and_then(|rel| std::fs::read(snap.generation.dir.join(rel)).ok());
    let made = state.made.get_with(&snap.generation.id, row, || {
        maker.glb(&snap.table, row as usize, texture.as_deref())
    });
    match made {
        Some(bytes) => {
            let mut r = Reply::new(200, "model/gltf-binary", Body::Shared(bytes));
            r.run = Some(snap.generation.id.clone());
            r
        }
        None => Reply::error(404, "the row has no fitted coefficients"),
    }
}

fn file(state: &State, snap: &crate::snapshot::Snapshot, rest: &str) -> Reply {
    let rest = rest.strip_prefix('/').unwrap_or(rest);
    let segs = match files::segments(rest) {
        Ok(s) => s,
        Err(_) => return Reply::error(400, "not a path of the run"),
    };
    match files::find(&state.out, &snap.generation.dir, &segs) {
        Ok(Found::File(f, len, real)) => {
            let name = real.file_name().and_then(|n| n.to_str()).unwrap_or("");
            let mut r = Reply::new(200, files::content_type(name), Body::File(f, len));
            r.run = Some(snap.generation.id.clone());
            r
        }
        Ok(Found::Dir(entries)) => {
            let mut html = String::from(
                "<!doctype html><meta charset=utf-8><link rel=icon href=/assets/favicon.svg>\
                 <title>files</title><ul>",
            );
            let base = if segs.is_empty() {
                String::new()
            } else {
                format!("{}/", segs.join("/"))
            };
            for (name, dir, len) in entries {
                let href = crate::api::file_url(&format!("{base}{name}"));
                let label = html_escape(&name);
                let size = if dir {
                    "/".to_string()
                } else {
                    format!(" ({len} bytes)")
                };
                html.push_str(&format!("<li><a href=\"{href}\">{label}</a>{size}</li>"));
            }
            html.push_str("</ul>");
            let mut r = Reply::new(200, HTML, Body::Bytes(html.into_bytes()));
            r.run = Some(snap.generation.id.clone());
            r
        }
        Err(Refused::BadPath) => Reply::error(400, "not a path of the run"),
        Err(Refused::NotFound) => Reply::error(404, "no such file in the run"),
    }
}

/// `text` safe inside HTML.
fn html_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
