#!/usr/bin/env python3
"""Independent check of `joint-design --json mu`: rebuilds M(jω) from the report's parameters and bounds μ
by an LMI per frequency (cvxpy), then compares with the Rust upper bounds.

Independent of the Rust code in both halves:
- M(jω) is not taken from the report: the loop's signal equations (plant with J, k_t, k_b pulled out as
  x̄(1 + r δ), weights, controller, e = r − θ, u_p = u + d) are written here as one complex linear system
  per frequency and solved with numpy for each input; no state space, no LFT formula.
- The upper bound is the LMI form: the least β with a diagonal X = diag(x_k I) > 0 such that
  Mᴴ X_L M ≼ β² X_R (X_L on the blocks' outputs, X_R on their inputs), found by bisection on β (to 1e-4),
  each step a semidefinite program (min t with Σ x_k(M_kᴴM_k − β²E_k) ≼ tI, Σx = 1; β is feasible iff
  t < 0), the Hermitian matrices as their real 2n×2n embeddings, solved by Clarabel. M is first balanced
  by a diagonal D0 that scipy finds for the Frobenius norm (it does not change the optimum).
  This equals min over D of σ̄(D M D⁻¹) (D² = X), the figure the Rust code finds by Osborne and descent.

Usage: check_mu.py REPORT.json [--tol 0.05]. Prints per frequency the two figures and exits 1 if any
differs by more than tol (relative), 0 otherwise. Needs numpy and cvxpy (`pip install cvxpy numpy`).
"""
import argparse
import json
import sys

import warnings

import numpy as np

warnings.filterwarnings("ignore", message="Solution may be inaccurate")

try:
    import cvxpy as cp
except ImportError:  # the caller (tests/cli.rs) decides whether a missing package skips or fails
    sys.stderr.write("check_mu.py: cvxpy is not installed (pip install cvxpy)\n")
    sys.exit(3)


def polyval(coeffs, s):
    return np.polyval(np.asarray(coeffs, dtype=float), s)


def tf(p, s):
    return polyval(p["numerator"], s) / polyval(p["denominator"], s)


def closed_loop(params, w):
    """M(jω): rows [z_J, z_kt, z_kb, W_e e, W_u u, W_y θ], columns [w_J, w_kt, w_kb, r, d]."""
    s = 1j * w
    j = params["joint"]
    J0, kt0, kb0 = j["inertia_kgm2"], j["torque_constant_nm_per_a"], j["viscous_damping_nms_per_rad"]
    gear, kd = j["gear_ratio"], j["oil_damping_nms_per_rad"]
    rj, rt, rb = params["uncertainty_rel"]
    K = tf(params["controller"], s)
    We, Wu, Wy = (tf(params[k], s) for k in ("weight_error", "weight_control", "weight_output"))
    # Unknowns x = [θ, v, τ, u, up, e]; inputs [wJ, wt, wb, r, d].
    n = 6
    TH, V, TAU, U, UP, E = range(n)
    A = np.zeros((n, n), complex)
    B = np.zeros((n, 5), complex)
    # s² θ = v
    A[0, TH], A[0, V] = s * s, -1
    # v = τ/(J0 I) − rJ wJ
    A[1, V], A[1, TAU] = 1, -1 / (J0 * gear)
    B[1, 0] = -rj
    # τ = kt0 (up + rt wt) − kb0 I (sθ + rb wb) − Kd sθ
    A[2, TAU], A[2, UP], A[2, TH] = 1, -kt0, kb0 * gear * s + kd * s
    B[2, 1], B[2, 2] = kt0 * rt, -kb0 * gear * rb
    # e = r − θ, u = K e, up = u + d
    A[3, E], A[3, TH] = 1, 1
    B[3, 3] = 1
    A[4, U], A[4, E] = 1, -K
    A[5, UP], A[5, U] = 1, -1
    B[5, 4] = 1
    X = np.linalg.solve(A, B)
    th, v, u, up, e = X[TH], X[V], X[U], X[UP], X[E]
    return np.array([v, up, s * th, We * e, Wu * u, Wy * th])


def herm_embed(H):
    return np.block([[H.real, -H.imag], [H.imag, H.real]])


def prescale(M, blocks):
    """A diagonal D0 = diag(d_k) from minimizing ‖D0 M D0⁻¹‖_F (scipy), so that the LMI's x stay near 1.

    Any fixed D0 leaves the optimum unchanged (the LMI searches all D); it only conditions the problem."""
    from scipy.optimize import minimize

    rows = np.concatenate([[k] * no for k, (no, _) in enumerate(blocks)])
    cols = np.concatenate([[k] * ni for k, (_, ni) in enumerate(blocks)])
    A = np.abs(M) ** 2

    def f(y):
        x = np.append(y, 0.0)
        return np.log(np.sum(A * np.exp(2 * (x[rows][:, None] - x[cols][None, :]))))

    y = minimize(f, np.zeros(len(blocks) - 1), method="BFGS").x if len(blocks) > 1 else np.zeros(0)
    x = np.append(y, 0.0)
    return np.exp(x[rows])[:, None] * M * np.exp(-x[cols])[None, :]


