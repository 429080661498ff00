#!/usr/bin/env bash
# The flight computer as Cortex-M4F firmware on QEMU's mps2-an386 (docs/firmware.md): builds the
# image, checks it, runs the paper scenario's recorded frames through it and prints
#
#   firmware_instructions_per_tick ff_mean=N ff_max=N vi_mean=N vi_max=N plan_mean=N
#   firmware_image flash=BYTES ram=BYTES stack_tick=BYTES
#   firmware_flight_image board=mps2 flash=BYTES ram=BYTES bss=BYTES stack_bound=BYTES
#   firmware_flight_image board=stm32 flash=BYTES ram=BYTES bss=BYTES stack_bound=BYTES
#
# Also builds the flight image (the HIL link's loop, `dfmav-firmware-link`) and checks it the
# same way (no panic path, no soft-double from its poll, flash, RAM with the stack's static
# bound from scripts/firmware_stack.py), for both boards. Fails if an image has a panic
# path, if the tick or the link loop can reach a soft-double routine, if any f32
# command differs by a bit from the same tick on the host, or if a budget of docs/firmware.md
# is exceeded. Needs scripts/firmware-setup.sh to have run (the target, QEMU, binutils).
set -euo pipefail
cd "$(dirname "$0")/.."
root="$PWD"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
image="$CARGO_TARGET_DIR/firmware/thumbv7em-none-eabihf/release/dfmav-firmware"
# The flight mode: the HIL link's serving loop on UART0 (`dfmav run --hil-spawn=qemu`).
link_image="$CARGO_TARGET_DIR/firmware/thumbv7em-none-eabihf/release/dfmav-firmware-link"
# The second board: the same flight loop on the STM32F405 of QEMU's netduinoplus2, on its
# vendor PAC (`--features stm32f405`; `dfmav run --hil-spawn=qemu-stm32`). Its own target
# directory: another memory map and feature set.
stm32_image="$CARGO_TARGET_DIR/firmware-stm32/thumbv7em-none-eabihf/release/dfmav-firmware-link"
# The host side (records the frames, replays them, compares). Built in the test profile by default,
# which shares the test suite's artifacts; f32 results do not depend on the optimisation level
# (no fast-math in Rust), which the bit-for-bit check below would catch.
feed_profile="${FIRMWARE_FEED_PROFILE:-test}"
case "$feed_profile" in
    release | bench) feed_dir=release ;;
    *) feed_dir=debug ;;
esac
feed_tool="$CARGO_TARGET_DIR/$feed_dir/examples/firmware_feed"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# From firmware/, so that its .cargo/config.toml (target, linker script) applies.
(cd firmware && cargo build --locked --release --target-dir "$CARGO_TARGET_DIR/firmware" >&2)
(cd firmware && cargo build --locked --release --features stm32f405 \
    --target-dir "$CARGO_TARGET_DIR/firmware-stm32" >&2)
stm32_bench="$CARGO_TARGET_DIR/firmware-stm32/thumbv7em-none-eabihf/release/dfmav-firmware"
cargo build --locked --profile "$feed_profile" --example firmware_feed >&2

# No panic path anywhere in either image: with nothing calling into core::panicking, the
# linker discards it (and the panic handler) entirely.
failed=0
for checked in "$image" "$link_image" "$stm32_bench" "$stm32_image"; do
    if arm-none-eabi-nm -C "$checked" | grep -i 'panic' >&2; then
        echo "firmware-bench: FAIL: $(basename "$checked") contains panic symbols (above)" >&2
        failed=1
    fi
done
# No soft-double arithmetic reachable from the tick, nor from the link loop's poll (frame
# decoding, the tick, the answer's encoding and sending).
soft_double=(__aeabi_d __aeabi_f2d __aeabi_i2d __aeabi_ui2d __aeabi_l2d __aeabi_ul2d df3 df2 dfsi dfdi)
arm-none-eabi-objdump -d --no-show-raw-insn "$image" >"$work/image.s"
python3 scripts/firmware_calls.py "$work/image.s" dfmav_firmware_tick \
    "${soft_double[@]}" >"$work/tick_calls.txt" || {
    echo "firmware-bench: FAIL: the tick reaches soft-double routines (above)" >&2
    failed=1
}
arm-none-eabi-objdump -d --no-show-raw-insn "$link_image" >"$work/link_image.s"
python3 scripts/firmware_calls.py "$work/link_image.s" dfmav_firmware_poll \
    "${soft_double[@]}" >"$work/poll_calls.txt" || {
    echo "firmware-bench: FAIL: the link loop's poll reaches soft-double routines (above)" >&2
    failed=1
}
arm-none-eabi-objdump -d --no-show-raw-insn "$stm32_image" >"$work/stm32_image.s"
python3 scripts/firmware_calls.py "$work/stm32_image.s" dfmav_firmware_poll \
    "${soft_double[@]}" >"$work/stm32_poll_calls.txt" || {
    echo "firmware-bench: FAIL: the STM32F405 link loop's poll reaches soft-double routines (above)" >&2
    failed=1
}

# The image reads feed.bin and writes result.bin in its working directory: one directory per
# feed (the full-state sensor's, and the IMU's for a computer with the estimator).
mkdir -p "$work/state" "$work/imu"
"$feed_tool" write "$work/state/feed.bin"
"$feed_tool" write "$work/imu/feed.bin" imu
for feed in state imu; do
    (
        cd "$work/$feed"
        timeout 600 qemu-system-arm -M mps2-an386 -nographic -monitor none -serial stdio \
            -semihosting-config enable=on,target=native -icount shift=0 -kernel "$image" >&2
    )
