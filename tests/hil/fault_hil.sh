#!/bin/sh
# hil fault test: the real-time run over vcan (scripts/hil-run.sh via hil_test.sh, judged by
# check_hil.py: torque finite and within limits; no fault if the longest feedback gap stayed
# within the watchdog's tolerance, the watchdog latched otherwise) with ffdrive-canfault losing,
# delaying and duplicating the plant's frames on their way to the firmware (fault_plant.sh).
# Then checks that the faults were injected: each injector counter named must be > 0.
# Usage: fault_hil.sh FAULT_BIN_DIR OUT_DIR "COUNTER ..."
set -u
bin=$1
out=$2
counters=${3:-lost burst_lost delayed duplicated forwarded_plant_to_fw}
here=$(cd "$(dirname "$0")" && pwd)
sh "$here/hil_test.sh" realtime "$bin" "$out"
rc=$?
[ $rc -eq 77 ] && exit 77
report="$out/canfault_report.txt"
if [ ! -f "$report" ]; then
  echo "FAIL injector report missing ($report)"
  exit 1
fi
echo "injector: $(tr '\n' ' ' < "$report")"
get() { sed -n "s/^$1=//p" "$report"; }
for k in $counters; do
  if [ "$(get $k)" -gt 0 ] 2>/dev/null; then
    echo "PASS injector $k > 0"
  else
    echo "FAIL injector $k is $(get $k)"
    rc=1
  fi
done
exit $rc
