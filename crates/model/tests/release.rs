//! The real CAFM release (through `CAFM_MODEL_DIR`): eq. 2 against an independent read of
//! the files, the built-in schemes against the README's facts, and the landmark basis.

mod common;

use std::collections::{HashMap, HashSet, VecDeque};

use cafm_model::{CAFM_VERTEX_COUNT, LandmarkScheme, MorphableModel};

/// The release and its folder, or None after `test`'s visible skip line.
fn real(test: &str) -> Option<(MorphableModel, std::path::PathBuf)> {
    let dir = cafm_testdata::dir(cafm_testdata::Data::Model, test)?;
    let m = MorphableModel::load(&dir).expect("the real release loads");
    Some((m, dir))
}

#[test]
fn sizes_and_hash_match_the_readme() {
    let Some((m, _)) = real("sizes_and_hash_match_the_readme") else {
        return;
    };
    assert_eq!(m.vertex_count(), CAFM_VERTEX_COUNT);
    assert_eq!(m.component_count(), 49);
    assert_eq!(m.triangles().len(), 2484);
    // README: σ between 0.50 and 0.81 (two decimals, so within [0.495, 0.815));
    // nose tip (largest z) is vertex 575.
    assert!(m.sigma().iter().all(|&s| (0.495..0.815).contains(&s)));
    let nose = (0..m.vertex_count())
        .max_by(|&a, &b| m.mean()[a][2].total_cmp(&m.mean()[b][2]))
        .unwrap();
    assert_eq!(nose, 575);
    // Every vertex is used (README), which also checks the Fortran-order mesh was transposed.
    let used: HashSet<u32> = m.triangles().as_flattened().iter().copied().collect();
    assert_eq!(used.len(), m.vertex_count());
    assert_eq!(m.provenance().sha256.as_ref().map(String::len), Some(64));
}

