#!/usr/bin/env bash
# Set up everything edem needs on a fresh Debian 12 machine (Python 3.11): the virtual environment .venv/
# with the pip packages, and YADE and Chromium (the report's browser check) from Debian's packages.
# Safe to run again: it only adds what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

as_root() { [ "$(id -u)" = 0 ]; }
apt_updated=0
apt_install() {
    if ! as_root; then
        echo "setup: '$*' is missing and this is not root: run 'sudo apt-get update && sudo apt-get install -y $*'" >&2
        return 1
    fi
    if [ "$apt_updated" = 0 ]; then apt-get update -q >/dev/null; apt_updated=1; fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@" >/dev/null
}

if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv 2>/dev/null || { rm -rf .venv; apt_install python3-venv && python3 -m venv .venv; }
fi
.venv/bin/python -m pip install -q --disable-pip-version-check -e '.[dev]' 2>&1 | grep -v '^WARNING: Location' || true
.venv/bin/python -c 'import edem, edem_reference, edem_validation, numpy, scipy, numba, pymunk, matplotlib, tqdm' \
    || { echo "setup: the Python packages did not install" >&2; exit 1; }

if ! ls /usr/lib/*/yade-double/py/yade >/dev/null 2>&1; then
    echo "setup: installing YADE from Debian's package (about a minute)" >&2
    apt_install yade || echo "setup: YADE is missing: its engines will be reported as missing" >&2
fi

if ! command -v chromium >/dev/null 2>&1; then
    echo "setup: installing Chromium from Debian's package (the report's browser check)" >&2
    apt_install chromium || echo "setup: chromium is missing: the report's browser check will fail as missing" >&2
fi

# The core's kernels compiled now rather than in the first run: numba caches them beside the sources
# (edem/__pycache__); cold they take about a minute (57 s measured here), which validate's workers would
# otherwise each spend at once, as would the test suite's subprocesses. A short bench of both core engines
# at 1 and 2 threads compiles the one-thread and the parallel time loop; with the cache warm it takes 8 s.
echo "setup: compiling the core's kernels if they are not cached (numba; about a minute the first time)" >&2
warm=$(mktemp -d)
.venv/bin/edem bench --scenes pour --sizes 300 --steps 20 --threads 1,2 --engines edem-ellipse,edem-circle \
    --out "$warm/bench" >/dev/null || echo "setup: compiling the core's kernels failed (above)" >&2
rm -rf "$warm"
