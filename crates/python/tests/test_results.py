"""What a Fit carries beyond params.csv, checked against closed forms: residuals and the
posed shape (eq. 3), robust losses, the Laplace posterior's precision, group fits, and
fit_dataset's loss and overlay options."""

import csv

import numpy as np
import pytest

import cafm
from conftest import DEMO_LANDMARKS, data_dir, project_pixels, rotation
from test_fit import dense_scheme

LAM = 3000.0


def views(model, alpha, poses, height=480.0, noise=0.0, seed=0):
    """cafm13 pixels of S(alpha) under each (pitch, yaw, roll, scale, tx, ty)."""
    rng = np.random.default_rng(seed)
    x = model.landmarks("cafm13", alpha)
    out = []
    for pitch, yaw, roll, scale, tx, ty in poses:
        p = project_pixels(x, scale, rotation(pitch, yaw, roll), [tx, ty], height)
        out.append(p + rng.normal(0, noise, p.shape))
    return np.array(out)


def landmark_basis(model, scheme):
    """B_i (K, N, 3): landmarks(α) is affine in α, so column j is landmarks(e_j) − landmarks(0)."""
    k = model.n_components
    mean = model.landmarks(scheme)
    return np.array([model.landmarks(scheme, np.eye(k)[j]) - mean for j in range(k)])


def test_residuals_and_posed_are_eq3(release):
    alpha = release.sample(3)
    pixels = views(release, alpha, [(10, -20, 5, 140, 240, 220)], noise=1.0)[0]
    pixels[4] = np.nan
    fit = release.fit(pixels, image_height=480.0)
    r = fit.residuals
    assert r.shape == (13, 2) and np.isnan(r[4]).all()
    observed = ~np.isnan(pixels[:, 0])
    np.testing.assert_allclose(r[observed], (fit.landmarks() - pixels)[observed], atol=1e-9)
    np.testing.assert_allclose(np.sqrt(np.mean(np.sum(r[observed] ** 2, axis=1))), fit.rmse,
                               rtol=1e-12)
    # f·R·X + (t2d, 0) in the y-up camera frame; its x, y are the y-up image frame.
    posed = fit.posed()
    expected = fit.scale * fit.shape() @ fit.rotation.T + np.r_[fit.translation, 0.0]
    np.testing.assert_allclose(posed, expected, atol=1e-9)
    np.testing.assert_allclose(np.column_stack([posed[:, 0], 480.0 - posed[:, 1]]),
                               fit.projected(), atol=1e-9)
    assert np.all(fit.robust_weights[observed] == 1.0) and np.isnan(fit.robust_weights[4])
    assert fit.loss_objective == fit.objective


def huber(e, c):
    return np.where(e <= c, e ** 2, 2 * c * e - c ** 2)


def cauchy(e, c):
    return c ** 2 * np.log1p(e ** 2 / c ** 2)


def geman_mcclure(e, c):
    return c ** 2 * e ** 2 / (c ** 2 + e ** 2)


# Geman–McClure's weights fall as the square of Cauchy's: a larger scale for the same inliers.
@pytest.mark.parametrize("loss,rho,c", [("huber", huber, 2.0), ("cauchy", cauchy, 2.0),
                                        ("geman-mcclure", geman_mcclure, 3.5)])
