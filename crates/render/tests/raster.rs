//! The rasteriser against closed forms: areas, exact coverage of shared edges, the z-buffer,
//! Lambert's law, culling.

use cafm_render::{Image, Layer, MeshStyle, Rgb, ScreenMesh, scan_triangle};

/// Pixels whose centre lies inside an axis-aligned right triangle equal its area to within
/// the pixels its perimeter crosses (each boundary pixel is in or out, never counted twice).
#[test]
fn right_triangle_covers_its_area_within_its_perimeter() {
    for (x0, y0, a, b) in [
        (3.3, 4.7, 40.0, 25.0),
        (0.5, 0.5, 10.0, 10.0),
        (10.25, 2.125, 17.3, 51.9),
        (-5.5, -3.0, 30.0, 20.0),
    ] {
        // Both orientations are scanned, and give the same pixels.
        let counts = [
            [[x0, y0], [x0 + a, y0], [x0, y0 + b]],
            [[x0, y0], [x0, y0 + b], [x0 + a, y0]],
        ]
        .map(|tri| {
            let mut n = 0u64;
            scan_triangle(tri, 200, 200, |_, _, _| n += 1);
            n
        });
        assert_eq!(counts[0], counts[1]);
        let count = counts[0];
        // Only the part inside the 200×200 image is scanned: clip the closed form the same way.
        let area = if x0 >= 0.0 && y0 >= 0.0 {
            a * b / 2.0
        } else {
            let mut inside = 0.0;
            // Numerical area of the triangle inside x ≥ 0, y ≥ 0 (fine quadrature).
            let steps = 2000;
            for i in 0..steps {
                let x = x0 + a * (i as f64 + 0.5) / steps as f64;
                if x < 0.0 {
                    continue;
                }
                let top = y0 + b * (1.0 - (x - x0) / a);
                inside += (top - y0.max(0.0)).max(0.0) * a / steps as f64;
            }
            inside
        };
        let perimeter = a + b + (a * a + b * b).sqrt();
        assert!(
            (count as f64 - area).abs() <= perimeter,
            "triangle at ({x0}, {y0}) legs {a}×{b}: {count} pixels, area {area}, perimeter {perimeter}"
        );
        // A stricter check that still cannot be tuned: the error is well under half the perimeter
        // for these shapes (boundary pixels are in about half the time).
        assert!((count as f64 - area).abs() <= 0.5 * perimeter);
    }
}

fn coverage_counts(verts: &[[f64; 2]], tris: &[[usize; 3]], w: u32, h: u32) -> Vec<u32> {
    let mut counts = vec![0u32; (w * h) as usize];
    for t in tris {
        scan_triangle([verts[t[0]], verts[t[1]], verts[t[2]]], w, h, |x, y, _| {
            counts[(y * w + x) as usize] += 1
        });
    }
    counts
}

/// A square split along a diagonal covers every pixel whose centre is inside it exactly once
/// (no crack, no double draw), whichever diagonal, including centres exactly on the edges.
#[test]
fn square_split_in_two_covers_every_pixel_exactly_once() {
    let (w, h) = (64u32, 64u32);
    // Integer corners put pixel centres exactly on no edge; half-integer corners put whole
    // rows and columns of centres exactly on the square's edges and on the diagonal.
    for (x0, y0, s) in [(4.0, 6.0, 40.0), (3.5, 7.5, 41.0), (10.3, 2.9, 33.7)] {
        let v = [[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]];
        for tris in [
            [[0, 1, 2], [0, 2, 3]],
            [[0, 1, 3], [1, 2, 3]],
            [[0, 2, 1], [3, 2, 0]],
        ] {
            let counts = coverage_counts(&v, &tris, w, h);
            for y in 0..h {
                for x in 0..w {
                    let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                    let c = counts[(y * w + x) as usize];
                    assert!(c <= 1, "pixel ({x}, {y}) drawn {c} times");
                    let strictly_inside = cx > x0 && cx < x0 + s && cy > y0 && cy < y0 + s;
                    if strictly_inside {
                        assert_eq!(c, 1, "crack at ({x}, {y}) in square ({x0}, {y0}) side {s}");
                    }
                    let outside = cx < x0 || cx > x0 + s || cy < y0 || cy > y0 + s;
                    if outside {
                        assert_eq!(c, 0, "pixel ({x}, {y}) outside the square drawn");
                    }
                }
            }
            // Exactly on the boundary: the top-left rule takes the left and top edges only.
            let total: u32 = counts.iter().sum();
            let cols = (0..w)
                .filter(|&x| x as f64 + 0.5 >= x0 && (x as f64 + 0.5) < x0 + s)
                .count();
            let rows = (0..h)
                .filter(|&y| y as f64 + 0.5 >= y0 && (y as f64 + 0.5) < y0 + s)
                .count();
            assert_eq!(total as usize, cols * rows, "square ({x0}, {y0}) side {s}");
        }
    }
}

