#!/usr/bin/env bash
# Real-Slurm check: the tiny test sweep run through a localhost Slurm cluster must collect
# exactly the tables the local executor gives. Needs a built target/release/softshear.
set -euo pipefail
cd "$(dirname "$0")/.."
exe=$PWD/target/release/softshear
work=$(mktemp -d /tmp/softshear-slurm-sweep.XXXXXX)
trap 'rm -rf "$work"' EXIT
"$exe" sweep plan tests/sweeps/tiny.toml --out "$work/local" >/dev/null
"$exe" sweep plan tests/sweeps/tiny.toml --out "$work/slurm" >/dev/null
"$exe" sweep run "$work/local" --jobs 2 >/dev/null
"$exe" sweep slurm "$work/slurm" --max-array 5 --throttle 2 --time 00:10:00 --exe "$exe" >/dev/null
for s in "$work"/slurm/slurm/array_*.sbatch; do
  timeout 600 sbatch --wait --quiet "$s"
done
"$exe" sweep status "$work/slurm"
"$exe" sweep collect "$work/local" >/dev/null
"$exe" sweep collect "$work/slurm" >/dev/null
for f in ensemble.csv pdf.csv widom.csv; do
  cmp "$work/local/collect/$f" "$work/slurm/collect/$f"
done
n=$(ls "$work"/slurm/tasks | wc -l)
echo "slurm sweep: $n tasks through sbatch --array; collected tables identical to the local run"
