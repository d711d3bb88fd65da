#!/bin/bash
# #33 item 6, the N series (examples/sweeps/resolution_n.toml): its unfinished tasks in the
# order of order.txt (seed-outer, then N, the rate 1e-4 before 1e-5, phi). Both workers end on
# it: the 1e-7 one after its tasks, the chain after the 1e-6 grid and the AQS samples. A task
# the other worker holds is refused (run.lock; run-task exits 75 as if interrupted, which
# scripts/run_ids.sh tells from a stop by the flag file /work/campaign/stopping) and skipped; a
# finished one is skipped.
exec /work/main/scripts/run_ids.sh /work/campaign/nseries/sweep $(cat /work/campaign/nseries/order.txt)
