#!/usr/bin/env bash
# The main job on the built-in default data: installs the package into .venv and runs
# `pfc demo` (extra arguments are passed on, e.g. --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q .
exec .venv/bin/pfc demo "$@"
