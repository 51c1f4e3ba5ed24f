//! Compactness, generalisation and specificity behave as the measures must.

use cafm_learn::{
    Alignment, BuildOptions, Components, MeshSet, QualityOptions, build_model, compactness,
    generalisation, mean_vertex_distance, quality_report, specificity,
};

fn synth_set(count: usize) -> MeshSet {
    let meshes = cafm_synth::heads(99, count)
        .into_iter()
        .enumerate()
        .map(|(i, m)| (format!("h{i}").into(), m))
        .collect();
    MeshSet::new(meshes).expect("set")
}

#[test]
fn generalisation_error_falls_as_components_grow() {
    let set = synth_set(16);
    let g = generalisation(&set, Alignment::Similarity, 12).expect("generalisation");
    assert_eq!(g.len(), 13);
    // Each held-out mesh is projected onto nested subspaces, so its squared error
    // cannot grow with k. The measure averages per-vertex distances (not squares),
    // which can wobble by a fraction of a percent once components carry little
    // variance; over the leading components it must fall strictly.
    for k in 1..=8 {
        assert!(g[k] < g[k - 1], "{g:?}");
    }
    for k in 9..g.len() {
        assert!(g[k] <= g[8], "{g:?}");
    }
    assert!(g[12] < 0.25 * g[0], "{g:?}");
}

#[test]
fn compactness_and_specificity_of_a_synth_model() {
    let set = synth_set(14);
    let (model, summary) = build_model(
        &set,
        &BuildOptions {
            alignment: Alignment::Similarity,
            components: Components::Count(8),
        },
    )
    .expect("build");
    let c = compactness(&model, Some(summary.total_variance));
    assert_eq!(c.len(), 8);
    assert!(c.windows(2).all(|w| w[1] > w[0]));
    assert!((c[7] - summary.variance_kept).abs() < 1e-12);
    // Without a total the retained variance is the reference: the last entry is 1.
    assert!((compactness(&model, None)[7] - 1.0).abs() < 1e-12);
    let s = specificity(&model, &set, Alignment::Similarity, 20, 5).expect("specificity");
    assert_eq!(s.len(), 9);
    // k = 0: every "sample" is the mean itself; compute its nearest-training distance
    // independently (the training meshes are aligned to the mean, as the measure says).
    let nearest = set
        .shapes
        .iter()
        .map(|t| {
            let tr =
                cafm_learn::procrustes(t, model.mean(), Alignment::Similarity, "t").expect("align");
            mean_vertex_distance(model.mean(), &tr.apply_all(t))
        })
        .fold(f64::INFINITY, f64::min);
    assert!((s[0] - nearest).abs() < 1e-12);
    assert!(s.iter().all(|x| x.is_finite() && *x > 0.0));
    // Same seed, same numbers.
    assert_eq!(
        s,
        specificity(&model, &set, Alignment::Similarity, 20, 5).expect("specificity")
    );
}

#[test]
fn report_without_meshes_has_only_compactness_and_says_so() {
    let set = synth_set(6);
    let (model, _) = build_model(&set, &BuildOptions::default()).expect("build");
    let r = quality_report(&model, None, &QualityOptions::default()).expect("report");
    assert!(r.generalisation.is_none() && r.specificity.is_none());
    assert!(r.notes.iter().any(|n| n.contains("only compactness")));
    assert!(r.compactness_of.contains("recorded"));
    let with = quality_report(
        &model,
        Some(&set),
        &QualityOptions {
            samples: 10,
            ..Default::default()
        },
    )
    .expect("report");
    assert_eq!(with.alignment, Some(Alignment::Similarity));
    assert!(with.generalisation.is_some() && with.specificity.is_some());
    // Both tables list every k from 0 to K.
    assert_eq!(
        with.table()
            .lines()
            .filter(|l| l.trim_start().starts_with(char::is_numeric))
            .count(),
        model.component_count() + 1
    );
}
