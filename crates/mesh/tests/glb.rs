//! Normals, morph targets and the Khronos validator.

mod common;

use std::path::Path;
use std::process::Command;

use cafm_mesh::{
    GlbTexture, MorphTarget, TriMesh, vertex_normals, write_glb, write_glb_textured,
    write_glb_with_morph_targets, write_glb_with_morph_targets_to, write_obj_textured,
};
use common::{bounds, cube, glb_json, octahedron, uv_sphere};

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[test]
fn octahedron_normals_are_the_vertex_directions() {
    // By symmetry each vertex's area-weighted normal is its own position (±e_i).
    let m = octahedron();
    for (n, p) in vertex_normals(&m).iter().zip(&m.positions) {
        for k in 0..3 {
            assert!((n[k] - p[k]).abs() <= 4.0 * f64::EPSILON, "{n:?} vs {p:?}");
        }
    }
}

/// Normals of a closed, outward-wound shape point away from its centre and are unit.
fn assert_outward_unit(mesh: &TriMesh, centre: [f64; 3]) {
    for (i, (n, p)) in vertex_normals(mesh).iter().zip(&mesh.positions).enumerate() {
        assert!(
            (norm(*n) - 1.0).abs() <= 4.0 * f64::EPSILON,
            "vertex {i}: |n| = {}",
            norm(*n)
        );
        let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
        let cos = (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]) / norm(d);
        assert!(cos > 0.0, "vertex {i}: normal {n:?} points inwards");
    }
}

#[test]
fn closed_shapes_have_outward_unit_normals() {
    let c = [3.0, -1.0, 0.25];
    assert_outward_unit(&cube(c), c);
    assert_outward_unit(&octahedron(), [0.0; 3]);
    assert_outward_unit(&uv_sphere(1.5, 10, 20), [0.0; 3]);
    // Flipping every triangle flips every normal.
    let mut flipped = cube(c);
    for t in &mut flipped.triangles {
        t.swap(1, 2);
    }
    for (a, b) in vertex_normals(&flipped)
        .iter()
        .zip(vertex_normals(&cube(c)))
    {
        assert_eq!(*a, b.map(|x| -x));
    }
}

fn morph_targets(mesh: &TriMesh) -> Vec<MorphTarget> {
    vec![
        MorphTarget {
            name: "inflate".into(),
            displacements: mesh.positions.iter().map(|p| p.map(|x| 0.5 * x)).collect(),
        },
        MorphTarget {
            name: "shear ½".into(),
            displacements: (0..mesh.positions.len())
                .map(|i| [0.1 * i as f64, -0.2, 1.0 / 3.0])
                .collect(),
        },
    ]
}

#[test]
fn morph_targets_read_back_with_bounds_weights_and_names() {
    let mesh = uv_sphere(1.0, 6, 8);
    let targets = morph_targets(&mesh);
    let weights = [0.25, -1.5];
    let mut buf = Vec::new();
    write_glb_with_morph_targets_to(&mut buf, &mesh, &targets, &weights).unwrap();

    let json = glb_json(&buf);
    assert_eq!(
        json["meshes"][0]["extras"]["targetNames"],
        serde_json::json!(["inflate", "shear ½"])
    );
    assert_eq!(json["meshes"][0]["weights"], serde_json::json!(weights));

    let (doc, buffers, _) = gltf::import_slice(&buf).unwrap();
    let gm = doc.meshes().next().unwrap();
    assert_eq!(gm.weights().unwrap(), &weights.map(|w| w as f32));
    let prim = gm.primitives().next().unwrap();
    assert_eq!(prim.morph_targets().count(), targets.len());
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    for ((mt, read), t) in prim
        .morph_targets()
        .zip(reader.read_morph_targets())
        .zip(&targets)
    {
        let (pos, normals, tangents) = read;
        assert!(normals.is_none() && tangents.is_none());
        let got: Vec<[f32; 3]> = pos.unwrap().collect();
        let want: Vec<[f32; 3]> = t
            .displacements
            .iter()
            .map(|d| d.map(|x| x as f32))
            .collect();
        assert_eq!(got, want, "target {}", t.name);
        let acc = mt.positions().unwrap();
        let want64: Vec<[f64; 3]> = want.iter().map(|d| d.map(f64::from)).collect();
        let (lo, hi) = bounds(&want64);
        assert_eq!(
            acc.min().unwrap(),
            serde_json::json!(lo),
            "target {} min",
            t.name
        );
        assert_eq!(
            acc.max().unwrap(),
            serde_json::json!(hi),
            "target {} max",
            t.name
        );
    }
}

