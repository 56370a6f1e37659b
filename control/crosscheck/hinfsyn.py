#!/usr/bin/env python3
"""Independent H-infinity optimum of the joint's mixed-sensitivity problem, from SLICOT (slycot) on a
generalized plant built here with control.interconnect from the transfer functions alone (no matrices from
rtd-control): w = [r, d], u_p = u + d, y = G u_p, e = r - y, z = [W_e e, W_u u, W_y y], measurement e.

Two figures:
- python-control's hinfsyn as it is (SB10AD, job 3). Its gamma is where SB10AD's gamma reduction stops
  keeping the closed loop *stable*; when its Riccati solutions are ill-conditioned (the paper's W_y) that gamma
  is not achieved, which its own closed loop's norm shows.
- the optimum by bisection on SLICOT's SB10FD (Glover-Doyle central controller at a fixed gamma): gamma is
  achieved when SB10FD returns a controller whose closed loop (formed here) is stable with an H-infinity norm
  (control.norm) at most gamma.

usage: hinfsyn.py a b  we_num/we_den wu_num/wu_den [wy_num/wy_den]   (coefficients comma-separated)
prints: hinfsyn_gamma, hinfsyn_closed_loop_norm, gamma, closed_loop_norm
"""
import sys

import control as ct
import numpy as np
import slycot


def tf(spec, name, inputs, outputs):
    num, den = spec.split("/")
    return ct.tf2ss(ct.tf([float(v) for v in num.split(",")], [float(v) for v in den.split(",")]),
                    name=name, inputs=inputs, outputs=outputs)


def plant(argv):
    a, b = float(argv[1]), float(argv[2])
    g = ct.tf2ss(ct.tf([b], [1.0, a, 0.0]), name="G", inputs="up", outputs="y")
    blocks = [g, tf(argv[3], "We", "e", "ze"), tf(argv[4], "Wu", "u", "zu")]
    outputs = ["ze", "zu"]
    if len(argv) > 5:
        blocks.append(tf(argv[5], "Wy", "y", "zy"))
        outputs.append("zy")
    up = ct.summing_junction(inputs=["u", "d"], output="up", name="sum_up")
    err = ct.summing_junction(inputs=["r", "-y"], output="e", name="sum_e")
    p = ct.interconnect(blocks + [up, err], inplist=["r", "d", "u"], outlist=outputs + ["e"])
    return ct.ss(p.A, p.B, p.C, p.D)


def lower_lft(p, k):
    """Closed loop of p (last input u, last output y; D22 = 0) with k: y -> u."""
    a, b, c, d = p.A, p.B, p.C, p.D
    b1, b2, c1, c2 = b[:, :-1], b[:, -1:], c[:-1], c[-1:]
    d11, d12, d21 = d[:-1, :-1], d[:-1, -1:], d[-1:, :-1]
    assert not d[-1:, -1:].any()
    ak, bk, ck, dk = k.A, k.B, k.C, k.D
    acl = np.block([[a + b2 @ dk @ c2, b2 @ ck], [bk @ c2, ak]])
    bcl = np.vstack([b1 + b2 @ dk @ d21, bk @ d21])
    ccl = np.hstack([c1 + d12 @ dk @ c2, d12 @ ck])
    return ct.ss(acl, bcl, ccl, d11 + d12 @ dk @ d21)


def achieved(p, gamma):
    """The closed loop's norm if SB10FD's controller at gamma is stabilizing and achieves gamma, else None."""
    n, m = p.B.shape
    try:
        ak, bk, ck, dk, _ = slycot.sb10fd(n, m, p.C.shape[0], 1, 1, gamma, p.A, p.B, p.C, p.D)
    except Exception:  # SlycotArithmeticError / ValueError: SLICOT's INFO says gamma is not achievable
        return None
    cl = lower_lft(p, ct.ss(ak, bk, ck, dk))
    if max(np.linalg.eigvals(cl.A).real) >= 0.0:
        return None
    norm = float(ct.norm(cl, p="inf"))
    return norm if norm <= gamma * (1.0 + 1e-6) else None


def bisect(p, rel_tol=1e-6):
    lo, hi = 0.0, 1.0
    while achieved(p, hi) is None:
        lo, hi = hi, hi * 4.0
        if hi > 1e8:
            raise SystemExit("no gamma up to 1e8 is achieved by SLICOT's SB10FD")
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if achieved(p, mid) is None:
            lo = mid
        else:
            hi = mid
    return hi, achieved(p, hi)


def main():
    p = plant(sys.argv)
    _, cl, gam, _ = ct.hinfsyn(p, 1, 1)
    print(f"hinfsyn_gamma {float(gam):.12e}")
    stable = max(np.linalg.eigvals(cl.A).real) < 0.0
    print(f"hinfsyn_closed_loop_norm {float(ct.norm(cl, p='inf')) if stable else float('inf'):.12e}")
    gamma, norm = bisect(p)
    print(f"gamma {gamma:.12e}")
    print(f"closed_loop_norm {norm:.12e}")


if __name__ == "__main__":
    main()