#[test]
fn mesh_matches_the_obj_faces() {
    // meanFace.obj lists the same faces 1-based (README); read it as an independent check of
    // the mesh.npy decoding (which is stored in Fortran order).
    let Some((m, dir)) = real("mesh_matches_the_obj_faces") else {
        return;
    };
    let text = std::fs::read_to_string(dir.join("meanFace.obj")).unwrap();
    let faces: Vec<[u32; 3]> = text
        .lines()
        .filter_map(|l| l.strip_prefix("f "))
        .map(|l| {
            let v: Vec<u32> = l
                .split_whitespace()
                .map(|t| t.split('/').next().unwrap().parse::<u32>().unwrap() - 1)
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    assert_eq!(faces, m.triangles());
}

#[test]
fn zero_coefficients_give_the_mean_bit_for_bit() {
    let Some((m, dir)) = real("zero_coefficients_give_the_mean_bit_for_bit") else {
        return;
    };
    let (shape, mean) = common::read_f64(&dir.join("meanFace.npy"));
    assert_eq!(shape, vec![1, 3 * m.vertex_count() as u64]);
    for alpha in [vec![], vec![0.0; 49], vec![0.0; 7]] {
        let s = m.shape(&alpha).unwrap();
        let got: Vec<u64> = s
            .vertices
            .as_flattened()
            .iter()
            .map(|x| x.to_bits())
            .collect();
        let want: Vec<u64> = mean.iter().map(|x| x.to_bits()).collect();
        assert_eq!(got, want);
    }
}

#[test]
fn unit_coefficient_adds_one_pca_row() {
    let Some((m, dir)) = real("unit_coefficient_adds_one_pca_row") else {
        return;
    };
    let (_, mean) = common::read_f64(&dir.join("meanFace.npy"));
    let (shape, pca) = common::read_f64(&dir.join("PCA.npy"));
    let (k, n3) = (shape[0] as usize, shape[1] as usize);
    for i in [0, 1, 17, k - 1] {
        let mut alpha = vec![0.0; i + 1];
        alpha[i] = 1.0;
        let s = m.shape(&alpha).unwrap();
        let flat = s.vertices.as_flattened();
        for j in 0..n3 {
            let row = pca[i * n3 + j];
            // S(eᵢ) is one rounded addition S̄ + sᵢ …
            assert_eq!(
                flat[j].to_bits(),
                (mean[j] + row).to_bits(),
                "component {i}, element {j}"
            );
            // … so S(eᵢ) − S̄ differs from the row by at most that rounding plus the
            // subtraction's: ulp(|S̄| + |sᵢ|).
            let bound = f64::EPSILON * (mean[j].abs() + row.abs());
            assert!(((flat[j] - mean[j]) - row).abs() <= bound);
        }
    }
}

#[test]
fn alpha_is_validated() {
    let Some((m, _)) = real("alpha_is_validated") else {
        return;
    };
    assert!(matches!(
        m.shape(&[0.0; 50]),
        Err(cafm_model::ModelError::TooManyCoefficients {
            given: 50,
            components: 49
        })
    ));
    assert!(matches!(
        m.shape(&[0.0, f64::NAN]),
        Err(cafm_model::ModelError::NonFiniteCoefficient { index: 1, .. })
    ));
    let mesh = m.mesh(&[0.3, -0.2]).unwrap();
    assert_eq!(mesh.positions, m.shape(&[0.3, -0.2]).unwrap().vertices);
    assert_eq!(mesh.triangles, m.triangles());
}

const CAFM13: [u32; 13] = [
    589, 775, 780, 716, 73, 136, 120, 1104, 1094, 463, 453, 561, 581,
];

#[test]
fn cafm13_landmarks_are_the_reference_vertices() {
    let Some((m, _)) = real("cafm13_landmarks_are_the_reference_vertices") else {
        return;
    };
    let s = m.scheme("cafm13").expect("cafm13 ships with the release");
    let lm = m.landmarks(s, &[]).unwrap();
    for (j, &v) in CAFM13.iter().enumerate() {
        assert_eq!(s.landmarks[j].weights, vec![(v, 1.0)]);
        assert_eq!(lm[j], m.mean()[v as usize], "landmark {j}");
    }
}

fn mirror_error(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] + b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn cafm13_is_bilaterally_symmetric_on_the_mean() {
    let Some((m, _)) = real("cafm13_is_bilaterally_symmetric_on_the_mean") else {
        return;
    };
    let s = m.scheme("cafm13").unwrap();
    let p = |name: &str| m.landmarks(s, &[]).unwrap()[s.position(name).unwrap()];
    // README: five left/right pairs mirror within 0.09, midline |x| < 0.01.
    for side in [
        "ear_outer",
        "ear_tip",
        "ear_inner",
        "eye_upper",
        "eye_lower",
    ] {
        let (l, r) = (p(&format!("left_{side}")), p(&format!("right_{side}")));
        assert!(l[0] < 0.0 && r[0] > 0.0, "left is x < 0 ({side})");
        let e = mirror_error(l, r);
        assert!(e <= 0.1, "{side}: mirror error {e}");
    }
    for mid in ["mouth", "chin", "bridge"] {
        assert!(p(mid)[0].abs() < 0.01, "{mid}");
    }
    // README heights: mouth −0.30, chin −0.55, bridge 0.38; upper eye points above lower.
    assert!((p("mouth")[1] + 0.30).abs() < 0.02);
    assert!((p("chin")[1] + 0.55).abs() < 0.02);
    assert!((p("bridge")[1] - 0.38).abs() < 0.02);
    assert!(p("left_eye_upper")[1] > p("left_eye_lower")[1]);
    assert!(p("right_eye_upper")[1] > p("right_eye_lower")[1]);
}

#[test]
fn cat9_matches_cafm13_and_eye_centres_sit_in_the_eyes() {
    let Some((m, _)) = real("cat9_matches_cafm13_and_eye_centres_sit_in_the_eyes") else {
        return;
    };
    let c13 = m.scheme("cafm13").unwrap();
    // The vertex definition; the shipped cat9 is calibrated (tested in cafm-eval).
    let c9 = &LandmarkScheme::builtin("cat9-vertex").unwrap();
    let names: Vec<&str> = c9.landmarks.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "left_eye",
            "right_eye",
            "mouth",
            "left_ear_1",
            "left_ear_2",
            "left_ear_3",
            "right_ear_1",
            "right_ear_2",
            "right_ear_3"
        ]
    );
    let p13 = m.landmarks(c13, &[]).unwrap();
    let p9 = m.landmarks(c9, &[]).unwrap();
    // Mouth and ears are the cafm13 points in the same (left-to-right) order.
    assert_eq!(p9[2..], p13[..7]);
    for (eye, upper, lower) in [(0, 7, 8), (1, 9, 10)] {
        let (c, u, l) = (p9[eye], p13[upper], p13[lower]);
        let mid = [0, 1, 2].map(|k| 0.5 * (u[k] + l[k]));
        let half = 0.5 * dist(u, l);
        assert!(
            dist(c, mid) < half,
            "eye {eye}: centre {c:?} far from {mid:?}"
        );
        assert!(
            c[1] < u[1] && c[1] > l[1],
            "eye {eye}: centre between its rim points"
        );
    }
    // The mesh is only approximately symmetric: hold the centres to the README's bound
    // for the cafm13 pairs.
    let e = mirror_error(p9[0], p9[1]);
    assert!(e <= 0.1, "eye centres mirror error {e}");
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Re-derives an eye patch as the cat9 docs define it: faces reached from the edge `seed`
/// without crossing an edge whose dihedral angle is ≥ `threshold_deg`.
fn eye_patch(m: &MorphableModel, seed: (u32, u32), threshold_deg: f64) -> Vec<u32> {
    let p = m.mean();
    let tris = m.triangles();
    let normal = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| p[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        n.map(|x| x / len)
    };
    let normals: Vec<[f64; 3]> = tris.iter().map(normal).collect();
    let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (f, t) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            by_edge.entry((a.min(b), a.max(b))).or_default().push(f);
        }
    }
    let cos_max = threshold_deg.to_radians().cos();
    let start = &by_edge[&(seed.0.min(seed.1), seed.0.max(seed.1))];
    let mut seen: HashSet<usize> = start.iter().copied().collect();
    let mut queue: VecDeque<usize> = start.iter().copied().collect();
    while let Some(f) = queue.pop_front() {
        let t = tris[f];
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            for &g in &by_edge[&(a.min(b), a.max(b))] {
                let d = normals[f]
                    .iter()
                    .zip(&normals[g])
                    .map(|(x, y)| x * y)
                    .sum::<f64>();
                if g != f && d > cos_max && seen.insert(g) {
                    queue.push_back(g);
                }
            }
        }
    }
    let mut v: Vec<u32> = seen.iter().flat_map(|&f| tris[f]).collect();
    v.sort_unstable();
    v.dedup();
    v
}

