#!/usr/bin/env bash
# Every C++ file is formatted as .clang-format says (docs/conventions.md); prints the first
# violations and fails when one is not. Fix with: clang-format -i FILE.
# Usage: formatting_test.sh SOURCE_DIR
set -euo pipefail
cd "${1:?usage: formatting_test.sh SOURCE_DIR}"
if ! command -v clang-format >/dev/null; then
  echo "FAIL: clang-format is not installed (scripts/install-deps.sh installs it)"
  exit 1
fi
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  list_files() { git ls-files -z -- '*.cpp' '*.h'; }
else
  list_files() { find engine orchestrator tests \( -name '*.cpp' -o -name '*.h' \) -print0; }
fi
if ! report=$(list_files | xargs -0 clang-format --dry-run --Werror 2>&1); then
  echo "FAIL: files not formatted as .clang-format says:"
  grep -E '^[^ ].*error:' <<<"$report" | cut -d: -f1 | sort | uniq -c | head -40
  exit 1
fi
echo "PASS: $(list_files | tr -cd '\0' | wc -c) C++ files formatted as .clang-format says"
