#!/usr/bin/env bash
# Creates the project's virtualenv (.venv), installs maturin, pytest and the test dependencies
# into it (NumPy, which the bindings return; the official `mcap` reader with its protobuf
# decoder; a WebSocket client for the live view's test; mypy, which checks the type stubs;
# pandas, which `dfmav.sweep` returns when it is there, with its type stubs; dask and distributed for
# `examples/python/dask_sweep.py`), and builds the Python bindings into it with maturin,
# sharing the workspace's target directory.
#
# Idempotent and quick when nothing changed: pip runs only when the requirement list differs
# from the one recorded in `.venv/requirements.installed` by the last successful install.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
python="${PYTHON:-python3}"
requirements=(
    "maturin>=1.5,<2" "pytest>=7"
    "numpy>=1.21"
    "mcap>=1.2" "mcap-protobuf-support>=0.5" "websockets>=12" "mypy>=1.8"
    "pandas>=2.0,<4" "pandas-stubs>=2.0" "dask>=2024.1" "distributed>=2024.1"
)
if [ ! -x .venv/bin/python ]; then
    "$python" -m venv .venv
fi
stamp=.venv/requirements.installed
wanted="$(printf '%s\n' "${requirements[@]}")"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$wanted" ]; then
    .venv/bin/python -m pip install --quiet --disable-pip-version-check "${requirements[@]}"
    printf '%s\n' "$wanted" > "$stamp"
fi
# maturin builds in the dev profile (dependencies optimised, see Cargo.toml) to keep the
# build short; the bindings' tests run whole scenarios in well under a second each.
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" \
    .venv/bin/maturin develop --quiet --manifest-path crates/dfmav-py/Cargo.toml
