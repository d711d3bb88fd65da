#!/bin/bash
# The resolution campaign (#33; results/README.md, "The resolution campaign") operated in one
# command each, as sessions 19-38 did by hand:
#
#   scripts/resolution.sh restore   # a fresh host: the campaign binary rebuilt from its commit
#                                   # and checked on a committed task (the same bits), then the
#                                   # work directories rebuilt from results/
#   scripts/resolution.sh start     # both workers, from where the directories stand
#   scripts/resolution.sh stop      # SIGINT to both (they checkpoint and exit 75), wait for them
#   scripts/resolution.sh sync      # stop, commit-sync finished tasks and checkpoints into
#                                   # results/, start again
#   scripts/resolution.sh report    # the combined report over everything committed, redrawn;
#                                   # its tables into report/summary.md and the README
#   scripts/resolution.sh status    # per sweep: finished, checkpointed, pending; each held
#                                   # task's strain; the AQS samples; the workers
#
# The workers: gamma-dot = 1e-7 on one core at normal priority, then the 1e-6 grid from its
# far end, then the N series; the chain (the 1e-6 grid of order.txt, the AQS samples, then the
# N series) at nice 10 on the other. A
# task the other worker holds is refused by its run.lock and skipped (run_ids.sh: run-task
# answers it with 75 like an interrupt, so `stop` marks a real stop with the flag file
# $W/stopping); a finished one is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$PWD
W=${CAMPAIGN:-/work/campaign}
SRC=${CAMPAIGN_SRC:-/work/campaign_src}
# The build the campaign started on (session 15); its bits are the campaign's.
COMMIT=5f594a4
CHECK=results/lowrate/sweep/tasks/rate=1e-5_phi=0.62_seed=4
R7_ORDER="12 13 6 10 14 2 7 11 15 3"
B=$W/bin/softshear

workers() { pgrep -f "$W/bin/softshear" || true; }

