#!/usr/bin/env python3
"""Checks one hil scenario's results (docs/hil.md). usage: check_hil.py SCENARIO OUT_DIR BIN_DIR

lockstep  the gate path with `complete` over vcan in lockstep: every tick answered in time, the
          merged tick log and metrics byte-identical to the in-process run over the in-memory
          bus (ffdrive-fw --inproc, same seed); the candump log decodes frame by frame with one
          SYNC, one feedback and one command per tick and nothing refused.
client    python3-can talked to the firmware (can_client.py all PASS); the firmware counted the
          7 malformed frames by reason, answered no malformed command, kept running, no fault.
ifdown    under a real-time run the interface goes down and up, then is deleted and
          re-created: both programs report it (ENETDOWN, gone), reopen it, the feedback resumes
          and the watchdog has latched (safe).
ident     the identification data run over vcan (ffdrive-ident run --can, ffdrive-plant
          --torque-actual): every tick answered with feedback and torque actual (0x281 right
          after its 0x181, same SYNC), nothing refused; the data equal the in-process run's to
          the wire's resolution; identified from them, the held-out gate path's torque error
          meets the identification's bounds (docs/identification.md), as the in-process data's does.
errframes the lockstep run (hold 6 s after the path) while tests/hil/errframes_inject.sh sends 9
          real error frames with cansend: both programs counted exactly those (by class), went
          warning -> passive -> bus-off -> active -> warning -> active, each sent the EMCYs
          0x8100 0x8120 0x8140 0x8100 0x0000 in that order after their causes in the candump
          capture, warned in their statusword exactly while not error-active; the path
          completed without a fault, and the tick log and metrics are byte-identical to the
          in-process run (error frames do not change control).
pause     the lockstep run (hold 6 s after the path) while both programs are stopped together
          (SIGSTOP) for 8 s, twice, as a paused machine stops them: longer than the firmware's
          answer timeout (5 s) and the plant's idle timeout (3 s); neither timed the other out,
          and the run is the in-process one bit for bit, as the lockstep run.
stuck     lockstep gate run, the plant's J1 encoder stuck from millisecond 700 (J1 at 6.9 rad/s):
          kEncoderInvalid latched within 2 ticks (and first), category 0: the drive commanded
          off (disable voltage) from that tick on, its brakes closed; torque within limits.
blocked   lockstep gate run with link 2 blocked (Simbody): kFollowingError latched, the
          blocked link did not move, the other joints swung less than the 0.2 rad error bound
          and, settled, were held within 0.01 rad; commands within their limits.
image     the product image ffdrive_fw under QEMU (-icount) in the loop: its UART carries the
          frames to ffdrive-uart-bridge on vcan, ffdrive-plant (Simbody) is the drive and
          image_client.py drives the gate path with complete (all PASS); the image's report
          (semihosting) shows every tick with its feedback, no lockstep timeout, no fault, no
          UART loss; the candump capture decodes to one SYNC, one feedback and one command per
          tick, nothing refused; against the host float build's in-process run of the same
          scenario (same parameters, enable and start ticks), the drive's torque per tick within
          1e-4 of each joint's peak and the max joint errors within 1 %. Tick times at the
          modelled clock are reported, and 0 overruns asserted on both boards (the M4F at
          125 M instructions/s, the M3 at 62.5: below a 72 MHz Cortex-M3); no fixed-point
          range event in the set-up or the run.
realtime  10.5 s of 1 ms timer ticks, judged on what the code guarantees whatever the scheduler
          did (fw_ticks.txt, one line per tick): the run completes; the controller's count of
          ticks without fresh feedback equals the gaps the session saw; kWatchdog latches at
          exactly the tick a gap first exceeds the watchdog's tolerance (T_wd + 1) and never
          before, no other fault ever; no torque commanded (controlword other than enable
          operation) on a tick beyond T_wd without feedback; once latched, the fault and its
          hold (quick stop, or shutdown once it ran out) stay to the end; no gap beyond T_wd:
          the path completes without a fault; torque commands finite and inside their limits.
          Timing quality (deadline misses, late feedback, SYNCs heard) is reported, not judged.
"""
import os
import subprocess
import sys

scenario, out, bindir = sys.argv[1], sys.argv[2], sys.argv[3]
fw = os.path.join(bindir, "ffdrive-fw")
failures = []


def check(name, ok, detail=""):
    print(("PASS " if ok else "FAIL ") + name + ((": " + str(detail)) if detail != "" else ""))
    if not ok:
        failures.append(name)


def report(name):
    r = {}
    with open(os.path.join(out, name)) as f:
        for line in f:
            if "=" in line:
                k, v = line.rstrip("\n").split("=", 1)
                r[k] = v
    return r


def decode():
    p = subprocess.run([fw, "--decode", os.path.join(out, "can.log")], capture_output=True,
                       text=True)
    check("candump log decodes", p.returncode == 0, p.stderr.strip())
    lines = p.stdout.splitlines()
    with open(os.path.join(out, "decoded.txt"), "w") as f:
        f.write(p.stdout)
    return lines


def count(lines, text):
    return sum(1 for l in lines if text in l)


def same_bytes(a, b):
    with open(a, "rb") as fa, open(b, "rb") as fb:
        return fa.read() == fb.read()


