#!/usr/bin/env bash
# Real-Slurm check of examples/slurm/jamming.sbatch: a shortened jamming-point run split into
# one array element per sample must give the ensemble table of the same run in one process.
# Needs a built target/release/softshear and a running cluster (ci/slurm_localhost.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
exe=$PWD/target/release/softshear
work=$(mktemp -d /tmp/softshear-slurm-jamming.XXXXXX)
trap 'rm -rf "$work"' EXIT
extra="--set system.n=128 --set jamming.samples=3 --set jamming.strain=0.02 --set jamming.average_from=0.01"
# shellcheck disable=SC2086
"$exe" jamming-point examples/jamming.toml --out "$work/local" $extra >/dev/null
SOFTSHEAR=$exe OUT=$work/slurm EXTRA=$extra timeout 600 sbatch --wait --quiet --array=0-2 \
  --chdir="$PWD" --output="$work/%A_%a.out" examples/slurm/jamming.sbatch
test -s "$work/slurm/summary.json"
cmp "$work/local/phi_gamma.csv" "$work/slurm/phi_gamma.csv"
echo "slurm jamming point: 3 samples through sbatch --array; ensemble table identical to one process"
