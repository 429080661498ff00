#!/usr/bin/env bash
# Installs what the firmware build and its QEMU run need (docs/firmware.md): the rustup target
# thumbv7em-none-eabihf, qemu-system-arm (for mps2-an386) and binutils-arm-none-eabi (sizes,
# symbols, disassembly). Idempotent; run as root on a fresh Debian machine (CI is).
set -euo pipefail
if ! rustup target list --installed | grep -qx thumbv7em-none-eabihf; then
    rustup target add thumbv7em-none-eabihf
fi
missing=()
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
command -v arm-none-eabi-objdump >/dev/null || missing+=(binutils-arm-none-eabi)
if ((${#missing[@]})); then
    if [[ $(id -u) -ne 0 ]]; then
        echo "firmware-setup: need root to install ${missing[*]} (apt-get)" >&2
        exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