/// A jittered grid triangulated both ways covers each interior pixel exactly once.
#[test]
fn jittered_mesh_has_no_cracks_and_no_double_draws() {
    let (w, h) = (80u32, 80u32);
    let n = 8;
    let mut v = Vec::new();
    let mut state = 12345u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) as f64 / (1u64 << 31) as f64) - 0.5
    };
    for j in 0..=n {
        for i in 0..=n {
            let inner = i > 0 && i < n && j > 0 && j < n;
            let jit = if inner { 4.0 } else { 0.0 };
            v.push([
                5.0 + 8.75 * i as f64 + jit * rnd(),
                5.0 + 8.75 * j as f64 + jit * rnd(),
            ]);
        }
    }
    let mut tris = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            if (i + j) % 2 == 0 {
                tris.push([a, b, d]);
                tris.push([a, d, c]);
            } else {
                tris.push([a, b, c]);
                tris.push([b, d, c]);
            }
        }
    }
    let counts = coverage_counts(&v, &tris, w, h);
    let lo = 5.0;
    let hi = 5.0 + 8.75 * n as f64;
    for y in 0..h {
        for x in 0..w {
            let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
            let c = counts[(y * w + x) as usize];
            assert!(c <= 1, "pixel ({x}, {y}) drawn {c} times");
            if cx > lo && cx < hi && cy > lo && cy < hi {
                assert_eq!(c, 1, "crack at ({x}, {y})");
            }
        }
    }
}

fn flat(albedo: Rgb) -> MeshStyle {
    MeshStyle {
        albedo,
        ambient: 1.0,
        cull_back_faces: true,
        wireframe: None,
    }
}

/// Of two overlapping triangles at different depths, the nearer (larger depth) one is seen at
/// every pixel they share, whichever is drawn first; outside the overlap each keeps its own.
#[test]
fn nearer_triangle_wins_at_every_pixel() {
    let (w, h) = (60u32, 60u32);
    // Front-facing: counter-clockwise as seen. Tilted planes; crossing depth ranges only
    // outside the overlap would be a weaker test: keep the near one strictly nearer.
    let near = [[5.0, 5.0, 10.0], [5.0, 50.0, 12.0], [50.0, 5.0, 11.0]];
    let far = [[15.0, 15.0, 1.0], [15.0, 58.0, 3.0], [58.0, 15.0, 2.0]];
    let (red, blue) = (Rgb([200, 0, 0]), Rgb([0, 0, 200]));
    for order in [[0, 1], [1, 0]] {
        let mut layer = Layer::new(w, h);
        for k in order {
            let (v, c) = if k == 0 { (near, red) } else { (far, blue) };
            layer
                .draw_mesh(
                    &ScreenMesh {
                        vertices: &v,
                        triangles: &[[0, 1, 2]],
                    },
                    &flat(c),
                )
                .unwrap();
        }
        let mut in_near = vec![false; (w * h) as usize];
        let mut in_far = vec![false; (w * h) as usize];
        let xy = |t: [[f64; 3]; 3]| t.map(|p| [p[0], p[1]]);
        scan_triangle(xy(near), w, h, |x, y, _| {
            in_near[(y * w + x) as usize] = true
        });
        scan_triangle(xy(far), w, h, |x, y, _| in_far[(y * w + x) as usize] = true);
        let mut overlap = 0;
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) as usize;
                let got = layer.get(x, y).map(|(c, _)| c);
                let want = match (in_near[i], in_far[i]) {
                    (true, _) => Some(red),
                    (false, true) => Some(blue),
                    _ => None,
                };
                overlap += (in_near[i] && in_far[i]) as u32;
                assert_eq!(got, want, "pixel ({x}, {y}), order {order:?}");
            }
        }
        assert!(
            overlap > 200,
            "the triangles must overlap ({overlap} pixels)"
        );
    }
}

