#!/usr/bin/env bash
# The whole test suite: formatting, lints, Rust tests (unit, integration, doc), docs, the no_std
# proof, and the Python bindings' tests (pytest, in the project's .venv, set up by
# scripts/setup-python.sh). One target directory for every step.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
# Property tests use a fixed seed here so that CI is reproducible; run `cargo test` without it
# to explore new cases.
export PROPTEST_RNG_SEED="${PROPTEST_RNG_SEED:-20261214}"

# Each step says how far into the suite it starts (the suite's budget is in the README).
step() { printf '\n==> %s  [%d s]\n' "$*" "$SECONDS"; }

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "no_std proof: model and controller link into a freestanding library without std or alloc"
cargo build --locked --release --manifest-path nostd-check/Cargo.toml \
    --target-dir "$CARGO_TARGET_DIR/nostd-check"

step "dfmav-sim's tree holds nothing heavy: a plant or firmware user pulls no file, log or socket crate"
heavy=$(cargo tree --locked -p dfmav-sim --edges normal --prefix none --format '{p}' \
    | awk '{print $1}' | sort -u \
    | grep -xE 'mcap|foxglove|prost-reflect|prost|toml|rayon|csv|serialport|zstd|lz4|tokio' || true)
if [ -n "$heavy" ]; then
    echo "dfmav-sim depends on: $heavy (move the code that needs it to the crate that owns it)" >&2
    exit 1
fi

step "every library crate packs (cargo package: manifest, README, licences, file list)"
cargo package --locked --allow-dirty --no-verify --quiet \
    -p dfmav-model -p dfmav-control -p dfmav-link -p dfmav-sim -p dfmav-log \
    -p dfmav-scenario -p dfmav-sweep -p dfmav-hil

step "cargo test (unit, integration, doc tests, examples)"
cargo test --workspace --exclude dfmav-py --locked

step "firmware: the f32 flight computer on an emulated Cortex-M4F (QEMU mps2-an386): image checks, bit-identity with the host, instructions per tick"
./scripts/firmware-setup.sh
(cd firmware && cargo fmt -- --check)
./scripts/firmware-bench.sh

step "firmware in the loop: the flight image in QEMU, in lockstep with the simulator over its UART (tests/hil_qemu.rs)"
cargo test --workspace --exclude dfmav-py --locked --test hil_qemu -- --ignored

step "cargo doc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --exclude dfmav-py --no-deps --locked

step "Python bindings: build into .venv with maturin, run pytest"
./scripts/setup-python.sh
.venv/bin/python -m pytest crates/dfmav-py/tests -q

echo
echo "all checks passed in $SECONDS s"
