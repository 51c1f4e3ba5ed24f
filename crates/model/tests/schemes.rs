//! Landmark scheme files: the documented JSON/TOML format and every rejection.

use std::path::Path;

use cafm_model::{Landmark, LandmarkScheme, ModelError};

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Reads `text` as a scheme file called `name` for 10 vertices and returns the error
/// message, checking it is a `Scheme` error naming the file.
fn rejects(name: &str, text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), name, text);
    match LandmarkScheme::read(&p, 10) {
        Err(ModelError::Scheme { path, message, .. }) => {
            assert_eq!(path.as_deref(), Some(p.as_path()));
            message
        }
        other => panic!("expected a Scheme error for {text}, got {other:?}"),
    }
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
    let m = rejects(
        "s.toml",
        "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 10 }]",
    );
    assert!(
        m.contains("\"a\"") && m.contains("10") && m.contains("0..10"),
        "{m}"
    );
    let m = rejects(
        "s.json",
        r#"{"name":"s","landmarks":[{"name":"a","weights":[[-1, 1.0]]}]}"#,
    );
    assert!(m.contains("-1"), "{m}");
}

#[test]
fn unknown_fields() {
    let m = rejects(
        "s.toml",
        "name = \"s\"\nlandmarks = [{ name = \"a\", vertex = 1, colour = 3 }]",
    );
    assert!(m.contains("colour"), "{m}");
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
    let m = rejects(
        "s.toml",
        "name = \"s\"\nlandmarks = [{ name = \" \", vertex = 1 }]",
    );
    assert!(m.contains("empty name"), "{m}");
    let m = rejects("s.toml", "name = \"\"\nlandmarks = []");
    assert!(m.contains("scheme name"), "{m}");
}

#[test]
fn bad_weights() {
    let cases = [
        ("[]", "empty weights"),
        ("[[1, 0.5], [2, 0.4]]", "sum to"),
        ("[[1, 1.5], [2, -0.5]]", "≥ 0"),
        ("[[1, nan]]", "finite"),
        ("[[1, inf]]", "finite"),
        ("[[1, 0.5], [1, 0.5]]", "twice"),
    ];
    for (w, expect) in cases {
        let m = rejects(
            "s.toml",
            &format!("name = \"s\"\nlandmarks = [{{ name = \"eye\", weights = {w} }}]"),
        );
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
    let m = rejects("s.toml", "name = \"s\"\nlandmarks = [{ name = \"a\" }]");
    assert!(m.contains("missing"), "{m}");
}

#[test]
fn syntax_errors_and_extensions() {
    rejects("s.toml", "name = ");
    rejects("s.json", "{\"name\": ");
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
            message,
        }) => {
            assert_eq!(scheme, "mem");
            assert!(path.is_none());
            assert!(message.contains("vertex index 3"), "{message}");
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
    }
    let m = rejects(
        "s.json",
        r#"{"name":"s","landmarks":[{"name":"a","vertex":1,"noise":1.0},{"name":"b","vertex":2}]}"#,
    );
    assert!(m.contains("\"b\"") && m.contains("all or none"), "{m}");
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
