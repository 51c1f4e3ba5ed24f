//! Landmark scheme files: the documented JSON/TOML format and every rejection.

use std::path::Path;

use cafm_model::{Landmark, LandmarkScheme, ModelError, SchemeProblem};

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Reads `text` as a scheme file called `name` for 10 vertices and returns the problem,
/// checking it is a `Scheme` error naming the file.
fn problem(name: &str, text: &str) -> SchemeProblem {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), name, text);
    match LandmarkScheme::read(&p, 10) {
        Err(ModelError::Scheme { path, problem, .. }) => {
            assert_eq!(path.as_deref(), Some(p.as_path()));
            problem
        }
        other => panic!("expected a Scheme error for {text}, got {other:?}"),
    }
}

/// [`problem`] in words.
fn rejects(name: &str, text: &str) -> String {
    problem(name, text).to_string()
}

#[test]
fn toml_and_json_read_the_same_scheme() {
    let dir = tempfile::tempdir().unwrap();
    let toml = write(
        dir.path(),
        "s.toml",
        r#"
name = "three"
landmarks = [
    { name = "tip", vertex = 9 },
    { name = "middle", weights = [[1, 0.25], [2, 0.75]] },
    { name = "whole", weights = [[0, 1]] },
]
"#,
    );
    let json = write(
        dir.path(),
        "s.JSON",
        r#"{"name": "three", "landmarks": [
            {"name": "tip", "vertex": 9},
            {"name": "middle", "weights": [[1, 0.25], [2, 0.75]]},
            {"name": "whole", "weights": [[0, 1.0]]}]}"#,
    );
    let a = LandmarkScheme::read(&toml, 10).unwrap();
    let b = LandmarkScheme::read(&json, 10).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        a.landmarks,
        vec![
            Landmark {
                name: "tip".into(),
                weights: vec![(9, 1.0)]
            },
            Landmark {
                name: "middle".into(),
                weights: vec![(1, 0.25), (2, 0.75)]
            },
            Landmark {
                name: "whole".into(),
                weights: vec![(0, 1.0)]
            },
        ]
    );
    assert_eq!(a.position("middle"), Some(1));
}

#[test]
fn vertex_index_out_of_range() {
    let text = "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 10 }]";
    assert!(
        matches!(
            problem("s.toml", text),
            SchemeProblem::VertexIndex { ref at, vertex: 10, vertices: 10 } if at.name == "a"
        ),
        "{}",
        rejects("s.toml", text)
    );
    let m = rejects("s.toml", text);
    assert!(
        m.contains("\"a\"") && m.contains("10") && m.contains("0..10"),
        "{m}"
    );
    let text = r#"{"name":"s","landmarks":[{"name":"a","weights":[[-1, 1.0]]}]}"#;
    assert!(matches!(
        problem("s.json", text),
        SchemeProblem::VertexIndex { vertex: -1, .. }
    ));
    assert!(rejects("s.json", text).contains("-1"));
}

