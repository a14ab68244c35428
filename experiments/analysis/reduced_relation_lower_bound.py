#!/usr/bin/env python3
"""Lower bound on the output radius of ANY reduced relation R_r of SPEC §12/§15 (any shape).

A reduced relation of mlsr is a set R of errors e = x - P x_r - c that is invariant under
e+ = (A + B K_r) e + d for every disturbance d in the zonotope D of docs/reduction.md (the
noise truncated per step with the budget delta_r). A relation that holds at e0 = 0 and is
invariant contains every error reachable from 0, hence the minimal robust invariant set
    mRPI(K_r) = D + M D + M^2 D + ...,   M = A + B K_r,
whatever its shape (ellipsoid, box, polytope). Its support in the output direction +-C_q,
    h(c) = sum_j [ c^T M^j centre + sum_g |c^T M^j G_g| ],
is therefore a lower bound on the output radius eps_r of every such R_r with that gain.
This script evaluates it from a problem file (the grid box itself stands for the box of x_r,
smaller than the enlarged box mlsr uses, so the bound stays a lower bound) and minimises it
over K_r by a Nelder-Mead search from a few starts (a local search: the minimum over K_r it
reports is the best found, not a proof over all gains; each value for a given K_r is exact
up to the series' tail, which is dropped: the terms are >= 0 up to the centre's sign and
decay like rho(M)^j).

Usage: reduced_relation_lower_bound.py PROBLEM.toml [delta_r ...]
Needs numpy (python3-numpy). Used in docs/reduction.md for bas4d_reduced.
"""
import sys
import tomllib
from math import erf, sqrt

import numpy as np


def normal_quantile(p):
    lo, hi = -40.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * (1.0 + erf(mid / sqrt(2.0))) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def truncation_radius(delta, k):
    # 1 - (1 - 2 Phi(-z))^k = delta (docs/reduction.md, exact for k independent normals)
    return -normal_quantile((1.0 - (1.0 - delta) ** (1.0 / k)) / 2.0)


def disturbance_zonotope(problem, delta):
    m = problem["model"]
    A = np.array(m["A"], float)
    B = np.array(m["B"], float)
    n = A.shape[0]
    a = np.array(m.get("offset", [0.0] * n), float)
    Bw = np.array(m["Bw"], float) @ np.linalg.cholesky(np.array(m["noise_cov"], float))
    red = problem["reduction"]
    P = np.array(red["projection"], float)
    c = np.array(red.get("offset", [0.0] * n), float)
    Pp = np.linalg.solve(P.T @ P, P.T)
    Ar, Br = Pp @ A @ P, Pp @ B
    Q = -np.linalg.pinv(B) @ (A @ P - P @ Ar)
    proj = np.eye(n) - P @ Pp
    lo = np.array(problem["state_space"]["lower"], float)
    hi = np.array(problem["state_space"]["upper"], float)
    ulo = np.array(problem["inputs"]["lower"], float)
    uhi = np.array(problem["inputs"]["upper"], float)
    Sx = A @ P + B @ Q - P @ Ar
    Su = B - P @ Br
    centre = Sx @ (lo + hi) / 2 + Su @ (ulo + uhi) / 2 + proj @ (a + A @ c - c)
    gens = [Sx[:, [i]] * (hi[i] - lo[i]) / 2 for i in range(len(lo))]
    gens += [Su[:, [i]] * (uhi[i] - ulo[i]) / 2 for i in range(len(ulo))]
    U, s, _ = np.linalg.svd(proj @ Bw, full_matrices=False)
    keep = s > 1e-12 * max(s.max(), 1e-300)
    if keep.any():
        z = truncation_radius(delta, int(keep.sum()))
        gens.append(U[:, keep] * s[keep] * z)
    G = np.hstack(gens)
    C = np.array(m["C"], float)
    return A, B, C, centre, G


def output_radius(A, B, C, centre, G, K, terms=400):
    M = A + B @ K
    if max(abs(np.linalg.eigvals(M))) >= 1.0:
        return float("inf")
    V = np.hstack([C.T, -C.T])
    h = np.zeros(V.shape[1])
    for _ in range(terms):
        h += centre @ V + np.abs(G.T @ V).sum(axis=0)
        V = M.T @ V
    return float(h.max())


def nelder_mead(f, x0, iterations=1500):
    n = len(x0)
    pts = [np.array(x0, float)]
    for i in range(n):
        p = np.array(x0, float)
        p[i] += 0.1 + 0.1 * abs(p[i])
        pts.append(p)
    vals = [f(p) for p in pts]
    for _ in range(iterations):
        order = np.argsort(vals)
        pts, vals = [pts[i] for i in order], [vals[i] for i in order]
        centroid = np.mean(pts[:-1], axis=0)
        xr = centroid + (centroid - pts[-1])
        fr = f(xr)
        if fr < vals[0]:
            xe = centroid + 2.0 * (centroid - pts[-1])
            fe = f(xe)
            pts[-1], vals[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < vals[-2]:
            pts[-1], vals[-1] = xr, fr
        else:
            xc = centroid + 0.5 * (pts[-1] - centroid)
            fc = f(xc)
            if fc < vals[-1]:
                pts[-1], vals[-1] = xc, fc
            else:
                pts = [pts[0] + 0.5 * (p - pts[0]) for p in pts]
                vals = [f(p) for p in pts]
    i = int(np.argmin(vals))
    return pts[i], vals[i]


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    with open(sys.argv[1], "rb") as f:
        problem = tomllib.load(f)
    deltas = [float(x) for x in sys.argv[2:]] or [problem["reduction"].get("truncation", 1e-4)]
    for delta in deltas:
        A, B, C, centre, G = disturbance_zonotope(problem, delta)
        m, n = B.shape[1], A.shape[0]
        f = lambda k: output_radius(A, B, C, centre, G, k.reshape(m, n), terms=150)
        best_k, best = np.zeros(m * n), f(np.zeros(m * n))
        rng = np.random.default_rng(1)
        for start in [np.zeros(m * n)] + [rng.normal(0.0, 0.5, m * n) for _ in range(3)]:
            k, v = nelder_mead(f, start)
            if v < best:
                best_k, best = k, v
        exact = output_radius(A, B, C, centre, G, best_k.reshape(m, n))
        print(f"delta_r = {delta:g}: output radius of any invariant R_r >= "
              f"{output_radius(A, B, C, centre, G, np.zeros((m, n))):.4f} with K_r = 0, "
              f">= {exact:.4f} with the best K_r found {np.round(best_k, 4).tolist()}")


if __name__ == "__main__":
    main()