def test_robust_loss_distrusts_an_outlier(release, loss, rho, c, tmp_path):
    """63 landmarks at 0.3 px noise and one 54 px off: a robust loss gives the outlier a
    weight near 0 and fits the rest (the squared loss spreads it over every landmark)."""
    alpha = release.sample(8)
    vertices = np.arange(0, release.n_vertices, 20)
    scheme = dense_scheme(tmp_path, vertices)
    rng = np.random.default_rng(2)
    pixels = project_pixels(release.shape(alpha)[vertices], 150.0, rotation(5, 15, -4),
                            [250, 230], 480.0) + rng.normal(0, 0.3, (len(vertices), 2))
    pixels[6] += [45.0, -30.0]
    kw = dict(scheme=scheme, lam=1.0, image_height=480.0)
    plain = release.fit(pixels, **kw)
    robust = release.fit(pixels, loss=loss, loss_scale=c, **kw)
    inliers = np.arange(len(vertices)) != 6
    w = robust.robust_weights
    assert w[6] < 0.05 and np.all(w[inliers] > 0.8)
    rms = lambda f: np.sqrt(np.mean(np.sum(f.residuals[inliers] ** 2, axis=1)))
    assert rms(robust) < 0.25 * rms(plain)
    assert np.abs(robust.alpha - alpha).max() < 0.5 * np.abs(plain.alpha - alpha).max()
    # The objective it minimised, Σ ρ(eᵢ) + λ Σ (α/σ)², from its own residuals.
    e = np.linalg.norm(robust.residuals, axis=1)
    prior = 1.0 * np.sum((robust.alpha / release.sigma) ** 2)
    np.testing.assert_allclose(robust.loss_objective, np.sum(rho(e, c)) + prior, rtol=1e-9)
    np.testing.assert_allclose(robust.objective, np.sum(e ** 2) + prior, rtol=1e-9)
    assert robust.loss_objective < np.sum(rho(np.linalg.norm(plain.residuals, axis=1), c)) \
        + np.sum((plain.alpha / release.sigma) ** 2)
    # fit_batch takes the same options and gives the same bits.
    batch = release.fit_batch(pixels[None], loss=loss, loss_scale=c, **kw)
    assert np.array_equal(batch.alpha[0], robust.alpha)
    assert batch.loss_objective[0] == robust.loss_objective
    assert np.array_equal(batch.residuals[0], robust.residuals)
    with pytest.raises(ValueError, match="loss"):
        release.fit(pixels, loss="l1", **kw)


