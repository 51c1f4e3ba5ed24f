//! A shape beyond the range of any real mesh (or not finite) is refused by
//! `MorphableModel::shape` and `mesh`, naming the vertex, the value and the limit, so
//! `shape --alpha 1e308` cannot write a mesh that `build-model` would refuse.

use cafm_model::{MAX_ABS_COORDINATE, ModelError, MorphableModel, Provenance};

/// A triangle model whose one component moves vertex 2's z by `scale`·α.
fn model(scale: f64) -> MorphableModel {
    let mut basis = vec![0.0; 9];
    basis[8] = scale;
    MorphableModel::new(
        vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        basis,
        vec![1.0],
        vec![[0, 1, 2]],
        Provenance {
            description: "test".into(),
            path: None,
            sha256: None,
        },
    )
    .unwrap()
}

#[test]
fn huge_coefficients_are_refused_naming_vertex_value_and_limit() {
    let m = model(1.0);
    let e = m.mesh(&[1e308]).unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::ShapeOutOfRange { vertex: 2, axis: 2, value, limit }
                if value == 1e308 && limit == MAX_ABS_COORDINATE
        ),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("vertex 2") && text.contains("z = 1e308") && text.contains("1e12"),
        "{text}"
    );
    assert!(matches!(
        m.shape(&[-2e12]),
        Err(ModelError::ShapeOutOfRange { vertex: 2, .. })
    ));
    // The limit itself is a shape; so are ordinary ones.
    assert_eq!(
        m.shape(&[-MAX_ABS_COORDINATE]).unwrap().vertices[2][2],
        -MAX_ABS_COORDINATE
    );
    assert_eq!(m.shape(&[0.5]).unwrap().vertices[2], [0.0, 1.0, 0.5]);
}

#[test]
fn a_shape_that_overflows_to_infinity_is_refused() {
    // Finite coefficients whose product with the basis overflows.
    let m = model(1e300);
    let e = m.shape(&[1e10]).unwrap_err();
    assert!(
        matches!(e, ModelError::ShapeOutOfRange { vertex: 2, axis: 2, value, .. } if value.is_infinite()),
        "{e:?}"
    );
    assert!(
        m.landmarks(
            &cafm_model::LandmarkScheme {
                name: "one".into(),
                landmarks: vec![cafm_model::Landmark {
                    name: "tip".into(),
                    weights: vec![(2, 1.0)],
                }],
            },
            &[1e10]
        )
        .is_err()
    );
}
