#!/usr/bin/env bash
# Fails (listing the files) when a tracked C++ file is not clang-formatted.
set -euo pipefail
cd "$(dirname "$0")/.."
bad=()
while IFS= read -r f; do
  [ -f "$f" ] || continue
  clang-format --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done < <(git ls-files '*.cpp' '*.hpp' 2>/dev/null || find src apps tests benchmarks -name '*.[ch]pp')
if [ ${#bad[@]} -gt 0 ]; then
  echo "check-format: not clang-formatted (run 'make format'): ${bad[*]}"
  exit 1
fi
echo "check-format: all C++ files formatted"