#[test]
fn unknown_fields() {
    let m = rejects(
        "s.toml",
        "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 1, colour = 3 }]",
    );
    assert!(m.contains("colour"), "{m}");
    assert!(matches!(
        problem("s.json", r#"{"name":"s","landmarks":[],"version":2}"#),
        SchemeProblem::Parse { .. }
    ));
    let m = rejects("s.json", r#"{"name":"s","landmarks":[],"version":2}"#);
    assert!(m.contains("version"), "{m}");
}

#[test]
fn duplicate_and_empty_names() {
    let m = rejects(
        "s.toml",
        "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 1 }, { name = \"a\", vertex = 2 }]",
    );
    assert!(m.contains("landmark 1") && m.contains("duplicate"), "{m}");
    assert!(matches!(
        problem(
            "s.toml",
            "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 1 }, { name = \"a\", vertex = 2 }]"
        ),
        SchemeProblem::DuplicateName { at } if at.index == 1
    ));
    let m = rejects(
        "s.toml",
        "name = \"s\"\nlandmarks = [{ name = \" \", vertex = 1 }]",
    );
    assert!(m.contains("empty name"), "{m}");
    let m = rejects("s.toml", "name = \"\"\nlandmarks = []");
    assert!(m.contains("scheme name"), "{m}");
    assert!(matches!(
        problem("s.toml", "name = \"\"\nlandmarks = []"),
        SchemeProblem::EmptySchemeName
    ));
}

#[test]
fn bad_weights() {
    type Want = fn(&SchemeProblem) -> bool;
    let cases: [(&str, &str, Want); 6] = [
        ("[]", "empty weights", |p| {
            matches!(p, SchemeProblem::EmptyWeights { .. })
        }),
        (
            "[[1, 0.5], [2, 0.4]]",
            "sum to",
            |p| matches!(p, SchemeProblem::WeightSum { sum, .. } if (sum - 0.9).abs() < 1e-12),
        ),
        ("[[1, 1.5], [2, -0.5]]", "≥ 0", |p| {
            matches!(p, SchemeProblem::NegativeWeight { vertex: 2, .. })
        }),
        ("[[1, nan]]", "finite", |p| {
            matches!(p, SchemeProblem::NonFiniteWeight { vertex: 1, .. })
        }),
        ("[[1, inf]]", "finite", |p| {
            matches!(p, SchemeProblem::NonFiniteWeight { vertex: 1, .. })
        }),
        ("[[1, 0.5], [1, 0.5]]", "twice", |p| {
            matches!(p, SchemeProblem::RepeatedVertex { vertex: 1, .. })
        }),
    ];
    for (w, expect, want) in cases {
        let text = format!("name = \"s\"\nlandmarks = [{{ name = \"eye\", weights = {w} }}]");
        let p = problem("s.toml", &text);
        assert!(want(&p), "{w}: {p:?}");
        let m = p.to_string();
        assert!(m.contains(expect) && m.contains("\"eye\""), "{w}: {m}");
    }
    // Within the documented 1e-9 of 1 is accepted, beyond is not.
    let dir = tempfile::tempdir().unwrap();
    let ok = write(
        dir.path(),
        "ok.toml",
        "name = \"s\"\nlandmarks = [{ name = \"e\", weights = [[1, 0.5], [2, 0.5000000005]] }]",
    );
    LandmarkScheme::read(&ok, 10).unwrap();
    rejects(
        "s.toml",
        "name = \"s\"\nlandmarks = [{ name = \"e\", weights = [[1, 0.5], [2, 0.500000002]] }]",
    );
}

#[test]
fn vertex_and_weights_are_exclusive_and_one_is_required() {
    let m = rejects(
        "s.toml",
        "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 1, weights = [[1, 1.0]] }]",
    );
    assert!(m.contains("not both"), "{m}");
    assert!(matches!(
        problem(
            "s.toml",
            "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 1, weights = [[1, 1.0]] }]"
        ),
        SchemeProblem::VertexAndWeights { .. }
    ));
    let text = "name = \"s\"\nlandmarks = [{ name = \"a\" }]";
    assert!(matches!(
        problem("s.toml", text),
        SchemeProblem::NoVertex { .. }
    ));
    assert!(rejects("s.toml", text).contains("missing"));
}

#[test]
fn syntax_errors_and_extensions() {
    rejects("s.toml", "name = ");
    rejects("s.json", "{\"name\": ");
    assert!(matches!(
        problem("s.toml", "name = "),
        SchemeProblem::Parse { .. }
    ));
    assert!(matches!(
        problem("s.yaml", "name: s"),
        SchemeProblem::Extension
    ));
    let m = rejects("s.yaml", "name: s");
    assert!(m.contains(".json or .toml"), "{m}");
}

#[test]
fn missing_file_is_io() {
    let p = Path::new("/nonexistent-cafm-dir/s.toml");
    assert!(matches!(
        LandmarkScheme::read(p, 10),
        Err(ModelError::Io { .. })
    ));
}

#[test]
fn validate_catches_in_memory_mistakes() {
    let s = LandmarkScheme {
        name: "mem".into(),
        landmarks: vec![Landmark {
            name: "a".into(),
            weights: vec![(3, 1.0)],
        }],
    };
    s.validate(4).unwrap();
    match s.validate(3) {
        Err(ModelError::Scheme {
            scheme,
            path,
            problem,
        }) => {
            assert_eq!(scheme, "mem");
            assert!(path.is_none());
            assert!(
                matches!(
                    problem,
                    SchemeProblem::VertexIndex {
                        vertex: 3,
                        vertices: 3,
                        ..
                    }
                ),
                "{problem:?}"
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn noise_is_read_validated_and_optional() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "n.json",
        r#"{"name": "n", "landmarks": [
            {"name": "a", "vertex": 1, "noise": 0.5},
            {"name": "b", "weights": [[2, 0.5], [3, 0.5]], "noise": 2.0}],
            "calibration": {"training_set": "x", "rows": 3, "anything": [1, {"b": null}]}}"#,
    );
    let (s, noise) = LandmarkScheme::read_with_noise(&p, 10).unwrap();
    let noise = noise.unwrap();
    assert_eq!(noise.sigma, vec![0.5, 2.0]);
    assert_eq!(noise.weights(), vec![4.0, 0.25]);
    // `read` drops the noise but reads the same scheme.
    assert_eq!(LandmarkScheme::read(&p, 10).unwrap(), s);
    let toml = write(
        dir.path(),
        "n.toml",
        "name = \"n\"\nlandmarks = [{ name = \"a\", vertex = 1, noise = 0.5 }, { name = \"b\", weights = [[2, 0.5], [3, 0.5]], noise = 2.0 }]",
    );
    assert_eq!(LandmarkScheme::read(&toml, 10).unwrap(), s);
    // Without noise: None.
    let (_, none) = LandmarkScheme::from_json_str_with_noise(
        r#"{"name": "n", "landmarks": [{"name": "a", "vertex": 1}]}"#,
        10,
    )
    .unwrap();
    assert!(none.is_none());
    for (noise, expect) in [
        ("0", "noise 0"),
        ("-1", "noise -1"),
        ("inf", "noise inf"),
        ("nan", "noise NaN"),
    ] {
        let m = rejects(
            "s.toml",
            &format!(
                "name = \"s\"\nlandmarks = [{{ name = \"eye\", vertex = 1, noise = {noise} }}]"
            ),
        );
        assert!(m.contains(expect) && m.contains("\"eye\""), "{noise}: {m}");
        assert!(matches!(
            problem(
                "s.toml",
                &format!(
                    "name = \"s\"\nlandmarks = [{{ name = \"eye\", vertex = 1, noise = {noise} }}]"
                )
            ),
            SchemeProblem::NonPositiveNoise { .. }
        ));
    }
    let m = rejects(
        "s.json",
        r#"{"name":"s","landmarks":[{"name":"a","vertex":1,"noise":1.0},{"name":"b","vertex":2}]}"#,
    );
    assert!(m.contains("\"b\"") && m.contains("all or none"), "{m}");
    assert!(matches!(
        problem(
            "s.json",
            r#"{"name":"s","landmarks":[{"name":"a","vertex":1,"noise":1.0},{"name":"b","vertex":2}]}"#
        ),
        SchemeProblem::PartialNoise { at } if at.index == 1
    ));
}

#[test]
fn builtin_schemes_by_name() {
    for name in cafm_model::BUILTIN_SCHEMES {
        let s = LandmarkScheme::builtin(name).unwrap();
        assert_eq!(s.name, name);
        s.validate(cafm_model::CAFM_VERTEX_COUNT).unwrap();
    }
    assert!(LandmarkScheme::builtin("cat10").is_none());
    assert_eq!(
        LandmarkScheme::builtin("cat9").unwrap(),
        LandmarkScheme::cat9()
    );
    let vertex = LandmarkScheme::builtin("cat9-vertex").unwrap();
    let names = |s: &LandmarkScheme| {
        s.landmarks
            .iter()
            .map(|l| l.name.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(names(&vertex), names(&LandmarkScheme::cat9()));
}

#[test]
fn to_json_writes_a_file_that_reads_back_to_the_same_values() {
    let scheme = LandmarkScheme {
        name: "cal \"x\"".into(),
        landmarks: vec![
            Landmark {
                name: "nose".into(),
                weights: vec![(4, 1.0)],
            },
            Landmark {
                name: "eye".into(),
                weights: vec![(1, 0.1), (2, 0.2), (3, 0.7000000000000001)],
            },
        ],
    };
    let noise = cafm_model::LandmarkNoise {
        sigma: vec![0.5, 1.0 / 3.0],
    };
    let record = serde_json::json!({ "rows": 2, "nested": { "a": [1, 2] } });
    let text = scheme.to_json(Some(&noise), Some(&record));
    assert!(
        text.contains("\"vertex\": 4") && text.contains("\"calibration\""),
        "{text}"
    );
    assert_eq!(
        text.lines().filter(|l| l.contains("\"name\": \"")).count(),
        3
    );
    let (back, back_noise) = LandmarkScheme::from_json_str_with_noise(&text, 10).unwrap();
    assert_eq!(back, scheme);
    assert_eq!(back_noise, Some(noise));
    // Without noise or record, the same scheme.
    let plain = scheme.to_json(None, None);
    assert!(!plain.contains("noise") && !plain.contains("calibration"));
    assert_eq!(LandmarkScheme::from_json_str(&plain, 10).unwrap(), scheme);
}
