#!/usr/bin/python3
"""The client of the image-in-the-loop run (python3-can, not ffdrive code): drives the product
image ffdrive_fw over vcan with the documented commands of docs/protocol.md (0x610 -> reply
0x590, status 0x190): waits for the image's boot-up heartbeat and status, enables (the image
queues its gate path), sets `complete`, holds 0.3 s of the image's ticks, starts the path, waits
for it to end (holding) and 0.5 s more, then ends the run with an NMT stop. Prints one PASS/FAIL
line per check; exit 0 when all pass.

usage: image_client.py IFNAME
"""
import sys
import time

import can

IFACE = sys.argv[1] if len(sys.argv) > 1 else "vcan0"
CMD, REPLY, STATUS, HEARTBEAT = 0x610, 0x590, 0x190, 0x710
STATES = ["boot", "disabled", "holding", "tracking", "stopping", "fault"]
SETTLE_TICKS, AFTER_TICKS = 300, 500
# The UART link runs a lockstep tick in milliseconds of wall time: timeouts are generous, the
# run's ticks are what counts.
TIMEOUT_S = 120.0

bus = can.Bus(interface="socketcan", channel=IFACE, fd=True,
              can_filters=[{"can_id": i, "can_mask": 0x7FF, "extended": False}
                           for i in (REPLY, STATUS, HEARTBEAT)])
failures = 0
# hil-inner.sh starts the bridge (and so the image's boot) only after this line.
print("client: listening on %s" % IFACE, flush=True)


def check(name, ok, detail=""):
    global failures
    print(("PASS " if ok else "FAIL ") + name + (": " + detail if detail else ""), flush=True)
    if not ok:
        failures += 1


def wait_for(pred, timeout=TIMEOUT_S):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = bus.recv(timeout=max(0.0, end - time.monotonic()))
        if m is not None and not m.is_error_frame and pred(m):
            return m
    return None


def status(m):
    d = m.data
    return {"state": STATES[d[2]] if d[2] < len(STATES) else "?", "method": d[3],
            "faults": int.from_bytes(d[8:12], "little"),
            "tick": int.from_bytes(d[12:16], "little")}


def next_status():
    m = wait_for(lambda m: m.arbitration_id == STATUS and len(m.data) == 20)
    return status(m) if m is not None else None


def command(code, token, arg=0):
    bus.send(can.Message(arbitration_id=CMD, data=bytes([code, token, arg, 0, 0, 0, 0, 0]),
                         is_extended_id=False))
    m = wait_for(lambda m: m.arbitration_id == REPLY and m.data[1] == token)
    if m is None:
        return None
    return {"result": m.data[2], "state": STATES[m.data[3]] if m.data[3] < len(STATES) else "?"}


def accepted(name, r, state=None):
    ok = r is not None and r["result"] == 0 and (state is None or r["state"] == state)
    check(name, ok, str(r) if r else "no reply")
    return ok


def wait_ticks(n, want_state=None):
    """Status frames until the image's tick has advanced n ticks (or the state left want)."""
    st = next_status()
    if st is None:
        return None
    end = st["tick"] + n
    while st is not None and st["tick"] < end:
        if want_state is not None and st["state"] != want_state:
            return st
        st = next_status()
    return st


hb = wait_for(lambda m: m.arbitration_id == HEARTBEAT and len(m.data) == 1)
check("boot-up heartbeat 0x710 of the image", hb is not None and hb.data[0] == 0x00,
      "state 0x%02X" % hb.data[0] if hb else "none")
st = next_status()
check("status 0x190: ticking, disabled (brakes closed)",
      st is not None and st["state"] == "disabled", str(st))
if st is None:
    sys.exit(1)

ok = accepted("enable accepted, holding (the gate path queued)", command(0x01, 1), "holding")
ok = accepted("set-method complete accepted", command(0x05, 2, 2)) and ok
st = wait_ticks(SETTLE_TICKS)
check("held %d ticks without a fault" % SETTLE_TICKS,
      st is not None and st["state"] == "holding" and st["faults"] == 0, str(st))
ok = accepted("start accepted, tracking", command(0x03, 3), "tracking") and ok

# The path: status frames until the state is no longer tracking.
st = next_status()
while st is not None and st["state"] == "tracking":
    st = next_status()
check("gate path ran to its end (holding), no fault",
      st is not None and st["state"] == "holding" and st["faults"] == 0, str(st))
st = wait_ticks(AFTER_TICKS, "holding")
check("held %d ticks after the path" % AFTER_TICKS,
      st is not None and st["state"] == "holding" and st["faults"] == 0, str(st))
print("last status: %s" % st, flush=True)

bus.send(can.Message(arbitration_id=0x000, data=bytes([0x02, 0x00]), is_extended_id=False))
bus.shutdown()
sys.exit(1 if failures else 0)