def csv_rows(path):
    """Header and rows of a numeric CSV; '#' lines (a data file's payload line) are not rows."""
    with open(path) as f:
        lines = [line for line in f if line.strip() and not line.startswith("#")]
    head = lines[0].strip().split(",")
    return head, [[float(x) for x in line.split(",")] for line in lines[1:]]


def run_tool(args, name):
    p = subprocess.run(args, capture_output=True, text=True)
    check(name, p.returncode == 0, (p.stdout + p.stderr).strip()[-400:] if p.returncode else "")
    return p


WATCHDOG = 0x80
STATE_FAULT = 5
CW_ENABLE_OPERATION, CW_QUICK_STOP, CW_SHUTDOWN = 0x000F, 0x0002, 0x0006


def check_gap_reactions(tolerance):
    """The documented reaction to every feedback gap of a real-time run, tick by tick
    (fw_ticks.txt). Returns the tick the watchdog latched at (None: it did not)."""
    with open(os.path.join(out, "fw_ticks.txt")) as f:
        head = f.readline().split()
        rows = [dict(zip(head, l.split())) for l in f if l.strip()]
    gap, read_once, expect_latch, latched_at = 0, False, None, None
    wrong_count, early, other, torque_blind, left_hold = [], [], [], [], []
    for k, r in enumerate(rows):
        fresh = r["fresh"] == "1"
        read_once = read_once or fresh
        gap = 0 if fresh else (gap + 1 if read_once else 0)
        faults, cw, state = int(r["faults"], 16), int(r["controlword"], 16), int(r["state"])
        if int(r["stale_ticks"]) != gap:
            wrong_count.append(k)
        if gap > tolerance and expect_latch is None:
            expect_latch = k
        if faults & WATCHDOG and latched_at is None:
            latched_at = k
        if faults & ~WATCHDOG:
            other.append((k, hex(faults)))
        if gap > tolerance and cw == CW_ENABLE_OPERATION:
            torque_blind.append(k)
        if latched_at is not None and (state != STATE_FAULT or not faults & WATCHDOG or
                                       cw not in (CW_QUICK_STOP, CW_SHUTDOWN)):
            left_hold.append((k, state, hex(faults), hex(cw)))
    longest = max((int(r["stale_ticks"]) for r in rows), default=0)
    print("gap reactions: %d ticks, longest gap %d ticks (tolerance %d), gap beyond it first at "
          "tick %s, watchdog latched at tick %s" % (len(rows), longest, tolerance, expect_latch,
                                                    latched_at))
    check("one trace line per tick", len(rows) == ticks, "%d of %d" % (len(rows), ticks))
    check("the controller counted every gap the session saw", not wrong_count,
          "ticks %s" % wrong_count[:5])
    check("watchdog latched exactly at the tick a gap first exceeded T_wd (T_wd + 1), never before",
          latched_at == expect_latch, "expected %s, latched %s" % (expect_latch, latched_at))
    check("no fault but the watchdog", not other, other[:5])
    check("no torque commanded beyond T_wd without feedback", not torque_blind, torque_blind[:5])
    check("once latched: fault state and its hold (quick stop, then shutdown) to the end",
          not left_hold, left_hold[:5])
    return latched_at


