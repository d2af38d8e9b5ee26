#!/usr/bin/env bash
# The README's two commands are what a new user runs: command 1 builds only the `triax` target and
# runs the main job; command 2 builds and tests everything, and .ci/run runs it word for word.
# Usage: readme_commands_test.sh SOURCE_DIR
set -euo pipefail
cd "${1:?usage: readme_commands_test.sh SOURCE_DIR}"
mapfile -t commands < <(grep -E '^    (scripts/install-deps\.sh|cmake --preset release) ' README.md)
if [[ ${#commands[@]} -ne 2 ]]; then
  echo "FAIL: README.md should have exactly two commands (install+build+run, build+test); found ${#commands[@]}:"
  printf '  %s\n' "${commands[@]}"
  exit 1
fi
first=${commands[0]#    } second=${commands[1]#    }
fail=0
[[ $first == *"cmake --build --preset release -j2 --target triax && "*"triax study run studies/quick.toml" ]] ||
  { echo "FAIL: command 1 must build only the triax target, then run the quick study: $first"; fail=1; }
[[ $second == "cmake --preset release && cmake --build --preset release -j2 && ctest --preset release -j2" ]] ||
  { echo "FAIL: command 2 must build everything and run every test: $second"; fail=1; }
grep -qxF "$second" .ci/run || { echo "FAIL: .ci/run does not run command 2 word for word"; fail=1; }
[[ $fail -eq 0 ]] && echo "README commands and .ci/run agree"
exit $fail
