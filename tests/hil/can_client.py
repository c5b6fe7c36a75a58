#!/usr/bin/python3
"""An outside CAN client (python3-can, not ffdrive code) that talks to ffdrive-fw over vcan
with the documented frames of docs/protocol.md: command 0x610 -> reply 0x590, status 0x190,
EMCY 0x090. Sends documented commands and checks the documented replies, then malformed
frames that must be counted and ignored (no reply, an EMCY, the firmware keeps running), and
ends the run with an NMT stop. Prints one PASS/FAIL line per check; exit 0 when all pass.

usage: can_client.py IFNAME
"""
import sys
import time

import can

IFACE = sys.argv[1] if len(sys.argv) > 1 else "vcan0"
CMD, REPLY, STATUS, EMCY = 0x610, 0x590, 0x190, 0x090
STATES = ["boot", "disabled", "holding", "tracking", "stopping", "fault"]

# Only what a client reads: replies, the firmware's status and EMCY (kernel filters). Unfiltered,
# a client that falls behind the lockstep run's 10^4 frames per second overflows its socket
# buffer and loses the one EMCY it waits for (seen: "reserved byte set: no EMCY" while the
# firmware's report counted it sent).
bus = can.Bus(interface="socketcan", channel=IFACE, fd=True,
              can_filters=[{"can_id": i, "can_mask": 0x7FF, "extended": False}
                           for i in (REPLY, STATUS, EMCY)])
failures = 0


def check(name, ok, detail=""):
    global failures
    print(("PASS " if ok else "FAIL ") + name + (": " + detail if detail else ""), flush=True)
    if not ok:
        failures += 1


def send(can_id, data, fd=False):
    bus.send(can.Message(arbitration_id=can_id, data=bytes(data), is_extended_id=False,
                         is_fd=fd, bitrate_switch=fd))


