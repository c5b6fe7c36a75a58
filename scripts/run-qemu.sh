#!/usr/bin/env bash
# Runs a firmware image under QEMU with semihosting; passes when the image exits 0 and printed PASS.
# Usage: scripts/run-qemu.sh MACHINE IMAGE.elf [extra qemu args...]
set -euo pipefail
machine=$1
image=$2
shift 2
out=$(mktemp)
trap 'rm -f "$out"' EXIT
set +e
# -icount shift=0,sleep=off: one instruction per ns of virtual time and no wall-clock time
# while the core sleeps in wfi, so SysTick and instruction counts are deterministic.
timeout 600 qemu-system-arm -M "$machine" -nographic -monitor none -serial null \
  -icount shift=0,sleep=off -semihosting-config enable=on,target=native -kernel "$image" "$@" >"$out" 2>&1
status=$?
set -e
cat "$out"
if [ "$status" -ne 0 ]; then
  echo "run-qemu: image exited with status $status" >&2
  exit 1
fi
if ! grep -q '^PASS' "$out"; then
  echo "run-qemu: image did not print PASS" >&2
  exit 1
fi
