#!/bin/sh
# Runs one libFuzzer harness for a fixed time and reports its executions and crashes.
# Usage: run_fuzz.sh NAME FUZZER SEED_DIR WORK_DIR SECONDS
#   The committed seeds are read-only input; new inputs go to WORK_DIR/corpus, crash artifacts
#   to WORK_DIR/ (crash-*, leak-*, timeout-*, oom-*). The last line of WORK_DIR/summary.txt is
#   the report (docs/reliability.md quotes it). Exit 0 only when the run ended without a crash.
set -u
name=$1
fuzzer=$2
seeds=$3
work=$4
seconds=$5
mkdir -p "$work/corpus"
rm -f "$work"/crash-* "$work"/leak-* "$work"/timeout-* "$work"/oom-* "$work/fuzz.log"
"$fuzzer" -max_total_time="$seconds" -print_final_stats=1 -timeout=10 -rss_limit_mb=2048 \
  -artifact_prefix="$work/" "$work/corpus" "$seeds" >"$work/fuzz.log" 2>&1
rc=$?
execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/fuzz.log" | tail -n 1)
[ -n "$execs" ] || execs=$(sed -n 's/^#\([0-9]*\).*/\1/p' "$work/fuzz.log" | tail -n 1)
[ -n "$execs" ] || execs=0
crashes=$(find "$work" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' \
  -o -name 'oom-*' \) | wc -l | tr -d ' ')
corpus=$(find "$work/corpus" -type f | wc -l | tr -d ' ')
line="fuzz $name: $execs executions in ${seconds} s, $crashes crashes, corpus $corpus inputs (exit $rc)"
echo "$line" | tee -a "$work/summary.txt"
if [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ]; then
  echo "--- last lines of $work/fuzz.log ---"
  tail -n 40 "$work/fuzz.log"
  exit 1
fi
exit 0
