#!/usr/bin/env bash
# The Python package (python/): build the abi3 wheel with maturin in a fresh virtual
# environment, install it, and run its tests (same bits as the CLI, ValueError messages,
# Ctrl-C checkpoints and resumes, the helpers against the CLI, GSD through gsd and freud), then
# the README's examples as written (examples/python/). Needs a built target/release/softshear.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
venv=$(mktemp -d /tmp/softshear-py.XXXXXX)
trap 'rm -rf "$venv"' EXIT
py=python3
if ! "$py" -m venv "$venv/env" >/dev/null 2>&1; then
  # Debian's python3 needs python3-venv for this.
  export DEBIAN_FRONTEND=noninteractive
  timeout 600 apt-get install -y -qq python3-venv >/dev/null
  py=/usr/bin/python3
  "$py" -m venv "$venv/env"
fi
env=$venv/env/bin
timeout 900 "$env/pip" install -q maturin numpy pytest pandas gsd freud-analysis matplotlib
# The README's one-line install: pip builds the wheel through maturin, the build backend.
timeout 1200 "$env/pip" install -q ./python
cd "$venv"
# SOFTSHEAR_CI: a missing optional reader (gsd, freud) fails instead of skipping.
SOFTSHEAR_CI=1 SOFTSHEAR_CLI=$root/target/release/softshear \
  timeout 600 "$env/python" -m pytest -q "$root/python/tests"
cd "$root"
out=$venv/examples
MPLBACKEND=Agg timeout 300 "$env/python" examples/python/notebook.py
test -s shear.png && mv shear.png "$venv/"
timeout 300 "$env/python" - "$out" <<'PY'
import sys
# sweep_tables.py as written, into a scratch directory instead of out/.
src = open("examples/python/sweep_tables.py").read().replace('"out/py-sweep"', repr(sys.argv[1]))
exec(compile(src, "examples/python/sweep_tables.py", "exec"))
PY
