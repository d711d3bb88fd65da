#!/usr/bin/env bash
# The Python readers of the field must load what we write: ASE our extended XYZ (frame count,
# sheared cell, positions, species and the S/L type column), and the `gsd` package our GSD
# trajectories (HOOMD schema: box tilt, types, positions against final.xyz, logged sigma_i).
# Needs a built target/release/softshear and python3 with ase and gsd (Debian: python3-ase,
# python3-gsd).
set -euo pipefail
cd "$(dirname "$0")/.."
exe=$PWD/target/release/softshear
work=$(mktemp -d /tmp/softshear-ase.XXXXXX)
trap 'rm -rf "$work"' EXIT
# The python3 on PATH, or Debian's, whichever has both.
py=python3
"$py" -c "import ase, gsd.hoomd" 2>/dev/null || py=/usr/bin/python3
"$exe" run tests/good/minimal.toml --out "$work/run" --set output.trajectory_every=0.05 >/dev/null
"$py" - "$work/run" <<'PY'
import sys, ase.io, numpy as np
d = sys.argv[1]
frames = ase.io.read(f"{d}/trajectory.xyz", index=":")
assert len(frames) == 5, len(frames)  # strain 0, 0.05, ..., 0.2
last = frames[-1]
final = ase.io.read(f"{d}/final.xyz")
assert len(final) == 100 and set(final.get_chemical_symbols()) == {"H", "He"}
assert list(final.arrays["type"][:2]) == ["S", "L"], final.arrays["type"][:2]
assert np.allclose(final.arrays["radius"][:2], [0.5, 0.7])
# The Lees-Edwards cell: a = (L,0,0), b = (offset,L,0), c = (0,0,L).
cell = final.get_cell()
L = cell[0][0]
assert abs(cell[1][1] - L) < 1e-12 and abs(cell[2][2] - L) < 1e-12 and 0 <= cell[1][0] < L
assert abs(last.info["strain"] - 0.2) < 1e-9, last.info
assert np.allclose(last.get_positions(), final.get_positions())
print(f"ase {ase.__version__}: {len(frames)} frames and final.xyz read (N = {len(final)}, L = {L:.4f})")
PY
"$exe" run tests/good/minimal.toml --out "$work/gsd" --set output.trajectory_every=0.05 \
  --set output.trajectory_format=gsd >/dev/null
"$py" - "$work/gsd" <<'PY'
import sys, gsd, gsd.hoomd, ase.io, numpy as np
d = sys.argv[1]
t = gsd.hoomd.open(f"{d}/trajectory.gsd", "rb")
assert len(t) == 5, len(t)
f = t[-1]
final = ase.io.read(f"{d}/final.xyz")
L = final.get_cell()[0][0]
Lx, Ly, Lz, xy, xz, yz = f.configuration.box
assert abs(Lx - L) < 1e-5 and xz == 0 and yz == 0
assert abs(xy * L - final.get_cell()[1][0]) < 1e-5, (xy, final.get_cell()[1])
assert f.configuration.step == 200 and f.particles.N == 100
assert list(f.particles.types) == ["S", "L"] and list(f.particles.typeid[:2]) == [0, 1]
assert np.allclose(f.particles.diameter[:2], [1.0, 1.4])
# Positions: the final ones up to a vector of the sheared lattice.
d = f.particles.position.astype(float) + L / 2 - final.get_positions()
ny = np.round(d[:, 1] / L)
d[:, 0] -= ny * xy * L
d[:, 1] -= ny * L
d[:, 0] -= np.round(d[:, 0] / L) * L
d[:, 2] -= np.round(d[:, 2] / L) * L
assert np.abs(d).max() < 1e-4, np.abs(d).max()
assert abs(f.log["softshear/strain"][0] - 0.2) < 1e-9 and len(f.log["particles/sigma_i"]) == 100
print(f"gsd {gsd.__version__}: {len(t)} frames of trajectory.gsd read, box tilt {xy:.4f}")
PY
# Disks (docs/model.md §16): ASE sees a cell periodic in x and y only, the gsd package a 2D
# HOOMD frame (dimensions 2, Lz = 0), both with every z coordinate 0.
"$exe" run tests/good/minimal.toml --out "$work/2d" --set system.dimension=2 --set system.phi=0.85 \
  --set output.trajectory_every=0.1 --set output.trajectory_format=gsd >/dev/null
"$py" - "$work/2d" <<'PY'
import sys, gsd.hoomd, ase.io, numpy as np
d = sys.argv[1]
final = ase.io.read(f"{d}/final.xyz")
assert list(final.pbc) == [True, True, False], final.pbc
assert len(final) == 100 and np.all(final.get_positions()[:, 2] == 0)
L = final.get_cell()[0][0]
f = gsd.hoomd.open(f"{d}/trajectory.gsd", "rb")[-1]
assert f.configuration.dimensions == 2, f.configuration.dimensions
Lx, Ly, Lz, xy, xz, yz = f.configuration.box
assert Lz == 0 and abs(Lx - L) < 1e-5 and abs(Ly - L) < 1e-5
assert np.all(f.particles.position[:, 2] == 0)
# Area fraction 0.85 from the box and the diameters.
phi = np.sum(np.pi / 4 * f.particles.diameter.astype(float) ** 2) / (Lx * Ly)
assert abs(phi - 0.85) < 1e-5, phi
print(f"2D: ase pbc {list(final.pbc)}, gsd dimensions {f.configuration.dimensions}, phi {phi:.4f}")
PY
