#!/usr/bin/env bash
# Runs the hil label N times in a row and prints, per run, the outcome and the timing figures of
# each real-time scenario (docs/hil.md, "Measured"). Stops at the first failing run.
#   scripts/hil-repeat.sh N [BUILD_DIR]     (default build/host, built)
set -uo pipefail
n=${1:?usage: hil-repeat.sh N [BUILD_DIR]}
build=${2:-build/host}
hil=$build/tests/hil
printf '%-4s %-22s %6s %8s %8s %8s %9s %8s\n' run scenario ticks on_time late misses max_gap watchdog
for ((r = 1; r <= n; r++)); do
  start=$(date +%s)
  if ! ctest --test-dir "$build" -L hil --output-on-failure > "$build/hil-repeat-$r.log" 2>&1; then
    echo "run $r: FAILED (log $build/hil-repeat-$r.log)"
    grep -E "Failed|FAIL" "$build/hil-repeat-$r.log" | head -20
    exit 1
  fi
  for s in realtime ifdown fault fault_loss20 fault_burst50 fault_late5; do
    rep=$hil/$s/fw_report.txt
    [ -f "$rep" ] || continue
    get() { sed -n "s/^$1=//p" "$rep"; }
    wd=$(awk 'NR > 1 && $5 != "0x000" { print $1; exit }' "$hil/$s/fw_ticks.txt")
    printf '%-4s %-22s %6s %8s %8s %8s %9s %8s\n' "$r" "$s" "$(get ticks)" \
      "$(get feedback_on_time)" "$(get feedback_late)" "$(get deadline_misses)" \
      "$(get max_late_run)" "${wd:-none}"
  done
  for s in image_m4f image_m3; do
    fo=$hil/$s/fw.out
    [ -f "$fo" ] || continue
    get() { sed -n "s/^$1=//p" "$fo"; }
    echo "$r $s: ticks $(get ticks), tick mean $(get tick_counts_mean) max $(get tick_counts_max) SysTick counts, overruns $(get overruns)"
  done
  echo "run $r: all hil tests passed in $(( $(date +%s) - start )) s"
done
