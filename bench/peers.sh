#!/usr/bin/env bash
# Times the reference scene (jammed-5206.data, 5206 spheres) in the peer codes installed on this
# machine, on one thread, and prints one line per code:
#     CODE ns_per_particle_step VALUE
# VALUE is the peer's own loop time over STEPS × 5206. Install the peers with
# `apt-get install lammps liggghts`; a peer that is not installed is left out with a note.
# Compare only with `triax bench` run on the same machine in the same session (docs/performance.md).
# Usage: bench/peers.sh [STEPS]   (default 20000)
set -euo pipefail
bench_dir=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
steps=${1:-20000}
particles=$(awk '$2 == "atoms" {print $1; exit}' "$bench_dir/jammed-5206.data")
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

# ns per particle-step from the "Loop time of T on ..." line of a LAMMPS-family log.
ns_per_particle_step() {
  awk -v steps="$steps" -v n="$particles" '/^Loop time of/ {printf "%.1f\n", $4 / steps / n * 1e9; found = 1}
    END {if (!found) exit 1}' "$1"
}

# run_peer NAME EXECUTABLE INPUT
run_peer() {
  local name=$1 executable=$2 input=$3
  if ! command -v "$executable" >/dev/null; then
    echo "# $name: $executable is not installed" >&2
    return 0
  fi
  (cd "$scratch" && OMP_NUM_THREADS=1 "$executable" -var scene "$bench_dir/jammed-5206.data" -var steps "$steps" \
     -in "$bench_dir/$input" -log "$name.log" -screen none)
  echo "$name ns_per_particle_step $(ns_per_particle_step "$scratch/$name.log")"
}

run_peer lammps_granular_hertz_mindlin lmp lammps.in
run_peer liggghts_hertz_history liggghts liggghts.in