def check_ident():
    import json
    import re
    ident = os.path.join(bindir, "ffdrive-ident")
    with open(os.path.join(out, "fw.out")) as f:
        text = f.read()
    print(text.strip())
    m = re.search(r"(\d+) ticks, torque actual in (\d+), (\d+) frames refused, (\d+) stale", text)
    check("data run over vcan completed", m is not None, text[-300:])
    if m is None:
        return
    ticks, torque, refused, stale = (int(x) for x in m.groups())
    check("every tick had the drive's torque actual", torque == ticks, "%d of %d" % (torque, ticks))
    check("nothing refused, nothing stale", refused == 0 and stale == 0, (refused, stale))
    plant = report("plant_report.txt")
    check("plant answered every SYNC, feedback and torque actual",
          int(plant["syncs"]) == ticks and int(plant["torque_frames"]) == ticks and
          int(plant["commands"]) == ticks and plant["held_ticks"] == "0" and
          plant["rejected"] == "0", {k: plant[k] for k in ("syncs", "torque_frames", "commands")})
    lines = decode()
    check("one torque actual per tick in the candump log",
          count(lines, " drive torque actual ") == ticks, count(lines, " drive torque actual "))
    check("nothing refused in the log", count(lines, "REFUSED") == 0, count(lines, "REFUSED"))
    # Each 0x281 follows its SYNC's 0x181 (same sync counter), before the command.
    last_fb, misordered = None, 0
    for l in lines:
        if " drive feedback " in l:
            last_fb = re.search(r" sync=(\d+)", l).group(1)
        elif " drive torque actual " in l:
            if re.search(r" sync=(\d+)", l).group(1) != last_fb:
                misordered += 1
            last_fb = None
    check("torque actual right after the feedback of the same SYNC", misordered == 0, misordered)

    # The same excitation in-process (sim/ident.cpp run_points, same seed and noise).
    exc = os.path.join(out, "excitation.csv")
    inproc = os.path.join(out, "data_inproc.csv")
    run_tool([ident, "run", "--excitation", exc, "--seed", "1", "--quiet", "--out", inproc],
             "in-process data run")
    hc, a = csv_rows(os.path.join(out, "data_can.csv"))
    hi, b = csv_rows(inproc)
    check("same columns and rows as in-process", hc == hi and len(a) == len(b),
          "%d vs %d rows" % (len(a), len(b)))
    if hc != hi or len(a) != len(b):
        return
    dq = max(abs(x[c] - y[c]) for x, y in zip(a, b) for c in range(1, 7))
    worst_rms, worst_max = 0.0, 0.0
    for c in range(7, 13):
        peak = max(abs(y[c]) for y in b)
        d = [x[c] - y[c] for x, y in zip(a, b)]
        worst_rms = max(worst_rms, (sum(e * e for e in d) / len(d)) ** 0.5 / peak)
        worst_max = max(worst_max, max(abs(e) for e in d) / peak)
    print("vcan vs in-process: max |dq| %.3g rad; dtau RMS %.3g, max %.3g of the joint's peak"
          % (dq, worst_rms, worst_max))
    check("same time stamps", all(x[0] == y[0] for x, y in zip(a, b)))
    # The wire carries commands and torques at 1 uN·m; the closed loop spreads that a little.
    # 0.1 % of peak RMS is 50x below the identification's 5 % bound.
    check("angles within 1e-5 rad of the in-process run", dq <= 1e-5, dq)
    check("torques within 0.1 % (RMS) and 1 % (max) of each joint's peak",
          worst_rms <= 1e-3 and worst_max <= 1e-2, (worst_rms, worst_max))

    results = {}
    for tag, data in (("can", os.path.join(out, "data_can.csv")), ("inproc", inproc)):
        d = os.path.join(out, "id_" + tag)
        run_tool([ident, "identify", "--data", data, "--out", d, "--truth-seed", "1",
                  "--excitation", exc], "identify from the %s data" % tag)
        v = os.path.join(out, "val_" + tag)
        run_tool([ident, "validate", "--params", os.path.join(d, "params.ffp"), "--out", v,
                  "--seed", "1", "--no-tracking"], "validate the %s identification" % tag)
        with open(os.path.join(v, "validation.json")) as f:
            results[tag] = json.load(f)
    err, lim = results["can"]["rel_rms_error"], results["can"]["rel_rms_limit"]
    print("held-out gate path, rel. RMS torque error (vcan data): " +
          " ".join("J%d %.2f %%" % (j + 1, 100 * e) for j, e in enumerate(err)))
    check("identified over vcan: J1-3 <= 5 %, J4-6 <= 10 % of peak",
          all(e <= l for e, l in zip(err, lim)) and lim == [0.05] * 3 + [0.1] * 3, err)
    diff = max(abs(x - y) for x, y in zip(err, results["inproc"]["rel_rms_error"]))
    check("same result as from the in-process data (within 0.2 points)", diff <= 0.002, diff)


