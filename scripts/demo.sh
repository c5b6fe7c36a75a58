#!/usr/bin/env bash
# The main job: runs the paper's experiment on the simulator and writes build/report/.
set -euo pipefail
cd "$(dirname "$0")/.."
out=build/report
mkdir -p "$out"
exe=build/host/host_sim/ffdrive-sim
if [ -x "$exe" ]; then
  "$exe" --method all --out "$out"
  echo "demo: report in $out/"
else
  # Until the simulator exists: the firmware image booting under QEMU is the end-to-end run.
  cmake --preset m4f >/dev/null && cmake --build --preset m4f
  scripts/run-qemu.sh mps2-an386 build/m4f/firmware/target/ffdrive_boot.elf | tee "$out/boot.log"
fi
