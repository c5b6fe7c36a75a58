#!/bin/sh
# One hil test: run SCENARIO over vcan (scripts/hil-run.sh), then check its results
# (check_hil.py). Usage: hil_test.sh SCENARIO BIN_DIR OUT_DIR
set -u
scenario=$1
bin=$2
out=$3
here=$(cd "$(dirname "$0")" && pwd)
sh "$here/../../scripts/hil-run.sh" "$scenario" "$out" "$bin"
rc=$?
if [ $rc -eq 77 ]; then exit 77; fi
if [ $rc -ne 0 ]; then
  echo "hil_test: $scenario run failed ($rc); fw: $(cat "$out/fw.err" 2>/dev/null) plant: $(cat "$out/plant.err" 2>/dev/null)" >&2
  [ -f "$out/client.txt" ] && cat "$out/client.txt"
  [ -f "$out/fw.out" ] && cat "$out/fw.out"
  exit 1
fi
exec python3 "$here/check_hil.py" "$scenario" "$out" "$bin"
