#!/bin/bash
# Run the tasks of sweep DIR by id, in the given order, one at a time (run-task resumes a
# checkpointed task and skips a finished one); stop at the first interrupt (exit 75).
B=${SOFTSHEAR:-/work/campaign/bin/softshear}
DIR=$1; shift
for id in "$@"; do
  $B run-task "$DIR" --id "$id"
  rc=$?
  echo "$(date -Is) task $id rc=$rc"
  [ $rc -eq 75 ] && exit 75
done
exit 0
