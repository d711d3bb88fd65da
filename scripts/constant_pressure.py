#!/usr/bin/env python3
"""mu(I) and phi(I) over seeds and N (README, "Shear at constant pressure"; #31 item 3).

Reads flow-curve directories under results/constant_pressure (the seed-1 curve is the
directory itself; `seedK/`, `nN/` and `p1e-4_full/` are results/constant_pressure/more.sh's):
each `summary.json` (its `rheology`: the fits mu = mu_0 + a I^alpha and phi = phi_c - b I^beta,
the latter stored as the fit of 1 - phi, so phi_c is `rheology.phi_c`)
and `mu_of_i.csv` (mu and phi per rate, with standard errors over the window). Prints
Markdown tables:
- per curve: N, seed, P, mu_0, alpha, phi_c, beta with the fits' errors;
- the seeds at P = 1e-3, N = 1000: mu_0 and phi_c as mean ± standard error over seeds, and mu
  and phi per I as mean ± standard error over seeds.

usage: scripts/constant_pressure.py [DIR]
"""
import csv
import json
import os
import sys

from ensemble_stats import mean_se

here = os.path.dirname(os.path.abspath(__file__))
root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "results", "constant_pressure")


def curve(d):
    """The fits and the per-rate rows of the flow curve in d, or None if it is not finished."""
    s = os.path.join(d, "summary.json")
    if not os.path.exists(os.path.join(d, "mu_of_i.csv")) or not os.path.exists(s):
        return None  # a rate's own directory, or a curve not finished
    summary = json.load(open(s))
    cfg = summary["config"]
    rows = list(csv.DictReader(open(os.path.join(d, "mu_of_i.csv"))))
    return {
        "n": cfg["system"]["n"],
        "seed": cfg["system"]["seed"],
        "p": cfg["shear"]["pressure"],
        "rheology": summary["rheology"],
        "rows": [{k: float(v) for k, v in r.items()} for r in rows],
    }


names = ["."] + sorted(n for n in os.listdir(root) if os.path.isdir(os.path.join(root, n)))
curves = {n: c for n in names if (c := curve(os.path.join(root, n)))}

print("| curve | N | seed | P | μ_0 | α | φ_c | β |")
print("|---|---|---|---|---|---|---|---|")
for name, c in curves.items():
    m, f = c["rheology"]["mu_fit"], c["rheology"]["phi_fit"]
    if m is None or f is None:
        print(f"| {name} | {c['n']} | {c['seed']} | {c['p']:g} | {len(c['rows'])} rates: no fit | | | |")
        continue
    print(f"| {'(this directory)' if name == '.' else name} | {c['n']} | {c['seed']} | {c['p']:g} "
          f"| {m['sigma_y']:.4f} ± {m['sigma_y_err']:.4f} | {m['n']:.2f} ± {m['n_err']:.2f} "
          f"| {c['rheology']['phi_c']:.4f} ± {f['sigma_y_err']:.4f} | {f['n']:.2f} ± {f['n_err']:.2f} |")

seeds = [c for c in curves.values() if c["n"] == 1000 and c["p"] == 1e-3]
if len(seeds) > 1:
    mu0 = mean_se([c["rheology"]["mu_fit"]["sigma_y"] for c in seeds])
    phic = mean_se([c["rheology"]["phi_c"] for c in seeds])
    alpha = mean_se([c["rheology"]["mu_fit"]["n"] for c in seeds])
    print(f"\n{len(seeds)} seeds at N = 1000, P = 1e-3: μ_0 = {mu0[0]:.4f} ± {mu0[1]:.4f}, "
          f"α = {alpha[0]:.2f} ± {alpha[1]:.2f}, φ_c = {phic[0]:.4f} ± {phic[1]:.4f} "
          "(mean ± standard error over seeds)\n")
    print("| γ̇ | I | μ | φ |")
    print("|---|---|---|---|")
    for k, r in enumerate(seeds[0]["rows"]):
        mu = mean_se([c["rows"][k]["mu"] for c in seeds])
        phi = mean_se([c["rows"][k]["phi"] for c in seeds])
        i = mean_se([c["rows"][k]["inertial_number"] for c in seeds])
        print(f"| {r['rate']:g} | {i[0]:.3g} | {mu[0]:.4f} ± {mu[1]:.4f} | {phi[0]:.5f} ± {phi[1]:.5f} |")