restore() {
  if [ -e "$W" ]; then
    echo "$W exists: on this host use start (restore rebuilds a fresh host only)" >&2
    exit 1
  fi
  git worktree prune
  [ -d "$SRC" ] || git worktree add --detach "$SRC" "$COMMIT"
  (cd "$SRC" && cargo build --release --locked)
  mkdir -p "$W/bin" && cp "$SRC/target/release/softshear" "$B"
  local tmp
  tmp=$(mktemp -d)
  "$B" run "$CHECK/config.toml" --out "$tmp/check" --threads 1 > /dev/null
  python3 scripts/campaign.py same "$tmp/check" "$CHECK"
  rm -rf "$tmp"
  python3 scripts/campaign.py restore results/lowrate "$W/resolution"
  # lowrate's own stages are not this campaign's: only its sweep is kept
  (cd "$W/resolution" && rm -rf aqs figures jamming headline.json plan.json report.* sweep_input.toml)
  cp -r results/lowrate_extra/sweep/tasks/* "$W/resolution/sweep/tasks/"
  python3 scripts/campaign.py restore results/resolution "$W/resolution"
  # the chain, its order file and the AQS samples live beside the sweeps
  (cd "$W" && mv resolution/aqs resolution/chain.sh resolution/order.txt . \
    && rm -rf resolution/jamming resolution/report)
  "$B" sweep plan examples/sweeps/resolution.toml --out "$W/resolution/sweep"
  python3 scripts/campaign.py restore results/resolution_1e-7 "$W/r7"
  "$B" sweep plan examples/sweeps/resolution_1e-7.toml --out "$W/r7/sweep"
  python3 scripts/campaign.py restore results/resolution_n "$W/nseries"
  rm -f "$W/nseries/jamming"
  "$B" sweep plan examples/sweeps/resolution_n.toml --out "$W/nseries/sweep"
  python3 scripts/campaign.py adopt "$W/resolution/sweep" "$W/nseries/sweep"
}

start() {
  if [ -n "$(workers)" ]; then
    echo "workers already running: $(workers | tr '\n' ' ')" >&2
    exit 1
  fi
  rm -f "$W/stopping"
  cd "$W"
  # After its own tasks the 1e-7 worker takes the chain's 1e-6 grid from the far end (the two
  # meet in the middle; a task the other holds is skipped), then the N series.
  local back
  back=$(tr -s ' \n' '\n' < order.txt | tac | tr '\n' ' ')
  (nohup sh -c "$REPO/scripts/run_ids.sh $W/r7/sweep $R7_ORDER \
    && $REPO/scripts/run_ids.sh $W/resolution/sweep $back && exec $W/nseries/run.sh" \
    >> rate1e-7.log 2>&1 &)
  (nohup nice -n 10 ./chain.sh >> resolution.log 2>&1 &)
}

stop() {
  # The flag tells run_ids.sh that the 75 which follows is a stop, not a busy task.
  touch "$W/stopping"
  pkill -INT -f "$W/bin/softshear" || true
  # A 1e-6 or 1e-7 step is short: the runs checkpoint and exit within seconds.
  for _ in $(seq 1 120); do
    [ -z "$(workers)" ] && return 0
    sleep 1
  done
  echo "workers still running after 120 s: $(workers | tr '\n' ' ')" >&2
  exit 1
}

sync_results() {
  stop
  # A failure below must not leave the campaign stopped (session 42: the first sync of a new
  # AQS sample failed, and both workers stayed down until they were started by hand).
  trap 'rc=$?; trap - EXIT; if [ $rc -ne 0 ]; then
    echo "sync failed (exit $rc): results/ holds what it got this far; the workers restart" >&2
    start; fi; exit $rc' EXIT
  python3 scripts/campaign.py sync "$W/resolution" results/resolution \
    --skip-in results/lowrate --skip-in results/lowrate_extra --checkpoints
  python3 scripts/campaign.py sync "$W/r7" results/resolution_1e-7 --checkpoints
  python3 scripts/campaign.py sync "$W/nseries" results/resolution_n --no-series --checkpoints
  # the AQS samples live beside the sweeps (restore moves them there), so they sync on their own
  python3 scripts/campaign.py sync "$W/aqs" results/resolution/aqs --checkpoints
  cp "$W/chain.sh" "$W/order.txt" results/resolution/
  # the work directories' jamming links are absolute: the committed (relative) one is put
  # back, any other dropped
  local l
  for l in results/resolution/jamming results/resolution_1e-7/jamming results/resolution_n/jamming; do
    if git ls-files --error-unmatch "$l" > /dev/null 2>&1; then
      git checkout -- "$l"
    else
      rm -f "$l"
    fi
  done
  trap - EXIT
  start
}

report() {
  cd results
  # the AQS samples: lowrate's (seed 1) and this campaign's finished ones
  local aqs=lowrate/aqs d
  for d in resolution/aqs/seed=*; do
    [ -f "$d/summary.json" ] && aqs="$aqs,$d"
  done
  python3 ../scripts/campaign.py union resolution/report lowrate/plan.json resolution/sweep \
    resolution_1e-7/sweep --task-dirs lowrate/sweep/tasks lowrate_extra/sweep/tasks \
    --stage "aqs=$aqs" --stage jamming=jamming_n1000 --stage sizes=resolution_n/sweep
  ../target/release/softshear plot resolution/report
  python3 ../scripts/campaign.py summary resolution/report --rates 1e-4,1e-5,1e-6,1e-7 \
    > resolution/report/summary.md
  python3 ../scripts/campaign.py splice ../README.md resolution-summary \
    < resolution/report/summary.md
  cat resolution/report/summary.md
}

status() {
  python3 scripts/campaign.py status "$W/resolution/sweep" "$W/r7/sweep" "$W/nseries/sweep"
  local d
  for d in "$W"/aqs/seed=*; do
    if [ -f "$d/summary.json" ]; then
      echo "$d: finished"
    elif [ -f "$d/checkpoint.json" ]; then
      echo "$d: checkpointed"
    fi
  done
  echo "workers: $(workers | tr '\n' ' ')"
}

case "${1:-}" in
  restore) restore ;;
  start) start ;;
  stop) stop ;;
  sync) sync_results ;;
  report) report ;;
  status) status ;;
  *) sed -n 2,17p "$0" >&2; exit 2 ;;
esac
