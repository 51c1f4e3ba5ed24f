"""An independent multi-start minimiser of cafm's Cauchy objective (issue 28), to check
that cafm's robust fits reach their lowest basin.

The objective is cafm's own, ``Σ c²·ln(1 + eᵢ²/c²) + λ Σ (αⱼ/σⱼ)²`` (eᵢ each landmark's
residual distance, c = 3 px), or with ``CAFM_MULTISTART_LOSS=geman-mcclure`` the
Geman–McClure one, ``Σ c²·eᵢ²/(c² + eᵢ²) + λ Σ (αⱼ/σⱼ)²`` (c = 5 px; the sets then come
from ``CAFM_ROBUST_LOSS=geman-mcclure … robust_basins``), written as a sum of squares for
``scipy.optimize.least_squares`` (a trust-region reflective method): landmark i contributes
the 2-vector ``dᵢ·√ρ(eᵢ)/eᵢ`` (squared norm ρ(eᵢ), smooth in dᵢ), the prior ``√λ·α/σ``.
Starts, none from cafm's robust machinery: the truth; α = 0 with the rotation on a
yaw × roll grid (yaw −60…60° by 30°, roll 0° or ``CAFM_MULTISTART_ROLLS``; ``CAFM_MULTISTART_ONLY``
picks sets by line) and f, t by
linear least squares of the mean shape; and cafm's own Cauchy fit (polished, to check it
is stationary). The sets
come from ``benches/examples/robust_basins.rs``:

    CAFM_MODEL_DIR=… cargo run --release -p cafm-benches --example robust_basins -- 1000
    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install numpy scipy
    CAFM_MODEL_DIR=… /tmp/venv/bin/python benches/python/robust_multistart.py \\
        "${TMPDIR:-/tmp}/cafm_robust_basins_18.0.txt" 18 [SETS] [CORRUPTED_ONLY]

It prints in how many sets cafm's objective is at or below the lowest scipy minimum
(within 1e-6 relative), the largest gaps, and the mean projected-mesh error of cafm's fit
and of the lowest scipy minimum on the corrupted sets.
"""

import os
import sys

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

CAFM13 = [589, 775, 780, 716, 73, 136, 120, 1104, 1094, 463, 453, 561, 581]
K = 49
N = 13
LOSS = os.environ.get("CAFM_MULTISTART_LOSS", "cauchy")
if LOSS not in ("cauchy", "geman-mcclure"):
    sys.exit(f"CAFM_MULTISTART_LOSS must be cauchy or geman-mcclure, not {LOSS!r}")
GM = LOSS == "geman-mcclure"
C = 5.0 if GM else 3.0
# Roll angles of the start grid (CAFM_MULTISTART_ROLLS="-30,0,30" for more starts).
ROLLS = [float(v) for v in os.environ.get("CAFM_MULTISTART_ROLLS", "0").split(",")]


def load_model(folder):
    mean = np.load(os.path.join(folder, "meanFace.npy")).reshape(-1, 3)
    pca = np.load(os.path.join(folder, "PCA.npy"))
    sigma = np.load(os.path.join(folder, "shapeEV.npy")).reshape(-1)
    basis = pca.T.reshape(-1, 3, K)
    return mean, basis, sigma


def unpack(row):
    at = [0]

    def take(m):
        v = row[at[0] : at[0] + m]
        at[0] += m
        return v

    def camera():
        return take(K), take(1)[0], take(9).reshape(3, 3), take(2)

    bad = row[0] > 0.5
    take(1)
    truth = camera()
    u = take(2 * N).reshape(N, 2)
    fit = camera()
    objective = take(1)[0]
    return bad, truth, u, fit, objective


def rho(e):
    if GM:
        return C * C * e * e / (C * C + e * e)
    return C * C * np.log1p((e / C) ** 2)


