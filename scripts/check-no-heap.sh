#!/usr/bin/env bash
# Fails if an object, archive or image defines or references a heap entry point.
# Usage: scripts/check-no-heap.sh NM FILE
set -euo pipefail
nm_tool=$1
file=$2
# malloc family, newlib's sbrk, C++ operator new/delete (any mangling: _Znw*, _Zna*, _Zdl*, _Zda*).
pattern='^(malloc|calloc|realloc|free|_sbrk|_sbrk_r|_malloc_r|_free_r|_calloc_r|_realloc_r|_Znw.*|_Zna.*|_Zdl.*|_Zda.*|__cxa_allocate_exception|__cxa_throw)$'
found=$("$nm_tool" "$file" 2>/dev/null | awk '{print $NF}' | grep -E "$pattern" | sort -u || true)
if [ -n "$found" ]; then
  echo "check-no-heap: $file uses the heap or exceptions:" >&2
  echo "$found" >&2
  exit 1
fi
echo "check-no-heap: $(basename "$file"): no heap or exception symbols"
