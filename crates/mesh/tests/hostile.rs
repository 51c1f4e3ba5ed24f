//! Hostile mesh files (issue 8): each reproducer is built here, and each must end in a
//! clear error naming the file: no abort, no unbounded allocation, no read outside the
//! glTF's own folder, no blocking on a FIFO.

use std::path::{Path, PathBuf};
use std::process::Command;

use cafm_mesh::{MeshError, SparseIndexProblem, TriMesh, read, read_bytes};
use serde_json::{Value, json};

/// A GLB from its JSON and binary chunk (both padded to 4 bytes as the spec requires).
fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(&b);
    out
}

/// One triangle: 3 `f32` vertices (36 bytes) then 3 `u16` indices (6 bytes).
fn triangle_bin() -> Vec<u8> {
    let mut bin = Vec::new();
    for v in [0.0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    for i in [0u16, 1, 2] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin
}

/// A glTF document for [`triangle_bin`] with the given buffer entry.
fn triangle_gltf(buffer: Value) -> Value {
    json!({
        "asset": { "version": "2.0" },
        "buffers": [buffer],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 36 },
            { "buffer": 0, "byteOffset": 36, "byteLength": 6 },
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
              "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] },
            { "bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR" },
        ],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] }],
    })
}

fn want_triangle(m: &TriMesh) {
    assert_eq!(
        m.positions,
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    );
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
}

