#!/bin/bash
# #31 item 3's open rows (README, "Shear at constant pressure"): seeds 2 and 3 of the P = 1e-3
# curve, the full nine-rate P = 1e-4 curve (the P = 1e-3 rates / sqrt(10), the same I; its
# three rates of p1e-4/ rerun among them), and N = 4000 at P = 1e-3, one after another on one
# thread at nice 5 (beside the background queue), on the build of ../COMMIT_more.
# Each ends as results/constant_pressure/<name>/ with flow_curve.csv, mu_of_i.csv, summary.json
# and each rate's config.toml and summary.json (the time series are left out).
set -euo pipefail
cd "$(dirname "$0")/../.."
W=${CP_WORK:-/work/cp}
B=$W/softshear
C=examples/constant_pressure.toml
run() {
  local name=$1
  shift
  nice -n 5 "$B" flow-curve $C "$@" --threads 1 --out "$W/$name"
}
run seed2 --set system.seed=2
run seed3 --set system.seed=3
run p1e-4_full --set shear.pressure=1e-4 \
  --set "flow_curve.rates=[2.024e-3, 1.012e-3, 5.06e-4, 2.53e-4, 1.265e-4, 6.325e-5, 3.162e-5, 1.581e-5, 7.906e-6]"
run n4000 --set system.n=4000