class Problem:
    def __init__(self, mean, basis, sigma, lam, u):
        self.m, self.b = mean[CAFM13], basis[CAFM13]
        self.sigma, self.lam, self.u = sigma, lam, u

    def objective(self, a, f, r, t):
        x = self.m + self.b @ a
        e = np.linalg.norm(f * x @ r[:2].T + t - self.u, axis=1)
        return rho(e).sum() + self.lam * np.sum((a / self.sigma) ** 2)

    def solve(self, start):
        a0, f0, r0, t0 = start
        rot0 = Rotation.from_matrix(r0)

        def unpack_theta(th):
            r = (rot0 * Rotation.from_rotvec(th[:3])).as_matrix()
            return th[6:], np.exp(th[3]), r, th[4:6]

        def dvec(th):
            a, f, r, t = unpack_theta(th)
            x = self.m + self.b @ a
            return f * x @ r[:2].T + t - self.u, f, r

        def scale(e2):
            # √(ρ(e)/e²) and its derivative in q = e² (limits 1 and −1/(4c²) at 0).
            if GM:
                # c/√(c² + q), smooth at 0.
                g = C * C + e2
                return C / np.sqrt(g), -0.5 * C * g ** -1.5
            q = np.maximum(e2, 1e-300)
            l = C * C * np.log1p(q / (C * C))
            s = np.sqrt(l / q)
            ds = (1.0 / (1.0 + q / (C * C)) / q - l / (q * q)) / (2.0 * s)
            small = e2 < 1e-12
            return np.where(small, 1.0, s), np.where(small, -1.0 / (4 * C * C), ds)

        def residuals(th):
            d, _, _ = dvec(th)
            s, _ = scale(np.sum(d * d, axis=1))
            return np.concatenate([(d * s[:, None]).reshape(-1), np.sqrt(self.lam) * th[6:] / self.sigma])

        def jac(th):
            d, f, r = dvec(th)
            jd = np.empty((N, 2, 6 + K))
            for k in range(6):
                h = 1e-7 * max(1.0, abs(th[k]))
                tp = th.copy()
                tp[k] += h
                jd[:, :, k] = (dvec(tp)[0] - d) / h
            jd[:, :, 6:] = f * np.einsum("cj,njk->nck", r[:2], self.b)
            s, ds = scale(np.sum(d * d, axis=1))
            # v = d·s(q), q = |d|²: ∂v = s·∂d + d·s'(q)·2dᵀ∂d.
            dq = 2.0 * np.einsum("nc,nck->nk", d, jd)
            jv = s[:, None, None] * jd + (d * ds[:, None])[:, :, None] * dq[:, None, :]
            jp = np.zeros((K, 6 + K))
            jp[:, 6:] = np.diag(np.sqrt(self.lam) / self.sigma)
            return np.vstack([jv.reshape(2 * N, 6 + K), jp])

        th0 = np.concatenate([[0, 0, 0, np.log(f0)], t0, a0])
        res = least_squares(residuals, th0, jac=jac, method="trf", x_scale="jac", max_nfev=200, xtol=1e-10, ftol=1e-10, gtol=1e-8)
        s = unpack_theta(res.x)
        return self.objective(*s), s


def grid_starts(mean, u):
    m = mean[CAFM13]
    out = []
    for yaw in (-60, -30, 0, 30, 60):
        for roll in ROLLS:
            r = Rotation.from_euler("YZ", [yaw, roll], degrees=True).as_matrix()
            p = m @ r[:2].T  # (N, 2) projection with f = 1
            # u ≈ f·p + t: linear least squares in (f, tx, ty).
            a = np.zeros((2 * N, 3))
            a[:, 0] = p.reshape(-1)
            a[0::2, 1] = 1
            a[1::2, 2] = 1
            sol, *_ = np.linalg.lstsq(a, u.reshape(-1), rcond=None)
            f = abs(sol[0]) if sol[0] != 0 else 1.0
            out.append((np.zeros(K), f, r, sol[1:]))
    return out


def main():
    path, lam = sys.argv[1], float(sys.argv[2])
    rows = np.loadtxt(path, ndmin=2)
    # CAFM_MULTISTART_ONLY="740,510": only those sets (0-based lines of the file).
    only = os.environ.get("CAFM_MULTISTART_ONLY")
    if only:
        rows = rows[[int(v) for v in only.split(",")]]
    if len(sys.argv) > 4 and sys.argv[4] == "1":
        rows = rows[rows[:, 0] > 0.5]
    if len(sys.argv) > 3:
        rows = rows[: int(sys.argv[3])]
    mean, basis, sigma = load_model(os.environ["CAFM_MODEL_DIR"])
    at_or_below = 0
    gaps = []
    err_cafm, err_best = [], []
    for row in rows:
        bad, truth, u, fit, ours = unpack(row)
        pr = Problem(mean, basis, sigma, lam, u)
        starts = [truth, fit] + grid_starts(mean, u)
        best, best_s = min((pr.solve(s) for s in starts), key=lambda v: v[0])
        ours_re = pr.objective(*fit)
        if ours_re <= best * (1 + 1e-6) + 1e-9:
            at_or_below += 1
        gaps.append((ours_re - best) / best)
        if bad:
            true_proj = (mean + basis @ truth[0]) @ (truth[1] * truth[2][:2].T) + truth[3]

            def mesh(s):
                p = (mean + basis @ s[0]) @ (s[1] * s[2][:2].T) + s[3]
                return np.sqrt(np.mean(np.sum((p - true_proj) ** 2, axis=1)))

            err_cafm.append(mesh(fit))
            err_best.append(mesh(best_s))
            if only:
                print(f"  set: cafm objective {ours_re:.4f}, scipy lowest {best:.4f}; mesh error cafm {mesh(fit):.2f} px, scipy lowest {mesh(best_s):.2f} px")
        if abs(ours_re - ours) > 1e-6 * abs(ours):
            print(f"  warning: cafm's loss_objective {ours} ≠ recomputed {ours_re}")
    n = len(rows)
    gaps = np.array(gaps)
    print(f"λ = {lam}: {n} sets; cafm at or below the lowest of {2 + 5 * len(ROLLS)} scipy minima in {at_or_below}/{n} ({100 * at_or_below / n:.1f} %)")
    print(f"  relative gap (cafm − scipy best)/scipy best: max {gaps.max():.3e}, sets above 1e-6: {int(np.sum(gaps > 1e-6))}, above 1e-2: {int(np.sum(gaps > 1e-2))}")
    if err_cafm:
        print(f"  corrupted sets ({len(err_cafm)}): projected-mesh error cafm {np.mean(err_cafm):.3f} px, scipy's lowest minimum {np.mean(err_best):.3f} px")


if __name__ == "__main__":
    main()
