"""L-BFGS-B chained over AQS steps from the checkpoint (see lbfgs.py)."""
import json, sys, numpy as np
from scipy.optimize import minimize
from newton import Enthalpy, DG, PT, FTOL, PTOL
ck = json.load(open(sys.argv[1])); st = ck["run"]["state"]
L0, gamma = st["space"]["l"], st["space"]["strain"]
pos = np.array(st["pos"]); radius = np.array(st["radius"])
sy = pos[:, 1] / L0
s = np.stack([pos[:, 0] / L0 - gamma * sy, sy, pos[:, 2] / L0], axis=1)
m = int(sys.argv[2]); steps = int(sys.argv[3])
tot = 0
for k in range(steps):
    gamma += DG
    E = Enthalpy(s, radius, L0, gamma)
    c = 0.3 * L0**3
    x0 = np.concatenate([(s * L0).ravel(), [0.0]])
    sc = np.ones_like(x0); sc[-1] = 1 / c
    def fg(y):
        h, g, _ = E.fun_grad(y * sc)
        return h, g * sc
    res = minimize(fg, x0 / sc, jac=True, method="L-BFGS-B", options=dict(maxcor=m, gtol=FTOL / 3, ftol=0, maxiter=10**6, maxfun=10**6))
    x = res.x * sc
    f, P = E.physical(x)
    q, eps = E.unpack(x); s = q / L0; L0 *= np.exp(eps)
    # pairs fixed during a step: check no particle moved by more than half the skin
    tot += E.evals
    print(f"step {k+1}: {E.evals} evaluations, max|F| {f:.1e}, P/P_t-1 {P/PT-1:.1e}, z {2*E.fun_grad(x)[2]['on'].sum()/E.n:.3f}, phi {np.sum(4/3*np.pi*radius**3)/L0**3:.5f}, max move {np.abs(q - x0[:-1].reshape(-1,3)).max():.3f}", flush=True)
print(f"m={m}: per step {tot/steps:.0f}")
