#!/usr/bin/env bash
# The whole test suite, from a fresh clone: Rust core tests (cargo test), the package built
# and installed with `pip install .` into .venv, pytest, and a check that the abi3 wheel
# from `maturin build --release` installs into a brand-new venv and imports.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

echo "== cargo fmt --check (the core, bindings, benches, fuzz targets)"
cargo fmt --all --check
(cd fuzz && cargo fmt --check)

echo "== cargo test (Rust core, no Python needed)"
cargo test --locked

echo "== fuzz smoke run (corpus replay is in cargo test: rust/tests/fuzz_corpus.rs)"
# Only where cargo-fuzz is installed (stable toolchain, no sanitizer): 3 s per target on top
# of the kept corpus. Elsewhere the replay above is the whole check. See RELIABILITY.md.
if cargo fuzz --version >/dev/null 2>&1; then
    for t in $(cargo fuzz list --fuzz-dir fuzz); do
        mkdir -p target/fuzz-smoke/"$t"   # new inputs go here, the kept corpus stays as is
        cargo fuzz run --fuzz-dir fuzz --sanitizer none "$t" target/fuzz-smoke/"$t" fuzz/corpus/"$t" -- \
            -timeout=3 -max_total_time=3 -max_len=4096 -rss_limit_mb=4096 2>&1 | grep -E "^Done|ERROR|panicked" || true
        [ "${PIPESTATUS[0]}" -eq 0 ] || { echo "fuzz target $t failed (artifact in fuzz/artifacts/$t)"; exit 1; }
    done
else
    echo "cargo-fuzz not installed: skipped"
fi

echo "== pip install .[test] into .venv"
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q ".[test]"

echo "== ruff (lint and format check; configuration in pyproject.toml)"
.venv/bin/ruff check python tests benches
.venv/bin/ruff format --check python tests benches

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