#[test]
fn morph_target_errors() {
    let mesh = octahedron();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.glb");
    let mut t = morph_targets(&mesh);
    t[1].displacements.pop();
    let e = write_glb_with_morph_targets(&path, &mesh, &t, &[]).unwrap_err();
    assert!(
        matches!(&e, cafm_mesh::MeshError::MorphTargetLength { path: Some(p), index: 1, expected: 6, actual: 5, .. } if p == &path),
        "{e:?}"
    );
    let t = morph_targets(&mesh);
    let e = write_glb_with_morph_targets(&path, &mesh, &t, &[1.0]).unwrap_err();
    assert!(
        matches!(
            e,
            cafm_mesh::MeshError::InvalidMorphTargets {
                problem: cafm_mesh::MorphProblem::WeightCount {
                    weights: 1,
                    targets: 2
                },
                ..
            }
        ),
        "{e:?}"
    );
    let mut t = morph_targets(&mesh);
    t[0].displacements[3][1] = f64::NAN;
    let e = write_glb_with_morph_targets(&path, &mesh, &t, &[]).unwrap_err();
    assert!(
        matches!(
            &e,
            cafm_mesh::MeshError::InvalidMorphTargets {
                problem: cafm_mesh::MorphProblem::NonFinite {
                    target: 0,
                    vertex: 3,
                    ..
                },
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("vertex 3"), "{e}");
    assert!(!path.exists());
}

/// A small checker texture as PNG bytes, and a sphere's texture coordinates (longitude,
/// latitude).
fn texture_and_uv(mesh: &TriMesh) -> (Vec<u8>, Vec<[f32; 2]>) {
    let mut img = cafm_render::RgbaImage::new(16, 16, [0; 4]).unwrap();
    for (i, p) in img.pixels_mut().iter_mut().enumerate() {
        let on = ((i % 16) / 4 + (i / 16) / 4) % 2 == 0;
        *p = if on {
            [200, 120, 40, 255]
        } else {
            [30, 60, 160, 255]
        };
    }
    let uv = mesh
        .positions
        .iter()
        .map(|p| {
            let r = norm(*p);
            let lon = p[2].atan2(p[0]) / std::f64::consts::TAU + 0.5;
            let lat = (p[1] / r).clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
            [lon as f32, lat as f32]
        })
        .collect();
    (img.encode_png().unwrap(), uv)
}

#[test]
fn textured_glb_carries_texcoords_and_an_embedded_png() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = uv_sphere(1.0, 8, 16);
    let (png, uv) = texture_and_uv(&mesh);
    let path = dir.path().join("t.glb");
    let tex = GlbTexture {
        uv: &uv,
        png: &png,
        normals: None,
    };
    write_glb_textured(&path, &mesh, &tex).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let json = glb_json(&bytes);
    let prim = &json["meshes"][0]["primitives"][0];
    assert!(prim["attributes"]["TEXCOORD_0"].is_number());
    assert_eq!(prim["material"], 0);
    assert_eq!(
        json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"],
        0
    );
    assert_eq!(json["images"][0]["mimeType"], "image/png");
    // The embedded image is our PNG, byte for byte.
    let view = &json["bufferViews"][json["images"][0]["bufferView"].as_u64().unwrap() as usize];
    let bin_start = 12 + 8 + u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize + 8;
    let off = bin_start + view["byteOffset"].as_u64().unwrap() as usize;
    let len = view["byteLength"].as_u64().unwrap() as usize;
    assert_eq!(&bytes[off..off + len], &png[..]);
    // The readers keep reading it: the same triangles and (f32) positions.
    let back = cafm_mesh::read(&path).unwrap();
    assert_eq!(back.triangles, mesh.triangles);
    assert_eq!(back.positions, common::f32_rounded(&mesh).positions);
    // Bad input is an error, and nothing is written.
    let bad = dir.path().join("bad.glb");
    let short = GlbTexture {
        uv: &uv[1..],
        png: &png,
        normals: None,
    };
    assert!(write_glb_textured(&bad, &mesh, &short).is_err());
    let not_png = GlbTexture {
        uv: &uv,
        png: b"GIF89a",
        normals: None,
    };
    assert!(write_glb_textured(&bad, &mesh, &not_png).is_err());
    assert!(!bad.exists());
}

#[test]
fn textured_obj_has_vt_a_material_and_the_png_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = uv_sphere(1.0, 6, 12);
    let (png, uv) = texture_and_uv(&mesh);
    let path = dir.path().join("cat.obj");
    write_obj_textured(&path, &mesh, &uv, &png).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("mtllib cat.mtl\nusemtl cafm\n"), "{text}");
    assert_eq!(
        text.lines().filter(|l| l.starts_with("vt ")).count(),
        mesh.positions.len()
    );
    let first_vt = text.lines().find(|l| l.starts_with("vt ")).unwrap();
    let v: Vec<f64> = first_vt[3..]
        .split(' ')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(v, vec![f64::from(uv[0][0]), 1.0 - f64::from(uv[0][1])]);
    let mtl = std::fs::read_to_string(dir.path().join("cat.mtl")).unwrap();
    assert!(mtl.contains("map_Kd cat.png"), "{mtl}");
    assert_eq!(std::fs::read(dir.path().join("cat.png")).unwrap(), png);
    // The OBJ reader reads it back bit for bit.
    assert_eq!(cafm_mesh::read(&path).unwrap(), mesh);
}

