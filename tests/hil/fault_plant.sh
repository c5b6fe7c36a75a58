#!/bin/sh
# Stands in for ffdrive-plant in the hil fault test (tests/hil/CMakeLists.txt, fault_hil.sh):
# the real plant runs on a second interface, vcan1, and ffdrive-canfault forwards between the
# firmware's interface and vcan1, losing/delaying/duplicating the plant's frames as
# canfault.args (next to this script's link) says. Runs inside the hil runner (root in UML).
set -u
here=$(dirname "$0")
fw_if=vcan0
plant_if=vcan1
first=1
for a in "$@"; do
  if [ $first -eq 1 ]; then set --; first=0; fi
  if [ "${prev:-}" = "--can" ]; then fw_if=$a; a=$plant_if; fi
  set -- "$@" "$a"
  prev=$a
  [ "$a" = "--can" ] && prev=--can
done
ip link add dev "$plant_if" type vcan 2>/dev/null
ip link set "$plant_if" mtu 72
ip link set up "$plant_if"
# The wire lasts as long as the run: the forwarder ends 0.2 s after the firmware's NMT stop or
# on the SIGTERM below; --max-s is only a backstop under the runner's 600 s (a fixed 120 s cut
# the wire in the middle of a run slowed down by a loaded machine, and the drive then heard
# nothing for 60 s).
# shellcheck disable=SC2046
"$here/ffdrive-canfault" --a "$fw_if" --b "$plant_if" $(cat "$here/canfault.args") \
  --max-s 560 --report canfault_report.txt > canfault.out 2>&1 &
c=$!
sleep 0.2
"$here/ffdrive-plant.real" "$@"
rc=$?
# The forwarder ends 0.2 s after it forwarded the NMT stop and writes its report; give it 5 s,
# then SIGTERM (it still writes the report).
n=0
while kill -0 "$c" 2>/dev/null && [ $n -lt 50 ]; do sleep 0.1; n=$((n + 1)); done
kill "$c" 2>/dev/null
wait "$c" 2>/dev/null
cat canfault_report.txt 2>/dev/null >&2
exit $rc
