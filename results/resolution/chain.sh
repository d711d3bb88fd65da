#!/bin/bash
# Session 26 on: the 1e-6 grid of the order file first, then #33 item 4's AQS samples (seeds 2-4; a finished one is skipped).
cd /work/campaign
B=/work/campaign/bin/softshear
/work/main/scripts/run_ids.sh /work/campaign/resolution/sweep $(cat /work/campaign/order.txt) || exit $?
for s in 2 3 4; do
  d=/work/campaign/aqs/seed=$s
  [ -f $d/summary.json ] && continue
  $B aqs /work/campaign/aqs/config.toml --set system.seed=$s --out $d
  rc=$?
  echo "$(date -Is) aqs seed $s rc=$rc"
  [ $rc -eq 0 ] || exit $rc
done
# Session 36 on: then #33 item 6, the N series (shared with the 1e-7 worker; nseries/run.sh).
# (Session 39 on, the order file ends with the 1e-6 seeds 5-8 at the grid points nearest the peaks.)
exec /work/campaign/nseries/run.sh
