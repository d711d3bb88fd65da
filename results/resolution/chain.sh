#!/bin/bash
# Session 23: the 1e-5 seeds 5-8, then #33 item 4's AQS samples (seeds 2-4), then the rest of the order.
cd /work/campaign
B=/work/campaign/bin/softshear
/work/main/scripts/run_ids.sh /work/campaign/resolution/sweep 80 88 96 104 81 89 97 105 82 90 98 106 83 91 99 107 || exit $?
for s in 2 3 4; do
  d=/work/campaign/aqs/seed=$s
  [ -f $d/summary.json ] && continue
  $B aqs /work/campaign/aqs/config.toml --set system.seed=$s --out $d
  rc=$?
  echo "$(date -Is) aqs seed $s rc=$rc"
  [ $rc -eq 0 ] || exit $rc
done
exec /work/main/scripts/run_ids.sh /work/campaign/resolution/sweep $(cat /work/campaign/resolution/order.txt)
