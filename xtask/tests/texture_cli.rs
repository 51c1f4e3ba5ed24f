//! `fit-dataset --outputs texture,meshes-glb` (and `meshes-obj`, one mesh format a run) end
//! to end on rendered demo photos
//! (no outside data): the painted demo head drawn at known cameras into JPEGs, and the
//! same photo stored as greyscale PNG, 16-bit PNG, with an EXIF orientation, as a CMYK
//! JPEG, truncated, and missing. Every row fits and gets a 1024² RGBA texture; each bad
//! photo is decoded right or gives "no information", with a warning in `summary.json`; the
//! GLBs pass the Khronos validator (when `CAFM_GLTF_VALIDATOR_DIR` is set); and
//! `render-mesh --texture` draws a GLB with its texture.

use std::path::{Path, PathBuf};
use std::process::Command;

use cafm::camera::{EulerAngles, Rotation, WeakPerspective};
use cafm::model::MorphableModel;
use cafm::render::{Image, Rgb, RgbaImage};
use cafm::texture::{Layout, paint_procedural};
use cafm::uv::UvAtlas;

const DEMO_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/demo/model.cafm");
const CMYK: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../crates/render/tests/fixtures/cmyk.jpg"
);
const PHOTO: u32 = 360;

fn xtask(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .unwrap()
}

fn camera(yaw: f64, size: f64) -> WeakPerspective {
    WeakPerspective {
        scale: 0.4 * size,
        rotation: Rotation::from_angles(EulerAngles {
            pitch: 5.0,
            yaw,
            roll: 0.0,
        }),
        translation: [size / 2.0, size / 2.0],
    }
}

/// The painted mean head drawn unlit at `camera` over grey.
fn photo(
    model: &MorphableModel,
    layout: &Layout,
    paint: &RgbaImage,
    cam: &WeakPerspective,
) -> Image {
    cafm::texture::photograph(
        layout,
        model.mean(),
        cam,
        paint,
        [PHOTO, PHOTO],
        Rgb([90, 90, 90]),
    )
    .unwrap()
}

/// A PNG of one 8- or 16-bit channel or three (colour type 0 or 2), stored uncompressed: the
/// test's own writer, as only cafm-render may use the codecs.
fn png(width: u32, height: u32, colour_type: u8, depth: u8, rows: &[Vec<u8>]) -> Vec<u8> {
    fn crc(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    fn chunk(out: &mut Vec<u8>, kind: &[u8], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc(&body).to_be_bytes());
    }
    let mut raw = Vec::new();
    for r in rows {
        raw.push(0); // filter: none
        raw.extend_from_slice(r);
    }
    // zlib: stored deflate blocks of at most 65535 bytes, then Adler-32.
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65535).collect();
    for (i, b) in blocks.iter().enumerate() {
        z.push(u8::from(i + 1 == blocks.len()));
        z.extend_from_slice(&(b.len() as u16).to_le_bytes());
        z.extend_from_slice(&(!(b.len() as u16)).to_le_bytes());
        z.extend_from_slice(b);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    z.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[depth, colour_type, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &z);
    chunk(&mut out, b"IEND", &[]);
    out
}

/// The photo as a greyscale 8-bit PNG and a 16-bit RGB PNG.
fn grey_and_wide(img: &Image) -> (Vec<u8>, Vec<u8>) {
    let (w, h) = (img.width(), img.height());
    let raw = img.as_bytes();
    let row = |y: u32| &raw[(y * w * 3) as usize..((y + 1) * w * 3) as usize];
    let grey: Vec<Vec<u8>> = (0..h)
        .map(|y| {
            row(y)
                .chunks_exact(3)
                .map(|p| ((u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2])) / 3) as u8)
                .collect()
        })
        .collect();
    let wide: Vec<Vec<u8>> = (0..h)
        .map(|y| {
            row(y)
                .iter()
                .flat_map(|&v| (u16::from(v) * 257).to_be_bytes())
                .collect()
        })
        .collect();
    (png(w, h, 0, 8, &grey), png(w, h, 2, 16, &wide))
}

/// A JPEG with an EXIF APP1 segment whose only tag is Orientation = 6.
fn with_orientation(jpeg: &[u8]) -> Vec<u8> {
    let mut app1 = b"Exif\x00\x00MM\x00\x2a\x00\x00\x00\x08\x00\x01\x01\x12\x00\x03\x00\x00\x00\x01\x00\x06\x00\x00\x00\x00\x00\x00".to_vec();
    let mut out = jpeg[..2].to_vec();
    out.extend_from_slice(&[0xFF, 0xE1]);
    out.extend_from_slice(&((app1.len() + 2) as u16).to_be_bytes());
    out.append(&mut app1);
    out.extend_from_slice(&jpeg[2..]);
    out
}

struct Run {
    _tmp: tempfile::TempDir,
    out: PathBuf,
    model: PathBuf,
}

