#!/usr/bin/env bash
# Installs the Debian 12 packages Triax builds and runs with (as root, or through sudo).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
as_root=()
[[ $(id -u) -eq 0 ]] || as_root=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -qq
# shellcheck disable=SC2046
"${as_root[@]}" apt-get install -y -qq $(grep -v '^#' "$here/scripts/packages.txt") >/dev/null