def check_errframes(lines):
    with open(os.path.join(out, "inject.txt")) as f:
        print(f.read().rstrip())
    total = sum(INJECTED_BY_CLASS.values())
    for who, r in (("firmware", rep), ("plant", plant)):
        got = {c: int(r["port_err_" + c]) for c in list(INJECTED_BY_CLASS) + list(OTHER_CLASSES)}
        want = dict(INJECTED_BY_CLASS, **{c: 0 for c in OTHER_CLASSES})
        check("%s counted the %d injected error frames" % (who, total),
              int(r["port_error_frames"]) == total and int(r["bus_rx_errors"]) == total,
              "port %s, node %s" % (r["port_error_frames"], r["bus_rx_errors"]))
        check("%s counted them by class" % who, got == want, got)
        states = {s: int(r["port_to_" + s]) for s in STATES_ENTERED}
        check("%s port entered each state as injected" % who,
              states == STATES_ENTERED and int(r["port_state_changes"]) == 6, states)
        node = {s: int(r["bus_to_" + s]) for s in STATES_ENTERED}
        check("%s reported every transition (6) and sent 5 EMCYs" % who,
              node == STATES_ENTERED and r["bus_transitions"] == "6" and
              r["bus_emcy_sent"] == "5" and r["bus_error_bursts"] == "0", node)
        check("%s back to error-active at the end" % who, r["bus_state"] == "error-active",
              r["bus_state"])
    check("firmware received the drive's 5 EMCYs", rep["drive_emcy"] == "5", rep["drive_emcy"])
    check("no frame refused by either node", rep["rejected"] == "0" and plant["rejected"] == "0")

    # The capture, in order: error frames, each node's bus-state EMCYs, statuswords.
    errs = [i for i, l in enumerate(lines) if " CAN error frame " in l]
    check("capture holds the %d error frames" % total, len(errs) == total, len(errs))
    sync_idx = [i for i, l in enumerate(lines) if " SYNC counter=" in l]
    check("every error frame landed while the run was going",
          len(errs) == total and sync_idx and sync_idx[0] < errs[0] and errs[-1] < sync_idx[-1])
    classes = [l.split("class=")[1].split()[0] for l in (lines[i] for i in errs)]
    if errs:
        at = [sum(1 for i in sync_idx if i < e) for e in (errs[0], errs[-1])]
        print("error frames %s between SYNC %d and %d of %d" %
              (" ".join(classes), at[0], at[1], len(sync_idx)))

    def stamp(line):
        return float(line.split()[0])

    latencies = []
    for node, name in ((0x10, "firmware"), (0x01, "drive")):
        tag = "EMCY node=0x%02X " % node
        emcy = [i for i, l in enumerate(lines) if tag in l and "reason=ok" in l]
        seq = []
        for i in emcy:
            f = lines[i]
            seq.append((int(f.split("code=")[1].split()[0], 16),
                        int(f.split("id/faults=")[1].split()[0], 16)))
        check("%s bus-state EMCYs in order %s" % (name, ["0x%04X" % c for c, _ in EMCY_SEQUENCE]),
              seq == EMCY_SEQUENCE, ["0x%04X/%d" % x for x in seq])
        if seq != EMCY_SEQUENCE or len(errs) != total:
            continue
        after = all(errs[c] < e for c, e in zip(EMCY_CAUSE, emcy))
        check("%s: each EMCY after the error frame that caused it" % name, after)
        latencies += [stamp(lines[e]) - stamp(lines[errs[c]]) for c, e in zip(EMCY_CAUSE, emcy)]
        # Statusword warning bit (0x0080) while not error-active: between the first EMCY
        # (warning) and 0x8140 (recovered), and between the 2nd 0x8100 and 0x0000.
        if node == 0x10:
            words = [(i, int(l.split("statusword=")[1].split()[0], 16)) for i, l in
                     enumerate(lines) if " firmware status " in l]
        else:
            words = [(i, int(l.split("statusword=")[1].split()[0], 16)) for i, l in
                     enumerate(lines) if " drive feedback " in l]
        inside = [w for i, w in words if emcy[0] < i < emcy[2] or emcy[3] < i < emcy[4]]
        check("%s statusword warns while not error-active (%d frames)" % (name, len(inside)),
              len(inside) > 0 and all(w & 0x0080 for w in inside))
        if node == 0x01:
            # The drive warns for nothing else in lockstep (no late command): clear elsewhere.
            outside = [w for i, w in words if i < emcy[0] or emcy[2] < i < emcy[3] or
                       i > emcy[4]]
            check("drive statusword without warning while error-active (%d frames)" %
                  len(outside), len(outside) > 0 and not any(w & 0x0080 for w in outside))
    if latencies:
        print("error frame -> EMCY: max %.1f ms, mean %.1f ms over %d" %
              (1e3 * max(latencies), 1e3 * sum(latencies) / len(latencies), len(latencies)))


def rows_file(name):
    """The exact per-tick rows (sim::write_rows_exact): ints, then C99 hex floats."""
    rows = []
    with open(os.path.join(out, name)) as f:
        for line in f:
            if line.startswith("#"):
                continue
            t = line.split()
            rows.append(t)
    return rows


def check_plant_fault(ticks):
    fw_rows = rows_file("fw_rows.txt")
    check("one row per tick", len(fw_rows) == ticks, len(fw_rows))
    faults = [int(r[1]) for r in fw_rows]
    first = next((k for k, f in enumerate(faults) if f != 0), None)
    check("a fault latched", first is not None)
    if first is None:
        return
    print("first fault 0x%x at tick %d" % (faults[first], first))
    with open(os.path.join(out, "fw_log.txt")) as f:
        fw_log = f.read()
    name = {"stuck": "encoder invalid (stop category 0)",
            "blocked": "following error (stop category 1)"}[scenario]
    check("the firmware's event log names the fault at its tick",
          ("tick %d: fault latched: %s" % (first, name)) in fw_log, fw_log.strip()[:300])
    if scenario == "stuck":
        stuck_ms = 700
        check("kEncoderInvalid first, alone", faults[first] == 0x1, hex(faults[first]))
        check("flagged within 2 ticks of the first repeated reading",
              stuck_ms <= first <= stuck_ms + 2, first - stuck_ms)
        import re
        after = []  # controlwords of the commands from the latch tick on (seq = tick)
        for l in decode():
            m = re.search(r" drive command seq=(\d+) .*controlword=(0x[0-9A-F]{4})", l)
            if m and int(m.group(1)) >= first:
                after.append(m.group(2))
        check("category 0: every command from the latch on is disable voltage (0x0000)",
              len(after) > 0 and set(after) == {"0x0000"}, sorted(set(after)))
        plant = report("plant_report.txt")
        check("the drive's holding brakes closed", int(plant["brake_engagements"]) == 1,
              plant["brake_engagements"])
    else:
        check("kFollowingError latched", (faults[first] & 0x4) != 0, hex(faults[first]))
        plant_rows = rows_file("plant_rows.txt")
        # plant half: saturation mask, time, q_link_true[6], ...
        q = [[float.fromhex(x) for x in r[2:8]] for r in plant_rows]
        j2 = max(abs(v[1] - q[0][1]) for v in q)
        check("the blocked link 2 did not move", j2 <= 1e-9, j2)
        # Link 2 stops dead while J3 and J5 swing at up to 3 rad/s: the category-1 hold takes
        # the shock (the other links swing out and back, up to 0.073 rad here) — never
        # further than the 0.2 rad following-error bound that latched the fault — and once
        # settled (100 ticks) holds each joint within 0.01 rad (docs/reliability.md).
        settle = first + 100
        for j in (0, 2, 3, 4, 5):
            swing = max(abs(q[k][j] - q[first][j]) for k in range(first, len(q)))
            held = max(abs(q[k][j] - q[settle][j]) for k in range(settle, len(q)))
            check("J%d: swing after the latch <= 0.2 rad, then held within 0.01 rad" % (j + 1),
                  swing <= 0.2 and held <= 0.01, "swing %.4f, held within %.2e" % (swing, held))