/// Rows: three good JPEGs (yaw −20, 0, 25), then the yaw-0 photo as greyscale PNG,
/// 16-bit PNG, EXIF-rotated JPEG, truncated JPEG, a missing file, and the 32 × 24 CMYK
/// fixture (with landmarks scaled to it).
fn run(meshes: &str) -> Run {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let model = MorphableModel::load(Path::new(DEMO_MODEL)).unwrap();
    let mean = model.mean().to_vec();
    let atlas = UvAtlas::unwrap(&cafm::mesh::TriMesh {
        positions: mean.clone(),
        triangles: model.triangles().to_vec(),
    })
    .unwrap();
    let layout = Layout::new(&atlas, &mean, 512).unwrap();
    let paint = paint_procedural(&layout, &mean).unwrap();
    let scheme = model.scheme("cat9").unwrap();
    let names: Vec<&str> = scheme.landmarks.iter().map(|l| l.name.as_str()).collect();
    let mut csv = String::from("image");
    for n in &names {
        csv.push_str(&format!(",{n}_x,{n}_y"));
    }
    csv.push_str(",image_height\n");
    let mut row = |file: &str, yaw: f64, size: f64| {
        let cam = camera(yaw, size);
        csv.push_str(file);
        for p in model.landmarks(scheme, &[]).unwrap() {
            let q = cam.project(p);
            csv.push_str(&format!(",{:.3},{:.3}", q[0], size - q[1]));
        }
        csv.push_str(&format!(",{size}\n"));
    };
    let photos = dir.join("photos");
    std::fs::create_dir_all(&photos).unwrap();
    let s = f64::from(PHOTO);
    for (i, yaw) in [-20.0, 0.0, 25.0].into_iter().enumerate() {
        let img = photo(&model, &layout, &paint, &camera(yaw, s));
        let name = format!("good_{i}.jpg");
        std::fs::write(photos.join(&name), img.encode_jpeg(92).unwrap()).unwrap();
        row(&name, yaw, s);
    }
    let front = photo(&model, &layout, &paint, &camera(0.0, s));
    let jpeg = front.encode_jpeg(92).unwrap();
    let (grey, wide) = grey_and_wide(&front);
    std::fs::write(photos.join("grey.png"), grey).unwrap();
    std::fs::write(photos.join("wide.png"), wide).unwrap();
    std::fs::write(photos.join("exif.jpg"), with_orientation(&jpeg)).unwrap();
    std::fs::write(photos.join("cut.jpg"), &jpeg[..jpeg.len() / 2]).unwrap();
    std::fs::copy(CMYK, photos.join("cmyk.jpg")).unwrap();
    for name in ["grey.png", "wide.png", "exif.jpg", "cut.jpg", "missing.jpg"] {
        row(name, 0.0, s);
    }
    row("cmyk.jpg", 0.0, 24.0);
    let landmarks = dir.join("landmarks.csv");
    std::fs::write(&landmarks, csv).unwrap();
    let out = dir.join("out");
    let o = xtask(&[
        "fit-dataset",
        "--model",
        DEMO_MODEL,
        "--landmarks",
        landmarks.to_str().unwrap(),
        "--images",
        photos.to_str().unwrap(),
        "--outputs",
        &format!("params,texture,{meshes}"),
        "--threads",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Run {
        model: PathBuf::from(DEMO_MODEL),
        out,
        _tmp: tmp,
    }
}

/// `render-mesh --texture` from the side at 200 × 200, with `--model` when given.
fn render_textured(
    mesh: &Path,
    texture: &Path,
    model: Option<&str>,
    out: &Path,
) -> std::process::Output {
    let mut args = vec![
        "render-mesh",
        "--mesh",
        mesh.to_str().unwrap(),
        "--texture",
        texture.to_str().unwrap(),
        "--view",
        "side",
        "--width",
        "200",
        "--height",
        "200",
        "--out",
        out.to_str().unwrap(),
    ];
    if let Some(m) = model {
        args.extend(["--model", m]);
    }
    xtask(&args)
}

/// Width, height, bit depth and colour type of a PNG.
fn png_header(path: &Path) -> (u32, u32, u8, u8) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[1..4], b"PNG", "{}", path.display());
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&b[16..20]), be(&b[20..24]), b[24], b[25])
}

fn stem(name: &str) -> String {
    name.rsplit_once('.').map_or(name, |(s, _)| s).to_string()
}

