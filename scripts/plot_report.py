#!/usr/bin/python3
"""PNG plots of an experiment run in the manner of the paper's Fig. 6-10.

Usage: /usr/bin/python3 scripts/plot_report.py DIR [--methods pd,gravity,complete]

Reads DIR/manifest.json (written by ffdrive-sim) and only the files it lists: each method's CSV
(ffdrive::sim::write_csv, one row per 1 ms tick), checked against the manifest's size and CRC-32.
Any other file in DIR is reported as a stray (not from that run). Writes into DIR:
  encoders_start.png         Fig. 6: measured motor-encoder angle vs reference at the start
  tracking_error.png         Fig. 7: tracking error per motor, gravity vs complete
  tool_accel.png             Fig. 8: tool acceleration (gravity removed, low-passed) + composite
  tool_accel_after_stop.png  Fig. 9: tool acceleration after the stop and its difference
  base_accel.png             Fig. 10: base acceleration (high-passed), complete vs gravity
The filtered columns come from the C++ side (metrics.hpp), so plots and metrics.json agree.
Debian's /usr/bin/python3 has numpy and matplotlib.
"""
import argparse
import json
import os
import sys
import zlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# The paper's colours (Fig. 6): reference green, complete red, gravity blue, PD black.
COLOURS = {"reference": "green", "complete": "red", "gravity": "blue", "pd": "black"}
JOINTS = 6
G = 9.80665
START_WINDOW_S = 0.15  # Fig. 6 shows the first interpolation points after the start
AFTER_STOP_S = 2.0


def load(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def joint(cols, stem, j):
    return cols["%s%d" % (stem, j + 1)]


def motion_span(cols):
    """First row whose reference moved, last row whose reference changed (as metrics.cpp)."""
    ref = np.stack([joint(cols, "q_ref_rad_", j) for j in range(JOINTS)], axis=1)
    moved = np.nonzero(np.abs(ref - ref[0]).max(axis=1) > 1e-12)[0]
    changed = np.nonzero(np.abs(np.diff(ref, axis=0)).max(axis=1) > 1e-12)[0]
    if len(moved) == 0:
        return 0, len(ref) - 1
    return int(moved[0]), int(changed[-1] + 1)


def save(fig, out_dir, name):
    fig.tight_layout()
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
    print("plot_report: wrote", path)


def fig6_encoders_start(runs, out_dir):
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    ref_drawn = False
    for name, cols in runs.items():
        start, _ = motion_span(cols)
        t = cols["time_s"]
        base = max(start - 1, 0)
        sel = (t >= t[base]) & (t <= t[base] + START_WINDOW_S)
        ticks = np.arange(np.count_nonzero(sel))  # interpolation point sequence, 1 ms each
        for j in range(JOINTS):
            ax = axes.flat[j]
            if not ref_drawn:
                ref = joint(cols, "q_ref_rad_", j)
                ax.plot(ticks, 1e3 * (ref[sel] - ref[base]), color=COLOURS["reference"],
                        label="reference", linewidth=2)
            meas = joint(cols, "q_meas_rad_", j)
            ax.plot(ticks, 1e3 * (meas[sel] - meas[base]), color=COLOURS.get(name, "gray"),
                    label=name, linewidth=1)
            ax.set_title("motor %d" % (j + 1))
            ax.set_xlabel("interpolation point (1 ms)")
            ax.set_ylabel("encoder angle / N - start (mrad)")
        ref_drawn = True
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("Fig. 6: motor encoder readings at the start")
    save(fig, out_dir, "encoders_start.png")


def fig7_tracking_error(runs, out_dir):
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True)
    for name in ("gravity", "complete", "pd"):
        if name not in runs or (name == "pd" and len(runs) > 1):
            continue  # the paper compares gravity and complete only
        cols = runs[name]
        for j in range(JOINTS):
            ax = axes.flat[j]
            ax.plot(cols["time_s"], 1e3 * joint(cols, "error_rad_", j),
                    color=COLOURS.get(name), label=name, linewidth=0.8)
            ax.set_title("motor %d" % (j + 1))
            ax.set_xlabel("time (s)")
            ax.set_ylabel("q* - q (mrad)")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("Fig. 7: tracking error of each motor")
    save(fig, out_dir, "tracking_error.png")


def tool(cols):
    a = np.stack([cols["tool_lin_filt_%s_m_s2" % k] for k in "xyz"], axis=1) / G
    return a, np.linalg.norm(a, axis=1)