/// A UV sphere of radius R, outward counter-clockwise triangles in the y-up frame.
fn sphere(r: f64, c: [f64; 2], rings: usize, segs: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    for i in 0..=rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
            // y-up unit vector, then to pixels (y down).
            let (x, y, z) = (th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
            v.push([c[0] + r * x, c[1] - r * y, r * z]);
        }
    }
    let mut t = Vec::new();
    let idx = |i: usize, j: usize| (i * segs + j % segs) as u32;
    for i in 0..rings {
        for j in 0..segs {
            let (a, b, cc, d) = (idx(i, j), idx(i, j + 1), idx(i + 1, j), idx(i + 1, j + 1));
            // Outward and counter-clockwise seen from outside, in the y-up frame.
            t.push([a, b, cc]);
            t.push([b, d, cc]);
        }
    }
    (v, t)
}

/// Under the head-on light with no ambient term, a white sphere's pixel is 255·cos θ with
/// cos θ = √(1 − ρ²/R²) at distance ρ from the centre (Lambert's law).
#[test]
fn shaded_sphere_follows_lamberts_law() {
    let (r, c) = (90.0, [100.0, 100.0]);
    let (rings, segs) = (96, 192);
    let (v, t) = sphere(r, c, rings, segs);
    // Orientation check of the test mesh itself: the triangle nearest the viewer faces it.
    let mut layer = Layer::new(200, 200);
    let style = MeshStyle {
        albedo: Rgb::WHITE,
        ambient: 0.0,
        cull_back_faces: true,
        wireframe: None,
    };
    layer
        .draw_mesh(
            &ScreenMesh {
                vertices: &v,
                triangles: &t,
            },
            &style,
        )
        .unwrap();
    // Interpolated normals of a tessellated sphere are off by at most about the angle one
    // facet spans (π/rings); cos changes by at most sin θ·δ + δ²/2, plus ½ of rounding.
    let delta = std::f64::consts::PI / rings as f64;
    let mut sampled = 0;
    for y in (10..190).step_by(7) {
        for x in (10..190).step_by(7) {
            let (dx, dy) = (x as f64 + 0.5 - c[0], y as f64 + 0.5 - c[1]);
            let rho2 = (dx * dx + dy * dy) / (r * r);
            if rho2 > 0.95 {
                continue;
            }
            let cos = (1.0 - rho2).sqrt();
            let sin = rho2.sqrt();
            let (got, _) = layer.get(x, y).expect("sphere pixel drawn");
            let tol = 255.0 * (sin * delta + delta * delta / 2.0) + 0.5 + 1e-9;
            let want = 255.0 * cos;
            for ch in got.0 {
                assert!(
                    (ch as f64 - want).abs() <= tol,
                    "pixel ({x}, {y}): {ch}, Lambert {want:.2} ± {tol:.2}"
                );
            }
            sampled += 1;
        }
    }
    assert!(sampled > 400);
    // The silhouette is the circle: outside it nothing is drawn.
    assert!(layer.get(2, 2).is_none());
    assert!(layer.get(100, 100).is_some());
}

