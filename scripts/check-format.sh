#!/usr/bin/env bash
# Fails if any tracked C++ source differs from .clang-format.
# Usage: scripts/check-format.sh SOURCE_DIR     (fix with: scripts/check-format.sh SOURCE_DIR --fix)
set -euo pipefail
root=$1
cd "$root"
mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.cpp' '*.hpp' '*.h' '*.cc' 2>/dev/null \
                     || find firmware hal host_sim tests -name '*.[ch]pp')
if [ "${2:-}" = "--fix" ]; then
  clang-format -i "${files[@]}"
  exit 0
fi
clang-format --dry-run --Werror "${files[@]}"
echo "check-format: ${#files[@]} files formatted"
