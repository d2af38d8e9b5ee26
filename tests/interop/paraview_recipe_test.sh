#!/bin/bash
# The ParaView recipe of docs/output-format.md ("Opening the snapshots in ParaView") checked as
# written: the python block between its `paraview-recipe` markers is run, unchanged, by ParaView's
# pvpython on a small cemented case, under a virtual X display (Debian's ParaView renders through
# X), and tests/interop/paraview_recipe.py compares what it shows with the case's .h5.
# pvpython (Debian python3-paraview) and Xvfb (xvfb) are in scripts/packages.txt; where either is
# missing the test is skipped (exit 77), except under CI=true, where that is a failure.
# usage: paraview_recipe_test.sh TRIAX SOURCE_DIR
set -euo pipefail
triax=$1 source_dir=$2
missing=()
command -v pvpython > /dev/null || missing+=("pvpython (Debian package python3-paraview)")
command -v Xvfb > /dev/null || missing+=("Xvfb (Debian package xvfb)")
if ((${#missing[@]})); then
  if [[ ${CI:-} == true ]]; then
    echo "FAIL: not installed on CI: ${missing[*]} (scripts/packages.txt lists them)"
    exit 1
  fi
  echo "SKIP: not installed: ${missing[*]} (scripts/install-deps.sh installs them)"
  exit 77
fi
work=$(mktemp -d)
xvfb=
cleanup() {
  [[ -n $xvfb ]] && kill "$xvfb" 2> /dev/null
  rm -rf "$work"
}
trap cleanup EXIT

# The recipe, as the docs give it.
sed -n '/<!-- paraview-recipe: begin -->/,/<!-- paraview-recipe: end -->/p' "$source_dir/docs/output-format.md" |
  sed -e '1,/^```python$/d' -e '/^```$/,$d' > "$work/recipe.py"
if ! grep -q 'SaveScreenshot' "$work/recipe.py"; then
  echo "FAIL: no recipe between the paraview-recipe markers of docs/output-format.md"
  exit 1
fi

cat > "$work/bonded.toml" << 'CASE'
name = "bonded"
seed = 3
density = "loose"
bond_strength = 20
confining_pressure_kpa = 300
[fidelity]
preset = "draft"
particle_count = 160
final_axial_strain = 0.02
first_compression_min_steps = 1000
first_compression_max_steps = 20000
equilibration_steps = 500
[protocol]
shear_record_strain = 1e-4
snapshot_strains = [0.0, 0.01, 0.02]
CASE
"$triax" run "$work/bonded.toml" --out "$work" --threads 1 --quiet

# A display of its own: Xvfb picks a free number and writes it to fd 3 once it listens (-ac: no
# cookie to hand over; -nolisten tcp: local clients only).
Xvfb -displayfd 3 -ac -noreset -screen 0 1280x1024x24 -nolisten tcp 3> "$work/display" 2> "$work/xvfb.log" &
xvfb=$!
for _ in $(seq 100); do
  [[ -s $work/display ]] && break
  sleep 0.1
done
if [[ ! -s $work/display ]]; then
  echo "FAIL: Xvfb did not start"
  cat "$work/xvfb.log"
  exit 1
fi
DISPLAY=:$(head -n 1 "$work/display") pvpython "$source_dir/tests/interop/paraview_recipe.py" "$work/recipe.py" \
  "$work/bonded" "$work/recipe.png"
