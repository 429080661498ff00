#!/usr/bin/env bash
# The whole test suite: formatting, lints, Rust tests (unit, integration, doc), docs, the no_std
# proof. One target directory for every step, so everything is built once.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"

step() { printf '\n==> %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "no_std proof: model and controller link into a freestanding library without std or alloc"
cargo build --locked --release --manifest-path nostd-check/Cargo.toml \
    --target-dir "$CARGO_TARGET_DIR/nostd-check"

step "cargo test (unit, integration, doc tests, examples)"
cargo test --workspace --exclude dfmav-py --locked

step "cargo doc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --exclude dfmav-py --no-deps --locked

echo
echo "all checks passed"