/// A `.gltf` in `dir` whose only buffer has `uri`.
fn gltf_with_uri(dir: &Path, uri: &str, len: usize) -> PathBuf {
    let path = dir.join("m.gltf");
    let doc = triangle_gltf(json!({ "uri": uri, "byteLength": len }));
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

/// The error of reading `path`, which must name it.
fn error_of(path: &Path) -> String {
    let e = read(path).expect_err("a hostile file must be refused");
    let m = e.to_string();
    assert!(
        m.starts_with(&path.display().to_string()),
        "the error names the file: {m}"
    );
    m
}

#[test]
fn sparse_position_accessor_with_2_pow_40_elements_is_refused_without_allocating() {
    // The 748-byte reproducer: POSITION is sparse with no buffer view and a count
    // of 2^40, so the gltf crate's reader would yield 2^40 zero vectors (13 TB).
    let bin = triangle_bin();
    let mut doc = triangle_gltf(json!({ "byteLength": bin.len() }));
    doc["accessors"][0] = json!({
        "componentType": 5126, "count": 1u64 << 40, "type": "VEC3",
        "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0],
        "sparse": {
            "count": 1,
            "indices": { "bufferView": 1, "componentType": 5123 },
            "values": { "bufferView": 0 },
        },
    });
    let bytes = glb(&doc, &bin);
    assert!(bytes.len() < 1024, "a small file: {} bytes", bytes.len());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.glb");
    std::fs::write(&path, &bytes).unwrap();
    let m = error_of(&path);
    assert!(
        m.contains("POSITION accessor") && m.contains("sparse accessor of 1099511627776 elements"),
        "{m}"
    );
    // The same from memory.
    assert!(read_bytes(&path, &bytes).is_err());
}

/// A GLB of an `n`-vertex triangle strip whose POSITION accessor is sparse: the entries
/// `substitutions` (`u32` indices) move their vertices to (9, 9, 9).
fn sparse_strip_glb(n: usize, substitutions: &[u32]) -> Vec<u8> {
    let mut bin = Vec::new();
    for i in 0..n {
        for c in [i as f32, (i % 2) as f32, 0.0] {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let positions = bin.len();
    for i in 0..n as u32 - 2 {
        for v in [i, i + 1, i + 2] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    let triangles = bin.len() - positions;
    for i in substitutions {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    for _ in substitutions {
        for c in [9.0f32; 3] {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let k = substitutions.len();
    let doc = json!({
        "asset": { "version": "2.0" },
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": positions },
            { "buffer": 0, "byteOffset": positions, "byteLength": triangles },
            { "buffer": 0, "byteOffset": positions + triangles, "byteLength": 4 * k },
            { "buffer": 0, "byteOffset": positions + triangles + 4 * k, "byteLength": 12 * k },
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
              "min": [0.0, 0.0, 0.0], "max": [9.0, 9.0, 9.0],
              "sparse": {
                  "count": k,
                  "indices": { "bufferView": 2, "componentType": 5125 },
                  "values": { "bufferView": 3 },
              } },
            { "bufferView": 1, "componentType": 5125, "count": 3 * (n - 2), "type": "SCALAR" },
        ],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] }],
    });
    glb(&doc, &bin)
}

#[test]
fn sparse_indices_beyond_the_accessor_or_out_of_order_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sparse.glb");
    // The sweep's file: vertex 10⁶ of a 642-vertex mesh, which a reader would drop.
    std::fs::write(&path, sparse_strip_glb(642, &[1_000_000])).unwrap();
    let e = read(&path).unwrap_err();
    assert!(
        matches!(
            &e,
            MeshError::SparseIndex {
                path: p,
                accessor: 0,
                entry: 0,
                index: 1_000_000,
                problem: SparseIndexProblem::OutOfRange { count: 642 },
            } if p == &path
        ),
        "{e:?}"
    );
    let m = error_of(&path);
    assert!(m.contains("accessor 0") && m.contains("1000000"), "{m}");
    // The first index that is not below the accessor's count is the one refused.
    std::fs::write(&path, sparse_strip_glb(642, &[641, 642])).unwrap();
    assert!(
        matches!(
            read(&path),
            Err(MeshError::SparseIndex {
                entry: 1,
                index: 642,
                ..
            })
        ),
        "{:?}",
        read(&path)
    );
    // Indices must increase strictly: a repeat or a step back would be dropped too.
    for (order, entry, previous) in [([5, 3], 1, 5), ([7, 7], 1, 7)] {
        std::fs::write(&path, sparse_strip_glb(642, &order)).unwrap();
        let e = read(&path).unwrap_err();
        assert!(
            matches!(
                &e,
                MeshError::SparseIndex { entry: en, problem: SparseIndexProblem::NotIncreasing { previous: p }, .. }
                    if *en == entry && *p == previous
            ),
            "{order:?}: {e:?}"
        );
    }
    // In range and in order, the substitutions are applied.
    std::fs::write(&path, sparse_strip_glb(642, &[3, 641])).unwrap();
    let m = read(&path).unwrap();
    assert_eq!(m.positions.len(), 642);
    assert_eq!(m.positions[3], [9.0; 3]);
    assert_eq!(m.positions[641], [9.0; 3]);
    assert_eq!(m.positions[4], [4.0, 0.0, 0.0]);
}

#[test]
fn dangling_accessors_and_triangle_indices_are_typed_errors() {
    let bin = triangle_bin();
    let mut doc = triangle_gltf(json!({ "byteLength": bin.len() }));
    doc["meshes"][0]["primitives"][0]["indices"] = json!(7);
    let path = Path::new("dangling.glb");
    assert!(
        matches!(
            read_bytes(path, &glb(&doc, &bin)),
            Err(MeshError::AccessorIndex {
                mesh: 0,
                primitive: 0,
                accessor: 7,
                accessors: 2,
                ..
            })
        ),
        "{:?}",
        read_bytes(path, &glb(&doc, &bin))
    );
    // Index 3 of a 3-vertex triangle.
    let mut bin = triangle_bin();
    bin[40..42].copy_from_slice(&3u16.to_le_bytes());
    let doc = triangle_gltf(json!({ "byteLength": bin.len() }));
    let e = read_bytes(path, &glb(&doc, &bin)).unwrap_err();
    assert!(
        matches!(
            &e,
            MeshError::IndexOutOfRange {
                index: 3,
                vertices: 3,
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "dangling.glb: mesh 0 primitive 0: index 3 out of range (3 vertices)"
    );
}

#[test]
fn buffer_views_beyond_the_loaded_bytes_are_refused() {
    // The view claims 36 bytes of a buffer that declares (and has) only 20.
    let bin = triangle_bin();
    let doc = triangle_gltf(json!({ "byteLength": 20 }));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short.glb");
    std::fs::write(&path, glb(&doc, &bin[..20])).unwrap();
    let m = error_of(&path);
    assert!(m.contains("exceeds its buffer 0 (20 bytes)"), "{m}");
    // A buffer declaring more bytes than the binary chunk holds.
    let doc = triangle_gltf(json!({ "byteLength": 4096 }));
    std::fs::write(&path, glb(&doc, &bin)).unwrap();
    let m = error_of(&path);
    assert!(
        m.contains("buffer 0 declares 4096 bytes, the GLB binary chunk holds 44"),
        "{m}"
    );
}

#[test]
fn embedded_data_uri_and_relative_buffers_are_read() {
    use base64::Engine as _;
    let dir = tempfile::tempdir().unwrap();
    let bin = triangle_bin();
    // Embedded GLB chunk.
    let path = dir.path().join("a.glb");
    std::fs::write(
        &path,
        glb(&triangle_gltf(json!({ "byteLength": bin.len() })), &bin),
    )
    .unwrap();
    want_triangle(&read(&path).unwrap());
    // data: URI, both from a file and from memory.
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let path = gltf_with_uri(dir.path(), &uri, bin.len());
    want_triangle(&read(&path).unwrap());
    want_triangle(&read_bytes(&path, &std::fs::read(&path).unwrap()).unwrap());
    // A relative, percent-encoded path into a sub-folder.
    std::fs::create_dir(dir.path().join("sub dir")).unwrap();
    std::fs::write(dir.path().join("sub dir/tri.bin"), &bin).unwrap();
    let path = gltf_with_uri(dir.path(), "sub%20dir/tri.bin", bin.len());
    want_triangle(&read(&path).unwrap());
    // The same file given as bytes has no folder to read from.
    let e = read_bytes(&path, &std::fs::read(&path).unwrap()).unwrap_err();
    assert!(e.to_string().contains("without a folder"), "{e}");
    // A symlink that stays inside the folder is fine.
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("sub dir/tri.bin", dir.path().join("link.bin")).unwrap();
        let path = gltf_with_uri(dir.path(), "link.bin", bin.len());
        want_triangle(&read(&path).unwrap());
    }
}

#[test]
fn buffer_uris_cannot_read_outside_the_files_folder() {
    let root = tempfile::tempdir().unwrap();
    let bin = triangle_bin();
    std::fs::write(root.path().join("outside.bin"), &bin).unwrap();
    let dir = root.path().join("meshes");
    std::fs::create_dir(&dir).unwrap();
    let outside = root.path().join("outside.bin");
    let cases = [
        ("/dev/zero", "an absolute path"),
        (outside.to_str().unwrap(), "an absolute path"),
        ("../outside.bin", "`..`"),
        ("%2E%2E/outside.bin", "`..`"),
        ("./../outside.bin", "`..`"),
        ("file:///etc/hostname", "a URI scheme"),
        ("http://example.invalid/x.bin", "a URI scheme"),
        ("../../etc/hostname", "`..`"),
    ];
    for (uri, why) in cases {
        let path = gltf_with_uri(&dir, uri, bin.len());
        let m = error_of(&path);
        assert!(
            m.contains("refusing buffer URI") && m.contains(why),
            "{uri}: {m}"
        );
    }
    #[cfg(unix)]
    {
        // A symlink in the folder that leads out of it, and one to a device.
        std::os::unix::fs::symlink(&outside, dir.join("escape.bin")).unwrap();
        let m = error_of(&gltf_with_uri(&dir, "escape.bin", bin.len()));
        assert!(m.contains("outside") && m.contains("a symlink"), "{m}");
        std::os::unix::fs::symlink("/dev/zero", dir.join("zero.bin")).unwrap();
        let m = error_of(&gltf_with_uri(&dir, "zero.bin", bin.len()));
        assert!(m.contains("refusing buffer URI"), "{m}");
    }
}

#[test]
fn a_buffer_file_is_read_only_up_to_its_declared_length_and_must_have_it() {
    let dir = tempfile::tempdir().unwrap();
    let bin = triangle_bin();
    // A longer file: only byteLength bytes are taken.
    let mut long = bin.clone();
    long.extend_from_slice(&[0xAB; 1000]);
    std::fs::write(dir.path().join("long.bin"), &long).unwrap();
    want_triangle(&read(&gltf_with_uri(dir.path(), "long.bin", bin.len())).unwrap());
    // A shorter file than declared.
    std::fs::write(dir.path().join("short.bin"), &bin[..10]).unwrap();
    let m = error_of(&gltf_with_uri(dir.path(), "short.bin", bin.len()));
    assert!(
        m.contains("declares 42 bytes") && m.contains("holds 10"),
        "{m}"
    );
    // A folder named as the buffer.
    std::fs::create_dir(dir.path().join("d.bin")).unwrap();
    let e = read(&gltf_with_uri(dir.path(), "d.bin", bin.len())).unwrap_err();
    assert!(
        matches!(
            &e,
            MeshError::NotRegularFile {
                kind: "a folder",
                ..
            }
        ),
        "{e:?}"
    );
}

/// Makes a FIFO with the system's `mkfifo`, or says why the test cannot.
fn mkfifo(path: &Path, test: &str) -> bool {
    match Command::new("mkfifo").arg(path).status() {
        Ok(s) if s.success() => true,
        other => {
            cafm_testdata::skip(test, &format!("cannot make a FIFO with mkfifo: {other:?}"));
            false
        }
    }
}

#[test]
fn fifos_and_devices_are_refused_without_being_opened() {
    let dir = tempfile::tempdir().unwrap();
    // A FIFO named like a mesh: opening it for reading would block forever.
    let fifo = dir.path().join("x.obj");
    if mkfifo(&fifo, "fifos_and_devices_are_refused_without_being_opened") {
        let e = read(&fifo).unwrap_err();
        assert!(
            matches!(&e, MeshError::NotRegularFile { kind: "a FIFO", path } if path == &fifo),
            "{e:?}"
        );
        assert!(e.to_string().contains("not a regular file"), "{e}");
        // A glTF buffer that is a FIFO inside the folder.
        let fifo = dir.path().join("buf.bin");
        assert!(mkfifo(
            &fifo,
            "fifos_and_devices_are_refused_without_being_opened"
        ));
        let e = read(&gltf_with_uri(dir.path(), "buf.bin", 44)).unwrap_err();
        assert!(
            matches!(&e, MeshError::NotRegularFile { kind: "a FIFO", .. }),
            "{e:?}"
        );
    }
    #[cfg(unix)]
    {
        // `/dev/zero` behind a mesh name is never read.
        let zero = dir.path().join("zero.ply");
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        let e = read(&zero).unwrap_err();
        assert!(
            matches!(
                &e,
                MeshError::NotRegularFile {
                    kind: "a device",
                    ..
                }
            ),
            "{e:?}"
        );
    }
}
