"""A scipy reference for cafm's robust fits (issue 11): the same corrupted landmark sets,
fitted with ``scipy.optimize.least_squares(loss=..., f_scale=3)`` on eq. 8's residuals.

The sets come from `benches/examples/robust_sets.rs` (one line per corrupted set: true α,
f, R, t; the clean and the corrupted 13 points; cafm's plain, Cauchy and Huber fits):

    CAFM_MODEL_DIR=… cargo run --release -p cafm-benches --example robust_sets -- 50
    pip install numpy scipy
    CAFM_MODEL_DIR=… python3 benches/python/robust_reference.py "${TMPDIR:-/tmp}/cafm_robust_sets_50.txt" 50 [SETS]

It prints the mean projected-mesh error (px, all 1256 vertices, against the truth) of cafm's
fits and of scipy's from several starts, and compares robust objectives in cafm's form
(ρ of each landmark's residual distance, ``Σ ρ(eᵢ) + λ Σ (αⱼ/σⱼ)²``), so a lower optimum
found by scipy would show as an optimiser problem, not a formulation one. scipy's losses act
on each residual component (x and y apart, and the prior's residuals too): its objective
is a different one, said in the output.
"""

import os
import sys

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

CAFM13 = [589, 775, 780, 716, 73, 136, 120, 1104, 1094, 463, 453, 561, 581]
K = 49
N = 13


def load_model(folder):
    mean = np.load(os.path.join(folder, "meanFace.npy")).reshape(-1, 3)
    pca = np.load(os.path.join(folder, "PCA.npy"))  # (K, 3n), one component per row
    sigma = np.load(os.path.join(folder, "shapeEV.npy")).reshape(-1)
    basis = pca.T.reshape(-1, 3, K)  # (n, 3, K)
    return mean, basis, sigma


def unpack(row):
    at = 0

    def take(m):
        nonlocal at
        v = row[at : at + m]
        at += m
        return v

    def camera():
        a = take(K)
        f = take(1)[0]
        r = take(9).reshape(3, 3)
        t = take(2)
        return a, f, r, t

    truth = camera()
    clean = take(2 * N).reshape(N, 2)
    bad = take(2 * N).reshape(N, 2)
    fits = [camera() for _ in range(3)]
    return truth, clean, bad, fits


def project(mean, basis, a, f, r, t, idx=None):
    if idx is not None:
        mean, basis = mean[idx], basis[idx]
    x = mean + basis @ a
    return f * x @ r[:2].T + t


def rho(loss, e, c=3.0):
    if loss == "cauchy":
        return c * c * np.log1p((e / c) ** 2)
    if loss == "huber":
        return np.where(e <= c, e * e, 2 * c * e - c * c)
    return e * e


def cafm_objective(mean, basis, sigma, lam, loss, u, a, f, r, t):
    """cafm's robust objective: ρ of each landmark's distance, plus the prior."""
    p = project(mean, basis, a, f, r, t, CAFM13)
    e = np.linalg.norm(p - u, axis=1)
    return rho(loss, e).sum() + lam * np.sum((a / sigma) ** 2)


def scipy_fit(mean, basis, sigma, lam, loss, u, start):
    a0, f0, r0, t0 = start
    m, b = mean[CAFM13], basis[CAFM13]
    rot0 = Rotation.from_matrix(r0)

    def unpack_theta(th):
        r = (rot0 * Rotation.from_rotvec(th[:3])).as_matrix()
        return th[6:], np.exp(th[3]), r, th[4:6]

    def residuals(th):
        a, f, r, t = unpack_theta(th)
        x = m + b @ a
        d = (f * x @ r[:2].T + t - u).reshape(-1)
        return np.concatenate([d, np.sqrt(lam) * a / sigma])

    th0 = np.concatenate([[0, 0, 0, np.log(f0)], t0, a0])
    res = least_squares(
        residuals,
        th0,
        loss=loss if loss != "squared" else "linear",
        f_scale=3.0,
        method="trf",
        x_scale="jac",
        max_nfev=2000,
    )
    return unpack_theta(res.x)


def main():
    path = sys.argv[1]
    lam = float(sys.argv[2]) if len(sys.argv) > 2 else 50.0
    mean, basis, sigma = load_model(os.environ["CAFM_MODEL_DIR"])
    rows = np.loadtxt(path, ndmin=2)
    if len(sys.argv) > 3:
        rows = rows[: int(sys.argv[3])]
    names = ["squared", "cauchy", "huber"]
    err = {}
    obj = {}

    def add(d, key, v):
        d.setdefault(key, []).append(v)

    for row in rows:
        truth, clean, bad, fits = unpack(row)
        true_proj = project(mean, basis, *truth)

        def mesh_error(cam):
            p = project(mean, basis, *cam)
            return np.sqrt(np.mean(np.sum((p - true_proj) ** 2, axis=1)))

        plain_clean = scipy_fit(mean, basis, sigma, lam, "squared", clean, fits[0])
        add(err, "scipy plain, uncorrupted", mesh_error(plain_clean))
        for name, fit in zip(names, fits):
            add(err, f"cafm {name}", mesh_error(fit))
        for loss in ["cauchy", "huber"]:
            starts = {"cafm plain": fits[0], "truth": truth, "cafm robust": fits[names.index(loss)]}
            for sname, start in starts.items():
                s = scipy_fit(mean, basis, sigma, lam, loss, bad, start)
                add(err, f"scipy {loss} from {sname}", mesh_error(s))
                add(obj, f"{loss}: scipy from {sname}", cafm_objective(mean, basis, sigma, lam, loss, bad, *s))
            add(obj, f"{loss}: cafm", cafm_objective(mean, basis, sigma, lam, loss, bad, *fits[names.index(loss)]))
            add(obj, f"{loss}: truth", cafm_objective(mean, basis, sigma, lam, loss, bad, *truth))
    n = len(rows)
    pu = np.mean(err["scipy plain, uncorrupted"])
    print(f"{n} corrupted sets, λ = {lam}; projected-mesh error (px), mean, and ratio to scipy's plain fit on the uncorrupted sets:")
    for k, v in err.items():
        print(f"  {k:40s} {np.mean(v):8.3f}  {np.mean(v) / pu:6.3f}×")
    print("cafm's robust objective (ρ of each landmark's distance + prior), mean, and sets where cafm is above by > 1e-6 relative:")
    for loss in ["cauchy", "huber"]:
        ours = np.array(obj[f"{loss}: cafm"])
        for k, v in obj.items():
            if k.startswith(loss):
                v = np.array(v)
                above = int(np.sum(ours > v * (1 + 1e-6)))
                print(f"  {k:40s} {np.mean(v):10.3f}   cafm above on {above}/{n}")


if __name__ == "__main__":
    main()