def fig8_tool_accel(runs, out_dir):
    fig, axes = plt.subplots(4, 1, figsize=(11, 10), sharex=True)
    for name in ("gravity", "complete"):
        if name not in runs:
            continue
        cols = runs[name]
        a, mag = tool(cols)
        for k in range(3):
            axes[k].plot(cols["time_s"], a[:, k], color=COLOURS[name], label=name, linewidth=0.8)
            axes[k].set_ylabel("%s (g)" % "xyz"[k])
        axes[3].plot(cols["time_s"], mag, color=COLOURS[name], label=name, linewidth=0.8)
    axes[3].set_ylabel("composite (g)")
    axes[3].set_xlabel("time (s)")
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 8: tool acceleration (gravity removed, low-passed), tool frame")
    save(fig, out_dir, "tool_accel.png")


def fig9_after_stop(runs, out_dir):
    if "gravity" not in runs or "complete" not in runs:
        return
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    series = {}
    for name in ("gravity", "complete"):
        cols = runs[name]
        _, stop = motion_span(cols)
        t = cols["time_s"]
        sel = (t > t[stop]) & (t <= t[stop] + AFTER_STOP_S + 1e-9)
        a, _ = tool(cols)
        series[name] = (t[sel] - t[stop], a[sel])
    n = min(len(series["gravity"][0]), len(series["complete"][0]))
    for k in range(3):
        for name in ("gravity", "complete"):
            ts, a = series[name]
            axes[k].plot(ts, a[:, k], color=COLOURS[name], label=name, linewidth=0.8)
        diff = np.abs(series["gravity"][1][:n, k]) - np.abs(series["complete"][1][:n, k])
        axes[k].plot(series["gravity"][0][:n], diff, color="gray", label="|gravity| - |complete|",
                     linewidth=0.6)
        axes[k].set_ylabel("%s (g)" % "xyz"[k])
    axes[2].set_xlabel("time after the stop (s)")
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 9: tool acceleration after the stop")
    save(fig, out_dir, "tool_accel_after_stop.png")


def fig10_base(runs, out_dir):
    names = [n for n in ("complete", "gravity", "pd") if n in runs]
    fig, axes = plt.subplots(len(names), 1, figsize=(11, 3 * len(names)), sharex=True,
                             squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        cols = runs[name]
        ax.plot(cols["time_s"], cols["base_a_hp_m_s2"], color=COLOURS[name], linewidth=0.6)
        ax.set_title("base acceleration, %s (high-passed)" % name)
        ax.set_ylabel("m/s²")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("Fig. 10: base acceleration")
    save(fig, out_dir, "base_accel.png")


PLOTS = ("encoders_start.png", "tracking_error.png", "tool_accel.png",
         "tool_accel_after_stop.png", "base_accel.png")


def crc32_of(path):
    crc = 0
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            crc = zlib.crc32(block, crc)
    return crc


def read_manifest(out_dir):
    """The files of the run (manifest.json), each checked; warns about any other file."""
    path = os.path.join(out_dir, "manifest.json")
    try:
        with open(path) as f:
            manifest = json.load(f)
    except (OSError, ValueError) as e:
        print("plot_report: error: %s: %s (written by ffdrive-sim)" % (path, e), file=sys.stderr)
        return None
    files = manifest.get("files", [])
    for entry in files:
        p = os.path.join(out_dir, entry["name"])
        if not os.path.isfile(p):
            print("plot_report: error: %s is in the manifest but missing" % p, file=sys.stderr)
            return None
        size, crc = os.path.getsize(p), "0x%08x" % crc32_of(p)
        if size != entry["bytes"] or crc != entry["crc32"]:
            print("plot_report: error: %s changed since the run (%d bytes, CRC-32 %s; the "
                  "manifest says %d, %s)" % (p, size, crc, entry["bytes"], entry["crc32"]),
                  file=sys.stderr)
            return None
    known = {e["name"] for e in files} | {"manifest.json"} | set(PLOTS)
    for name in sorted(os.listdir(out_dir)):
        if name not in known and os.path.isfile(os.path.join(out_dir, name)):
            print("plot_report: warning: %s is not a file of this run (not in manifest.json); "
                  "not read" % os.path.join(out_dir, name), file=sys.stderr)
    return files


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir")
    p.add_argument("--methods", default="pd,gravity,complete")
    args = p.parse_args(argv)
    files = read_manifest(args.dir)
    if files is None:
        return 1
    csvs = {e["method"]: e["name"] for e in files if e.get("kind") == "csv"}
    runs = {}
    for name in args.methods.split(","):
        if name in csvs:
            runs[name] = load(os.path.join(args.dir, csvs[name]))
    if not runs:
        print("plot_report: no CSV of %s in %s/manifest.json" % (args.methods, args.dir),
              file=sys.stderr)
        return 1
    fig6_encoders_start(runs, args.dir)
    fig7_tracking_error(runs, args.dir)
    fig8_tool_accel(runs, args.dir)
    fig9_after_stop(runs, args.dir)
    fig10_base(runs, args.dir)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
