//! Vertex colours: PLY `red/green/blue` and GLB `COLOR_0`, read back, and the Khronos
//! validator on a coloured GLB.

use std::path::Path;
use std::process::Command;

use cafm_mesh::{TriMesh, read, write_glb_colored, write_ply_colored};

/// A closed tetrahedron, counter-clockwise seen from outside.
fn tetra() -> TriMesh {
    TriMesh {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    }
}

const COLORS: [[u8; 3]; 4] = [[255, 255, 255], [255, 0, 0], [10, 128, 200], [0, 0, 0]];

/// The vertex records of a PLY: (x, y, z, r, g, b) parsed from ASCII or little-endian binary.
fn ply_vertices(bytes: &[u8], n: usize) -> Vec<([f64; 3], [u8; 3])> {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.contains(
        "property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
    ));
    let body = &bytes[end..];
    if header.contains("format ascii") {
        let text = std::str::from_utf8(body).unwrap();
        text.lines()
            .take(n)
            .map(|l| {
                let c: Vec<&str> = l.split(' ').collect();
                (
                    [
                        c[0].parse().unwrap(),
                        c[1].parse().unwrap(),
                        c[2].parse().unwrap(),
                    ],
                    [
                        c[3].parse().unwrap(),
                        c[4].parse().unwrap(),
                        c[5].parse().unwrap(),
                    ],
                )
            })
            .collect()
    } else {
        body.chunks_exact(27)
            .take(n)
            .map(|r| {
                let f = |i: usize| f64::from_le_bytes(r[8 * i..8 * i + 8].try_into().unwrap());
                ([f(0), f(1), f(2)], [r[24], r[25], r[26]])
            })
            .collect()
    }
}

#[test]
fn ply_colours_read_back_in_both_encodings() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = tetra();
    for binary in [false, true] {
        let path = dir.path().join(format!("c{binary}.ply"));
        write_ply_colored(&path, &mesh, &COLORS, binary).unwrap();
        // Our reader skips the colour properties and gets the mesh bit for bit.
        let back = read(&path).unwrap();
        assert_eq!(back.positions, mesh.positions);
        assert_eq!(back.triangles, mesh.triangles);
        let v = ply_vertices(&std::fs::read(&path).unwrap(), 4);
        for (i, (p, c)) in v.iter().enumerate() {
            assert_eq!(*p, mesh.positions[i]);
            assert_eq!(*c, COLORS[i]);
        }
    }
}

#[test]
fn glb_colour_0_holds_the_linear_colours() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = tetra();
    let path = dir.path().join("c.glb");
    write_glb_colored(&path, &mesh, &COLORS).unwrap();
    let back = read(&path).unwrap();
    assert_eq!(back.triangles, mesh.triangles);
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let colors: Vec<[f32; 3]> = reader.read_colors(0).unwrap().into_rgb_f32().collect();
    // sRGB → linear (IEC 61966-2-1), evaluated here independently.
    let linear = |c: u8| {
        let c = c as f64 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    for (got, want) in colors.iter().zip(&COLORS) {
        for k in 0..3 {
            assert!(
                (got[k] as f64 - linear(want[k])).abs() < 1e-6,
                "{got:?} vs {want:?}"
            );
        }
    }
    assert_eq!(colors[0], [1.0, 1.0, 1.0]);
    assert_eq!(colors[3], [0.0, 0.0, 0.0]);
}

#[test]
fn a_wrong_colour_count_is_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = tetra();
    let ply = dir.path().join("x.ply");
    let e = write_ply_colored(&ply, &mesh, &COLORS[..3], true).unwrap_err();
    assert!(
        e.to_string().contains("3 vertex colours for 4 vertices"),
        "{e}"
    );
    assert!(e.to_string().contains("x.ply"), "{e}");
    let glb = dir.path().join("x.glb");
    let e = write_glb_colored(&glb, &mesh, &COLORS[..3]).unwrap_err();
    assert!(
        e.to_string().contains("3 vertex colours for 4 vertices"),
        "{e}"
    );
    assert!(!ply.exists() && !glb.exists());
}

#[test]
fn khronos_validator_accepts_a_coloured_glb() {
    let Some(vdir) = cafm_testdata::dir(
        cafm_testdata::Data::GltfValidator,
        "khronos_validator_accepts_a_coloured_glb",
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.glb");
    write_glb_colored(&path, &tetra(), &COLORS).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/gltf_validate.mjs");
    let out = Command::new("node")
        .env("NODE_PATH", Path::new(&vdir).join("node_modules"))
        .arg(&script)
        .arg(&path)
        .output()
        .expect("run node");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "validator failed: {:?}", out.status);
    assert!(
        stdout.contains("errors=0 ") && stdout.contains("warnings=0 "),
        "{stdout}"
    );
}
