#!/bin/sh
# The README's first command, as a newcomer meets it: a clean clone of this checkout's HEAD
# (committed work only), then
#   make -n demo   lists the host build,
#   make demo      exits 0 and writes the report, the metrics and the five plots,
#   make demo      again, after a source file was touched, rebuilds that program first.
# Usage: demo_from_clone.sh SOURCE_DIR WORK_DIR      Exit 77 (skip): SOURCE_DIR is no git checkout.
set -u
unset MAKEFLAGS MFLAGS MAKELEVEL  # a make of its own, not a sub-make of `make test`
src=$1
work=$2
failures=0
check() {  # check NAME CONDITION-EXIT-STATUS [DETAIL]
  if [ "$2" -eq 0 ]; then echo "PASS $1"; else echo "FAIL $1${3:+: $3}"; failures=$((failures + 1)); fi
}
git -C "$src" rev-parse --git-dir > /dev/null 2>&1 || { echo "SKIP: $src is not a git checkout"; exit 77; }
rm -rf "$work"
mkdir -p "$work"
git clone -q "$src" "$work/clone" || { echo "FAIL git clone $src"; exit 1; }
cd "$work/clone" || exit 1

make -n demo > "$work/make-n.txt" 2>&1
grep -q "cmake --build --preset host" "$work/make-n.txt"
check "make -n demo lists the host build" $? "$(tr '\n' ' ' < "$work/make-n.txt")"

start=$(date +%s)
make demo > "$work/demo1.log" 2>&1
rc=$?
check "make demo from the clean clone exits 0 ($(( $(date +%s) - start )) s)" $rc \
  "exit $rc; $(tail -n 5 "$work/demo1.log" | tr '\n' ' ')"
grep -q "demo: building" "$work/demo1.log"
check "make demo says what it builds" $?
for f in report.md metrics.json encoders_start.png tracking_error.png tool_accel.png \
         tool_accel_after_stop.png base_accel.png; do
  test -s "build/report/$f"
  check "build/report/$f written" $?
done

touch host_sim/apps/ffdrive-sim.cpp
make demo > "$work/demo2.log" 2>&1
rc=$?
check "a second make demo exits 0" $rc "exit $rc"
grep -q "ffdrive-sim.dir/apps/ffdrive-sim.cpp.o" "$work/demo2.log"
check "after touching host_sim/apps/ffdrive-sim.cpp, make demo rebuilds it" $?

echo "demo from a clean clone: $failures failed"
[ $failures -eq 0 ]