/// Writes the GLBs the validator checks; returns their paths.
fn validator_inputs(dir: &Path) -> Vec<std::path::PathBuf> {
    let plain = dir.join("plain.glb");
    write_glb(&plain, &uv_sphere(1.0, 12, 24)).unwrap();
    let cube_path = dir.join("cube.glb");
    write_glb(&cube_path, &cube([0.5, 0.0, -2.0])).unwrap();
    let morph = dir.join("morph.glb");
    let mesh = uv_sphere(2.0, 8, 16);
    write_glb_with_morph_targets(&morph, &mesh, &morph_targets(&mesh), &[0.5, 0.0]).unwrap();
    let textured = dir.join("textured.glb");
    let mesh = uv_sphere(1.0, 12, 24);
    let (png, uv) = texture_and_uv(&mesh);
    let normals = vertex_normals(&mesh);
    let tex = GlbTexture {
        uv: &uv,
        png: &png,
        normals: Some(&normals),
    };
    write_glb_textured(&textured, &mesh, &tex).unwrap();
    vec![plain, cube_path, morph, textured]
}

/// Runs the Khronos glTF validator (tests/gltf_validate.mjs) when
/// `CAFM_GLTF_VALIDATOR_DIR` names a directory where `npm install gltf-validator` ran.
#[test]
fn khronos_validator_accepts_our_glbs() {
    let Some(vdir) = cafm_testdata::dir(
        cafm_testdata::Data::GltfValidator,
        "khronos_validator_accepts_our_glbs",
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let files = validator_inputs(dir.path());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/gltf_validate.mjs");
    let out = Command::new("node")
        .env("NODE_PATH", Path::new(&vdir).join("node_modules"))
        .arg(&script)
        .args(&files)
        .output()
        .expect("run node");
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "validator failed: {:?}", out.status);
    assert_eq!(stdout.matches("errors=0 ").count(), files.len(), "{stdout}");
    // Our meshes are clean: no warnings either (e.g. non-unit normals, bad bounds).
    assert_eq!(
        stdout.matches("warnings=0 ").count(),
        files.len(),
        "{stdout}"
    );
}
