#!/usr/bin/env bash
# Every test of the project, Rust and Python, from a fresh checkout: the one command the README names
# and .ci/run calls. It creates (or reuses) a virtual environment in .venv, builds the extension into it
# and runs pytest. One cargo profile (dev, optimised) serves every step, so the tree is built once.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo test (workspace crates and the marblemaze package)"
cargo test --workspace --exclude marblemaze-py

echo "== benchmarks build (they are run by hand: cargo bench)"
cargo check --workspace --exclude marblemaze-py --benches

echo "== rig with V4L2 capture (the v4l2 feature builds v4l2-sys with bindgen: needs libclang-dev)"
if ! dpkg -s libclang-dev >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libclang-dev >/dev/null
  fi
fi
if dpkg -s libclang-dev >/dev/null 2>&1; then
  # The rig crate's V4L2 unit tests, and the CLI's V4L2 path (`rig --camera /dev/videoN`).
  cargo test -p rig --features v4l2 --lib
  cargo check --features v4l2
else
  echo "libclang-dev is not installed and cannot be installed here: skipping the v4l2 build check"
fi

echo "== Python: virtual environment"
if [ ! -x .venv/bin/python ]; then
  # Debian and Ubuntu ship venv's pip bootstrap separately (python3-venv).
  if ! python3 -c "import ensurepip" >/dev/null 2>&1 && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
  fi
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r py/requirements-dev.txt

echo "== Python: build the extension into the environment"
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" .venv/bin/maturin develop --manifest-path py/Cargo.toml

echo "== Python: pytest"
.venv/bin/python -m pytest py/tests
