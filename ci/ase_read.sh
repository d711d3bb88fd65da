#!/usr/bin/env bash
# ASE, the most common Python reader of extended XYZ, must load our trajectories and final
# configurations: frame count, sheared cell, positions, species and the S/L type column.
# Needs a built target/release/softshear and python3 with ase (Debian: python3-ase).
set -euo pipefail
cd "$(dirname "$0")/.."
exe=$PWD/target/release/softshear
work=$(mktemp -d /tmp/softshear-ase.XXXXXX)
trap 'rm -rf "$work"' EXIT
# The python3 on PATH, or Debian's, whichever has ase.
py=python3
"$py" -c "import ase" 2>/dev/null || py=/usr/bin/python3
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
