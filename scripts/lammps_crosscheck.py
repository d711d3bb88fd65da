#!/usr/bin/env python3
"""Cross-check softshear against LAMMPS on the same model (physics.md §14).

For each phi, runs `seeds` independent samples in both codes (N, rate, dt = 0.1 t0, strain,
window as given) and compares the ensemble means of sigma_el + sigma_dis (LAMMPS's pair
virial) and z, with standard errors over samples. Needs `lmp` on PATH and a release build.

usage: scripts/lammps_crosscheck.py [--phi 0.60,0.66] [--seeds 4] [--n 1000] [--rate 1e-3]
                                    [--strain 3] [--lo 1] [--friction MU]
                                    [--law hooke|hertz] [--cor E] [--dimension 2|3]
                                    [--dynamics paper|sllod]
                                    [--out target/crosscheck]

With --friction MU > 0 both codes shear frictional spheres (softshear `contact.friction`, its
default k_t = 2/7 k and eta_t = eta/2; LAMMPS `tangential linear_history` with the same
values and `fix nve/sphere`), from frictionless FIRE-relaxed starts.

With --law hertz both codes shear Hertzian spheres (docs/model.md §2.4): LAMMPS `hertz` with
one k_ij per type pair and `damping tsuji` at restitution --cor; softshear `contact.law =
"hertz"` with the restitution a LAMMPS head-on collision (bench/in.collision.lmp) measures for
that --cor, so both run the same Tsuji dashpot whatever LAMMPS's fit of its coefficient.

With --dimension 2 both codes shear disks (docs/model.md §16): softshear `system.dimension = 2`,
LAMMPS `dimension 2` with `fix enforce2d`; phi is then the area fraction, and both stresses
are per area. Hooke; with --friction both spin about z with I = 1/2 m R^2 (LAMMPS `fix
nve/sphere disc`).
"""
import argparse, json, math, os, subprocess, sys

from ensemble_stats import mean_se

ap = argparse.ArgumentParser()
ap.add_argument("--phi", default="0.60,0.66")
ap.add_argument("--seeds", type=int, default=4)
ap.add_argument("--n", type=int, default=1000)
ap.add_argument("--rate", type=float, default=1e-3)
ap.add_argument("--strain", type=float, default=3.0)
ap.add_argument("--lo", type=float, default=1.0)
ap.add_argument("--dt", type=float, default=0.1)
ap.add_argument("--friction", type=float, default=0.0)
ap.add_argument("--law", default="hooke", choices=["hooke", "hertz"])
ap.add_argument("--cor", type=float, default=0.0)
ap.add_argument("--dimension", type=int, default=3, choices=[2, 3])
# softshear's equation of motion (docs/model.md §3.2): the paper's peculiar-velocity form or
# SLLOD, which is what LAMMPS's `fix deform remap v` integrates.
ap.add_argument("--dynamics", default="paper", choices=["paper", "sllod"])
ap.add_argument("--out", default="target/crosscheck")
a = ap.parse_args()
if a.dimension == 2 and a.law != "hooke":
    sys.exit("--dimension 2: Hooke disks only (with or without friction)")
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
exe = os.path.join(root, "target", "release", "softshear")
lmp_in = os.path.join(root, "bench", "in.shear.lmp")
os.makedirs(a.out, exist_ok=True)
nsteps = round(a.strain / (a.rate * a.dt))


def lammps_restitution():
    """The restitution of LAMMPS's law: a head-on collision at v0 = 1e-2."""
    log = os.path.join(os.path.abspath(a.out), "collision.log")
    subprocess.run(["lmp", "-in", os.path.join(root, "bench", "in.collision.lmp"), "-screen",
                    "none", "-log", log, "-var", "law", a.law, "-var", "cor", str(a.cor)],
                   check=True)
    line = [l for l in open(log) if l.startswith("RESTITUTION")][0]
    return float(line.split("=")[1])