def wait_for(pred, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = bus.recv(timeout=max(0.0, end - time.monotonic()))
        if m is not None and not m.is_error_frame and pred(m):
            return m
    return None


def command(code, token, arg=0, timeout=5.0):
    send(CMD, [code, token, arg, 0, 0, 0, 0, 0])
    return wait_for(lambda m: m.arbitration_id == REPLY and m.data[1] == token, timeout)


def decode_reply(m):
    return {"code": m.data[0], "token": m.data[1], "result": m.data[2],
            "state": STATES[m.data[3]] if m.data[3] < len(STATES) else "?",
            "statusword": m.data[4] | (m.data[5] << 8), "faults": m.data[6] | (m.data[7] << 8)}


def status_frame(timeout=5.0):
    m = wait_for(lambda m: m.arbitration_id == STATUS and len(m.data) == 20, timeout)
    if m is None:
        return None
    d = m.data
    return {"state": STATES[d[2]] if d[2] < len(STATES) else "?", "method": d[3],
            "statusword": d[4] | (d[5] << 8), "faults": int.from_bytes(d[8:12], "little"),
            "tick": int.from_bytes(d[12:16], "little"),
            "bad_frames": d[16] | (d[17] << 8)}


# The firmware is up when its status TPDO (100 Hz) appears.
st = status_frame(timeout=60.0)
check("firmware status frame 0x190 seen", st is not None)
if st is None:
    sys.exit(1)
print("status:", st, flush=True)

# Documented commands and replies. ffdrive-fw --commands enables itself once at boot (the
# simulated arm has no brake), so the first status shows "holding".
r = command(0x07, 1)
check("status request answered", r is not None and decode_reply(r)["result"] == 0,
      str(decode_reply(r)) if r else "no reply")
if r:
    check("status request reports holding", decode_reply(r)["state"] == "holding",
          decode_reply(r)["state"])
    sw = decode_reply(r)["statusword"]
    check("statusword operation enabled + voltage enabled (0x0014)", (sw & 0x0014) == 0x0014,
          hex(sw))

r = command(0x04, 2)  # stop while holding: refused with 'wrong state' (1)
check("stop while holding refused (result 1 = wrong state)",
      r is not None and decode_reply(r)["result"] == 1, str(decode_reply(r)) if r else "no reply")

r = command(0x05, 3, 1)  # set method gravity while holding
check("set-method gravity accepted", r is not None and decode_reply(r)["result"] == 0,
      str(decode_reply(r)) if r else "no reply")

r = command(0x03, 5)  # start the queued gate path
check("start accepted, state tracking",
      r is not None and decode_reply(r)["result"] == 0 and decode_reply(r)["state"] == "tracking",
      str(decode_reply(r)) if r else "no reply")

# Malformed frames: each must be refused without a reply, counted, and reported by EMCY.
bad = [
    ("command of 7 bytes", CMD, [0x07, 0x61, 0, 0, 0, 0, 0], False),
    ("unknown command code 0x55", CMD, [0x55, 0x62, 0, 0, 0, 0, 0, 0], False),
    ("reserved byte set", CMD, [0x07, 0x63, 0, 0, 0, 0, 0, 1], False),
    ("set-method argument 9", CMD, [0x05, 0x64, 9, 0, 0, 0, 0, 0], False),
    ("drive feedback as classic 8 bytes", 0x181, [0] * 8, False),
    ("unknown identifier 0x123", 0x123, [1, 2, 3], False),
    ("heartbeat state 0x42", 0x701, [0x42], False),
]
emcys = []
for name, can_id, data, fd in bad:
    send(can_id, data, fd)
    # EMCY error code 0x8100 (communication) or 0x8210 (PDO/frame length), naming the frame.
    e = wait_for(lambda m: m.arbitration_id == EMCY
                 and (m.data[0] | (m.data[1] << 8)) in (0x8100, 0x8210)
                 and (m.data[4] | (m.data[5] << 8)) == can_id, 2.0)
    emcys.append(e)
    check("EMCY naming 0x%03X for %s" % (can_id, name), e is not None,
          "reason %d" % e.data[3] if e else "no EMCY")
    time.sleep(0.05)  # one EMCY per tick at most: let a tick pass between bad frames

no_reply = wait_for(lambda m: m.arbitration_id == REPLY and m.data[1] in (0x61, 0x62, 0x63, 0x64),
                    0.5)
check("no reply to malformed commands", no_reply is None)

r = command(0x07, 6)
check("firmware still answers after malformed frames", r is not None and decode_reply(r)["result"] == 0,
      str(decode_reply(r)) if r else "no reply")
if r:
    check("no fault latched", decode_reply(r)["faults"] == 0 and decode_reply(r)["state"] != "fault",
          str(decode_reply(r)))

st = status_frame()
check("status frame counts the malformed frames", st is not None and st["bad_frames"] >= len(bad),
      str(st))

# Let the path run out, then disable.
end = time.monotonic() + 30.0
state = None
while time.monotonic() < end:
    st = status_frame()
    state = st["state"] if st else None
    if state != "tracking":
        break
check("trajectory ran to its end (holding)", state == "holding", str(state))
r = command(0x02, 7)
check("disable accepted, state disabled",
      r is not None and decode_reply(r)["result"] == 0 and decode_reply(r)["state"] == "disabled",
      str(decode_reply(r)) if r else "no reply")
r = command(0x01, 8)
check("enable accepted, state holding",
      r is not None and decode_reply(r)["result"] == 0 and decode_reply(r)["state"] == "holding",
      str(decode_reply(r)) if r else "no reply")
r = command(0x03, 9)  # the path starts far from the end pose: refused (3)
check("start away from the path's first point refused (result 3 = start too far)",
      r is not None and decode_reply(r)["result"] == 3, str(decode_reply(r)) if r else "no reply")

send(0x000, [0x02, 0x00])  # NMT stop, all nodes: ends the run
print("malformed frames sent: %d" % len(bad), flush=True)
bus.shutdown()
sys.exit(1 if failures else 0)
