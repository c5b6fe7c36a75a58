#!/usr/bin/env bash
# Flash, RAM and stack of the replay images and of the product image ffdrive_fw (the numbers in
# docs/target.md):
#   - arm-none-eabi-size per image, the golden tables' (the gate path's) share of flash, the
#     controller (the firmware) object;
#   - the static frames from -fstack-usage (replay_main.cpp.su, fw_main.cpp.su);
#   - the measured stack high-water mark: the replay image paints its stack and runs here under
#     QEMU; ffdrive_fw needs a drive, so its figure is read from the last hil image run's report
#     (build/host/tests/hil/image_<variant>/fw.out), when there is one.
# Usage: scripts/target-size.sh [M4F_BUILD_DIR [M3_BUILD_DIR]]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
m4f=${1:-$root/build/m4f}
m3=${2:-$root/build/m3}
hil=${3:-$root/build/host/tests/hil}
for v in "M4F float:mps2-an386:$m4f:m4f" "M3 fixed:mps2-an385:$m3:m3"; do
  IFS=: read -r name machine dir variant <<<"$v"
  img=$dir/firmware/target/ffdrive_replay.elf
  su=$dir/firmware/target/CMakeFiles/ffdrive_replay.dir/replay_main.cpp.su
  [ -f "$img" ] || { echo "target-size: $img missing" >&2; exit 1; }
  echo "== $name ($img)"
  arm-none-eabi-size "$img" "$dir/firmware/target/ffdrive_boot.elf"
  read -r text data bss _ < <(arm-none-eabi-size "$img" | awk 'NR == 2 {print $1, $2, $3}')
  golden=0
  while read -r _ size _ _; do
    golden=$((golden + 16#$size))
  done < <(arm-none-eabi-nm -S "$img" | grep 'golden')
  rig=$(arm-none-eabi-nm -S "$img" | grep g_rig_storage | while read -r _ s _ _; do echo $((16#$s)); done)
  stack=$(arm-none-eabi-nm "$img" | awk '$3 == "_stack_top" {t = $1} $3 == "_stack_limit" {l = $1} END {print t, l}')
  read -r top limit <<<"$stack"
  reserve=$((16#$top - 16#$limit))
  echo "flash: text $text B, golden vectors $golden B, code + constants $((text - golden)) B"
  echo "RAM: data $data B, statics $((bss - reserve)) B (controller $rig B), stack reserve $reserve B"
  echo "static frames (-fstack-usage) of the tick path:"
  sed -E 's/^.*\.(hpp|cpp):[0-9]+:[0-9]+://' "$su" |
    grep -E "ISR_SysTick|replay::step|compute_feedforward|inverse_dynamics_terms|gravity\(|ReferenceStage<S>::next|DiffWindow<S>::emit|update_reference|read_encoders|compute_feedback|write_output" |
    awk -F'\t' '{printf "  %6d B  %s\n", $2, substr($1, 1, 100)}'
  "$root/scripts/run-qemu.sh" "$machine" "$img" -icount shift=0,sleep=off | grep -E "stack used"
  fw=$dir/firmware/target/ffdrive_fw.elf
  fwsu=$dir/firmware/target/CMakeFiles/ffdrive_fw.dir/fw_main.cpp.su
  [ -f "$fw" ] || { echo "target-size: $fw missing" >&2; exit 1; }
  read -r text data bss _ < <(arm-none-eabi-size "$fw" | awk 'NR == 2 {print $1, $2, $3}')
  hexsize() { arm-none-eabi-nm -S "$fw" | awk -v n="$1" '$4 ~ n {print $2}'; }
  path=$((16#$(hexsize kGatePathQ28)))
  firmware=$((16#$(hexsize g_fw_storage)))
  echo "ffdrive_fw: text $text B (gate path $path B), data $data B," \
    "statics $((bss - reserve)) B (firmware $firmware B), stack reserve $reserve B"
  echo "static frames (-fstack-usage), largest of fw_main.cpp's translation unit:"
  sed -E 's/^.*\.(hpp|cpp):[0-9]+:[0-9]+://' "$fwsu" | sort -t$'\t' -k2 -n -r | head -n 8 |
    awk -F'\t' '{printf "  %6d B  %s\n", $2, substr($1, 1, 100)}'
  sed -E 's/^.*\.(hpp|cpp):[0-9]+:[0-9]+://' "$fwsu" |
    grep -E "ISR_SysTick|finish_tick|send_command|Controller<S>::tick|compute_feedforward|ReferenceStage<S>::next" |
    awk -F'\t' '{printf "  %6d B  %s\n", $2, substr($1, 1, 100)}'
  if [ -f "$hil/image_$variant/fw.out" ]; then
    echo "ffdrive_fw stack used (hil image run): $(sed -n 's/^stack_used_bytes=//p' "$hil/image_$variant/fw.out") B"
  else
    echo "ffdrive_fw stack used: no hil image run in $hil/image_$variant"
  fi
done