def hil_env(key):
    with open(os.path.join(out, "hil.env")) as f:
        for line in f:
            if line.startswith(key + "="):
                return line.rstrip("\n").split("=", 1)[1].strip('"')
    raise KeyError(key + " not in hil.env")


def image_report():
    """The image's report: key=value lines after 'ffdrive_fw report' in QEMU's output."""
    r, on = {}, False
    with open(os.path.join(out, "fw.out")) as f:
        for line in f:
            line = line.rstrip("\n")
            if line == "ffdrive_fw report":
                on = True
            elif on and "=" in line:
                k, v = line.split("=", 1)
                r[k] = v
    return r


def compiled_param_file(path):
    """The parameter file compiled into the image, written back as a .ffp for the host run."""
    import re
    hdr = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "firmware",
                       "include", "ffdrive", "params", "compiled_params.hpp")
    with open(hdr) as f:
        text = f.read()
    body = text[text.index("kCompiledParamFile"):]
    body = body[body.index("{") + 1:body.index("}")]
    data = bytes(int(x, 16) for x in re.findall(r"0x([0-9A-Fa-f]{2})", body))
    with open(path, "wb") as f:
        f.write(data)
    return len(data)


def hexrows(path):
    rows = []
    with open(path) as f:
        for line in f:
            if not line.startswith("#"):
                rows.append(line.split())
    return rows


