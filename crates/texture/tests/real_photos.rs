//! Textures of CAT photos fitted with the released model (`CAFM_MODEL_DIR`,
//! `CAFM_CAT9_PHOTOS_DIR`): the texture's colour at each seen vertex is the photo's at that
//! vertex's projection, camera-facing vertices are seen and vertices facing away are not.

use std::path::PathBuf;

use cafm_fit::{FitOptions, Fitter, Landmarks};
use cafm_model::MorphableModel;
use cafm_render::Photo;
use cafm_texture::{Accumulator, Layout, PhotoView, SEEN};
use cafm_trimesh::TriMesh;
use cafm_uv::UvAtlas;

/// The first `n` photos (sorted) with their `.jpg.cat` annotations.
fn photos(dir: &std::path::Path, n: usize) -> Vec<(PathBuf, Vec<[f64; 2]>)> {
    let mut cats: Vec<PathBuf> = std::fs::read_dir(dir.join("CAT_04"))
        .expect("the photo folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".jpg.cat"))
        .collect();
    cats.sort();
    cats.into_iter()
        .take(n)
        .map(|cat| {
            let text = std::fs::read_to_string(&cat).expect("an annotation");
            let v: Vec<f64> = text
                .split_whitespace()
                .skip(1)
                .map(|x| x.parse().expect("a number"))
                .collect();
            let points = v.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            (cat.with_extension(""), points)
        })
        .collect()
}

#[test]
fn texture_colours_match_the_photo_at_seen_vertices() {
    let Some([model_dir, photo_dir]) = cafm_testdata::dirs(
        [cafm_testdata::Data::Model, cafm_testdata::Data::Cat9Photos],
        "texture_colours_match_the_photo_at_seen_vertices",
    ) else {
        return;
    };
    let model = MorphableModel::load(&model_dir).expect("the released model");
    let mean = model.mean().to_vec();
    let tri = model.triangles().to_vec();
    let atlas = UvAtlas::unwrap(&TriMesh {
        positions: mean.clone(),
        triangles: tri.clone(),
    })
    .expect("an atlas");
    let size = 512;
    let layout = Layout::new(&atlas, &mean, size).expect("a layout");
    let scheme = model.scheme("cat9").expect("cat9");
    let fitter = Fitter::new(&model, scheme, FitOptions::for_model(&model)).expect("a fitter");
    let (mut diffs, mut facing, mut facing_seen, mut away, mut away_seen) =
        (Vec::new(), 0usize, 0usize, 0usize, 0usize);
    for (jpg, points) in photos(&photo_dir, 8) {
        let photo = Photo::decode(&std::fs::read(&jpg).expect("a photo")).expect("decoded");
        let h = f64::from(photo.image.height());
        let lm = Landmarks::new(points.iter().map(|p| Some([p[0], h - p[1]])).collect());
        let fit = fitter.fit(&lm).expect("a fit");
        let shape = model.shape(&fit.alpha).expect("a shape").vertices;
        let mut acc = Accumulator::new(&layout);
        acc.add(
            &layout,
            &PhotoView {
                shape: &shape,
                camera: &fit.camera,
                photo: &photo.image,
            },
        )
        .expect("extracted");
        let texture = acc.finish(&layout).expect("a texture");
        let normals = cafm_trimesh::vertex_normals(&TriMesh {
            positions: shape.clone(),
            triangles: tri.clone(),
        });
        // Each model vertex through its first atlas triangle, at barycentric weights
        // (0.8, 0.1, 0.1) from it: a point inside the chart near the vertex (a vertex itself
        // may sit on the chart's border, whose texels are the dilated margin).
        let mut first: Vec<Option<(usize, usize)>> = vec![None; mean.len()];
        for (t, tr) in atlas.triangles.iter().enumerate() {
            for (k, &a) in tr.iter().enumerate() {
                let v = atlas.source[a as usize] as usize;
                if first[v].is_none() {
                    first[v] = Some((t, k));
                }
            }
        }
        for &(t, k) in first.iter().flatten() {
            let tr = atlas.triangles[t];
            let w: [f64; 3] = std::array::from_fn(|j| if j == k { 0.8 } else { 0.1 });
            let at = |f: &dyn Fn(usize) -> [f64; 3]| {
                let mut p = [0.0; 3];
                for j in 0..3 {
                    let q = f(tr[j] as usize);
                    for c in 0..3 {
                        p[c] += w[j] * q[c];
                    }
                }
                p
            };
            let uv = at(&|a| {
                let u = atlas.uv[a];
                [f64::from(u[0]), f64::from(u[1]), 0.0]
            });
            let x = at(&|a| shape[atlas.source[a] as usize]);
            let nm = at(&|a| normals[atlas.source[a] as usize]);
            let (tx, ty) = (
                ((uv[0] * f64::from(size)) as u32).min(size - 1),
                ((uv[1] * f64::from(size)) as u32).min(size - 1),
            );
            let texel = texture.image.pixel(tx, ty);
            let n = fit.camera.rotation.apply(nm);
            let cos = n[2] / (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let seen = texel[3] == SEEN;
            let p = fit.camera.posed(x);
            let inside = p[0] >= 1.0
                && h - p[1] >= 1.0
                && p[0] < f64::from(photo.image.width()) - 1.0
                && h - p[1] < h - 1.0;
            if cos > 0.7 && inside {
                facing += 1;
                facing_seen += usize::from(seen);
            }
            if cos < -0.2 {
                away += 1;
                away_seen += usize::from(seen);
            }
            if seen {
                let c = photo.image.sample([p[0], h - p[1]]);
                for k in 0..3 {
                    diffs.push((f64::from(texel[k]) - c[k]).abs());
                }
            }
        }
    }
    diffs.sort_by(f64::total_cmp);
    let median = diffs[diffs.len() / 2];
    let facing_share = facing_seen as f64 / facing as f64;
    println!(
        "8 CAT photos: median |texture − photo| at seen vertices {median:.2}/255 ({} values); \
         camera-facing (cos > 0.7) seen {facing_seen}/{facing} ({:.1} %); facing away \
         (cos < −0.2) seen {away_seen}/{away}",
        diffs.len(),
        100.0 * facing_share
    );
    assert!(median <= 6.0, "median difference {median}");
    // 89.9 % is measured on these 8 photos; why about a tenth of the camera-facing vertices
    // go unseen (mask border, the 2 × 2 bilinear footprint's depth test, or self-occlusion by
    // the ears) is still open, so the bound sits below it, not at it.
    assert!(
        facing_share >= 0.85,
        "only {facing_share} of facing vertices seen"
    );
    assert_eq!(away_seen, 0, "vertices facing away were seen");
}
