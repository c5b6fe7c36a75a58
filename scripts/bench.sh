#!/usr/bin/env bash
# make bench (after the host, m4f and m3 trees are built): runs the host benchmark, the target
# instruction counts and the target stage counts, and regenerates the table of
# docs/performance.md from what this one run measured.
#
#   build/bench/host.json              Google Benchmark JSON of ffdrive_bench
#   build/bench/target_icount.json     instructions per tick on the replay images
#                                      (scripts/target-icount.sh)
#   build/bench/target_stages.json     instructions per stage call (tests/bench/target_stages.cpp)
#   docs/performance.md                the table between its bench-table markers
#
# Usage: scripts/bench.sh
# Environment (defaults in brackets): FFDRIVE_BENCH_HOST_DIR [build/host],
#   FFDRIVE_BENCH_M4F_DIR [build/m4f], FFDRIVE_BENCH_M3_DIR [build/m3],
#   FFDRIVE_BENCH_OUT_DIR [build/bench], FFDRIVE_BENCH_DOC [docs/performance.md],
#   FFDRIVE_BENCH_REPETITIONS [5], FFDRIVE_BENCH_MIN_TIME [0.5] (seconds per repetition).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
host=${FFDRIVE_BENCH_HOST_DIR:-$root/build/host}
m4f=${FFDRIVE_BENCH_M4F_DIR:-$root/build/m4f}
m3=${FFDRIVE_BENCH_M3_DIR:-$root/build/m3}
out=${FFDRIVE_BENCH_OUT_DIR:-$root/build/bench}
doc=${FFDRIVE_BENCH_DOC:-$root/docs/performance.md}
reps=${FFDRIVE_BENCH_REPETITIONS:-5}
min_time=${FFDRIVE_BENCH_MIN_TIME:-0.5}
mkdir -p "$out"

# ---- host ------------------------------------------------------------------------------------
bench=$host/tests/bench/ffdrive_bench
if [ ! -x "$bench" ]; then
  echo "bench: $bench missing (build the host tree first: cmake --build --preset host)" >&2
  exit 1
fi
# Repetitions with their median: the machine is shared, one run can be unlucky.
"$bench" --benchmark_out="$out/host.json" --benchmark_out_format=json \
  --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true \
  --benchmark_min_time="$min_time"

# ---- target: whole tick (replay images) --------------------------------------------------------
rm -f "$out/target_icount.json" "$out/target_icount_detail.json"
if [ -x "$root/scripts/target-icount.sh" ]; then
  "$root/scripts/target-icount.sh" "$m4f" "$m3" "$out" ||
    echo "bench: target-icount.sh failed; the table says so" >&2
else
  echo "bench: scripts/target-icount.sh not there yet; target tick counts skipped" >&2
fi

# ---- target: stages (an image of our own, built with the firmware's flags) -------------------
# Flags as the m4f/m3 trees compile the firmware (toolchains/arm-none-eabi.cmake, CMake
# Release): the CPU line is read from the per-core file so it cannot drift.
cpu_flags() {
  sed -n 's/^set(FFDRIVE_CPU_FLAGS "\(.*\)")$/\1/p' "$root/toolchains/cpu-$1.cmake"
}
# Eigen where the cross tree found it (the top-level CMakeLists.txt's FFDRIVE_EIGEN_DIR).
eigen=$(sed -n 's/^FFDRIVE_EIGEN_DIR:PATH=//p' "$m4f/CMakeCache.txt" 2>/dev/null || true)
eigen=${eigen:-/usr/include/eigen3}
stage_image() {  # cpu "defines" output.elf
  local cpu=$1 defs=$2 elf=$3
  local flags extra
  read -r -a flags <<<"$(cpu_flags "$cpu")"
  read -r -a extra <<<"$defs"
  arm-none-eabi-g++ "${flags[@]}" -std=c++20 -O3 -DNDEBUG -ffunction-sections -fdata-sections \
    -fno-exceptions -fno-rtti -fno-threadsafe-statics -DEIGEN_DONT_VECTORIZE \
    -DEIGEN_MAX_STATIC_ALIGN_BYTES=0 "${extra[@]}" -I"$root/firmware/include" \
    -I"$root/hal/target/mps2" -I"$root/hal/include" -isystem "$eigen" \
    "$root/tests/bench/target_stages.cpp" "$root/firmware/target/mps2/startup.cpp" \
    -T"$root/firmware/target/mps2/mps2.ld" -Wl,--gc-sections -nostartfiles --specs=nano.specs \
    --specs=nosys.specs -o "$elf"
}
stages_json=$out/target_stages.json
rm -f "$stages_json"
if command -v arm-none-eabi-g++ >/dev/null && command -v qemu-system-arm >/dev/null; then
  ok=1
  declare -A stage_logs
  for v in m4f_float:cortex-m4f::mps2-an386 m3_fixed:cortex-m3:-DFFDRIVE_VARIANT_FIXED:mps2-an385; do
    IFS=: read -r name cpu def machine <<<"$v"
    stage_logs[$name]=''
    # Two images: the operations alone, and the tick with its stage timers (see the source).
    for kind in ops tick; do
      defs=$def
      [ "$kind" = tick ] && defs="$def -DFFDRIVE_STAGES_TICK"
      elf=$out/target_stages_${name}_$kind.elf
      if stage_image "$cpu" "$defs" "$elf" &&
        log=$("$root/scripts/run-qemu.sh" "$machine" "$elf" -icount shift=0,sleep=off); then
        stage_logs[$name]+=$log$'\n'
      else
        ok=0
      fi
    done
  done
  if [ "$ok" = 1 ]; then
    {
      printf '{'
      sep=''
      for name in m4f_float m3_fixed; do
        printf '%s"%s": {' "$sep" "$name"
        awk '$1 == "stage" { printf "%s\"%s\": %s", s, $2, $3; s = ", " }' <<<"${stage_logs[$name]}"
        printf '}'
        sep=', '
      done
      printf ', "unit": "instructions per call (QEMU -icount shift=0; operations: mean of 200 calls, loop overhead subtracted; tick_*: mean of 400 ticks from the controller stage timers, resolution 40 per stage and tick)"}\n'
    } >"$stages_json"
    cat "$stages_json"
  else
    echo "bench: target stage images failed; the table says so" >&2
  fi
else
  echo "bench: arm-none-eabi-g++ or qemu-system-arm missing; target stages skipped" >&2
fi

# ---- the table -------------------------------------------------------------------------------
/usr/bin/python3 "$root/scripts/bench_table.py" --out-dir "$out" --m4f-dir "$m4f" --m3-dir "$m3" \
  --update "$doc"
