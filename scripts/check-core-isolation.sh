#!/usr/bin/env bash
# Fails if the controller core (firmware/include, firmware/src) includes a HAL, OS or host header
# (the CAN node under firmware/include/ffdrive/node/ may include the HAL's interfaces,
# ffdrive/hal/hal.hpp, and nothing else of it), names the heap or formats text with printf. The
# core must compile for a bare MCU with Eigen alone. Nothing under firmware/ includes CLI11
# (host programs only).
# Usage: scripts/check-core-isolation.sh SOURCE_DIR
set -euo pipefail
root=$1
core=("$root/firmware/include" "$root/firmware/src")
bad=0
report() { echo "check-core-isolation: $1" >&2; bad=1; }

# The CAN node (firmware/include/ffdrive/node/) is the one part of the core that talks to
# peripherals: through the HAL's interfaces (hal.hpp: CanPort, EventSink) and nothing else.
hits=$(grep -rnE '^\s*#\s*include\s*[<"](ffdrive/hal/|hal/|mps2|linux/|sys/|unistd|pthread|thread>|mutex>|iostream|fstream|Simbody|SimTK)' "${core[@]}" |
  grep -vE '^[^:]*/firmware/include/ffdrive/node/[^/:]+\.hpp:[0-9]+:\s*#\s*include\s*"ffdrive/hal/hal\.hpp"' || true)
[ -n "$hits" ] && report "forbidden include in the core:
$hits"
# No text formatting in the core: printf-family calls (newlib's allocate for floating point).
hits=$(grep -rnE '\b(s|sn|f|v|vs|vsn)?printf\s*\(|\bputs\s*\(' "${core[@]}" | grep -vE '^\S+:\s*//' || true)
[ -n "$hits" ] && report "printf-family call in the core:
$hits"
hits=$(grep -rnE '\b(malloc|calloc|realloc|free)\s*\(|\bnew\s+[A-Za-z_]|std::(vector|string|map|unordered_map|function|shared_ptr|unique_ptr|make_unique|make_shared)\b|\bthrow\b|dynamic_cast|typeid' "${core[@]}" | grep -vE '^\S+:\s*//' || true)
[ -n "$hits" ] && report "heap, exceptions or RTTI in the core:
$hits"
# CLI11 parses the host programs' command lines only: nowhere under firmware/ (target/ too).
hits=$(grep -rnE '^\s*#\s*include\s*[<"]CLI/' "$root/firmware" || true)
[ -n "$hits" ] && report "CLI11 is for the host programs, not firmware/:
$hits"
if [ "$bad" -ne 0 ]; then exit 1; fi
echo "check-core-isolation: $(find "${core[@]}" -type f | wc -l) core files clean"
