mod common;
use cafm_fit::{FitOptions, Fitter, Method};
use common::*;
use rand::SeedableRng;

#[test]
fn quick() {
    let model = synthetic_model(1, 400, 49);
    let scheme = random_scheme(2, 400, 13);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..10 {
        let a = random_alpha(&mut rng, 49, 0.14);
        let cam = random_camera(&mut rng);
        let lm = observe(&model, &scheme, &a, &cam, 1.0, &mut rng);
        let e = fitter.fit(&lm).unwrap();
        let p = fitter.fit_with(&lm, &FitOptions { method: Method::Paper, ..FitOptions::default() }).unwrap();
        let t = objective(&model, &scheme, &lm, &a, &cam, 3000.0);
        let eo = objective(&model, &scheme, &lm, &e.alpha, &e.camera, 3000.0);
        let (g, h) = fd_gradient(&model, &scheme, &lm, &e.alpha, &e.camera, 3000.0);
        let (gp, hp) = fd_gradient(&model, &scheme, &lm, &p.alpha, &p.camera, 3000.0);
        println!("paper {:.3} exact {:.3} ({eo:.3}) truth {t:.3} it {} conv {} grad {:.2e} paper grad {:.2e}", p.objective, e.objective, e.iterations, e.converged,
            scaled_gradient(&g, &h, e.objective), scaled_gradient(&gp, &hp, p.objective));
    }
}
