#!/bin/sh
# HIL runner: runs one scenario of the two CAN programs (ffdrive-fw, ffdrive-plant) over a
# SocketCAN vcan interface and leaves the results in OUT_DIR (docs/hil.md).
#
#   scripts/hil-run.sh SCENARIO OUT_DIR BIN_DIR
#     SCENARIO  lockstep | realtime | client | ifdown | ident | errframes | pause | stuck |
#               blocked | image
#     (image: HIL_IMAGE, the firmware image's ELF; HIL_QEMU_MACHINE, mps2-an386 or mps2-an385;
#     HIL_ICOUNT, QEMU's -icount shift)
#     BIN_DIR   folder holding ffdrive-fw and ffdrive-plant (and ffdrive-ident for ident)
#   Environment: HIL_RT_PLANT=rigid|simbody (the real-time run's plant, default rigid: the
#   Simbody plant needs ~0.5 ms of CPU per tick, too much inside UML on 2 shared cores),
#   HIL_PLANT_ARGS / HIL_FW_ARGS (extra options for the real-time run's programs).
#
# On a kernel with vcan (root, `ip link add ... type vcan` works) it runs right here. Otherwise
# (as on these machines, whose kernel has no CAN) it boots User-Mode Linux with the host file system as root
# and scripts/hil-inner.sh as PID 1, which loads the CAN modules, creates vcan0 (mtu 72, CAN
# FD), runs the scenario and writes OUT_DIR/result (PID 1's exit status does not come out).
# Exit status: the scenario's (0 ok), 77 when neither vcan nor UML is available, 3 when UML
# gave no result. Works with stdin at /dev/null and no terminal (CI).
set -u
scenario=${1:?usage: hil-run.sh SCENARIO OUT_DIR BIN_DIR}
out=${2:?usage: hil-run.sh SCENARIO OUT_DIR BIN_DIR}
bin=${3:?usage: hil-run.sh SCENARIO OUT_DIR BIN_DIR}
here=$(cd "$(dirname "$0")" && pwd)
case "$scenario" in lockstep|realtime|client|ifdown|ident|errframes|pause|stuck|blocked|image) ;; *) echo "hil-run: unknown scenario '$scenario'" >&2; exit 2 ;; esac
mkdir -p "$out"
out=$(cd "$out" && pwd)
bin=$(cd "$bin" && pwd)
[ -x "$bin/ffdrive-fw" ] && [ -x "$bin/ffdrive-plant" ] || { echo "hil-run: no ffdrive-fw/ffdrive-plant in $bin" >&2; exit 2; }
rm -f "$out/result" "$out/inner.log"

env_file="$out/hil.env"
cat > "$env_file" <<EOT
HIL_SCENARIO=$scenario
HIL_OUT=$out
HIL_BIN=$bin
HIL_SCRIPTS=$here
HIL_TESTS=$(cd "$here/../tests/hil" && pwd)
HIL_PLANT_ARGS="${HIL_PLANT_ARGS:-}"
HIL_RT_PLANT="${HIL_RT_PLANT:-rigid}"
HIL_FW_ARGS="${HIL_FW_ARGS:-}"
HIL_AFTER_STOP_S=6
HIL_IMAGE="${HIL_IMAGE:-}"
HIL_QEMU_MACHINE="${HIL_QEMU_MACHINE:-mps2-an386}"
HIL_ICOUNT="${HIL_ICOUNT:-3}"
EOT
if [ "$scenario" = image ] && [ ! -f "${HIL_IMAGE:-}" ]; then
  echo "hil-run: no firmware image '${HIL_IMAGE:-}' (HIL_IMAGE): build the cross tree (make test builds every tree)" >&2
  exit 2
fi

# A kernel with vcan: run here (needs root for ip link).
if [ "$(id -u)" = 0 ] && ip link add dev hilprobe0 type vcan 2>/dev/null; then
  ip link del dev hilprobe0
  echo "hil-run: host kernel has vcan; running $scenario here"
  HIL_ENV="$env_file" HIL_HOST=1 sh "$here/hil-inner.sh"
  [ -f "$out/result" ] || { echo "hil-run: no result" >&2; exit 3; }
  exit "$(cat "$out/result")"
fi

uml=$(command -v linux.uml || true)
[ -n "$uml" ] || uml=/usr/bin/linux.uml
if [ ! -x "$uml" ]; then
  echo "hil-run: SKIP: no vcan in this kernel and no User-Mode Linux (/usr/bin/linux.uml)" >&2
  exit 77
fi
echo "hil-run: booting User-Mode Linux for $scenario (results in $out)"
# UML keeps its memory in a file under TMPDIR; give it a private one.
umltmp=$(mktemp -d)
start=$(date +%s)
TMPDIR="$umltmp" timeout 600 "$uml" mem=384M rootfstype=hostfs rootflags=/ rw \
  init="$here/hil-inner.sh" HIL_ENV="$env_file" con=null con0=fd:0,fd:1 \
  </dev/null >"$out/uml-console.log" 2>&1
status=$?
rm -rf "$umltmp"
echo "hil-run: UML exited ($status) after $(( $(date +%s) - start )) s"
if [ -f "$out/inner.log" ]; then
  cat "$out/inner.log"
fi
if [ ! -f "$out/result" ]; then
  echo "hil-run: UML gave no result; console:" >&2
  tail -n 40 "$out/uml-console.log" >&2
  exit 3
fi
exit "$(cat "$out/result")"