def check_image():
    machine = hil_env("HIL_QEMU_MACHINE")
    icount = int(hil_env("HIL_ICOUNT"))
    with open(os.path.join(out, "client.txt")) as f:
        client = f.read()
    print(client.strip())
    check("client: every check passed", "FAIL" not in client and client.count("PASS") >= 8)
    with open(os.path.join(out, "fw.out")) as f:
        fw_out = f.read()
    check("image printed PASS", "\nPASS\n" in fw_out, fw_out[-300:])
    r = image_report()
    plant = report("plant_report.txt")
    ticks = int(r["ticks"])
    print("image: " + ", ".join("%s=%s" % kv for kv in r.items()))
    check("image: no fault, ends holding", r["faults"] == "0" and r["final_state"] == "2",
          "faults %s state %s" % (r["faults"], r["final_state"]))
    check("image: every tick had the feedback of its SYNC (lockstep)",
          r["feedback_on_time"] == r["ticks"] and r["feedback_late"] == "0" and
          r["lockstep_timeouts"] == "0", "%s of %d" % (r["feedback_on_time"], ticks))
    check("image: UART and framing lost nothing", r["uart_rx_overruns"] == "0" and
          r["uart_rx_lost"] == "0" and r["serial_dropped"] == "0" and
          r["serial_tx_full"] == "0" and r["send_failures"] == "0")
    check("image: nothing refused (frames, commands)",
          r["rejected"] == "0" and r["commands_refused"] == "0", r["rejected"])
    # The client's NMT stop ends the plant; the image's last tick may still run (its feedback
    # came before the stop) and send a command nobody applies: that one.
    check("plant applied every command (the last may come after its NMT stop)",
          int(plant["commands"]) in (ticks - 1, ticks) and plant["held_ticks"] == "0",
          "%s commands, %d ticks" % (plant["commands"], ticks))
    # Virtual time: SysTick counts at systick_hz of virtual time, 2^shift ns per instruction.
    hz = int(r["systick_hz"])
    ns_per_count = 1e9 / hz
    ips = 1e9 / (1 << icount)
    mean_us = int(r["tick_counts_mean"]) * ns_per_count * 1e-3
    max_us = int(r["tick_counts_max"]) * ns_per_count * 1e-3
    print("timing: -icount shift=%d models %.1f M instructions/s; tick mean %.1f us (%d "
          "instructions), max %.1f us (%d instructions) of a %d us period; overruns %s" % (
              icount, ips * 1e-6, mean_us, mean_us * 1e-6 * ips, max_us, max_us * 1e-6 * ips,
              int(r["period_counts"]) * ns_per_count * 1e-3, r["overruns"]))
    check("image at its modelled clock: 0 overruns", r["overruns"] == "0", r["overruns"])
    check("no fixed-point range event (set-up, run)",
          r["setup_range_events"] == "0" and r["range_events"] == "0",
          "%s, %s" % (r["setup_range_events"], r["range_events"]))

    lines = decode()
    syncs = count(lines, " SYNC counter=")
    check("one SYNC per tick in the candump log", syncs in (ticks, ticks + 1), syncs)
    check("one drive feedback per tick", count(lines, " drive feedback ") in (ticks, ticks + 1))
    check("one drive command per tick", count(lines, " drive command ") == ticks)
    check("nothing refused in the log", count(lines, "REFUSED") == 0, count(lines, "REFUSED"))

    # The host float build's run of the same scenario: in process, the compiled-in parameters,
    # the image's settle between enable and start; aligned at the enable tick.
    e_i, s_i = int(r["enable_tick"]), int(r["start_tick"])
    inproc = os.path.join(out, "inproc")
    os.makedirs(inproc, exist_ok=True)
    ffp = os.path.join(out, "compiled_params.ffp")
    compiled_param_file(ffp)
    settle = s_i - e_i
    for attempt in range(2):
        p = subprocess.run([fw, "--inproc", "--method", "complete", "--seed", "1", "--quiet",
                            "--params", ffp, "--settle-s", "%.3f" % (settle * 1e-3),
                            "--after-stop-s", "0.4", "--out", inproc],
                           capture_output=True, text=True)
        check("host float run in process (attempt %d)" % (attempt + 1), p.returncode == 0,
              (p.stdout + p.stderr)[-400:])
        fwr = hexrows(os.path.join(inproc, "fw_rows.txt"))
        states = [int(t[0]) for t in fwr]
        e_h = next(k for k, st in enumerate(states) if st in (2, 3))
        s_h = next(k for k, st in enumerate(states) if st == 3)
        if s_h - e_h == s_i - e_i:
            break
        settle += (s_i - e_i) - (s_h - e_h)
    check("same enable-to-start ticks as the image", s_h - e_h == s_i - e_i,
          "host %d, image %d" % (s_h - e_h, s_i - e_i))
    # The image's commands from the capture (motor side, 1 uN*m on the wire: target + offset
    # is the command) and the feedback it got, one per tick in SYNC order.
    cmds, feedback = [], []
    for l in lines:
        if " drive command " in l or " drive feedback " in l:
            f = dict(t.split("=", 1) for t in l.split() if "=" in t)
            if " drive command " in l:
                cmds.append([(int(round(float(a) * 1e3)) + int(round(float(b) * 1e3))) * 1e-6
                             for a, b in zip(f["target_mNm"].split(","),
                                             f["offset_mNm"].split(","))])
            else:
                feedback.append("%d %s" % (int(f["statusword"], 16), f["pos"].replace(",", " ")))
    # The host float controller on the image's own readings: the same torques, to float
    # rounding (FMA contraction and sinf differ between the builds) and the wire's 1 uN*m.
    fb_file = os.path.join(out, "image_feedback.txt")
    with open(fb_file, "w") as f:
        f.write("\n".join(feedback[:ticks]) + "\n")
    rp_file = os.path.join(out, "replay_torques.txt")
    run_tool([os.environ.get("IMAGE_REPLAY", "image_replay"), "--params", ffp, "--feedback",
              fb_file, "--enable-tick", str(e_i), "--start-tick", str(s_i), "--out", rp_file],
             "host float controller replayed on the image's feedback")
    rp = hexrows(rp_file)
    check("replay: one tick per image tick, same states",
          len(rp) == ticks and int(rp[s_i][0]) == 3 and int(rp[-1][0]) == 2, len(rp))
    worst = []
    for j in range(6):
        peak = max(abs(float.fromhex(t[1 + j])) for t in rp)
        d = max(abs(cmds[k][j] - float.fromhex(rp[k][1 + j])) for k in range(len(rp)))
        worst.append((d, peak))
    rel = max(d / p for d, p in worst)
    detail = " ".join("%.2e" % (d / p) for d, p in worst)
    if machine == "mps2-an386":
        check("M4F: commanded torque per tick within 1e-4 of each joint's peak of the host "
              "float controller on the same readings", rel <= 1e-4, detail)
    else:
        print("info: M3 fixed point against the host float controller on the same readings: "
              "torque per tick within %s of each joint's peak (by joint)" % detail)
    # Closed loop: the host float run's own commands, reported (the two arms differ by an
    # encoder count at times, which the D term turns into up to ~1e-2 N*m).
    tau_h = lambda k, j: float.fromhex(fwr[k][56 + j])
    n = min(len(cmds) - e_i, len(fwr) - e_h)
    check("the image's run covers the host run's path and hold", n >= len(fwr) - e_h - 1,
          "%d of %d ticks" % (n, len(fwr) - e_h))
    gear = [float(x) for x in dict(l.split("=", 1) for l in p.stdout.splitlines()
                                   if "=" in l)["gear_ratio"].split(",")]
    loop = []
    for j in range(6):
        peak = max(abs(tau_h(k + e_h, j)) for k in range(n))
        loop.append(max(abs(cmds[k + e_i][j] * gear[j] - tau_h(k + e_h, j))
                        for k in range(n)) / peak)
    print("info: closed loop, image vs host float run: commanded torque within %s of each "
          "joint's peak" % " ".join("%.2e" % w for w in loop))
    pi = hexrows(os.path.join(out, "plant_rows.txt"))
    ph = hexrows(os.path.join(inproc, "plant_rows.txt"))
    n = min(n, len(pi) - e_i, len(ph) - e_h)
    qt = lambda row, j: float.fromhex(row[2 + j])  # plant rows: mask, time, q_link_true x6, ...
    # Max joint errors while tracking and after: the controller's reference (host rows) minus
    # the arm's link angle, per joint.
    qref = lambda k, j: float.fromhex(fwr[k][2 + j])
    err_i, err_h = [], []
    for j in range(6):
        err_h.append(max(abs(qref(k + e_h, j) - qt(ph[k + e_h], j))
                         for k in range(s_h - e_h, n)))
        err_i.append(max(abs(qref(k + e_h, j) - qt(pi[k + e_i], j))
                         for k in range(s_h - e_h, n)))
    rel = [abs(a - b) / b for a, b in zip(err_i, err_h)]
    check("max joint errors within 1 % of the host float run's", max(rel) <= 0.01,
          "image %s host %s (rad)" % (" ".join("%.3e" % e for e in err_i),
                                      " ".join("%.3e" % e for e in err_h)))


