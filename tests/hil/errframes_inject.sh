#!/bin/sh
# Sends real CAN error frames on IF while the errframes hil scenario runs (scripts/hil-inner.sh,
# docs/hil.md): an 8-hex-digit id with CAN_ERR_FLAG (0x20000000) set goes out as an error frame,
# with the class in the id and the details in the 8 data bytes (linux/can/error.h). The order
# walks the bus state warning -> passive -> bus-off -> restarted -> warning -> active, with
# three protocol violations between; check_hil.py expects exactly these counts (by class) and
# EMCYs. After the last frame one SYNC must follow: the firmware was still running.
#   usage: errframes_inject.sh IF
set -u
ifname=${1:?usage: errframes_inject.sh IF}
spacing_s=0.1
sent=0
send() {
  # $1 = id#data, $2 = what it is
  if ! cansend "$ifname" "$1"; then
    echo "inject: cansend $1 failed"
    exit 1
  fi
  sent=$((sent + 1))
  echo "inject: $(date +%s.%N) $1 $2"
  sleep $spacing_s
}
send 20000004#0004000000000000 "controller: rx warning"
send 20000008#0000040000000000 "protocol violation: bit stuffing"
send 20000004#0010000000000000 "controller: rx passive"
send 20000008#0000020000000000 "protocol violation: form"
send 20000040#0000000000000000 "bus-off"
send 20000100#0000000000000000 "restarted"
send 20000008#0000040000000000 "protocol violation: bit stuffing"
send 20000004#0008000000000000 "controller: tx warning"
send 20000004#0040000000000000 "controller: back to error active"
# A SYNC after the last error frame: the run was still going when all of them were sent.
if timeout 10 candump -n 1 "$ifname,080:7FF" > /dev/null 2>&1; then
  echo "inject: $sent error frames sent; a SYNC followed"
  exit 0
fi
echo "inject: $sent error frames sent, but no SYNC within 10 s after the last: the run had ended"
exit 2
