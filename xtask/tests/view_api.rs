//! `cargo xtask view`'s JSON, checked against the run's own files: each landmark's given
//! position is the input's, its residual is fitted − given, and their RMSE is `params.csv`'s
//! `rmse_px`; `/api/rows` objects keep `params.csv`'s column order; a run whose overlays are
//! JPEG has thumbnails and overlays like one with PNGs.

mod view_support;

use std::collections::HashMap;
use std::fmt;

use serde::de::{Deserializer, MapAccess, Visitor};
use serde_json::Value;
use view_support::{demo_subset, fit, get, repo, serve, tmp};

/// The keys of a JSON object in the order the text has them (serde_json's map sorts them).
struct Keys(Vec<String>);

impl<'de> serde::Deserialize<'de> for Keys {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Keys, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Keys;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an object")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Keys, A::Error> {
                let mut keys = Vec::new();
                while let Some((k, _)) = m.next_entry::<String, serde::de::IgnoredAny>()? {
                    keys.push(k);
                }
                Ok(Keys(keys))
            }
        }
        d.deserialize_map(V)
    }
}

/// The first `n` demo rows fitted with `outputs` into `dir/out` and served.
fn served_subset(
    dir: &std::path::Path,
    n: usize,
    outputs: &str,
) -> (
    view_support::Reaped,
    std::net::SocketAddr,
    std::path::PathBuf,
) {
    let (out, _) = fit_subset(dir, n, outputs);
    let (server, addr) = serve(&out, &[]);
    (server, addr, out)
}

/// The first `n` demo rows fitted with `outputs` into `dir/out`: the run and the input.
fn fit_subset(
    dir: &std::path::Path,
    n: usize,
    outputs: &str,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let out = dir.join("out");
    let input = demo_subset(dir, n);
    fit(&out, outputs, Some(&input));
    (out, input)
}

/// Every row of the served run, by name.
fn rows_by_name(addr: std::net::SocketAddr) -> Vec<Value> {
    let page = get(addr, "/api/rows?sort=name&limit=1000").json();
    page["rows"].as_array().unwrap().clone()
}

/// The demo input's landmarks by image: `name → (x, y)` where both cells are present.
fn demo_input() -> HashMap<String, HashMap<String, (f64, f64)>> {
    let text = std::fs::read_to_string(repo().join("fixtures/demo/landmarks.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let mut points = HashMap::new();
            for (i, h) in header.iter().enumerate() {
                if let Some(name) = h.strip_suffix("_x")
                    && let (Ok(x), Ok(y)) = (cells[i].parse(), cells[i + 1].parse())
                {
                    points.insert(name.to_string(), (x, y));
                }
            }
            (cells[0].to_string(), points)
        })
        .collect()
}

#[test]
fn each_landmark_has_its_given_position_and_residual_and_their_rmse_is_the_fit() {
    let dir = tmp();
    let (_server, addr, _) = served_subset(dir.path(), 12, "params,landmarks");
    let given = demo_input();
    let mut missing_seen = 0;
    for row in &rows_by_name(addr) {
        let image = row["image"].as_str().unwrap();
        let r = get(addr, &format!("/api/row?image={image}")).json();
        let want = &given[image];
        let (mut sum, mut n) = (0.0, 0);
        for p in r["landmarks"].as_array().unwrap() {
            let name = p["name"].as_str().unwrap();
            let (x, y) = (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap());
            match want.get(name) {
                Some(&(gx, gy)) => {
                    assert_eq!(
                        (p["given_x"].as_f64(), p["given_y"].as_f64()),
                        (Some(gx), Some(gy))
                    );
                    let res = p["residual_px"].as_f64().unwrap();
                    assert!(
                        (res - (x - gx).hypot(y - gy)).abs() < 1e-12,
                        "{image} {name}"
                    );
                    assert!((p["dx"].as_f64().unwrap() - (x - gx)).abs() < 1e-12);
                    sum += res * res;
                    n += 1;
                }
                None => {
                    assert!(p["given_x"].is_null() && p["residual_px"].is_null(), "{p}");
                    missing_seen += 1;
                }
            }
        }
        // The fit's RMSE is over the landmarks it was given: the residuals' RMSE is it.
        let rmse = (sum / n as f64).sqrt();
        let fitted = row["rmse_px"].as_f64().unwrap();
        assert!(
            (rmse - fitted).abs() < 1e-9 * fitted.max(1.0),
            "{image}: {rmse} vs {fitted}"
        );
        assert_eq!(r["residual"]["landmarks"], n);
        assert!((r["residual"]["rmse_px"].as_f64().unwrap() - fitted).abs() < 1e-9);
        assert!(r["residual"]["given_missing"].is_null());
    }
    assert!(
        missing_seen > 0,
        "the demo input has missing landmarks (demo_003)"
    );
}

