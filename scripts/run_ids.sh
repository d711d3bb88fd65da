#!/bin/bash
# Run the tasks of sweep DIR by id, in the given order, one at a time (run-task resumes a
# checkpointed task and skips a finished one). Stop at an interrupt (exit 75) once the stop
# flag exists (scripts/resolution.sh stop makes it before its SIGINT). Without the flag a 75 is
# the other worker's task: run-task answers a task whose run.lock another live process holds
# as interrupted (75, "checkpoint in ..."), so that one is skipped, not a reason to stop.
B=${SOFTSHEAR:-/work/campaign/bin/softshear}
STOP=${CAMPAIGN_STOP:-/work/campaign/stopping}
DIR=$1; shift
for id in "$@"; do
  $B run-task "$DIR" --id "$id"
  rc=$?
  echo "$(date -Is) task $id rc=$rc"
  if [ $rc -eq 75 ]; then
    [ -e "$STOP" ] && exit 75
    echo "$(date -Is) task $id held by the other worker: skipped"
  fi
done
exit 0
