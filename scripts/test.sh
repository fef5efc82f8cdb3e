#!/usr/bin/env bash
# The whole test suite, from a fresh clone: Rust core tests (cargo test), the package built
# and installed with `pip install .` into .venv, pytest, and a check that the abi3 wheel
# from `maturin build --release` installs into a brand-new venv and imports.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

echo "== cargo test (Rust core, no Python needed)"
cargo test --locked

echo "== pip install .[test] into .venv"
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q ".[test]"

echo "== abi3 wheel into a fresh venv"
.venv/bin/python -m pip install -q "maturin>=1.5,<2"
rm -rf target/ci-wheels target/ci-wheel-venv
.venv/bin/maturin build --release --locked --out target/ci-wheels 2>&1 | tail -n 2
wheels=(target/ci-wheels/*.whl)
[ ${#wheels[@]} -eq 1 ] || { echo "expected one wheel, got ${#wheels[@]}"; exit 1; }
case "${wheels[0]}" in *abi3*) ;; *) echo "wheel is not abi3: ${wheels[0]}"; exit 1 ;; esac
"$PY" -m venv target/ci-wheel-venv
target/ci-wheel-venv/bin/python -m pip install -q "${wheels[0]}"
(cd /tmp && "$OLDPWD/target/ci-wheel-venv/bin/python" -c "import pfc_rs, numpy as np; w = pfc_rs.contact_wrenches(np.eye(3) * 0.05, -np.eye(3), radius=0.05); print('wheel ok:', pfc_rs.__version__, pfc_rs.epsilon(w))")

echo "== pytest"
.venv/bin/python -m pytest -q "$@"
