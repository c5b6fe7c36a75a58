#!/usr/bin/env bash
# The main job: the paper's experiment on the simulator (three methods on the gate path),
# writing build/report/: report.md, metrics.json, one CSV per method and the PNG plots.
set -euo pipefail
cd "$(dirname "$0")/.."
out=build/report
mkdir -p "$out"
build/host/host_sim/ffdrive-sim --method all --out "$out" "$@"
# Debian's python3 carries numpy and matplotlib (a python3 earlier on PATH may not).
/usr/bin/python3 scripts/plot_report.py "$out"
echo "demo: report in $out/report.md, plots in $out/*.png"
