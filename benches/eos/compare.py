#!/usr/bin/env python3
"""Compare cafm-fit with eos (https://github.com/patrikhuber/eos) on the same inputs.

    pip install eos-py numpy
    python3 benches/eos/compare.py [COUNT]      # from the workspace root

Exports COUNT seeded landmark sets with the Rust example `eos_inputs` (real model if
CAFM_MODEL_DIR is set, else the synthetic stand-in), runs eos's linear pipeline on them
(10 iterations of `estimate_orthographic_projection_linear` + `fit_shape_to_landmarks_linear`,
i.e. Algorithm 1), times it per fit, runs the Rust timing in the same invocation, and
prints the ratio and both objectives (eq. 8).

eos's shape fit minimises ||A c + b||^2 / (sd_2d^2 + sd_3d^2) + lambda ||c||^2 with the
rescaled basis V = U * sqrt(eigenvalues). With sd_2d = 1, sd_3d = 0, U = B diag(sigma) and
eigenvalues 1, this is eq. 8 with alpha = sigma * c; the script checks that eos's rescaled
basis equals B diag(sigma). The eos model holds only the N landmark vertices (all eos reads).
eos computes in float32; the objectives below are evaluated in float64 from its outputs.
"""
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import eos

LAMBDA = 3000.0
ITERATIONS = 10


def cargo(*args):
    cmd = ["cargo", "run", "--release", "--quiet", "-p", "cafm-benches", "--example", "eos_inputs", "--", *args]
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def load_model(path):
    with open(path) as f:
        n, k = map(int, f.readline().split())
        rows = [list(map(float, line.split())) for line in f]
    mean = np.array(rows[:n])
    basis = np.array(rows[n:n + 3 * n])  # (3N, K), row 3j+c = coordinate c of landmark j
    sigma = np.array(rows[n + 3 * n])
    return mean, basis, sigma


def objective(mean, basis, sigma, u, alpha, s, rot, t):
    x = (mean.reshape(-1) + basis @ alpha).reshape(-1, 3)
    proj = s * x @ rot[:2].T + t
    return float(np.sum((proj - u) ** 2) + LAMBDA * np.sum((alpha / sigma) ** 2))


def make_eos_fit(mean, basis, sigma, in_eos=None):
    """eos's Algorithm 1 loop on one set of landmarks u (n × 2): (alpha, s, R, t).

    Seconds spent inside the two eos calls are added to in_eos[0] when given."""
    n, k = mean.shape[0], basis.shape[1]
    if in_eos is None:
        in_eos = [0.0]
    rescaled = (basis * sigma).astype(np.float32)
    pca = eos.morphablemodel.PcaModel(
        mean.reshape(-1).astype(np.float32), rescaled, np.ones(k, dtype=np.float32), [[0, 1, 2]])
    # Verify the mapping: eos's rescaled basis must be B diag(sigma) (to float32 rounding).
    err = np.abs(np.asarray(pca.get_rescaled_pca_basis()) - rescaled).max() / np.abs(rescaled).max()
    assert err < 1e-6, f"eos rescaled basis differs from B diag(sigma) by {err} (relative)"
    vertex_ids = list(range(n))

    def eos_fit(u):
        image_points = [np.array(p, dtype=np.float32) for p in u]
        x = mean.copy()
        for _ in range(ITERATIONS):
            model_points = [np.array([*p, 1.0], dtype=np.float32) for p in x]
            t = time.perf_counter()
            cam = eos.fitting.estimate_orthographic_projection_linear(image_points, model_points, False, 0)
            in_eos[0] += time.perf_counter() - t
            rot = np.asarray(cam.R, dtype=np.float64)
            p = np.zeros((3, 4), dtype=np.float32)
            p[:2, :3] = cam.s * rot[:2]
            # eos's translation is in model units (x = s * (R12 X + t)), so it is scaled here.
            p[0, 3], p[1, 3], p[2, 3] = cam.s * cam.tx, cam.s * cam.ty, 1.0
            # `lambda` is a Python keyword, so the arguments are positional.
            t = time.perf_counter()
            c = eos.fitting.fit_shape_to_landmarks_linear(
                pca, p, image_points, vertex_ids, np.array([], dtype=np.float32), LAMBDA, None, 1.0, 0.0)
            in_eos[0] += time.perf_counter() - t
            c = np.asarray(c, dtype=np.float64)
            alpha = sigma * c
            x = (mean.reshape(-1) + basis @ alpha).reshape(-1, 3)
        return alpha, cam.s, rot, cam.s * np.array([cam.tx, cam.ty])

    return eos_fit


def main():
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    work = tempfile.mkdtemp(prefix="cafm-eos-")
    cargo("export", work, str(count))
    mean, basis, sigma = load_model(os.path.join(work, "model.txt"))
    sets = np.loadtxt(os.path.join(work, "sets.txt"), ndmin=2).reshape(count, -1, 2)
    n, k = mean.shape[0], basis.shape[1]

    in_eos = [0.0]  # seconds spent inside the two eos calls (excludes Python glue)
    eos_fit = make_eos_fit(mean, basis, sigma, in_eos)

    t0 = time.perf_counter()
    results = [eos_fit(u) for u in sets]
    eos_us = (time.perf_counter() - t0) * 1e6 / count
    eos_call_us = in_eos[0] * 1e6 / count
    l_eos = np.array([objective(mean, basis, sigma, u, *r) for u, r in zip(sets, results)])
    ortho = max(np.abs(r[2].T @ r[2] - np.eye(3)).max() for r in results)

    out = cargo("fit", work, "5")
    rust_us = {line.split()[1]: float(line.split()[2]) for line in out.splitlines() if line.startswith("rust_us_per_fit")}
    l_rust = np.loadtxt(os.path.join(work, "rust_objectives.txt"), ndmin=2)

    print(f"{count} sets, {n} landmarks, {k} components, lambda = {LAMBDA}, {ITERATIONS} iterations")
    print(f"eos (Python bindings, float32) Algorithm 1: {eos_us:10.2f} us/fit, mean objective {l_eos.mean():.1f}, max |R^T R - I| {ortho:.1e}")
    print(f"  of which inside the eos calls (binding + C++): {eos_call_us:.2f} us/fit")
    print(f"cafm-fit Paper:                             {rust_us['Paper']:10.2f} us/fit, mean objective {l_rust[:, 0].mean():.1f}")
    print(f"cafm-fit Exact:                             {rust_us['Exact']:10.2f} us/fit, mean objective {l_rust[:, 1].mean():.1f}")
    print(f"speed ratio eos / Paper = {eos_us / rust_us['Paper']:.1f} (eos calls only: {eos_call_us / rust_us['Paper']:.1f}), "
          f"eos / Exact = {eos_us / rust_us['Exact']:.1f} (eos calls only: {eos_call_us / rust_us['Exact']:.1f})")
    rel = (l_eos - l_rust[:, 0]) / l_rust[:, 0]
    print(f"objective eos vs Paper: median relative difference {np.median(rel):.2e}, max |.| {np.abs(rel).max():.2e}")
    print(f"Exact below eos in {(l_rust[:, 1] <= l_eos * (1 + 1e-6)).sum()}/{count} sets; mean Exact/eos {l_rust[:, 1].mean() / l_eos.mean():.3f}")


if __name__ == "__main__":
    main()