#[test]
fn without_its_input_a_row_says_why_and_keeps_its_fitted_landmarks() {
    let dir = tmp();
    let (out, input) = fit_subset(dir.path(), 3, "params,landmarks");
    std::fs::remove_file(&input).unwrap();
    let (_server, addr) = serve(&out, &[]);
    let r = get(addr, "/api/row?image=demo_001.png").json();
    let why = r["residual"]["given_missing"].as_str().unwrap();
    assert!(why.contains("cannot be read"), "{why}");
    assert!(r["residual"]["rmse_px"].is_null());
    let points = r["landmarks"].as_array().unwrap();
    assert_eq!(points.len(), 9);
    assert!(
        points
            .iter()
            .all(|p| p["x"].is_f64() && p["given_x"].is_null())
    );
}

#[test]
fn rows_keep_the_column_order_of_params_csv() {
    let dir = tmp();
    let (_server, addr, out) = served_subset(dir.path(), 4, "params,uncertainty");
    let header: Vec<String> = std::fs::read_to_string(out.join("params.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(String::from)
        .collect();
    assert!(header.len() > 30 && header.iter().any(|h| h == "sd_yaw"));
    let body = get(addr, "/api/rows?limit=2").body;
    let page: Value = serde_json::from_slice(&body).unwrap();
    let rows = page["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    // Re-read the raw text, keeping the keys' order.
    #[derive(serde::Deserialize)]
    struct Page {
        rows: Vec<Keys>,
    }
    let page: Page = serde_json::from_slice(&body).unwrap();
    for keys in &page.rows {
        assert_eq!(
            keys.0[..header.len()],
            header[..],
            "params.csv's order first"
        );
        assert_eq!(
            keys.0[header.len()..],
            [
                "row",
                "lolo",
                "flagged",
                "uncertainty",
                "thumb",
                "overlay",
                "mesh",
                "texture"
            ]
        );
    }
    // A field list keeps the file's order, not the list's.
    let body = get(addr, "/api/rows?limit=1&fields=rmse_px,image,yaw").body;
    let page: Page = serde_json::from_slice(&body).unwrap();
    assert_eq!(page.rows[0].0, ["image", "yaw", "rmse_px"]);
    #[derive(serde::Deserialize)]
    struct RowPage {
        row: Keys,
    }
    let one: RowPage =
        serde_json::from_slice(&get(addr, "/api/row?image=demo_002.png").body).unwrap();
    assert_eq!(one.row.0[..header.len()], header[..]);
}

#[test]
fn jpeg_overlays_have_thumbnails_and_row_pages() {
    let dir = tmp();
    let (out, _) = fit_subset(dir.path(), 3, "params,landmarks,overlays");
    // As `fit-dataset --overlay-format jpeg` writes them: overlays/NAME.jpg.
    let overlays = out.join("current/overlays");
    let mut names = Vec::new();
    for e in std::fs::read_dir(&overlays).unwrap() {
        let p = e.unwrap().path();
        if !p
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("demo_")
        {
            continue; // the contact sheet
        }
        let img = cafm::render::Image::decode(&std::fs::read(&p).unwrap()).unwrap();
        std::fs::write(p.with_extension("jpg"), img.encode_jpeg(90).unwrap()).unwrap();
        std::fs::remove_file(&p).unwrap();
        names.push(p.file_stem().unwrap().to_string_lossy().into_owned());
    }
    assert_eq!(names.len(), 3);
    let (_server, addr) = serve(&out, &[]);
    assert_eq!(get(addr, "/api/summary").json()["has"]["overlays"], true);
    for row in &rows_by_name(addr) {
        let overlay = row["overlay"].as_str().unwrap();
        assert!(overlay.ends_with(".jpg"), "{overlay}");
        let file = view_support::get_ok(addr, overlay, "image/jpeg");
        let thumb = get(addr, row["thumb"].as_str().unwrap());
        assert_eq!(thumb.status, 200);
        let t = cafm::render::Image::decode(&thumb.body).unwrap();
        let full = cafm::render::Image::decode(&file.body).unwrap();
        assert_eq!(
            t.width().max(t.height()),
            360.min(full.width().max(full.height()))
        );
        let page = get(addr, &format!("/row/{}", row["image"].as_str().unwrap()));
        assert_eq!(page.status, 200);
        let r = get(
            addr,
            &format!("/api/row?image={}", row["image"].as_str().unwrap()),
        )
        .json();
        let listed = r["files"].as_array().unwrap();
        assert!(
            listed
                .iter()
                .any(|f| f["what"] == "overlay" && f["url"] == overlay)
        );
    }
}

#[test]
fn a_run_without_meshes_gets_them_made_from_alpha_and_its_model() {
    let dir = tmp();
    let input = demo_subset(dir.path(), 4);
    let (bare, with) = (dir.path().join("bare"), dir.path().join("with"));
    fit(&bare, "params", Some(&input));
    fit(&with, "params,meshes-glb", Some(&input));
    let (_server, addr) = serve(&bare, &[]);
    for row in &rows_by_name(addr) {
        let url = row["mesh"].as_str().unwrap();
        assert!(url.starts_with("/mesh/"), "{url}");
        let made = view_support::get_ok(addr, url, "model/gltf-binary");
        // Byte for byte what fit-dataset's meshes-glb wrote for the same row.
        let stem = row["image"].as_str().unwrap().trim_end_matches(".png");
        let written = std::fs::read(with.join(format!("meshes/{stem}.glb"))).unwrap();
        assert_eq!(made.body, written, "{stem}");
        // Cached: the same bytes again.
        assert_eq!(get(addr, url).body, written);
    }
    assert_eq!(get(addr, "/mesh/99.glb").status, 404);
    assert_eq!(get(addr, "/mesh/x.glb").status, 400);
    // A run whose model is gone says it has no meshes.
    let model = dir.path().join("model.cafm");
    std::fs::copy(repo().join("fixtures/demo/model.cafm"), &model).unwrap();
    let gone = dir.path().join("gone");
    let o = std::process::Command::new(view_support::XTASK)
        .args(["fit-dataset", "--out"])
        .arg(&gone)
        .args(["--outputs", "params", "--model"])
        .arg(&model)
        .arg("--landmarks")
        .arg(&input)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_file(&model).unwrap();
    let (_gone_server, gone_addr) = serve(&gone, &[]);
    let r = get(gone_addr, "/api/row?image=demo_000.png").json();
    assert!(r["row"]["mesh"].is_null());
    assert_eq!(get(gone_addr, "/mesh/0.glb").status, 404);
}

/// The JSON chunk of a GLB.
fn glb_json(glb: &[u8]) -> Value {
    assert_eq!(&glb[..4], b"glTF");
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    assert_eq!(&glb[16..20], b"JSON");
    serde_json::from_slice(&glb[20..20 + len]).unwrap()
}

#[test]
fn a_texture_without_a_glb_to_carry_it_goes_on_a_made_mesh() {
    let dir = tmp();
    let input = demo_subset(dir.path(), 2);
    let out = dir.path().join("out");
    fit(&out, "params,meshes-ply", Some(&input));
    // A texture for the first row, as `texture` writes them beside PLY meshes.
    let png = {
        let mut img = cafm::render::Image::new(64, 64, cafm::render::Rgb([200, 120, 40])).unwrap();
        img.fill_rect(0, 0, 32, 32, cafm::render::Rgb([20, 40, 220]), 1.0);
        img.encode_png().unwrap()
    };
    let textures = out.join("current/textures");
    std::fs::create_dir_all(&textures).unwrap();
    std::fs::write(textures.join("demo_000.png"), &png).unwrap();
    let (_server, addr) = serve(&out, &[]);
    let rows = rows_by_name(addr);
    let (first, second) = (&rows[0], &rows[1]);
    assert_eq!(first["texture"], "/files/textures/demo_000.png");
    let textured = get(addr, first["mesh"].as_str().unwrap()).body;
    let json = glb_json(&textured);
    assert_eq!(json["images"].as_array().map(Vec::len), Some(1), "{json}");
    assert!(json["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"].is_number());
    // The texture is embedded as it is.
    assert!(
        textured.windows(png.len()).any(|w| w == png),
        "the PNG is in the GLB"
    );
    // The row without a texture gets the plain mesh, as meshes-glb would write it.
    let plain = get(addr, second["mesh"].as_str().unwrap()).body;
    assert!(glb_json(&plain).get("images").is_none());
    let with = dir.path().join("with");
    fit(&with, "params,meshes-glb", Some(&input));
    assert_eq!(
        plain,
        std::fs::read(with.join("meshes/demo_001.glb")).unwrap()
    );
}