#[test]
fn cat9_eye_vertices_are_the_crease_bounded_eye_patches() {
    let Some((m, _)) = real("cat9_eye_vertices_are_the_crease_bounded_eye_patches") else {
        return;
    };
    let c9 = &LandmarkScheme::builtin("cat9-vertex").unwrap();
    for (eye, seed, count) in [(0, (1104, 1094), 34), (1, (463, 453), 35)] {
        let mut stored: Vec<u32> = c9.landmarks[eye].weights.iter().map(|w| w.0).collect();
        stored.sort_unstable();
        assert_eq!(stored.len(), count);
        assert_eq!(eye_patch(&m, seed, 20.0), stored, "eye {eye}");
        // Equal weights.
        let w = 1.0 / count as f64;
        assert!(c9.landmarks[eye].weights.iter().all(|&(_, x)| x == w));
    }
    // The documented stability: 16°–22° give the same patch for the left eye.
    assert_eq!(
        eye_patch(&m, (1104, 1094), 16.5),
        eye_patch(&m, (1104, 1094), 22.0)
    );
}

#[test]
// The index loops mirror the documented row `3j + c`, column `i` layout.
#[allow(clippy::needless_range_loop)]
fn landmark_basis_agrees_with_shape_differences() {
    let Some((m, _)) = real("landmark_basis_agrees_with_shape_differences") else {
        return;
    };
    for s in [m.scheme("cafm13").unwrap(), m.scheme("cat9").unwrap()] {
        let lb = m.landmark_basis(s).unwrap();
        let k = lb.components;
        assert_eq!(k, m.component_count());
        assert_eq!(lb.basis.len(), 3 * s.len() * k);
        assert_eq!(lb.mean, m.landmarks(s, &[]).unwrap());
        assert_eq!(lb.sigma, m.sigma());
        // Column i of the basis is X(eᵢ) − X(0); single-vertex landmarks exactly up to the
        // addition rounding, weighted ones within ε·Σ|terms|.
        for i in 0..k {
            let mut e = vec![0.0; k];
            e[i] = 1.0;
            let x = m.landmarks(s, &e).unwrap();
            for j in 0..s.len() {
                for c in 0..3 {
                    let col = lb.basis[(3 * j + c) * k + i];
                    let diff = x[j][c] - lb.mean[j][c];
                    // Σ|terms|: a weighted point between mirrored vertices (a midline
                    // point of the calibrated cat9) has x ≈ 0 from large cancelling terms.
                    let terms: f64 = s.landmarks[j]
                        .weights
                        .iter()
                        .map(|&(v, w)| {
                            let v = v as usize;
                            w * (m.mean()[v][c].abs() + m.component(i)[3 * v + c].abs())
                        })
                        .sum();
                    let bound = 4.0
                        * f64::EPSILON
                        * (x[j][c].abs() + lb.mean[j][c].abs() + col.abs() + terms);
                    assert!(
                        (diff - col).abs() <= bound,
                        "{} landmark {j} c{c} comp {i}",
                        s.name
                    );
                }
            }
        }
        // And for a general α: X(α) = mean + basis·α.
        let alpha = m.sample(7, cafm_model::Spread::Isotropic(0.3));
        let x = m.landmarks(s, &alpha).unwrap();
        for j in 0..s.len() {
            for c in 0..3 {
                let row = &lb.basis[(3 * j + c) * k..(3 * j + c + 1) * k];
                let lin: f64 =
                    lb.mean[j][c] + row.iter().zip(&alpha).map(|(b, a)| b * a).sum::<f64>();
                let scale: f64 = lb.mean[j][c].abs()
                    + row
                        .iter()
                        .zip(&alpha)
                        .map(|(b, a)| (b * a).abs())
                        .sum::<f64>();
                assert!((x[j][c] - lin).abs() <= 2.0 * (k as f64) * f64::EPSILON * scale);
            }
        }
    }
}

#[test]
fn builtin_schemes_parse_and_reject_other_topologies() {
    // No model needed: the embedded files are valid for CAFM and not for a smaller mesh.
    let c13 = LandmarkScheme::cafm13();
    let c9 = LandmarkScheme::cat9();
    assert_eq!((c13.len(), c9.len()), (13, 9));
    c13.validate(CAFM_VERTEX_COUNT).unwrap();
    c9.validate(CAFM_VERTEX_COUNT).unwrap();
    assert!(c13.validate(1000).is_err());
}
