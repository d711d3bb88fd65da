#!/bin/bash
# The 2D jamming point at N = 1024 (#30 item 5; README "Two dimensions"): 20 samples by the
# paper's protocol (examples/jamming.toml: P_t = 1e-5, AQS steps of 1e-3 to gamma = 1, the mean
# over gamma >= 0.5), about 8 core-hours (1370 s a sample with the host to itself), run in the background over several sessions and
# committed in pieces as results/jamming2d_n1024/:
#
#   scripts/jamming2d.sh start    # the run, from where its directory stands (two samples at a
#                                 # time, nice 10); on a fresh host from the committed pieces
#   scripts/jamming2d.sh stop     # SIGINT: each sample in flight checkpoints and the run exits
#   scripts/jamming2d.sh sync     # stop, copy finished samples and checkpoints into results/,
#                                 # start again
#   scripts/jamming2d.sh status   # finished samples, samples in flight, the run
#
# The binary is copied into the work directory when the run first starts, so the run keeps its
# bits whatever main becomes; a fresh host builds it again from COMMIT (recorded at the first
# start in results/jamming2d_n1024/COMMIT) and checks it on a committed sample before resuming.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$PWD
W=${JAMMING2D:-/work/jam2d}
OUT=$W/n1024
RES=$REPO/results/jamming2d_n1024
B=$W/softshear
SAMPLES=20
ARGS=(examples/jamming.toml --set system.dimension=2 --set system.n=1024 --set system.phi=0.84
  --set jamming.samples=$SAMPLES --threads 2)

running() { pgrep -f "$B jamming-point" || true; }

binary() {
  [ -x "$B" ] && return
  mkdir -p "$W"
  if [ -f "$RES/COMMIT" ]; then
    local src=$W/src commit
    commit=$(cat "$RES/COMMIT")
    [ -d "$src" ] || git worktree add --detach "$src" "$commit"
    (cd "$src" && cargo build --release --locked)
    cp "$src/target/release/softshear" "$B"
  else
    cp target/release/softshear "$B"
    mkdir -p "$RES" && git rev-parse --short HEAD > "$RES/COMMIT"
  fi
}

# A fresh host: the work directory from the committed pieces (the checkpoints gunzipped).
restore() {
  [ -d "$OUT" ] || [ ! -d "$RES/samples" ] || {
    mkdir -p "$OUT/samples"
    cp "$RES/config.toml" "$OUT/"
    cp "$RES"/samples/*.{json,csv} "$OUT/samples/" 2> /dev/null || true
    for c in "$RES"/samples/*.ckpt.json.gz; do
      [ -e "$c" ] && gunzip -c "$c" > "$OUT/samples/$(basename "$c" .gz)"
    done
    # The same bits, cheaply: the first finished sample's isotropic start and first AQS step
    # (the first three lines of its table), rerun by this binary, are identical.
    local first
    first=$(ls "$RES"/samples/[0-9][0-9][0-9].csv 2> /dev/null | head -1 || true)
    if [ -n "$first" ]; then
      local k tmp
      k=$((10#$(basename "$first" .csv)))
      tmp=$(mktemp -d)
      "$B" jamming-point "${ARGS[@]}" --set jamming.strain=1e-3 --set jamming.average_from=0 \
        --samples "$k" --out "$tmp" > /dev/null
      cmp <(head -3 "$tmp/samples/$(basename "$first")") <(head -3 "$first")
      rm -rf "$tmp"
    fi
  }
}

start() {
  [ -z "$(running)" ] || { echo "already running"; return; }
  binary
  restore
  mkdir -p "$OUT"
  (cd "$REPO" && setsid nohup nice -n 10 "$B" jamming-point "${ARGS[@]}" --out "$OUT" \
    >> "$W/run.log" 2>&1 < /dev/null &)
}

stop() {
  local p
  p=$(running)
  [ -n "$p" ] || return 0
  kill -INT $p
  while [ -n "$(running)" ]; do sleep 2; done
}

sync() {
  stop
  mkdir -p "$RES/samples"
  cp "$OUT/config.toml" "$RES/"
  [ ! -f "$OUT/summary.json" ] || cp "$OUT/summary.json" "$RES/"
  rm -f "$RES"/samples/*.ckpt.json.gz
  for f in "$OUT"/samples/*; do
    case $f in
      *.ckpt.json) gzip -c "$f" > "$RES/samples/$(basename "$f").gz" ;;
      *.json | *.csv) cp "$f" "$RES/samples/" ;;
    esac
  done
  [ -f "$OUT/summary.json" ] || start
}

status() {
  local done flight
  done=$(ls "$OUT"/samples/[0-9][0-9][0-9].json 2> /dev/null | wc -l || true)
  flight=$(ls "$OUT"/samples/*.ckpt.json 2> /dev/null | wc -l || true)
  echo "$OUT: $done of $SAMPLES samples finished, $flight checkpointed"
  [ ! -f "$OUT/summary.json" ] || echo "summary.json written"
  echo "run: $(running)"
}

"${1:?usage: jamming2d.sh start|stop|sync|status}"