class Lmi:
    """The feasibility LMI for one block structure and matrix size, compiled once (cvxpy parameters)."""

    def __init__(self, shape, blocks):
        rows, cols = shape
        self.blocks = blocks
        self.k = len(blocks)
        size = 2 * cols
        self.EL = [cp.Parameter((size, size), symmetric=True) for _ in blocks]
        self.ER = []
        c0 = 0
        for (_, ni) in blocks:
            er = np.zeros(cols)
            er[c0:c0 + ni] = 1
            self.ER.append(herm_embed(np.diag(er).astype(complex)))
            c0 += ni
        self.x = cp.Variable(self.k, nonneg=True)
        self.b2 = cp.Parameter(nonneg=True)
        self.t = cp.Variable()
        lhs = sum(self.x[k] * self.EL[k] - (self.b2 * self.x[k]) * self.ER[k] for k in range(self.k))
        # For fixed β: min t with Σ x_k (M_kᴴM_k − β² E_k) ≼ t I, Σ x = 1: β is feasible iff t < 0.
        self.prob = cp.Problem(cp.Minimize(self.t), [lhs << self.t * np.eye(size), cp.sum(self.x) == 1])

    def upper(self, M):
        M = prescale(M, self.blocks)
        rows, _ = M.shape
        r0 = 0
        for k, (no, _) in enumerate(self.blocks):
            el = np.zeros(rows)
            el[r0:r0 + no] = 1
            H = herm_embed(M.conj().T @ np.diag(el) @ M)
            self.EL[k].value = (H + H.T) / 2
            r0 += no
        hi = np.linalg.norm(M, 2) * 1.0001 + 1e-300
        lo = 0.0
        best = hi
        while hi - lo > 1e-4 * hi:
            mid = 0.5 * (lo + hi)
            self.b2.value = mid * mid
            try:
                self.prob.solve(solver=cp.CLARABEL)
            except cp.error.SolverError:
                self.prob.solve(solver=cp.SCS, eps=1e-10, max_iters=200000)
            if self.prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
                raise RuntimeError(f"LMI solve failed: {self.prob.status}")
            if self.t.value < 0:
                hi = mid
                # Certify: σ̄(D M D⁻¹) at the LMI's own D = diag(sqrt(x)) is an upper bound whatever the
                # solver's accuracy; the least one seen is the figure compared.
                best = min(best, self.certified(M, np.maximum(self.x.value, 1e-300)))
            else:
                lo = mid
        return best

    def certified(self, M, x):
        rows = np.concatenate([[k] * no for k, (no, _) in enumerate(self.blocks)])
        cols = np.concatenate([[k] * ni for k, (_, ni) in enumerate(self.blocks)])
        d = np.sqrt(x)
        return np.linalg.norm(d[rows][:, None] * M / d[cols][None, :], 2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("report")
    ap.add_argument("--tol", type=float, default=0.05)
    args = ap.parse_args()
    rep = json.load(open(args.report))
    params = rep["params"]
    rs_lmi = Lmi((3, 3), [(1, 1)] * 3)
    rp_lmi = Lmi((6, 5), [(1, 1)] * 3 + [(3, 2)])
    worst = 0.0
    bad = 0
    peak = {"rs": (0.0, 0.0), "rp": (0.0, 0.0)}
    print(f"{'omega':>10} {'RS rust':>10} {'RS lmi':>10} {'RP rust':>10} {'RP lmi':>10}")
    for pt in rep["points"]:
        w = pt["omega_rad_s"]
        M = closed_loop(params, w)
        rs = rs_lmi.upper(M[:3, :3])
        rp = rp_lmi.upper(M)
        for key, ours, lmi in (("rs", pt["rs_upper"], rs), ("rp", pt["rp_upper"], rp)):
            rel = abs(ours - lmi) / max(lmi, 1e-12)
            worst = max(worst, rel)
            if rel > args.tol:
                bad += 1
            if lmi > peak[key][0]:
                peak[key] = (lmi, w)
        print(f"{w:10.4g} {pt['rs_upper']:10.5g} {rs:10.5g} {pt['rp_upper']:10.5g} {rp:10.5g}")
    print(f"LMI peaks: RS {peak['rs'][0]:.5g} at {peak['rs'][1]:.4g} rad/s, RP {peak['rp'][0]:.5g} at {peak['rp'][1]:.4g} rad/s")
    print(f"Rust peaks: RS {rep['peaks']['rs_upper'][0]:.5g}, RP {rep['peaks']['rp_upper'][0]:.5g}")
    print(f"worst relative difference {worst:.3g} over {2 * len(rep['points'])} bounds; {bad} beyond {args.tol}")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
