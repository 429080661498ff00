#!/usr/bin/env bash
# Lockstep throughput of the HIL link (BENCHMARKS.md, docs/hil.md): the 45 s paper scenario at
# 1 kHz (45 001 ticks and the release interrupt: 45 002 evaluations), without a log, in process
# and through a spawned `dfmav fc` over loopback UDP, TCP and stdio pipes, in f64 and f32.
# Wall time is the whole command (spawning the child and the handshake included); the round
# trip p50 / p99 are the link's own histogram (`dfmav run` prints them). RUNS=N repetitions
# (default 5); the median wall time is reported with that run's percentiles.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --bin dfmav --quiet
bin="$CARGO_TARGET_DIR/release/dfmav"
runs="${RUNS:-5}"
scenario=scenarios/paper_dock_undock.toml
evaluations=45002

printf '%-9s %-10s %10s %12s %10s %10s\n' precision link "wall s" "ticks/s" "p50 us" "p99 us"
for precision in f64 f32; do
    for link in in-process udp tcp stdio; do
        results=()
        for _ in $(seq "$runs"); do
            args=(run "$scenario" --no-log -q --set "run.controller_precision=$precision")
            [[ $link != in-process ]] && args+=("--hil-spawn=$link")
            start=$(date +%s%N)
            out=$("$bin" "${args[@]}" 2>/dev/null)
            end=$(date +%s%N)
            wall=$(( (end - start) / 1000 ))
            p50=$(sed -n 's/.*round trip p50 \([0-9]*\) us.*/\1/p' <<<"$out")
            p99=$(sed -n 's/.*, p99 \([0-9]*\) us.*/\1/p' <<<"$out")
            results+=("$wall ${p50:--} ${p99:--}")
        done
        median=$(printf '%s\n' "${results[@]}" | sort -n | sed -n "$(( (runs + 1) / 2 ))p")
        read -r wall p50 p99 <<<"$median"
        awk -v p="$precision" -v l="$link" -v w="$wall" -v n="$evaluations" -v a="$p50" -v b="$p99" \
            'BEGIN { printf "%-9s %-10s %10.3f %12.0f %10s %10s\n", p, l, w / 1e6, n / (w / 1e6), a, b }'
    done
done