law_set = []
if a.law == "hertz":
    restitution = lammps_restitution()
    law_set = ["--set", "contact.law=hertz", "--set", f"contact.restitution={restitution}"]
    print(f"LAMMPS hertz/tsuji cor = {a.cor}: measured restitution {restitution:.6f}", flush=True)


def lammps(phi, seed):
    tag = os.path.join(os.path.abspath(a.out), f"lmp_{phi}_{seed}")
    subprocess.run(["lmp", "-in", lmp_in, "-screen", "none", "-log", tag + ".log",
                    "-var", "N", str(a.n), "-var", "phi", str(phi), "-var", "rate", str(a.rate),
                    "-var", "nsteps", str(nsteps), "-var", "dtfac", str(a.dt),
                    "-var", "seed", str(1000 + seed), "-var", "tag", tag,
                    "-var", "mu", str(a.friction), "-var", "law", a.law, "-var", "cor", str(a.cor),
                    "-var", "dim", str(a.dimension)],
                   check=True)
    sig, z = [], []
    for line in open(tag + ".stress.dat"):
        if line.startswith("#"):
            continue
        f = line.split()
        gamma = int(f[0]) * a.rate * a.dt
        if a.lo < gamma <= a.strain:
            sig.append(-float(f[2]))
    for line in open(tag + ".z.dat"):
        if line.startswith("#"):
            continue
        f = line.split()
        gamma = int(f[0]) * a.rate * a.dt
        if a.lo < gamma <= a.strain:
            z.append(float(f[1]))
    return sum(sig) / len(sig), sum(z) / len(z)


def softshear(phi, seed):
    d = os.path.join(a.out, f"ss_{phi}_{seed}")
    subprocess.run([exe, "run", os.path.join(root, "examples", "quick.toml"), "--out", d,
                    "--set", f"system.n={a.n}", "--set", f"system.phi={phi}",
                    "--set", f"system.seed={seed}", "--set", f"shear.rate={a.rate}",
                    "--set", f"shear.strain={a.strain}", "--set", f"shear.window=[{a.lo},{a.strain}]",
                    "--set", f"shear.max_strain_step={a.rate * a.dt}", "--set", f"shear.max_dt={a.dt}",
                    "--set", f"contact.friction={a.friction}",
                    "--set", f"system.dimension={a.dimension}",
                    "--set", f"shear.dynamics=\"{a.dynamics}\"",
                    "--threads", "1"] + law_set, check=True, stdout=subprocess.DEVNULL)
    s = json.load(open(os.path.join(d, "summary.json")))["steady_state"]
    return s["sigma_el"]["mean"] + s["sigma_dis"]["mean"], s["z"]["mean"]


rows = []
for phi in [float(p) for p in a.phi.split(",")]:
    L = [lammps(phi, s) for s in range(a.seeds)]
    S = [softshear(phi, s) for s in range(a.seeds)]
    ls, lz = mean_se([x[0] for x in L]), mean_se([x[1] for x in L])
    ss, sz = mean_se([x[0] for x in S]), mean_se([x[1] for x in S])
    def agree(p, q):
        d = abs(p[0] - q[0]); e = math.hypot(p[1], q[1])
        return d, e, d <= 2 * e
    r = {"phi": phi, "lammps_sigma": ls, "softshear_sigma": ss, "lammps_z": lz, "softshear_z": sz,
         "sigma_agree_2se": agree(ls, ss)[2], "z_agree_2se": agree(lz, sz)[2]}
    rows.append(r)
    print(f"phi={phi}: sigma_el+dis LAMMPS {ls[0]:.4e} ± {ls[1]:.1e} | softshear {ss[0]:.4e} ± {ss[1]:.1e}"
          f" | z LAMMPS {lz[0]:.4f} ± {lz[1]:.4f} | softshear {sz[0]:.4f} ± {sz[1]:.4f}"
          f" | agree within 2 se: sigma {r['sigma_agree_2se']}, z {r['z_agree_2se']}", flush=True)
json.dump({"args": vars(a), "rows": rows,
           "restitution": restitution if a.law == "hertz" else None}, open(os.path.join(a.out, "crosscheck.json"), "w"), indent=1)
