#!/usr/bin/env bash
# Instructions per controller tick on the target, per variant and method, counted
# deterministically under QEMU (-icount shift=0: 1 instruction = 1 ns; SysTick at 25 MHz counts
# every 40 instructions, docs/target.md; sleep=off, see run()). Runs the golden replay images of
# the m4f and m3 trees and writes build/bench/target_icount.json:
#   {"m4f_float": {"pd": N, "gravity": N, "complete": N}, "m3_fixed": {...}}
# N is the mean over the ticks tracking the gate path with that method (resolution 40).
# Per-tick maxima and tick counts go to build/bench/target_icount_detail.json.
# Usage: scripts/target-icount.sh [M4F_BUILD_DIR [M3_BUILD_DIR [OUT_DIR]]]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
m4f=${1:-$root/build/m4f}
m3=${2:-$root/build/m3}
out=${3:-$root/build/bench}
mkdir -p "$out"

# sleep=off: with the default sleep=on QEMU lets virtual time run in real time while the core
# sleeps in WFI between ticks, so SysTick's phase at each ISR entry (and a count here or there)
# varies from run to run; with sleep=off the clock jumps to the next deadline: repeatable.
run() {  # machine image -> replay log on stdout
  "$root/scripts/run-qemu.sh" "$1" "$2" -icount shift=0,sleep=off
}

declare -A logs
for v in m4f_float:mps2-an386:$m4f m3_fixed:mps2-an385:$m3; do
  IFS=: read -r name machine dir <<<"$v"
  image=$dir/firmware/target/ffdrive_replay.elf
  if [ ! -f "$image" ]; then
    echo "target-icount: $image missing (build the $name tree first)" >&2
    exit 1
  fi
  logs[$name]=$(run "$machine" "$image")
done

field() {  # log key method
  awk -v k="$2" -v m="$3" '$1 == k && $2 == m { print $3 }' <<<"$1"
}

json=$out/target_icount.json
detail=$out/target_icount_detail.json
{
  printf '{'
  sep=''
  for name in m4f_float m3_fixed; do
    printf '%s"%s": {' "$sep" "$name"
    printf '"pd": %s, "gravity": %s, "complete": %s}' \
      "$(field "${logs[$name]}" icount pd)" "$(field "${logs[$name]}" icount gravity)" \
      "$(field "${logs[$name]}" icount complete)"
    sep=', '
  done
  printf '}\n'
} >"$json"
{
  printf '{'
  sep=''
  for name in m4f_float m3_fixed; do
    printf '%s"%s": {' "$sep" "$name"
    msep=''
    for m in pd gravity complete; do
      t=$(awk -v m="$m" '$1 == "tracking" && $2 == "ticks" && $3 == m { print $4 }' <<<"${logs[$name]}")
      printf '%s"%s": {"mean": %s, "max": %s, "ticks": %s}' "$msep" "$m" \
        "$(field "${logs[$name]}" icount "$m")" "$(field "${logs[$name]}" icount_max "$m")" "$t"
      msep=', '
    done
    printf '}'
    sep=', '
  done
  printf ', "unit": "instructions per controller tick (QEMU -icount shift=0, resolution 40)"}\n'
} >"$detail"
cat "$json"
