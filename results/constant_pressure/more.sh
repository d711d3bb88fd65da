#!/bin/bash
# #31 item 3's open rows (README, "Shear at constant pressure"), one flow curve after another
# on one thread at nice 5 (beside the background queue), on the build of COMMIT_more: seeds
# 2-8 of the P = 1e-3 curve; the full nine-rate P = 1e-4 curve (the P = 1e-3 rates / sqrt(10),
# the same I; p1e-4/'s three rates rerun among them); N = 2000 and 4000 at P = 1e-3. A finished
# curve is skipped, so a rerun continues. `more.sh sync` copies each finished curve into
# results/constant_pressure/<name>/ (flow_curve.csv, mu_of_i.csv, summary.json and each rate's
# config.toml and summary.json; the time series are left out); scripts/constant_pressure.py
# tables them.
set -euo pipefail
cd "$(dirname "$0")/../.."
W=${CP_WORK:-/work/cp}
B=$W/softshear
C=examples/constant_pressure.toml
RES=results/constant_pressure
CURVES=(seed2 seed3 seed4 seed5 seed6 seed7 seed8 p1e-4_full n2000 n4000)
args() {
  case $1 in
    seed*) echo "--set system.seed=${1#seed}" ;;
    n*) echo "--set system.n=${1#n}" ;;
    p1e-4_full) echo "--set shear.pressure=1e-4 --set flow_curve.rates=[2.024e-3,1.012e-3,5.06e-4,2.53e-4,1.265e-4,6.325e-5,3.162e-5,1.581e-5,7.906e-6]" ;;
  esac
}
if [ "${1:-run}" = sync ]; then
  for name in "${CURVES[@]}"; do
    [ -f "$W/$name/summary.json" ] || continue
    mkdir -p "$RES/$name"
    cp "$W/$name"/{flow_curve.csv,mu_of_i.csv,summary.json} "$RES/$name/"
    for r in "$W/$name"/rate_*; do
      mkdir -p "$RES/$name/$(basename "$r")"
      cp "$r"/{config.toml,summary.json} "$RES/$name/$(basename "$r")/"
    done
  done
  exit
fi
for name in "${CURVES[@]}"; do
  [ -f "$W/$name/summary.json" ] && continue
  # shellcheck disable=SC2046 # args() splits into --set pairs
  nice -n 5 "$B" flow-curve $C $(args "$name") --threads 1 --out "$W/$name"
done
exit
