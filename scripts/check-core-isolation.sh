#!/usr/bin/env bash
# Fails if the controller core (firmware/include, firmware/src) includes a HAL, OS or host header,
# or names the heap. The core must compile for a bare MCU with Eigen alone. Nothing under
# firmware/ includes CLI11 (host programs only).
# Usage: scripts/check-core-isolation.sh SOURCE_DIR
set -euo pipefail
root=$1
core=("$root/firmware/include" "$root/firmware/src")
bad=0
report() { echo "check-core-isolation: $1" >&2; bad=1; }

hits=$(grep -rnE '^\s*#\s*include\s*[<"](ffdrive/hal/|hal/|mps2|linux/|sys/|unistd|pthread|thread>|mutex>|iostream|fstream|Simbody|SimTK)' "${core[@]}" || true)
[ -n "$hits" ] && report "forbidden include in the core:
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