/// Back faces are culled; with culling off they are drawn (and lit from their other side).
#[test]
fn back_faces_are_culled() {
    // Clockwise as the picture is seen: facing away from the viewer.
    let v = [[5.0, 5.0, 0.0], [40.0, 5.0, 0.0], [5.0, 40.0, 0.0]];
    let mesh = ScreenMesh {
        vertices: &v,
        triangles: &[[0, 1, 2]],
    };
    let mut layer = Layer::new(50, 50);
    layer.draw_mesh(&mesh, &MeshStyle::default()).unwrap();
    assert!(layer.covered_box().is_none());
    let style = MeshStyle {
        cull_back_faces: false,
        ambient: 0.0,
        albedo: Rgb::WHITE,
        ..MeshStyle::default()
    };
    layer.draw_mesh(&mesh, &style).unwrap();
    let (c, _) = layer.get(10, 10).unwrap();
    assert_eq!(
        c,
        Rgb([153, 153, 153]),
        "a back face square to the light, lit from its own side at the 60 % tint"
    );
    // Centres on the hypotenuse x + y = 45 belong to the other side (not a top-left edge).
    assert_eq!(layer.covered_box(), Some([5, 5, 38, 38]));
}

#[test]
fn bad_meshes_are_errors_and_draw_nothing() {
    let v = [[5.0, 5.0, 0.0], [5.0, 40.0, f64::NAN], [40.0, 5.0, 0.0]];
    let mut layer = Layer::new(50, 50);
    let e = layer
        .draw_mesh(
            &ScreenMesh {
                vertices: &v,
                triangles: &[[0, 1, 2]],
            },
            &MeshStyle::default(),
        )
        .unwrap_err();
    assert!(e.to_string().contains("vertex 1"), "{e}");
    let v = [[5.0, 5.0, 0.0], [5.0, 40.0, 0.0], [40.0, 5.0, 0.0]];
    let e = layer
        .draw_mesh(
            &ScreenMesh {
                vertices: &v,
                triangles: &[[0, 1, 2], [0, 1, 3]],
            },
            &MeshStyle::default(),
        )
        .unwrap_err();
    assert!(e.to_string().contains("triangle 1"), "{e}");
    assert!(layer.covered_box().is_none());
}

/// Compositing at opacity a gives round(a·src + (1 − a)·dst) where drawn, dst elsewhere.
#[test]
fn composite_blends_only_drawn_pixels() {
    let v = [[0.0, 0.0, 0.0], [0.0, 10.0, 0.0], [10.0, 0.0, 0.0]];
    let mut layer = Layer::new(10, 10);
    layer
        .draw_mesh(
            &ScreenMesh {
                vertices: &v,
                triangles: &[[0, 1, 2]],
            },
            &flat(Rgb([200, 100, 0])),
        )
        .unwrap();
    let mut img = Image::new(10, 10, Rgb([0, 100, 200])).unwrap();
    layer.composite_over(&mut img, 0.5);
    // a = 128/255 after quantising the opacity to 8 bits.
    let a = 128.0 / 255.0;
    let mix = |s: f64, d: f64| (a * s + (1.0 - a) * d).round() as u8;
    assert_eq!(
        img.pixel(1, 1),
        Rgb([mix(200.0, 0.0), 100, mix(0.0, 200.0)])
    );
    assert_eq!(img.pixel(9, 9), Rgb([0, 100, 200]));
}

#[test]
fn wireframe_marks_visible_edges() {
    let v = [[2.0, 2.0, 0.0], [2.0, 40.0, 0.0], [40.0, 2.0, 0.0]];
    let mut layer = Layer::new(50, 50);
    let style = MeshStyle {
        wireframe: Some(Rgb([1, 2, 3])),
        ..MeshStyle::default()
    };
    layer
        .draw_mesh(
            &ScreenMesh {
                vertices: &v,
                triangles: &[[0, 1, 2]],
            },
            &style,
        )
        .unwrap();
    // The left edge x = 2 runs through the pixel column 2; the interior is shaded.
    assert_eq!(layer.get(2, 20).unwrap().0, Rgb([1, 2, 3]));
    assert_ne!(layer.get(10, 10).unwrap().0, Rgb([1, 2, 3]));
}