#[test]
fn textures_meshes_and_warnings_for_every_photo() {
    let r = run("meshes-glb");
    let all = [
        "good_0.jpg",
        "good_1.jpg",
        "good_2.jpg",
        "grey.png",
        "wide.png",
        "exif.jpg",
        "cut.jpg",
        "missing.jpg",
        "cmyk.jpg",
    ];
    for name in all {
        let s = stem(name);
        let png = r.out.join(format!("textures/{s}.png"));
        assert_eq!(png_header(&png), (1024, 1024, 8, 6), "{s}: 1024² RGBA");
        assert!(r.out.join(format!("meshes/{s}.glb")).is_file(), "{s}.glb");
    }
    // With meshes-obj: the OBJ, its .mtl and the PNG beside it (the texture's bytes), and
    // render-mesh draws the OBJ as it draws the GLB.
    let obj = run("meshes-obj");
    for name in all {
        let s = stem(name);
        for ext in ["obj", "mtl"] {
            assert!(
                obj.out.join(format!("meshes/{s}.{ext}")).is_file(),
                "{s}.{ext}"
            );
        }
        assert_eq!(
            std::fs::read(obj.out.join(format!("meshes/{s}.png"))).unwrap(),
            std::fs::read(obj.out.join(format!("textures/{s}.png"))).unwrap(),
            "{s}.png"
        );
    }
    let o = render_textured(
        &obj.out.join("meshes/good_1.obj"),
        &obj.out.join("meshes/good_1.png"),
        Some(DEMO_MODEL),
        &obj.out.join("obj.png"),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(r.out.join("summary.json")).unwrap())
            .unwrap();
    let warnings = summary["warnings"].as_array().unwrap();
    let reasons = |image: &str| -> Vec<String> {
        warnings
            .iter()
            .filter(|w| w["image"] == image)
            .map(|w| w["reason"].as_str().unwrap().to_string())
            .collect()
    };
    for good in ["good_0.jpg", "good_1.jpg", "good_2.jpg", "cmyk.jpg"] {
        assert!(reasons(good).is_empty(), "{good}: {:?}", reasons(good));
    }
    let expect = [
        ("grey.png", "greyscale"),
        ("wide.png", "16-bit"),
        ("exif.jpg", "EXIF orientation 6"),
        ("cut.jpg", "not decoded"),
        ("missing.jpg", "not read"),
    ];
    for (image, word) in expect {
        let r = reasons(image);
        assert!(
            r.iter().any(|m| m.contains(word)),
            "{image}: expected a warning with {word:?}, got {r:?}"
        );
    }
    // Decoded right: the greyscale, 16-bit and EXIF photos' textures are seen where the
    // JPEG's is, and their colours agree with it (grey: with its luma).
    let texture = |name: &str| {
        RgbaImage::decode(
            &std::fs::read(r.out.join(format!("textures/{}.png", stem(name)))).unwrap(),
        )
        .unwrap()
    };
    let reference = texture("good_1.jpg");
    let seen = |t: &RgbaImage| t.pixels().iter().filter(|p| p[3] == 255).count();
    let n_ref = seen(&reference);
    assert!(n_ref > 50_000, "{n_ref} texels seen");
    for (name, grey) in [("wide.png", false), ("exif.jpg", false), ("grey.png", true)] {
        let t = texture(name);
        let (mut diff, mut both) = (0.0, 0usize);
        for (p, q) in t.pixels().iter().zip(reference.pixels()) {
            if p[3] == 255 && q[3] == 255 {
                let q = if grey {
                    let g = (u32::from(q[0]) + u32::from(q[1]) + u32::from(q[2])) / 3;
                    [g as u8; 3]
                } else {
                    [q[0], q[1], q[2]]
                };
                diff += (0..3).map(|k| f64::from(p[k].abs_diff(q[k]))).sum::<f64>() / 3.0;
                both += 1;
            }
        }
        assert!(
            both as f64 > 0.98 * n_ref as f64,
            "{name}: {both} of {n_ref} seen"
        );
        let mean = diff / both as f64;
        assert!(
            mean < 4.0,
            "{name}: mean |Δ| {mean:.2} against the JPEG's texture"
        );
    }
    // No information: nothing seen, nothing mirrored or filled.
    for name in ["cut.jpg", "missing.jpg"] {
        let t = texture(name);
        assert!(
            t.pixels().iter().all(|p| p[3] == 0),
            "{name}: alpha 0 everywhere"
        );
    }
    // The tiny CMYK photo is decoded and sampled.
    assert!(seen(&texture("cmyk.jpg")) > 1000);

    // render-mesh draws a textured GLB with its texture: the picture has the painted colours.
    let glb = r.out.join("meshes/good_1.glb");
    let png = r.out.join("textures/good_1.png");
    let pic = r.out.join("side.png");
    let o = render_textured(&glb, &png, r.model.to_str(), &pic);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let drawn = RgbaImage::decode(&std::fs::read(&pic).unwrap()).unwrap();
    let colours: std::collections::HashSet<[u8; 4]> = drawn.pixels().iter().copied().collect();
    assert!(
        colours.len() > 500,
        "{} colours: not textured",
        colours.len()
    );
    // Without --model the texture is refused by the argument parser.
    let o = render_textured(&glb, &png, None, &pic);
    assert!(!o.status.success());

    // The Khronos validator accepts every GLB (no error).
    let Some(vdir) = cafm_testdata::dir(
        cafm_testdata::Data::GltfValidator,
        "textures_meshes_and_warnings_for_every_photo (validator)",
    ) else {
        return;
    };
    let glbs: Vec<PathBuf> = all
        .iter()
        .map(|n| r.out.join(format!("meshes/{}.glb", stem(n))))
        .collect();
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../crates/mesh/tests/gltf_validate.mjs");
    let out = Command::new("node")
        .env("NODE_PATH", Path::new(&vdir).join("node_modules"))
        .arg(&script)
        .args(&glbs)
        .output()
        .expect("run node");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "validator: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(stdout.matches("errors=0 ").count(), glbs.len(), "{stdout}");
}
