//! A model built from samples of the released CAFM model spans the release's leading
//! directions (needs `CAFM_MODEL_DIR`).

use cafm_learn::{Alignment, BuildOptions, Components, MeshSet, build_model, principal_angles};
use cafm_mesh::TriMesh;
use cafm_model::{MorphableModel, Spread};
use faer::Mat;

const SAMPLES: usize = 100;
const K: usize = 20;

#[test]
fn built_model_spans_the_released_leading_directions() {
    let Some(dir) = cafm_testdata::dir(
        cafm_testdata::Data::Model,
        "built_model_spans_the_released_leading_directions",
    ) else {
        return;
    };
    let release = MorphableModel::load_cafm_release(std::path::Path::new(&dir)).expect("release");
    let (n3, kr) = (3 * release.vertex_count(), release.component_count());
    // α ~ N(0, 1/50): the release's plausible spread (its README), not its σ.
    let spread = 1.0 / 50f64.sqrt();
    let meshes = (0..SAMPLES as u64)
        .map(|seed| {
            let shape = release
                .shape(&release.sample(seed, Spread::Isotropic(spread)))
                .expect("shape");
            (
                format!("sample {seed}").into(),
                TriMesh {
                    positions: shape.vertices,
                    triangles: release.triangles().to_vec(),
                },
            )
        })
        .collect();
    let set = MeshSet::new(meshes).expect("set");
    // The samples share one frame: no alignment, so PCA sees exactly the sampled variation.
    let (built, _) = build_model(
        &set,
        &BuildOptions {
            alignment: Alignment::None,
            components: Components::Count(K),
        },
    )
    .expect("build");

    // The release's leading directions: its rows are not orthonormal, so take the SVD
    // of the basis matrix B (kr × 3n). Sample covariance (1/50)·BᵀB has eigenvectors
    // = right singular vectors, eigenvalues λᵢ = dᵢ²/50.
    let b = Mat::<f64>::from_fn(kr, n3, |i, j| release.component(i)[j]);
    let svd = b.thin_svd().expect("svd");
    let d: Vec<f64> = (0..kr).map(|i| svd.S().column_vector()[i]).collect();
    let lambda: Vec<f64> = d.iter().map(|x| x * x * spread * spread).collect();
    let v = svd.V();
    let released_rows = |k: usize| -> Vec<f64> {
        (0..k)
            .flat_map(|i| (0..n3).map(move |j| v[(j, i)]))
            .collect()
    };
    let built_rows =
        |k: usize| -> Vec<f64> { (0..k).flat_map(|i| built.component(i).to_vec()).collect() };

    let all = principal_angles(&built_rows(K), &released_rows(K), n3).expect("angles");
    eprintln!("principal angles (degrees) between the built and released top-{K} subspaces:");
    eprintln!(
        "  {:?}",
        all.iter()
            .map(|a| (a.to_degrees() * 100.0).round() / 100.0)
            .collect::<Vec<_>>()
    );
    for k in 1..=K {
        let angles = principal_angles(&built_rows(k), &released_rows(k), n3).expect("angles");
        // First-order perturbation of sample-covariance eigenvectors (Gaussian data,
        // m samples): E‖sin Θ‖²_F ≈ (1/(m−1)) Σ_{i≤k<j} λᵢλⱼ/(λᵢ−λⱼ)².
        let predicted: f64 = (0..k)
            .flat_map(|i| (k..kr).map(move |j| (i, j)))
            .map(|(i, j)| lambda[i] * lambda[j] / (lambda[i] - lambda[j]).powi(2))
            .sum::<f64>()
            / (SAMPLES - 1) as f64;
        let sin_f = angles.iter().map(|a| a.sin().powi(2)).sum::<f64>().sqrt();
        let largest = angles.last().copied().unwrap_or(0.0);
        eprintln!(
            "k={k:2}: largest angle {:6.2}°, ‖sin Θ‖_F {sin_f:.3} (first-order prediction {:.3})",
            largest.to_degrees(),
            predicted.sqrt()
        );
        // The leading few are well separated: their subspaces must match to within
        // three times the predicted sampling error, and stay small in absolute terms.
        if k <= 4 {
            assert!(
                sin_f < 3.0 * predicted.sqrt(),
                "k={k}: {sin_f} vs predicted {}",
                predicted.sqrt()
            );
            assert!(largest < 0.35, "k={k}: largest angle {largest}");
        }
    }
}
