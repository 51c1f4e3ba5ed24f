//! `--outputs uncertainty,meshes-ply|meshes-glb`: meshes coloured by the posterior sd
//! (white where surest, red where least sure), matching `vertex_sigma.npy`.

use std::path::Path;

use cafm_dataset::RunOptions;
use cafm_model::MorphableModel;

fn demo() -> (MorphableModel, std::path::PathBuf) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/demo");
    (
        MorphableModel::load(&root.join("model.cafm")).unwrap(),
        root.join("landmarks.csv"),
    )
}

/// Row 0 of `vertex_sigma.npy` (header of 128 bytes, `<f8`).
fn first_sigma_row(out: &Path, n: usize) -> Vec<f64> {
    let bytes = std::fs::read(out.join("vertex_sigma.npy")).unwrap();
    bytes[128..128 + 8 * n]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

#[test]
fn ply_meshes_are_red_where_the_fit_is_least_sure() {
    let (model, landmarks) = demo();
    let out = tempfile::tempdir().unwrap();
    let mut o = RunOptions::new(&landmarks);
    o.out = out.path().to_path_buf();
    o.threads = Some(1);
    o.outputs = "params,uncertainty,meshes-ply".parse().unwrap();
    let s = cafm_dataset::run(&model, o, &mut |_| {}).unwrap();
    assert_eq!(s.failed, 0);
    let n = model.vertex_count();
    let sd = first_sigma_row(out.path(), n);
    let bytes = std::fs::read(out.path().join("meshes/demo_000.ply")).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = String::from_utf8_lossy(&bytes[..end]);
    assert!(header.contains("property uchar red\nproperty uchar green\nproperty uchar blue\n"));
    let colors: Vec<[u8; 3]> = bytes[end..]
        .chunks_exact(27)
        .take(n)
        .map(|r| [r[24], r[25], r[26]])
        .collect();
    let max = (0..n).max_by(|&a, &b| sd[a].total_cmp(&sd[b])).unwrap();
    let min = (0..n).min_by(|&a, &b| sd[a].total_cmp(&sd[b])).unwrap();
    assert_eq!(colors[max], [255, 0, 0]);
    assert_eq!(colors[min], [255, 255, 255]);
    // Monotone: a larger sd is never whiter.
    for a in 0..n {
        for b in 0..n {
            if sd[a] < sd[b] {
                assert!(colors[a][1] >= colors[b][1]);
            }
        }
    }
    // Without `uncertainty` the meshes carry no colour.
    let plain = tempfile::tempdir().unwrap();
    let mut o = RunOptions::new(&landmarks);
    o.out = plain.path().to_path_buf();
    o.outputs = "params,meshes-ply".parse().unwrap();
    cafm_dataset::run(&model, o, &mut |_| {}).unwrap();
    let bytes = std::fs::read(plain.path().join("meshes/demo_000.ply")).unwrap();
    assert!(!String::from_utf8_lossy(&bytes[..400]).contains("uchar red"));
}