if scenario == "image":
    check_image()
    print("%d failed" % len(failures))
    sys.exit(1 if failures else 0)

if scenario == "ident":
    check_ident()
    print("%d failed" % len(failures))
    sys.exit(1 if failures else 0)

rep = report("fw_report.txt")
plant = report("plant_report.txt")
ticks = int(rep["ticks"])
print("firmware: " + ", ".join("%s=%s" % (k, rep[k]) for k in (
    "mode", "scheduling", "ticks", "deadline_misses", "feedback_late", "max_late_run",
    "rtt_mean_us", "rtt_max_us", "rejected", "port_error_frames", "bus_transitions",
    "final_state", "faults")))
if scenario in ("realtime", "ifdown"):
    # Real time on one UML CPU: timing quality is reported, not judged (docs/hil.md).
    print("timing: plant heard %s of %d SYNCs (%s gaps); feedback on time %s, late %s; "
          "deadline misses %s; longest period %s us" % (
              plant["syncs"], ticks, plant["sync_gaps"], rep["feedback_on_time"],
              rep["feedback_late"], rep["deadline_misses"], rep.get("period_max_us", "?")))
elif scenario == "client":
    # The client's NMT stop ends both programs; it may reach the drive after the firmware's
    # last SYNC, whose tick then never runs (the firmware ends in the wait): that one SYNC.
    check("plant answered every SYNC (the last may be overtaken by the client's NMT stop)",
          int(plant["syncs"]) in (ticks, ticks + 1), "%s SYNCs, %d ticks" % (plant["syncs"], ticks))
else:
    check("plant answered every SYNC", int(plant["syncs"]) == ticks, plant["syncs"])

limits = [float(x) for x in rep["torque_limit_Nm"].split(",")]
peaks = [float(x) for x in rep["max_abs_torque_Nm"].split(",")]
check("torque commands finite and within limits",
      all(p == p and p <= l * (1 + 1e-6) for p, l in zip(peaks, limits)),
      "peak %s limit %s" % (peaks, limits))

# tests/hil/errframes_inject.sh: what it sends, by class (SocketCanStats counters), and what
# the nodes must make of it. The hold after the path: HIL_AFTER_STOP_S, written by
# scripts/hil-run.sh into OUT_DIR/hil.env for the run inside UML (one value for both sides).

AFTER_STOP_S = hil_env("HIL_AFTER_STOP_S") if scenario in ("errframes", "pause") else ""
INJECTED_BY_CLASS = {"controller": 4, "protocol": 3, "bus_off": 1, "restarted": 1}
OTHER_CLASSES = ("tx_timeout", "lost_arbitration", "transceiver", "ack", "bus_error", "other")
STATES_ENTERED = {"error_warning": 2, "error_passive": 1, "bus_off": 1, "error_active": 2}
# (EMCY code, state entered: 0 active, 1 warning, 2 passive, 3 bus-off); none entering bus-off.
EMCY_SEQUENCE = [(0x8100, 1), (0x8120, 2), (0x8140, 0), (0x8100, 1), (0x0000, 0)]
# Index (0-based, among the error frames) of the frame that causes each EMCY.
EMCY_CAUSE = [0, 2, 5, 7, 8]

if scenario == "pause":
    with open(os.path.join(out, "inner.log")) as f:
        inner = f.read()
    check("both programs stopped and continued twice while the run went",
          inner.count("hil: stopped both programs") == 2 and
          inner.count("hil: continued both") == 2,
          [l for l in inner.splitlines() if "both" in l or "ended before" in l])
    check("the plant did not time the firmware out", plant["idle_timeout"] == "0",
          plant["idle_timeout"])
    # Where the stops fell is the scheduler's choice: inside a tick's wait for the drive (the
    # firmware's answer timeout tried) shows as a round trip of 8 s or more.
    print("info: longest SYNC-to-answer round trip %s us (a stop inside a tick's wait: >= 8e6)"
          % rep["rtt_max_us"])

