"""The minimiser comparison (docs/performance.md §5.4), second lead: Newton with a sparse direct solve (Levenberg-Marquardt
damping, backtracking on H) for the same enthalpy as newton.py. Counts Newton steps
(one factorisation each) and gradient evaluations, and times the factorisations."""
import json, sys, time
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from newton import Enthalpy, PT, FTOL, PTOL, DG


def hessian(E, x):
    _, _, c = E.fun_grad(x)
    on, rhat, g, r, d, delta, lam, V = (c[k] for k in ("on", "rhat", "g", "r", "d", "delta", "lam", "V"))
    M = E.M()
    i, j = E.i[on], E.j[on]
    rh, gg, rr, dd, de = rhat[on], g[on], r[on], d[on], delta[on]
    I3 = np.eye(3)
    K = rh[:, :, None] * rh[:, None, :] - (de / dd)[:, None, None] * (I3 - rh[:, :, None] * rh[:, None, :])
    A = lam**2 * np.einsum("ba,pbc,cd->pad", M, K, M)  # M^T K M
    n = E.n
    rows, cols, vals = [], [], []
    ii = 3 * i[:, None, None] + np.arange(3)[None, :, None]
    jj = 3 * j[:, None, None] + np.arange(3)[None, :, None]
    ci = 3 * i[:, None, None] + np.arange(3)[None, None, :]
    cj = 3 * j[:, None, None] + np.arange(3)[None, None, :]
    for R, C, s in ((ii, ci, 1), (jj, cj, 1), (ii, cj, -1), (jj, ci, -1)):
        rows.append(np.broadcast_to(R, A.shape).ravel()); cols.append(np.broadcast_to(C, A.shape).ravel()); vals.append(s * A.ravel())
    Kr = np.einsum("pab,pb->pa", K, rr)
    he = lam * (Kr + gg) @ M  # lam M^T (K r + g)
    m = 3 * n
    for idx, s in ((i, 1), (j, -1)):
        R = (3 * idx[:, None] + np.arange(3)).ravel()
        rows += [R, np.full(R.size, m)]; cols += [np.full(R.size, m), R]; vals += [s * he.ravel(), s * he.ravel()]
    ee = np.sum(Kr * rr) + np.sum(gg * rr) + 9 * PT * V
    rows.append(np.array([m])); cols.append(np.array([m])); vals.append(np.array([ee]))
    H = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m + 1, m + 1)).tocsc()
    return H


def newton(E, x, mu=1e-6):
    steps = fails = 0
    tfac = 0.0
    h, gr, _ = E.fun_grad(x)
    while True:
        fmax, P = E.physical(x)
        if fmax < FTOL and abs(P - PT) < PTOL * PT:
            return x, steps, tfac, fails
        H = hessian(E, x)
        # scale: the box row/column is of order V; damp relative to each diagonal
        D = sp.diags(np.maximum(H.diagonal(), 1e-3))
        while True:
            t = time.time()
            lu = splu((H + mu * D).tocsc())
            p = -lu.solve(gr)
            tfac += time.time() - t
            steps += 1
            xn = x + p
            hn, grn, _ = E.fun_grad(xn)
            if hn <= h + 4e-16 * abs(h):
                x, h, gr = xn, hn, grn
                mu = max(mu / 3, 1e-12)
                break
            fails += 1
            mu *= 10
        if steps > 20000:
            raise SystemExit("no convergence")


def main():
    ck = json.load(open(sys.argv[1]))
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    st = ck["run"]["state"]
    L0, gamma = st["space"]["l"], st["space"]["strain"]
    pos = np.array(st["pos"]); radius = np.array(st["radius"])
    sy = pos[:, 1] / L0
    s = np.stack([pos[:, 0] / L0 - gamma * sy, sy, pos[:, 2] / L0], axis=1)
    tot_n = tot_e = 0
    for k in range(steps):
        gamma += DG
        E = Enthalpy(s, radius, L0, gamma)
        x = np.concatenate([(s * L0).ravel(), [0.0]])
        t = time.time()
        x, nsteps, tfac, fails = newton(E, x)
        wall = time.time() - t
        fmax, P = E.physical(x)
        q, eps = E.unpack(x)
        s = q / L0; L0 *= np.exp(eps)
        z = 2 * E.fun_grad(x)[2]["on"].sum() / E.n
        tot_n += nsteps; tot_e += E.evals
        print(f"step {k+1}: Newton solves {nsteps} (rejected {fails}), gradient evals {E.evals}, "
              f"factorisation {tfac*1e3/nsteps:.1f} ms each, max|F| {fmax:.1e} P/P_t-1 {P/PT-1:.1e} z {z:.3f} "
              f"phi {np.sum(4/3*np.pi*radius**3)/L0**3:.5f} wall {wall:.1f} s", flush=True)
    print("per step: solves", tot_n / steps, "gradient evals", tot_e / steps)


if __name__ == "__main__":
    main()
