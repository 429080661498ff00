#!/usr/bin/env bash
# Creates the project's virtualenv (.venv), installs maturin, pytest and the test dependencies
# into it (NumPy, which the bindings return; the official `mcap` reader with its protobuf
# decoder; a WebSocket client for the live view's test; mypy, which checks the type stubs), and
# builds the Python bindings into it with maturin, sharing the
# workspace's target directory.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
python="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    "$python" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check "maturin>=1.5,<2" "pytest>=7" \
    "numpy>=1.21" \
    "mcap>=1.2" "mcap-protobuf-support>=0.5" "websockets>=12" "mypy>=1.8"
# maturin builds in the dev profile (dependencies optimised, see Cargo.toml) to keep the
# build short; the bindings' tests run whole scenarios in well under a second each.
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" \
    .venv/bin/maturin develop --quiet --manifest-path crates/dfmav-py/Cargo.toml
