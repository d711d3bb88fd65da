#!/bin/bash
# Long jamming-point runs in the background, one after another, over several sessions and
# hosts, each committed in pieces as results/NAME/ (the README's open items of #30 and #31):
#
#   scripts/background.sh start    # the queue from where it stands: the first unfinished run
#                                  # (two samples at a time, nice 10), then the next; on a fresh
#                                  # host each run's directory is rebuilt from results/NAME first
#   scripts/background.sh stop     # SIGINT: each sample in flight checkpoints and the queue exits
#   scripts/background.sh sync     # stop, copy every started run's finished samples and
#                                  # checkpoints into results/, start again
#   scripts/background.sh status   # per run: samples finished of the total, checkpointed, the
#                                  # core-hours left at the median wall of its finished samples
#
# The queue is scripts/background.queue, one run a line: NAME and the jamming-point arguments
# (without --out). A run's binary is that of results/NAME/COMMIT, recorded by the first `start`
# that finds the run pending (the checkout's src/ must then be committed), built once into
# $BACKGROUND/bin/COMMIT and kept, so a run keeps its bits whatever main becomes. Restoring on
# a fresh host checks that binary on the first committed sample (its isotropic start and
# first AQS step, byte for byte) first.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$PWD
W=${BACKGROUND:-/work/background}
RESULTS=${BACKGROUND_RESULTS:-$REPO/results}
QUEUE=${BACKGROUND_QUEUE:-$REPO/scripts/background.queue}
ME=$REPO/scripts/background.sh

# The queue's runs as "NAME<tab>ARGS".
entries() { grep -v '^\s*\(#\|$\)' "$QUEUE" | sed 's/^\(\S*\)\s\+/\1\t/'; }

# The queue of this work directory (its path is on the loop's command line for this), not
# another's: a test's queue beside a real one must not see it.
queue_pid() { pgrep -f "bash $ME loop $W\$" || true; }

# Whether the checkout builds HEAD's binary (src/ and Cargo.* as committed).
builds_head() { git diff --quiet HEAD -- src Cargo.toml Cargo.lock; }

# The binary of run NAME (built from its COMMIT if this host has none of that commit).
binary() {
  local res=$RESULTS/$1 commit
  if [ ! -f "$res/COMMIT" ]; then
    builds_head || {
      echo "background.sh: $1 would record HEAD as its build, but src/ or Cargo.* differ from HEAD; commit first" >&2
      return 1
    }
    mkdir -p "$res" && git rev-parse --short HEAD > "$res/COMMIT"
  fi
  commit=$(cat "$res/COMMIT")
  local bin=$W/bin/$commit/softshear
  if [ ! -x "$bin" ]; then
    mkdir -p "$W/bin/$commit"
    if [ "$(git rev-parse --short HEAD)" = "$commit" ] && builds_head; then
      cargo build --release --locked -q
      cp target/release/softshear "$bin"
    else
      local src=$W/src/$commit
      [ -d "$src" ] || git worktree add --detach "$src" "$commit" > /dev/null
      (cd "$src" && cargo build --release --locked -q)
      cp "$src/target/release/softshear" "$bin"
    fi
  fi
  echo "$bin"
}

