#!/usr/bin/env bash
# Instructions per controller tick, counted by callgrind (repeatable whatever the machine does).
# For each of FF, VI and the whole paper plan, in f64 and f32: total instructions executed in
# `replay_ticks` divided by the number of ticks replayed.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --example tick_count >/dev/null
binary="${CARGO_TARGET_DIR:-target}/release/examples/tick_count"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
printf '%-12s %-5s %8s %14s %12s\n' set float ticks instructions per_tick
for float in f64 f32; do
    for set in ff vi supervisor estimated; do
        ticks=$(valgrind --tool=callgrind --callgrind-out-file="$out/cg.$set.$float" \
            --toggle-collect='*replay_ticks*' "$binary" "$set" "$float" 2>/dev/null | awk '/^ticks/ {print $2}')
        total=$(callgrind_annotate "$out/cg.$set.$float" 2>/dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
        printf '%-12s %-5s %8s %14s %12.0f\n' "$set" "$float" "$ticks" "$total" "$(echo "$total / $ticks" | bc -l)"
    done
done
