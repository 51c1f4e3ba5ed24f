//! The generated heads are valid, consistently wound, symmetric where they should
//! be, and carry their landmarks where the cat9 names say.

use std::collections::HashMap;

use cafm_synth::{CAT9_NAMES, HeadParams, Template, head, heads};

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn normal(p: &[[f64; 3]], t: [u32; 3]) -> [f64; 3] {
    let [a, b, c] = t.map(|i| p[i as usize]);
    cross(sub(b, a), sub(c, a))
}

#[test]
fn template_is_a_closed_consistently_wound_icosphere() {
    let t = Template::new();
    let m = t.mesh();
    // Level-3 icosphere: 10·4³ + 2 vertices, 20·4³ triangles.
    assert_eq!(m.positions.len(), 642);
    assert_eq!(m.triangles.len(), 1280);
    // Closed and consistently wound: every directed edge once, and its reverse once.
    let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
    for &[a, b, c] in &m.triangles {
        for e in [(a, b), (b, c), (c, a)] {
            *edges.entry(e).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &edges {
        assert_eq!(n, 1, "directed edge {a}->{b} used {n} times");
        assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} has no reverse");
    }
    // Euler characteristic of a sphere.
    assert_eq!(m.positions.len() + m.triangles.len() - edges.len() / 2, 2);
    // Outward: every face normal points away from the centre.
    for &tri in &m.triangles {
        let c = tri.map(|i| m.positions[i as usize]);
        let centroid = [0, 1, 2].map(|k| (c[0][k] + c[1][k] + c[2][k]) / 3.0);
        assert!(dot(normal(&m.positions, tri), centroid) > 0.0);
    }
}

#[test]
fn template_is_mirror_symmetric_and_landmarks_are_mirrored() {
    let t = Template::new();
    let p = &t.mesh().positions;
    for (i, v) in p.iter().enumerate() {
        let j = t.mirror(i).expect("mirror") as usize;
        assert!(j < p.len(), "vertex {i} has no mirror");
        assert_eq!(p[j], [-v[0], v[1], v[2]]);
    }
    let names: Vec<&str> = t.cat9().iter().map(|(n, _)| *n).collect();
    assert_eq!(names, CAT9_NAMES);
    let idx: HashMap<&str, u32> = t.cat9().iter().copied().collect();
    let m = |n: &str| t.mirror(idx[n] as usize).expect("mirror");
    assert_eq!(m("left_eye"), idx["right_eye"]);
    assert_eq!(m("mouth"), idx["mouth"]);
    assert_eq!(m("left_ear_1"), idx["right_ear_3"]);
    assert_eq!(m("left_ear_2"), idx["right_ear_2"]);
    assert_eq!(m("left_ear_3"), idx["right_ear_1"]);
}

#[test]
fn average_head_is_cat_like_in_the_cafm_frame() {
    let t = Template::new();
    let h = head(&t, &HeadParams::average());
    let idx: HashMap<&str, u32> = t.cat9().iter().copied().collect();
    let at = |n: &str| h.positions[idx[n] as usize];
    // Ears listed left to right in the image: x increasing (x to the viewer's right).
    let ears = [
        "left_ear_1",
        "left_ear_2",
        "left_ear_3",
        "right_ear_1",
        "right_ear_2",
        "right_ear_3",
    ];
    for w in ears.windows(2) {
        assert!(at(w[0])[0] < at(w[1])[0], "{} not left of {}", w[0], w[1]);
    }
    // Tips above their bases, eyes above the mouth, everything on the front but ears.
    for (tip, bases) in [
        ("left_ear_2", ["left_ear_1", "left_ear_3"]),
        ("right_ear_2", ["right_ear_1", "right_ear_3"]),
    ] {
        for b in bases {
            assert!(at(tip)[1] > at(b)[1] + 0.2, "{tip} not above {b}");
        }
    }
    assert!(at("left_eye")[0] < 0.0 && at("right_eye")[0] > 0.0);
    assert!(at("left_eye")[1] > at("mouth")[1] && at("mouth")[0] == 0.0);
    assert!(at("mouth")[2] > 0.8 && at("left_eye")[2] > 0.5);
    // The average head is exactly symmetric.
    for (i, v) in h.positions.iter().enumerate() {
        let w = h.positions[t.mirror(i).expect("mirror") as usize];
        assert!(
            (w[0] + v[0]).abs() < 1e-12
                && (w[1] - v[1]).abs() < 1e-12
                && (w[2] - v[2]).abs() < 1e-12
        );
    }
}

#[test]
fn random_heads_keep_outward_winding_and_differ() {
    let t = Template::new();
    let all = heads(7, 30);
    for (k, h) in all.iter().enumerate() {
        assert_eq!(h.triangles, t.mesh().triangles);
        // No triangle folds over: its normal keeps the template normal's side.
        for &tri in &h.triangles {
            let n0 = normal(&t.mesh().positions, tri);
            let n1 = normal(&h.positions, tri);
            assert!(dot(n0, n1) > 0.0, "head {k}: triangle {tri:?} flipped");
        }
    }
    // Deterministic per (seed, index) and different between indices.
    assert_eq!(heads(7, 3)[2], all[2]);
    assert_eq!(HeadParams::seeded(7, 5), HeadParams::seeded(7, 5));
    assert_ne!(all[0].positions, all[1].positions);
}
