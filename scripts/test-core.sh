#!/usr/bin/env bash
# The core layer alone: tests/core/ in a bare virtual environment (.venv-core/) that holds only what
# `pip install -e .` brings (numpy, scipy, numba) and the test runner (pytest, hypothesis): no pymunk, no
# matplotlib, no YADE. It proves that the core and its tests need nothing of the adapters or the harness.
# Arguments go to pytest. The core's pip packages take the versions of .venv/ where it exists (scripts/setup.sh),
# so that numba's cache of the compiled kernels beside the sources serves both environments.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv-core

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" 2>/dev/null || { rm -rf "$venv"; echo "test-core: python3 -m venv failed (python3-venv: bash scripts/setup.sh)" >&2; exit 1; }
fi
constraints=$(mktemp)
trap 'rm -f "$constraints"' EXIT
if [ -x .venv/bin/python ]; then
    .venv/bin/python -m pip freeze --disable-pip-version-check 2>/dev/null \
        | grep -iE '^(numpy|scipy|numba|llvmlite|pytest|hypothesis)==' >"$constraints" || true
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check -c "$constraints" -e . pytest hypothesis 2>&1 \
    | grep -v '^WARNING: Location' || true
# What the bare environment must not hold: the adapters' and the harness's packages.
"$venv/bin/python" - <<'EOF'
import importlib.util
import sys

extra = [m for m in ("pymunk", "matplotlib", "tqdm", "dask", "yade") if importlib.util.find_spec(m)]
if extra:
    sys.exit(f"test-core: {sys.prefix} is not bare: it holds {', '.join(extra)}")
EOF
exec "$venv/bin/python" -m pytest tests/core "$@"
