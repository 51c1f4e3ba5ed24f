//! The exported morph targets reproduce the model's shapes, and the file is valid glTF.

use cafm_learn::{Alignment, BuildOptions, Components, MeshSet, build_model, export_gltf};
use cafm_model::MorphableModel;

fn model() -> MorphableModel {
    let meshes = cafm_synth::heads(5, 12)
        .into_iter()
        .enumerate()
        .map(|(i, m)| (format!("h{i}").into(), m))
        .collect();
    let set = MeshSet::new(meshes).expect("set");
    build_model(
        &set,
        &BuildOptions {
            alignment: Alignment::Similarity,
            components: Components::Count(6),
        },
    )
    .expect("build")
    .0
}

#[test]
fn weighted_morph_targets_reproduce_the_model_shapes() {
    let model = model();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("model.glb");
    assert_eq!(export_gltf(&model, &path, Some(5)).expect("export"), 5);
    let (doc, buffers, _) = gltf::import(&path).expect("import");
    let mesh = doc.meshes().next().expect("a mesh");
    let prim = mesh.primitives().next().expect("a primitive");
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let base: Vec<[f32; 3]> = reader.read_positions().expect("positions").collect();
    let targets: Vec<Vec<[f32; 3]>> = reader
        .read_morph_targets()
        .map(|(p, _, _)| p.expect("position displacements").collect())
        .collect();
    assert_eq!(base.len(), model.vertex_count());
    assert_eq!(targets.len(), 5);
    // The gltf crate drops `extras` without its feature: read the JSON chunk directly
    // (GLB: 12-byte header, then chunk length, chunk type, JSON).
    let bytes = std::fs::read(&path).expect("read glb");
    let len = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + len]).expect("json chunk");
    let names: Vec<&str> = json["meshes"][0]["extras"]["targetNames"]
        .as_array()
        .map(|a| a.iter().filter_map(|n| n.as_str()).collect())
        .unwrap_or_default();
    // Each name records its displacement scale (the demo's σ is the data's spread: σᵢ).
    let expected: Vec<String> = (0..5)
        .map(|i| format!("PC{:02} (+{:.4})", i + 1, model.sigma()[i]))
        .collect();
    assert_eq!(names, expected);
    let indices: Vec<u32> = reader.read_indices().expect("indices").into_u32().collect();
    assert_eq!(
        indices,
        model
            .triangles()
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<_>>()
    );
    // A glTF viewer shows base + Σ wᵢ·targetᵢ; with target i = σᵢ·sᵢ this must be
    // S(α) with αᵢ = wᵢ·σᵢ (eq. 2). Positions are f32 (relative 6e-8 on O(1)
    // coordinates), so 1e-5 leaves a wide margin.
    for (i, w) in [(0usize, 1.0f64), (1, -2.0), (4, 0.7)] {
        let mut alpha = vec![0.0; model.component_count()];
        alpha[i] = w * model.sigma()[i];
        let expected = model.shape(&alpha).expect("shape").vertices;
        for (v, e) in expected.iter().enumerate() {
            for c in 0..3 {
                let got = f64::from(base[v][c]) + w * f64::from(targets[i][v][c]);
                assert!(
                    (got - e[c]).abs() < 1e-5,
                    "target {i} vertex {v}: {got} vs {}",
                    e[c]
                );
            }
        }
    }
    // Asking for more components than the model has is an error, not a panic.
    assert!(export_gltf(&model, &path, Some(7)).is_err());
}

/// Runs the Khronos glTF validator on an export (like the mesh crate's check);
/// `CAFM_GLTF_VALIDATOR_DIR` is a folder with `npm install gltf-validator` done.
#[test]
fn export_passes_the_khronos_validator() {
    let Some(dir) = cafm_testdata::dir(
        cafm_testdata::Data::GltfValidator,
        "export_passes_the_khronos_validator",
    ) else {
        return;
    };
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../mesh/tests/gltf_validate.mjs");
    let tmp = tempfile::tempdir().expect("tempdir");
    let path = tmp.path().join("model.glb");
    export_gltf(&model(), &path, None).expect("export");
    let out = std::process::Command::new("node")
        .arg(&script)
        .arg(&path)
        .env("NODE_PATH", std::path::Path::new(&dir).join("node_modules"))
        .current_dir(&dir)
        .output()
        .expect("run node");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(out.status.success(), "validator failed: {text}");
    assert!(
        text.contains("errors=0 ") && text.contains("warnings=0 "),
        "{text}"
    );
}

/// For a model whose σ only scales the regulariser (the CAFM release), a target is one
/// plausible standard deviation (`CAFM_PLAUSIBLE_SPREAD`), not +1σ, which tears the face.
#[test]
fn release_like_models_use_the_plausible_spread() {
    let model = model().with_sigma_meaning(cafm_model::SigmaMeaning::RegulariserScale);
    let targets = cafm_learn::morph_targets(&model, 3);
    let s = cafm_model::CAFM_PLAUSIBLE_SPREAD;
    for (i, t) in targets.iter().enumerate() {
        assert_eq!(t.name, format!("PC{:02} (+{s:.4})", i + 1));
        for (d, c) in t.displacements.iter().zip(model.component(i).chunks(3)) {
            for a in 0..3 {
                assert_eq!(d[a], s * c[a]);
            }
        }
    }
}
