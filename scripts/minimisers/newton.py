"""The minimiser comparison (docs/performance.md §5.4): would a second-order minimiser pay in the jamming protocol?

Prototype of a truncated-Newton (trust-region Krylov) minimisation of the enthalpy
H = U + P_t V over (positions, ln L), the same objective as softshear's pressure-controlled
FIRE, from a relaxed state of the jamming protocol (a checkpoint), one AQS step at a time.
Counts gradient evaluations and Hessian-vector products (each costs about one force
evaluation: one pass over the pairs) against FIRE's iterations for the same steps.
"""
import json, sys, time  # noqa: E401
import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

PT, FTOL, PTOL, DG = 1e-5, 1e-9, 1e-3, 1e-3


class Enthalpy:
    def __init__(self, s, radius, L0, gamma):
        self.n = len(radius)
        self.radius = radius
        self.L0, self.gamma = L0, gamma
        self.set_pairs(s, 0.0)
        self.evals = 0
        self.hvs = 0
        self._cache = None

    def M(self):
        return np.array([[1.0, self.gamma, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])

    def set_pairs(self, s, eps):
        # candidate pairs within contact + skin, in real space, via the sheared minimum image
        L = self.L0 * np.exp(eps)
        n = self.n
        cut = 2 * self.radius.max() + 0.3
        # brute force over all pairs (N = 256 or 1000: fine for a prototype)
        i, j = np.triu_indices(n, 1)
        ds = s[i] - s[j]
        ds -= np.round(ds)
        r = L * ds @ self.M().T
        d = np.linalg.norm(r, axis=1)
        keep = d < self.radius[i] + self.radius[j] + 0.3
        self.i, self.j = i[keep], j[keep]
        self.R = self.radius[self.i] + self.radius[self.j]
        self.s_build = s.copy()

    def unpack(self, x):
        q = x[:-1].reshape(-1, 3)
        return q, x[-1]

    def geometry(self, x):
        q, eps = self.unpack(x)
        lam = np.exp(eps)
        dq = (q[self.i] - q[self.j]) / self.L0
        dq -= np.round(dq)
        dq *= self.L0
        r = lam * dq @ self.M().T
        d = np.linalg.norm(r, axis=1)
        return q, eps, lam, r, d

    def fun_grad(self, x):
        key = x.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        self.evals += 1
        q, eps, lam, r, d = self.geometry(x)
        delta = self.R - d
        on = delta > 0
        U = 0.5 * np.sum(delta[on] ** 2)
        rhat = r / d[:, None]
        g = np.where(on[:, None], -delta[:, None] * rhat, 0.0)  # dU/dr_ij
        gq_pair = lam * g @ self.M()  # lam M^T g  (row vectors)
        G = np.zeros((self.n, 3))
        np.add.at(G, self.i, gq_pair)
        np.add.at(G, self.j, -gq_pair)
        V = (self.L0 * lam) ** 3
        ge = np.sum(g * r) + 3 * PT * V
        H = U + PT * V
        grad = np.concatenate([G.ravel(), [ge]])
        out = (H, grad, dict(on=on, rhat=rhat, g=g, r=r, d=d, delta=delta, lam=lam, V=V))
        self._cache = (key, out)
        return out

    def fun(self, x):
        return self.fun_grad(x)[0]

    def jac(self, x):
        return self.fun_grad(x)[1]

    def hessp(self, x, v):
        self.hvs += 1
        _, _, c = self.fun_grad(x)
        self.evals -= 0
        on, rhat, g, r, d, delta, lam, V = (c[k] for k in ("on", "rhat", "g", "r", "d", "delta", "lam", "V"))
        vq, ve = self.unpack(v)
        M = self.M()
        dr = lam * (vq[self.i] - vq[self.j]) @ M.T + r * ve
        # K dr with K = rr^T - (delta/d)(I - rr^T) on contacts
        rdr = np.sum(rhat * dr, axis=1)
        Kdr = rhat * rdr[:, None] - (delta / d)[:, None] * (dr - rhat * rdr[:, None])
        Kdr[~on] = 0.0
        dgq = lam * ve * g @ M + lam * Kdr @ M
        G = np.zeros((self.n, 3))
        np.add.at(G, self.i, dgq)
        np.add.at(G, self.j, -dgq)
        he = np.sum(Kdr * r) + np.sum(g * dr) + 9 * PT * V * ve
        return np.concatenate([G.ravel(), [he]])

    def physical(self, x):
        """max |F_i| (real space) and P."""
        _, _, c = self.fun_grad(x)
        f = np.zeros((self.n, 3))
        np.add.at(f, self.i, -c["g"])
        np.add.at(f, self.j, c["g"])
        P = -np.sum(c["g"] * c["r"]) / (3 * c["V"])
        return np.abs(np.linalg.norm(f, axis=1)).max(), P


def relax(E, x, method, gtol):
    t = time.time()
    res = minimize(E.fun, x, jac=E.jac, hessp=E.hessp, method=method,
                   options=dict(gtol=gtol, maxiter=20000) if method != "Newton-CG" else dict(xtol=1e-14, maxiter=20000))
    return res, time.time() - t


def main():
    ck = json.load(open(sys.argv[1]))
    method = sys.argv[2] if len(sys.argv) > 2 else "trust-krylov"
    steps = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    st = ck["run"]["state"]
    L0, gamma = st["space"]["l"], st["space"]["strain"]
    pos = np.array(st["pos"])
    radius = np.array(st["radius"])
    sy = pos[:, 1] / L0
    s = np.stack([pos[:, 0] / L0 - gamma * sy, sy, pos[:, 2] / L0], axis=1)
    total = 0
    for k in range(steps):
        gamma += DG
        E = Enthalpy(s, radius, L0, gamma)
        x = np.concatenate([(s * L0).ravel(), [0.0]])
        f0, p0 = E.physical(x)
        gtol = 1e-11
        for attempt in range(6):
            res, wall = relax(E, x, method, gtol)
            fmax, P = E.physical(res.x)
            if fmax < FTOL and abs(P - PT) < PTOL * PT:
                break
            x = res.x
            gtol /= 10
        cost = E.evals + E.hvs
        total += cost
        q, eps = E.unpack(res.x)
        s = q / L0
        L0 = L0 * np.exp(eps)
        on = E.fun_grad(res.x)[2]["on"]
        z = 2 * on.sum() / E.n
        print(f"step {k+1}: start max|F| {f0:.2e} P {p0:.3e}; evals {E.evals} Hv {E.hvs} "
              f"(= {cost} force-evaluation equivalents) max|F| {fmax:.2e} P/P_t-1 {P/PT-1:.1e} "
              f"z {z:.3f} phi {np.sum(4/3*np.pi*radius**3)/L0**3:.5f} {wall:.1f} s", flush=True)
    print("total", total, "per step", total / steps)


if __name__ == "__main__":
    main()
