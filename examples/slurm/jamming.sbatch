#!/bin/bash
# The jamming point on a Slurm cluster: one array element per sample, all writing into one
# --out on a shared filesystem. Each element computes its own sample on one core (about
# 45 CPU-minutes at N = 1000); the element that completes the last sample writes
# phi_gamma.csv and summary.json. An element stopped by its time limit or by preemption
# checkpoints its sample (exit 75) and is requeued; it resumes with the same bits.
#
# Submit from the repository root, one element per sample (jamming.samples = 60 in the config):
#   sbatch --array=0-59 examples/slurm/jamming.sbatch
# Settings by environment (exported to the job): SOFTSHEAR (the binary, default softshear on
# PATH), CONFIG (default examples/jamming.toml), OUT (default runs/jamming), EXTRA (more
# arguments, e.g. "--set system.n=2000 --set jamming.samples=20").
# A run whose elements all finished but one that died with its node leaves that sample's
# lock (OUT/samples/NNN.lock, naming host and pid): delete it and resubmit that element.
#SBATCH --job-name=softshear-jamming
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=04:00:00
#SBATCH --output=slurm-jamming-%A_%a.out
#SBATCH --open-mode=append
#SBATCH --requeue
#SBATCH --signal=B:TERM@120
set -u
exe=${SOFTSHEAR:-softshear}
# EXTRA is split into words on purpose.
# shellcheck disable=SC2086
"$exe" jamming-point "${CONFIG:-examples/jamming.toml}" --out "${OUT:-runs/jamming}" \
  --samples "$SLURM_ARRAY_TASK_ID" --threads 1 ${EXTRA:-} &
pid=$!
# Forward the time-limit / preemption signal: the sample checkpoints and the run exits 75.
trap 'kill -TERM "$pid" 2>/dev/null' TERM
wait "$pid"; rc=$?
if [ "$rc" -gt 128 ]; then wait "$pid"; rc=$?; fi
if [ "$rc" -eq 75 ]; then
  scontrol requeue "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
fi
exit "$rc"