done
"$feed_tool" check "$work/state/feed.bin" "$work/state/result.bin" >"$work/figures.txt" || failed=1
"$feed_tool" check "$work/imu/feed.bin" "$work/imu/result.bin" >"$work/figures_imu.txt" || failed=1
grep '^firmware_instructions_per_tick ' "$work/figures.txt"
grep '^firmware_instructions_per_tick_estimated ' "$work/figures_imu.txt"
# The second board: the IMU feed through the STM32F405 bench image in QEMU's netduinoplus2
# (the same tick; its SysTick counts at QEMU's 168 MHz core clock), bit-identical too.
mkdir -p "$work/stm32"
cp "$work/imu/feed.bin" "$work/stm32/feed.bin"
(
    cd "$work/stm32"
    timeout 600 qemu-system-arm -M netduinoplus2 -nographic -monitor none -serial stdio \
        -semihosting-config enable=on,target=native -icount shift=0 -kernel "$stm32_bench" >&2
)
"$feed_tool" check "$work/stm32/feed.bin" "$work/stm32/result.bin" 168000000 \
    >"$work/figures_stm32.txt" || failed=1
sed -n 's/^firmware_instructions_per_tick_estimated /firmware_stm32_instructions_per_tick_estimated /p' \
    "$work/figures_stm32.txt"
stack_estimated=$(sed -n 's/^stack_tick=//p' "$work/figures_imu.txt")
stack_tick=$(sed -n 's/^stack_tick=//p' "$work/figures.txt")
stack_total=$(sed -n 's/^stack_total=//p' "$work/figures.txt")
read -r text data bss _ < <(arm-none-eabi-size "$image" | tail -n 1)
# Flash: code, constants and the initial values of data. RAM: data, bss and the deepest stack
# the run reached (the flight computer lives on the stack of the loop).
flash=$((text + data))
ram=$((data + bss + stack_total))
echo "firmware_image flash=$flash ram=$ram stack_tick=$stack_tick"

# The budgets of docs/firmware.md.
figure() { sed -n "s/.* $1=\([0-9]*\).*/\1/p" "$work/figures.txt"; }
budget() {
    if (($2 > $3)); then
        echo "firmware-bench: FAIL: $1 = $2, over its budget of $3" >&2
        failed=1
    fi
}
# The estimator's (issue 20): mean <= 4 000 and max <= 10 000 instructions over the whole
# run, its tick's stack <= 2 KB.
if grep -q '^firmware_instructions_per_tick_estimated ' "$work/figures_imu.txt"; then
    estimated() { sed -n "s/.* $1=\([0-9]*\).*/\1/p" "$work/figures_imu.txt"; }
    budget estimated_mean "$(estimated plan_mean)" 4000
    # A fix's work is spread over three ticks (docs/estimation.md), so no tick carries it all.
    budget estimated_max "$(estimated plan_max)" 10000
    budget stack_estimated "${stack_estimated:-0}" 2048
    echo "firmware_estimated stack_tick=${stack_estimated:-0}"
fi
if grep -q '^firmware_instructions_per_tick ' "$work/figures.txt"; then
    ff_mean=$(figure ff_mean) vi_mean=$(figure vi_mean)
    budget ff_mean "$ff_mean" 2000
    budget vi_mean "$vi_mean" 4000
    budget ff_max "$(figure ff_max)" $((2 * ff_mean))
    budget vi_max "$(figure vi_max)" $((2 * vi_mean))
fi
# 64 KB like the flight image (issue 21); 32 KB until the estimator (issue 20).
budget flash "$flash" 65536
# The flight images' budgets (issue 21, docs/firmware.md): 64 KB of flash (the tick, the
# estimator, the link's framing, CRC table, handshake hashes, signed link, replay rule, upload
# and parameters) and 16 KB of RAM: data, bss (the server: its flight computer, which holds
# the configuration flown or being uploaded) and the deepest stack any path from the reset
# handler can reach, bounded from the disassembly (scripts/firmware_stack.py, which fails if
# the bound does not hold: recursion, a call through a register, a frame sized by data), plus
# one exception's frame with the FPU's registers (104 B).
flight_image_budgets() {
    local board=$1 checked=$2 listing=$3 text data bss bound
    read -r text data bss _ < <(arm-none-eabi-size "$checked" | tail -n 1)
    python3 scripts/firmware_stack.py "$listing" Reset >"$work/$board.stack" || {
        echo "firmware-bench: FAIL: the $board flight image's stack has no static bound (above)" >&2
        failed=1
    }
    bound=$(sed -n 's/^stack_bound=//p' "$work/$board.stack")
    budget "${board}_link_flash" $((text + data)) 65536
    budget "${board}_link_ram" $((data + bss + ${bound:-0} + 104)) 16384
    echo "firmware_flight_image board=$board flash=$((text + data)) ram=$((data + bss + ${bound:-0} + 104)) bss=$bss stack_bound=${bound:-0}"
}
flight_image_budgets mps2 "$link_image" "$work/link_image.s"
flight_image_budgets stm32 "$stm32_image" "$work/stm32_image.s"
# 2 KB (issue 20: the estimator's budget); 1 KB until the estimator.
budget stack_tick "${stack_tick:-0}" 2048
exit "$failed"