if scenario in ("lockstep", "errframes", "pause"):
    check("trajectory completed, no fault", rep["completed"] == "1" and rep["faults"] == "0x0",
          rep["final_state"])
    check("every tick had its feedback (lockstep)",
          rep["feedback_late"] == "0" and int(rep["feedback_on_time"]) == ticks)
    check("drive applied every command", int(plant["commands"]) == ticks and
          plant["held_ticks"] == "0", plant["commands"])
    p = subprocess.run([fw, "--merge", out, "--quiet"], capture_output=True, text=True)
    check("rows merge", p.returncode == 0, p.stderr.strip())
    inproc = os.path.join(out, "inproc")
    os.makedirs(inproc, exist_ok=True)
    extra = ["--after-stop-s", AFTER_STOP_S] if AFTER_STOP_S else []
    p = subprocess.run([fw, "--inproc", "--method", "complete", "--seed", "1", "--quiet",
                        "--out", inproc] + extra, capture_output=True, text=True)
    check("in-process run over the memory bus", p.returncode == 0, p.stdout + p.stderr)
    for name in ("fw_rows.txt", "plant_rows.txt", "log.csv", "metrics.json"):
        check("%s bit-identical to the in-process run" % name,
              same_bytes(os.path.join(out, name), os.path.join(inproc, name)))
    lines = decode()
    check("one SYNC per tick in the candump log", count(lines, " SYNC counter=") == ticks,
          count(lines, " SYNC counter="))
    check("one drive feedback per tick", count(lines, " drive feedback ") == ticks)
    check("one drive command per tick", count(lines, " drive command ") == ticks)
    check("torque applied (controlword 0x000F)", count(lines, "controlword=0x000F") > ticks // 2)
    check("nothing refused in the log", count(lines, "REFUSED") == 0, count(lines, "REFUSED"))
    print("sample:\n  " + "\n  ".join(l for l in lines[:400] if "drive command" in l
                                       and "0x000F" in l)[:600])
    with open(os.path.join(out, "fw_log.txt")) as f:
        fw_log = [l.split(": ", 1)[1] for l in f.read().splitlines()]
    if scenario == "errframes":
        check_errframes(lines)
        # One event-log line per tick in which the bus state moved (two changes read in one
        # tick show as the later one): it went to bus-off and ended error-active.
        states = [l for l in fw_log if l.startswith("CAN bus state: ")]
        check("event log: the bus states, ending error-active, nothing else",
              "CAN bus state: bus-off" in states and states[-1] == "CAN bus state: error-active"
              and len(states) == len(fw_log), fw_log)
    else:
        check("event log empty (no fault, nothing to report)", fw_log == [], fw_log)

elif scenario == "client":
    with open(os.path.join(out, "client.txt")) as f:
        text = f.read()
    print(text)
    check("client: all checks passed", "FAIL" not in text and text.count("PASS") >= 20,
          text.count("PASS"))
    check("firmware counted the 7 malformed frames", rep["rejected"] == "7", rep["rejected"])
    check("firmware kept running, no fault", rep["final_state"] != "fault" and
          rep["faults"] == "0x0", rep["final_state"])
    lines = decode()
    check("decoder names commands and replies",
          count(lines, " command status-request ") >= 2 and count(lines, " reply ") >= 8)
    check("decoder shows the malformed frames refused with a reason",
          count(lines, "REFUSED (") >= 7, count(lines, "REFUSED ("))

elif scenario == "realtime":
    misses = int(rep["deadline_misses"])
    tolerance = int(rep["watchdog_ticks"])
    late = int(rep["max_late_run"])
    print("deadline misses: %d in %d ticks; longest run without feedback: %d ticks "
          "(watchdog tolerance %d)" % (misses, ticks, late, tolerance))
    check("at least 10 s of 1 ms ticks", ticks >= 10000, ticks)
    lines = decode()
    status = [l for l in lines if " firmware status " in l]
    check("status frames report the deadline-miss count",
          len(status) >= ticks // 20 and all("deadline_misses=" in l for l in status),
          len(status))
    check("the run completed its 10.5 s", ticks == 10500, ticks)
    latched_at = check_gap_reactions(tolerance)
    if latched_at is None:
        check("no gap beyond the watchdog's tolerance: no fault, path completed",
              rep["faults"] == "0x0" and rep["final_state"] != "fault" and
              rep["completed"] == "1", "%s %s" % (rep["final_state"], rep["faults"]))
elif scenario == "ifdown":
    fwp = {k: int(rep[k]) for k in ("port_network_down", "port_gone", "port_reopens")}
    print("firmware port:", fwp, "plant port:",
          {k: plant[k] for k in ("port_network_down", "port_gone", "port_reopens")})
    check("firmware ran its 5 s through the outage", ticks == 5000, ticks)
    check("firmware saw the link down (ENETDOWN)", fwp["port_network_down"] >= 1)
    check("firmware saw the interface gone and reopened it",
          fwp["port_gone"] >= 1 and fwp["port_reopens"] >= 1)
    check("plant saw the interface gone and reopened it",
          int(plant["port_gone"]) >= 1 and int(plant["port_reopens"]) >= 1)
    latched_at = check_gap_reactions(int(rep["watchdog_ticks"]))
    check("the outage latched the watchdog (safe)", latched_at is not None, rep["faults"])
    with open(os.path.join(out, "fw_ticks.txt")) as f:
        fresh_end = sum(1 for l in f.read().splitlines()[1:][-1000:] if l.split()[1] == "1")
    check("feedback resumed after the reopen (fresh feedback in the last 1000 ticks)",
          fresh_end > 0, "%d of the last 1000 ticks fresh" % fresh_end)
    lines = decode()
    check("capture after the re-creation holds traffic", count(lines, " SYNC counter=") > 1000,
          count(lines, " SYNC counter="))
elif scenario in ("stuck", "blocked"):
    check_plant_fault(ticks)
else:
    check("known scenario", False, scenario)

print("%d failed" % len(failures))
sys.exit(1 if failures else 0)