def test_posterior_precision_is_the_gauss_newton_hessian(release):
    """inv(covariance)'s α block is (Σᵢ (f·R₁₂·Bᵢ)ᵀ(f·R₁₂·Bᵢ) + λ·diag(1/σ²)) / σ_n²: the
    residuals are linear in α, so this block of JᵀJ + diag(0, Λ) is exact."""
    alpha = release.sample(11)
    pixels = views(release, alpha, [(8, -12, 3, 130, 240, 250)], noise=1.0, seed=4)[0]
    fit = release.fit(pixels, image_height=480.0)
    post = fit.posterior(noise=2.0)
    k = release.n_components
    assert post.covariance.shape == (6 + k, 6 + k) and post.noise_source == "given"
    b = landmark_basis(release, "cafm13")  # (K, N, 3)
    j = fit.scale * np.einsum("ac,kic->iak", fit.rotation[:2], b).reshape(-1, k)  # (2N, K)
    precision = (j.T @ j + LAM * np.diag(1 / release.sigma ** 2)) / 2.0 ** 2
    got = np.linalg.inv(post.covariance)[6:, 6:]
    np.testing.assert_allclose(got, precision, rtol=1e-6, atol=1e-9 * np.abs(precision).max())
    np.testing.assert_allclose(post.alpha_covariance, post.covariance[6:, 6:], rtol=1e-12)
    np.testing.assert_allclose(post.alpha_sd, np.sqrt(np.diag(post.alpha_covariance)))
    assert post.pose_covariance.shape == (6, 6)
    # sd(f) = f·sd(log f) (delta method).
    np.testing.assert_allclose(post.scale_sd, fit.scale * np.sqrt(post.covariance[3, 3]))
    np.testing.assert_allclose(post.translation_sd, np.sqrt(np.diag(post.covariance)[4:6]))
    # A vertex's model-frame covariance is B_v Σ_α B_vᵀ; its RMS sd is √(tr/3).
    v = 589
    bv = release.basis[:, v, :]  # (K, 3)
    cov_v = bv.T @ post.alpha_covariance @ bv
    np.testing.assert_allclose(post.vertex_covariance(v), cov_v, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(post.vertex_rms_sd()[v], np.sqrt(np.trace(cov_v) / 3), rtol=1e-9)
    assert post.vertex_image_covariance(v).shape == (2, 2)
    with pytest.raises(ValueError, match="out of range"):
        post.vertex_covariance(release.n_vertices)
    # Estimated noise: σ̂² = L/(2n − 6) with 13 landmarks.
    est = fit.posterior(noise="estimated")
    assert est.noise_source == "estimated" and est.degrees_of_freedom == 20
    np.testing.assert_allclose(est.noise_sigma ** 2, fit.objective / 20, rtol=1e-12)
    for bad in (0.0, -1.0, "guess"):
        with pytest.raises(ValueError, match="noise"):
            fit.posterior(noise=bad)


def test_group_fit_shares_alpha(release):
    alpha = release.sample(21)
    poses = [(5, -25, 2, 140, 250, 240), (-8, 0, -5, 120, 230, 260), (10, 28, 6, 150, 260, 250)]
    pts = views(release, alpha, poses, noise=1.0, seed=6)
    group = release.fit_group(pts, image_height=480.0)
    assert len(group) == 3 and group.lam == LAM
    for img in group.images:
        assert np.array_equal(img.alpha, group.alpha)
    # Each image's objective is its data term + the prior; the group counts the prior once.
    prior = LAM * np.sum((group.alpha / release.sigma) ** 2)
    np.testing.assert_allclose(
        group.objective, sum(img.objective for img in group.images) - 2 * prior, rtol=1e-9)
    for img, p in zip(group.images, pts):
        np.testing.assert_allclose(img.objective, np.sum(img.residuals ** 2) + prior, rtol=1e-9)
        np.testing.assert_allclose(img.residuals, img.landmarks() - p, atol=1e-9)
    # A group of one is exactly fit.
    one = release.fit_group(pts[:1], image_height=480.0)
    single = release.fit(pts[0], image_height=480.0)
    assert np.array_equal(one.alpha, single.alpha) and one.objective == single.objective
    with pytest.raises(ValueError, match="shape"):
        release.fit_group(pts[0])


def test_group_posterior(release):
    """A group of one has Fit.posterior's covariance; three views of one cat know its shape
    better than any one view; each image's posterior is over its own camera."""
    alpha = release.sample(21)
    poses = [(5, -25, 2, 140, 250, 240), (-8, 0, -5, 120, 230, 260), (10, 28, 6, 150, 260, 250)]
    pts = views(release, alpha, poses, noise=1.0, seed=6)
    one = release.fit_group(pts[:1], image_height=480.0).posterior(noise=2.0)
    single = release.fit(pts[0], image_height=480.0).posterior(noise=2.0)
    assert len(one) == 1 and one.noise_source == "given" and one.noise_sigma == 2.0
    np.testing.assert_allclose(one.alpha_covariance, single.alpha_covariance, rtol=1e-9,
                               atol=1e-12 * np.abs(single.alpha_covariance).max())
    np.testing.assert_allclose(one.images[0].covariance, single.covariance, rtol=1e-9,
                               atol=1e-12 * np.abs(single.covariance).max())
    group = release.fit_group(pts, image_height=480.0)
    post = group.posterior()
    k = release.n_components
    assert len(post) == 3 and post.alpha_covariance.shape == (k, k)
    np.testing.assert_allclose(post.alpha_covariance, post.alpha_covariance.T, rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(post.alpha_covariance) > 0)
    np.testing.assert_allclose(post.alpha_sd, np.sqrt(np.diag(post.alpha_covariance)))
    for img, p in zip(post.images, pts):
        alone = release.fit(p, image_height=480.0).posterior()
        np.testing.assert_allclose(img.alpha_covariance, post.alpha_covariance, rtol=1e-9)
        assert np.trace(post.alpha_covariance) < np.trace(alone.alpha_covariance)
    est = group.posterior(noise="estimated")
    assert est.noise_source == "estimated"
    # Σ_g (2·13 − 6) = 60 degrees of freedom.
    np.testing.assert_allclose(est.noise_sigma ** 2, group.objective / 60, rtol=1e-9)
    with pytest.raises(ValueError, match="noise"):
        group.posterior(noise="guess")


def test_fit_dataset_robust_loss_equals_fit(release, tmp_path):
    cat9 = data_dir("CAFM_CAT9_DIR")
    summary = cafm.fit_dataset(release, cat9, tmp_path, outputs="params", loss="cauchy",
                               loss_scale=4.0)
    assert summary["fitted"] == 224
    names, points, heights = cafm.read_landmarks(cat9)
    with open(tmp_path / "params.csv", newline="") as f:
        rows = {r["image"]: r for r in csv.DictReader(f)}
    for name, p, h in list(zip(names, points, heights))[:40]:
        fit = release.fit(p, scheme="cat9", loss="cauchy", loss_scale=4.0,
                          image_height=None if np.isnan(h) else float(h))
        assert float(rows[name]["objective"]) == fit.objective
        assert [float(rows[name][f"alpha_{i}"]) for i in range(49)] == fit.alpha.tolist()


def test_fit_dataset_overlays_from_an_images_folder(release, tmp_path):
    """A csv input's photos come from `images` joined with the image column, as --images."""
    photos = data_dir("CAFM_CAT9_PHOTOS_DIR")
    names, points, heights = cafm.read_landmarks(photos)
    names, points, heights = names[:3], points[:3], heights[:3]
    landmark_names = release.landmark_names("cat9")
    table = tmp_path / "cats.csv"
    with open(table, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["image"] + [f"{n}_{c}" for n in landmark_names for c in "xy"]
                   + ["image_height"])
        for name, p, h in zip(names, points, heights):
            w.writerow([name] + [repr(float(v)) for v in p.reshape(-1)] + [repr(float(h))])
    out = tmp_path / "out"
    summary = cafm.fit_dataset(release, table, out, outputs="params,overlays", images=photos)
    assert summary["fitted"] == 3 and not summary.get("warnings")
    pngs = sorted(p.name for p in (out / "overlays").rglob("*.png"))
    assert len(pngs) == 4 and "contact_sheet.png" in pngs
    # Without the folder there is no photo to look for: the same fits over plain canvases.
    bare = cafm.fit_dataset(release, table, tmp_path / "bare", outputs="params,overlays")
    assert bare["fitted"] == 3
    for name in pngs:
        if name != "contact_sheet.png":
            [with_photo] = (out / "overlays").rglob(name)
            [canvas] = (tmp_path / "bare" / "overlays").rglob(name)
            assert with_photo.read_bytes() != canvas.read_bytes()
    # A folder without the photos: canvases, and a warning per row naming the file.
    empty = tmp_path / "nophotos"
    empty.mkdir()
    missing = cafm.fit_dataset(release, table, tmp_path / "missing", outputs="params,overlays",
                               images=empty)
    assert len(missing["warnings"]) == 3 and missing["fitted"] == 3


def test_fit_dataset_group_by_equals_fit_group(demo, tmp_path):
    # Five rows per made-up cat, as the README's awk line builds it.
    lines = DEMO_LANDMARKS.read_text().splitlines()
    grouped = tmp_path / "grouped.csv"
    body = [f"{line},cat{i // 5}" for i, line in enumerate(lines[1:])]
    grouped.write_text("\n".join([lines[0] + ",cat"] + body) + "\n")
    summary = cafm.fit_dataset(demo, grouped, tmp_path / "out", outputs="params",
                               group_by="cat", threads=1)
    assert summary["rows"] == 100 and summary["groups"] == 20
    with open(tmp_path / "out" / "params.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    names, points, heights = cafm.read_landmarks(DEMO_LANDMARKS)
    k = demo.n_components
    for g in (0, 7):
        part = rows[5 * g:5 * g + 5]
        assert {r["group"] for r in part} == {f"cat{g}"}
        group = demo.fit_group(points[5 * g:5 * g + 5], scheme="cat9",
                               image_height=heights[5 * g:5 * g + 5])
        for r in part:
            alpha = np.array([float(r[f"alpha_{j}"]) for j in range(k)])
            assert np.array_equal(alpha, group.alpha), (g, r["image"])
