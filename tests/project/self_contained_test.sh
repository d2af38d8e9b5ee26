#!/usr/bin/env bash
# The project stands on its own: no tracked file refers to material outside the repository (a
# folder beside the clone, or the model text that docs/model.md replaces). A user's clone has
# nothing beside it.
# Usage: self_contained_test.sh SOURCE_DIR
set -euo pipefail
cd "${1:?usage: self_contained_test.sh SOURCE_DIR}"
# The patterns are assembled so that this file does not match itself.
outside='\.\./'"shared"
model_text='MODEL'"\.md"
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  list_files() { git ls-files -z; }
else
  list_files() { find . -path ./build -prune -o -path ./results -prune -o -type f -print0; }
fi
found=$(list_files | xargs -0 grep -I -l -E "$outside|$model_text" 2>/dev/null || true)
if [[ -n $found ]]; then
  echo "FAIL: these files refer to material outside the project:"
  list_files | xargs -0 grep -I -n -E "$outside|$model_text" 2>/dev/null | head -40
  exit 1
fi
echo "PASS: $(list_files | tr -cd '\0' | wc -c) files, none refers to material outside the project"