# A fresh host: run NAME's directory from the committed pieces (checkpoints gunzipped), and the
# binary checked on the first finished sample.
restore() {
  local name=$1 bin=$2 args=$3 out=$W/$1 res=$RESULTS/$1
  [ ! -d "$out" ] && [ -d "$res/samples" ] || return 0
  mkdir -p "$out/samples"
  cp "$res/config.toml" "$out/"
  cp "$res"/samples/*.{json,csv} "$out/samples/" 2> /dev/null || true
  for c in "$res"/samples/*.ckpt.json.gz; do
    [ -e "$c" ] && gunzip -c "$c" > "$out/samples/$(basename "$c" .gz)"
  done
  local first k tmp
  first=$(ls "$res"/samples/[0-9][0-9][0-9].csv 2> /dev/null | head -1 || true)
  [ -n "$first" ] || return 0
  k=$((10#$(basename "$first" .csv)))
  tmp=$(mktemp -d)
  # shellcheck disable=SC2086 # the queue's arguments split on spaces
  "$bin" jamming-point $args --set jamming.strain=1e-3 --set jamming.average_from=0 \
    --samples "$k" --out "$tmp" > /dev/null
  cmp <(head -3 "$tmp/samples/$(basename "$first")") <(head -3 "$first") || {
    echo "background.sh: $name: the rebuilt binary does not reproduce $first; not resuming" >&2
    rm -rf "$tmp" "$out"
    return 1
  }
  rm -rf "$tmp"
}

# The queue itself (started detached by `start`, with $W as its marker argument): each
# unfinished run in order, in the foreground, so that a stop's SIGINT reaches the run and the
# queue ends with it.
loop() {
  local name args bin rc
  while IFS=$'\t' read -r name args; do
    [ ! -f "$W/$name/summary.json" ] || continue
    bin=$(binary "$name")
    restore "$name" "$bin" "$args"
    mkdir -p "$W/$name"
    echo "$(date -Is) $name: start" >> "$W/queue.log"
    rc=0
    # shellcheck disable=SC2086
    (cd "$REPO" && "$bin" jamming-point $args --out "$W/$name") >> "$W/$name.log" 2>&1 < /dev/null || rc=$?
    echo "$(date -Is) $name: exit $rc" >> "$W/queue.log"
    [ "$rc" = 0 ] && [ -f "$W/$name/summary.json" ] || return 0
  done < <(entries)
}

start() {
  [ -z "$(queue_pid)" ] || { echo "already running"; return; }
  mkdir -p "$W"
  # Every pending run's binary, here: a run not started before records HEAD now (not whatever
  # the checkout holds when the queue reaches it), and an error shows now.
  local name args
  while IFS=$'\t' read -r name args; do
    [ -f "$W/$name/summary.json" ] || binary "$name" > /dev/null
  done < <(entries)
  setsid nohup nice -n 10 bash "$ME" loop "$W" >> "$W/queue.log" 2>&1 < /dev/null &
}

stop() {
  local q
  q=$(queue_pid)
  [ -n "$q" ] || return 0
  # The whole group: the queue and its run (the run checkpoints its samples on SIGINT).
  kill -INT -- "-$(ps -o pgid= "$q" | tr -d ' ')"
  while [ -n "$(queue_pid)" ]; do sleep 2; done
}

sync() {
  stop
  local name args out res f
  while IFS=$'\t' read -r name args; do
    out=$W/$name res=$RESULTS/$name
    [ -d "$out/samples" ] || continue
    mkdir -p "$res/samples"
    cp "$out/config.toml" "$res/"
    [ ! -f "$out/summary.json" ] || cp "$out/summary.json" "$res/"
    rm -f "$res"/samples/*.ckpt.json.gz
    for f in "$out"/samples/*; do
      case $f in
        *.ckpt.json) gzip -c "$f" > "$res/samples/$(basename "$f").gz" ;;
        *.json | *.csv) cp "$f" "$res/samples/" ;;
      esac
    done
  done < <(entries)
  start
}

status() {
  local name args out total done flight left
  while IFS=$'\t' read -r name args; do
    out=$W/$name
    total=$(sed -n 's/.*jamming\.samples=\([0-9]*\).*/\1/p' <<< "$args")
    done=$(ls "$out"/samples/[0-9][0-9][0-9].json 2> /dev/null | wc -l || true)
    flight=$(ls "$out"/samples/*.ckpt.json 2> /dev/null | wc -l || true)
    # The median wall of a finished sample (its summary's wall_s), times the samples left.
    left=$(python3 - "$out" "$total" <<'EOF'
import json, pathlib, sys
out, total = pathlib.Path(sys.argv[1]), int(sys.argv[2] or 0)
walls = sorted(json.loads(p.read_text()).get("wall_s", 0) for p in out.glob("samples/[0-9][0-9][0-9].json"))
print(f"{walls[len(walls) // 2] * (total - len(walls)) / 3600:.1f} core-hours left" if walls else "no sample finished")
EOF
)
    echo "$name: $done of $total finished, $flight checkpointed, $left$([ -f "$out/summary.json" ] && echo ', summary.json written')"
  done < <(entries)
  echo "queue: $(queue_pid)"
}

# One line, read whole before it runs, with its exit: the queue's bash (which runs for hours)
# must not read on into a script edited meanwhile.
"${1:?usage: background.sh start|stop|sync|status}"; exit
