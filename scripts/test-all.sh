#!/usr/bin/env bash
# Every test of the project, Rust and Python, from a fresh checkout: the one command the README names
# and .ci/run calls. It creates (or reuses) a virtual environment in .venv, builds the extension into it
# and runs pytest. One cargo profile (dev, optimised) serves every step, so the tree is built once.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo test (workspace crates and the marblemaze package)"
cargo test --workspace --exclude marblemaze-py

echo "== Python: virtual environment"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r py/requirements-dev.txt

echo "== Python: build the extension into the environment"
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" .venv/bin/maturin develop --manifest-path py/Cargo.toml

echo "== Python: pytest"
.venv/bin/python -m pytest py/tests
