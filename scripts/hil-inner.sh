#!/bin/sh
# PID 1 inside User-Mode Linux (or a plain script on a kernel with vcan): CAN modules, vcan0
# with CAN FD, one scenario of the two programs, the result into $HIL_OUT/result, power off.
# Called by scripts/hil-run.sh; settings come from the file named by $HIL_ENV.
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
export LC_ALL=C
. "$HIL_ENV"
log="$HIL_OUT/inner.log"
: > "$log"
say() { echo "hil: $*" >> "$log"; }

finish() {
  echo "$1" > "$HIL_OUT/result"
  sync
  if [ -z "${HIL_HOST:-}" ]; then
    poweroff -f
  fi
  exit "$1"
}

if [ -z "${HIL_HOST:-}" ]; then
  mount -t proc proc /proc
  mount -t sysfs sysfs /sys 2>/dev/null
  mount -t tmpfs tmpfs /dev/shm 2>/dev/null
  ver=$(uname -r)
  mod=/usr/lib/uml/modules/$ver/kernel
  [ -d "$mod" ] || mod=$(ls -d /usr/lib/uml/modules/*/kernel | head -n 1)
  for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
    if ! insmod "$mod/$m" >> "$log" 2>&1; then
      say "insmod $m failed"
      finish 4
    fi
  done
  ip link set lo up
  ip link add dev vcan0 type vcan && ip link set vcan0 mtu 72 && ip link set up vcan0 || {
    say "cannot create vcan0"; finish 4; }
  ifname=vcan0
else
  ifname=hilvcan$$
  ip link add dev "$ifname" type vcan && ip link set "$ifname" mtu 72 && ip link set up "$ifname" || finish 4
fi
say "kernel $(uname -r), $ifname up (mtu $(cat /sys/class/net/$ifname/mtu 2>/dev/null))"

fw="$HIL_BIN/ffdrive-fw"
plant="$HIL_BIN/ffdrive-plant"

# Two devices on one CPU (docs/hil.md): UML has one processor, and the firmware's real-time loop
# runs at SCHED_FIFO 50. On the robot the drive is hardware of its own and so is a bus analyser,
# neither waits for the firmware's CPU: here both run at SCHED_FIFO 60, above the firmware, so a
# drive answers when real hardware would and the capture misses nothing. (At normal priority the
# firmware, always runnable once it falls behind, starved them: 15 of 10 500 feedbacks on time.)
# The fault forwarder is the wire between them and inherits the drive's priority.
dev=""
if chrt -f 60 true 2>/dev/null; then
  dev="chrt -f 60"
  say "drive, capture and forwarder at SCHED_FIFO 60 (firmware's real-time loop: 50)"
else
  say "SCHED_FIFO refused: drive and capture at normal priority"
fi
cd "$HIL_OUT" || finish 4
rm -f candump-*.log can.log fw_rows.txt plant_rows.txt log.csv metrics.json fw_report.txt \
  plant_report.txt client.txt decoded.txt data_can.csv

# candump -l writes candump-<date>.log in the working directory (-D: survives a link down);
# ",0:0,#FFFFFFFF" logs the CAN error frames too, beside every data frame; -r: a large socket
# buffer, so a long lockstep run at full speed loses nothing in the capture.
$dev candump -D -r 8388608 -l "$ifname,0:0,#FFFFFFFF" >> "$log" 2>&1 &
dump=$!
sleep 0.2

case "$HIL_SCENARIO" in
  lockstep)
    $dev "$plant" --can "$ifname" --out . > plant.out 2> plant.err &
    p=$!
    "$fw" --can "$ifname" --mode lockstep --method complete --quiet --out . > fw.out 2> fw.err
    rc=$?
    wait $p; prc=$?
    ;;
  realtime)
    rt_plant=
    [ "${HIL_RT_PLANT:-rigid}" = rigid ] && rt_plant=--rigid
    $dev "$plant" --can "$ifname" $rt_plant ${HIL_PLANT_ARGS:-} --out . > plant.out 2> plant.err &
    p=$!
    "$fw" --can "$ifname" --mode realtime --method complete --duration-s 10.5 ${HIL_FW_ARGS:-} \
      --quiet --out . \
      > fw.out 2> fw.err
    rc=$?
    # 1 = the script did not complete (e.g. a fault): the checker judges whether that was safe.
    [ $rc -eq 1 ] && rc=0
    wait $p; prc=$?
    ;;
  client)
    # Lockstep keeps the firmware out of real-time trouble while an outside client talks to
    # it; the client ends the run with an NMT stop.
    $dev "$plant" --can "$ifname" --out . > plant.out 2> plant.err &
    p=$!
    "$fw" --can "$ifname" --mode lockstep --commands --duration-s 600 --quiet --out . \
      > fw.out 2> fw.err &
    f=$!
    /usr/bin/python3 "$HIL_TESTS/can_client.py" "$ifname" > client.txt 2>&1
    crc=$?
    wait $f; rc=$?
    wait $p; prc=$?
    [ $crc -eq 0 ] || rc=10
    ;;
  ident)
    # The identification data run over the bus (docs/identification.md): ffdrive-ident is the
    # firmware node (lockstep), ffdrive-plant the drive with its torque-actual TPDO2 mapped.
    [ -f excitation.csv ] || "$HIL_BIN/ffdrive-ident" excite --out excitation.csv > excite.out 2>&1
    $dev "$plant" --can "$ifname" --excitation excitation.csv --torque-actual --seed 1 --out . \
      > plant.out 2> plant.err &
    p=$!
    "$HIL_BIN/ffdrive-ident" run --can "$ifname" --excitation excitation.csv --seed 1 --quiet \
      --out data_can.csv > fw.out 2> fw.err
    rc=$?
    wait $p; prc=$?
    ;;
  errframes)
    # The lockstep gate run while real CAN error frames (cansend, CAN_ERR_FLAG in the id, 8
    # data bytes) go out on the interface: af_can delivers them to every socket with an error
    # filter, i.e. to both programs. The hold after the path is HIL_AFTER_STOP_S, 6 s
    # (hil-run.sh sets it; check_hil.py runs the in-process twin with the same), so the run
    # outlasts the injection with a wide margin; the
    # injector starts on the first drive feedback and, after its last frame, waits for a SYNC:
    # proof that the firmware was still running when every error frame was on the bus.
    timeout 120 candump -n 1 "$ifname,181:7FF" > first-feedback.txt 2>&1 &
    w=$!
    $dev "$plant" --can "$ifname" --out . > plant.out 2> plant.err &
    p=$!
    "$fw" --can "$ifname" --mode lockstep --method complete \
      --after-stop-s "$HIL_AFTER_STOP_S" --quiet --out . \
      > fw.out 2> fw.err &
    f=$!
    if wait $w; then
      say "first feedback at $(date +%s.%N): injecting"
      sh "$HIL_TESTS/errframes_inject.sh" "$ifname" > inject.txt 2>&1
      irc=$?
    else
      say "no drive feedback within 120 s: nothing injected"
      irc=12
    fi
    say "injector exit $irc at $(date +%s.%N)"
    wait $f; rc=$?
    wait $p; prc=$?
    [ $irc -eq 0 ] || rc=11
    ;;
  pause)
    # The whole machine stops while the lockstep gate run goes (a CI virtual machine paused and
    # resumed): both programs SIGSTOPped at once for 8 s, twice, then continued. Every clock is
    # 8 s on when they resume, more than the firmware's answer timeout (5 s) and the plant's
    # idle timeout (3 s here); neither may time the other out, and the run must be the
    # in-process one bit for bit. The hold after the path (HIL_AFTER_STOP_S) keeps it going
    # past both pauses.
    timeout 120 candump -n 1 "$ifname,181:7FF" > first-feedback.txt 2>&1 &
    w=$!
    $dev "$plant" --can "$ifname" --idle-timeout-s 3 --out . > plant.out 2> plant.err &
    p=$!
    "$fw" --can "$ifname" --mode lockstep --method complete \
      --after-stop-s "$HIL_AFTER_STOP_S" --quiet --out . > fw.out 2> fw.err &
    f=$!
    paused=0
    if wait $w; then
      for after in 1 1.5; do
        sleep $after
        # Both alive, else no pause (a program left stopped would hang the run).
        if kill -0 $f 2>/dev/null && kill -0 $p 2>/dev/null; then
          kill -STOP $f $p 2>/dev/null
          say "stopped both programs at $(date +%s.%N)"
          sleep 8
          kill -CONT $f $p 2>/dev/null
          say "continued both at $(date +%s.%N)"
          paused=$((paused + 1))
        else
          say "a program had ended before pause $((paused + 1))"
        fi
      done
    else
      say "no drive feedback within 120 s: nothing paused"
    fi
    wait $f; rc=$?
    wait $p; prc=$?
    [ $paused -eq 2 ] || rc=13
    ;;
  image)
    # The product image in the loop (docs/hil.md, "The image in the loop"): QEMU runs the
    # firmware image ffdrive_fw (HIL_IMAGE) on HIL_QEMU_MACHINE with -icount shift=HIL_ICOUNT
    # (virtual time from instructions: the tick times the image reads off SysTick model a core
    # of 10^9 / 2^shift instructions per second); its UART0 is a Unix socket, which
    # ffdrive-uart-bridge connects to vcan0; ffdrive-plant (Simbody) plays the drive and
    # tests/hil/image_client.py is the client. QEMU waits for the bridge before the image
    # boots, the bridge starts when the client listens, so the boot-up heartbeat is seen. The
    # client's NMT stop ends the plant and the image (it prints its report and exits).
    sock="$HIL_OUT/uart0.sock"
    rm -f "$sock"
    $dev "$plant" --can "$ifname" --out . > plant.out 2> plant.err &
    p=$!
    /usr/bin/python3 "$HIL_TESTS/image_client.py" "$ifname" > client.txt 2>&1 &
    c=$!
    timeout 600 qemu-system-arm -M "$HIL_QEMU_MACHINE" -nographic -monitor none \
      -icount shift="$HIL_ICOUNT" -semihosting-config enable=on,target=native \
      -chardev socket,id=uart0,path="$sock",server=on,wait=on -serial chardev:uart0 \
      -kernel "$HIL_IMAGE" > fw.out 2>&1 &
    q=$!
    n=0
    while [ $n -lt 300 ] && { [ ! -S "$sock" ] || ! grep -q "^client: listening" client.txt; }; do
      sleep 0.1; n=$((n + 1))
    done
    "$HIL_BIN/ffdrive-uart-bridge" --serial "unix:$sock" --can "$ifname" \
      --report bridge_report.txt > bridge.out 2> bridge.err &
    b=$!
    say "image $(basename "$HIL_IMAGE") on $HIL_QEMU_MACHINE, icount shift $HIL_ICOUNT; bridge up"
    wait $c; crc=$?
    wait $q; rc=$?
    kill -TERM $b 2>/dev/null
    wait $b; brc=$?
    wait $p; prc=$?
    say "client exit $crc, image exit $rc, bridge exit $brc"
    [ $crc -eq 0 ] || rc=10
    # The bridge ends with exit 1 when QEMU closes the stream, as it does once the image has
    # exited: that is the run's normal end; any other exit of the bridge is a failure.
    if [ $brc -ne 0 ] && ! { [ $brc -eq 1 ] && grep -q "was closed" bridge.err; }; then
      [ $rc -ne 0 ] || rc=14
    fi
    ;;
  stuck|blocked)
    # Plant-side fault injection over vcan (docs/reliability.md), lockstep, the gate path with
    # complete: J1's motor encoder sticks from the plant's millisecond 700 (J1 at 6.9 rad/s
    # then), or link 2 is blocked at its start angle. The script ends in the fault (exit 1):
    # check_hil.py judges the reaction.
    if [ "$HIL_SCENARIO" = stuck ]; then pf="--stuck-encoder 1@700"; else pf="--block-joint 2"; fi
    $dev "$plant" --can "$ifname" $pf --out . > plant.out 2> plant.err &
    p=$!
    "$fw" --can "$ifname" --mode lockstep --method complete --quiet --out . > fw.out 2> fw.err
    rc=$?
    [ $rc -eq 1 ] && rc=0
    wait $p; prc=$?
    ;;
  ifdown)
    # The interface goes down, comes back, is deleted and re-created under a real-time run:
    # both programs must report it and reopen; the firmware's watchdog must latch (safe).
    $dev "$plant" --can "$ifname" --rigid --out . > plant.out 2> plant.err &
    p=$!
    "$fw" --can "$ifname" --mode realtime --commands --duration-s 5 --quiet --out . \
      > fw.out 2> fw.err &
    f=$!
    # The outage is an event of the world at a wall time, not of this CPU: the script that
    # causes it runs above the firmware (SCHED_FIFO 70), else the busy real-time firmware
    # delays it until after its run.
    [ -n "$dev" ] && chrt -f -p 70 $$ > /dev/null
    # It must hit a running firmware: under load both programs can take seconds to start (the
    # drive's first heartbeat, the firmware's wait for it), so the schedule starts at the first
    # SYNC on the bus, not at a fixed time after the launch.
    if timeout 60 candump -n 1 "$ifname,080:7FF" > /dev/null 2>&1; then
      say "first SYNC seen"
    else
      say "no SYNC within 60 s"
    fi
    sleep 1.5; ip link set "$ifname" down; say "link down"
    sleep 0.5; ip link set "$ifname" up; say "link up"
    sleep 0.5; ip link del dev "$ifname"; say "link deleted"
    sleep 0.5
    ip link add dev "$ifname" type vcan && ip link set "$ifname" mtu 72 && ip link set up "$ifname"
    say "link re-created"
    kill -INT $dump 2>/dev/null   # candump ends with its interface; restart it
    wait $dump 2>/dev/null
    for c in candump-*.log; do [ -f "$c" ] && mv "$c" can-before.log; done
    $dev candump -D -r 8388608 -l "$ifname,0:0,#FFFFFFFF" >> "$log" 2>&1 &
    dump=$!
    wait $f; rc=$?
    [ $rc -eq 1 ] && rc=0
    wait $p; prc=$?
    ;;
esac
sleep 0.2
kill -INT $dump 2>/dev/null
wait $dump 2>/dev/null
for f in candump-*.log; do [ -f "$f" ] && mv "$f" can.log; done
say "fw exit $rc, plant exit $prc"
[ $rc -eq 0 ] && [ $prc -eq 0 ] || { [ $rc -eq 0 ] && rc=5; }
if [ -n "${HIL_HOST:-}" ]; then ip link del dev "$ifname"; fi
finish $rc
