#!/usr/bin/env bash
# Fault injection on `triax study run` with a tiny study (tests/fault/tiny-study.toml):
#   1. a full disk where the results go (a small tmpfs; where mounting is not possible, a file-size
#      limit, `ulimit -f`, makes the writes fail instead), met by the checkpoints, the case files and
#      the database: no crash, a message naming the file and the cause, no debris; then a rerun with
#      room finishes with results equal to an uninterrupted run's;
#   2. SIGINT at random moments (once: a clean stop; twice: at once): the next run starts at once and
#      the results equal an uninterrupted run's;
#   3. malformed study files, each refused at once with its message, touching nothing;
#   4. other hostile inputs (a damaged or empty database, coincident spheres, radii of 1e300 m, a
#      folder as a case file): an error naming the cause, no number that is not one, no debris.
# "Equal": every result row of the database (tests/cluster/compare_databases.py) and every dataset
# of every case file (hdf5_same_datasets). Usage: fault_injection_test.sh TRIAX SOURCE_DIR HDF5_SAME
set -uo pipefail
triax=$1
source_dir=$2
same_datasets=$3
study=$source_dir/tests/fault/tiny-study.toml
compare=$source_dir/tests/cluster/compare_databases.py
work=$(mktemp -d)
mounts=()
cleanup() {
  for m in "${mounts[@]}"; do umount "$m" 2>/dev/null; done
  rm -rf "$work"
}
trap cleanup EXIT
failures=0
fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}
now_ms() { echo $(($(date +%s%N) / 1000000)); }

# The runs a fault meets hold their nodes under leases of 600 s: a next run that waited for one
# instead of starting at once would take that long, far beyond the bound on its wall time.
run_study() {  # results folder, threads, steps between checkpoints (each an fsync), more arguments
  local results=$1 threads=$2 interval=$3
  shift 3
  "$triax" study run "$study" --results "$results" --checkpoint-interval "$interval" --threads "$threads" "$@"
}
rerun_bound_ms=120000

# Results equal to the reference run's, and nothing left that a finished study does not leave.
check_results() {  # label, results folder
  local label=$1 results=$2
  python3 "$compare" "$work/reference/tiny.sqlite" "$results/tiny.sqlite" >"$work/compare.txt" 2>&1 ||
    fail "$label: database differs from the uninterrupted run: $(head -c 600 "$work/compare.txt")"
  for h5 in "$work"/reference/cases/*.h5; do
    "$same_datasets" "$h5" "$results/cases/$(basename "$h5")" >"$work/same.txt" 2>&1 ||
      fail "$label: $(basename "$h5") differs from the uninterrupted run: $(cat "$work/same.txt")"
  done
  local debris
  debris=$(find "$results" -name '*.tmp' -o -name '*.checkpoint' -o -name '*-journal' | head -5)
  [[ -z $debris ]] || fail "$label: left behind: $debris"
}

"$triax" study run "$study" --results "$work/reference" --threads 1 >"$work/reference.log" 2>&1 ||
  { cat "$work/reference.log"; echo "FAIL: the uninterrupted run failed"; exit 1; }

# ---- 1. a full disk --------------------------------------------------------------------------------
mkdir -p "$work/probe"
if mount -t tmpfs -o size=64k tmpfs "$work/probe" 2>/dev/null; then
  umount "$work/probe"
  disk=tmpfs
else
  disk=ulimit
  echo "note: cannot mount a tmpfs here; a file-size limit (ulimit -f) makes the writes fail instead"
fi
seen_checkpoint=0 seen_case_file=0 seen_database=0
# Sizes (KiB) at which the run (on one thread, so that its writes come in one order) meets the end
# of the disk in the database (~0.12 MB), a case's checkpoint (~0.03 MB) or a case's HDF5 file
# (~0.7-1 MB): every 25 KiB up to 400, where the first of each lies, then a few larger.
for size in $(seq 100 25 400) 700 1100 1500; do
  results=$work/full-$size
  mkdir -p "$results"
  if [[ $disk == tmpfs ]]; then
    mount -t tmpfs -o size=${size}k tmpfs "$results" && mounts+=("$results")
    run_study "$results" 1 400 --lease 600 >"$work/full.log" 2>&1
    rc=$?
  else
    (trap '' XFSZ; ulimit -f "$size"; run_study "$results" 1 400 --lease 600 >"$work/full.log" 2>&1)
    rc=$?
  fi
  if [[ $rc -ne 0 && $rc -ne 1 ]]; then
    fail "disk of $size KiB: exit status $rc (a crash?): $(tail -c 800 "$work/full.log")"
  elif [[ $rc -eq 1 ]]; then
    stopped=$(grep -E "the run stopped:|error:" "$work/full.log" | head -1)
    grep -qE "No space left on device|database or disk is full|File too large|disk I/O error" <<<"$stopped" ||
      fail "disk of $size KiB: the message does not give the cause: $stopped"
    grep -qF "$results/" <<<"$stopped" || fail "disk of $size KiB: the message does not name the file: $stopped"
    grep -q "continues where this run stopped\|error:" "$work/full.log" || fail "disk of $size KiB: no word on what to do"
    grep -q "\.checkpoint" <<<"$stopped" && seen_checkpoint=1
    grep -q "\.h5" <<<"$stopped" && seen_case_file=1
    grep -q "\.sqlite" <<<"$stopped" && seen_database=1
    [[ -z $(find "$results" -name '*.tmp') ]] || fail "disk of $size KiB: left $(find "$results" -name '*.tmp')"
  fi
  [[ $disk == tmpfs ]] && mount -o remount,size=64m "$results"
  started=$(now_ms)
  run_study "$results" 2 400 >"$work/rerun.log" 2>&1 || fail "disk of $size KiB: the rerun failed: $(tail -c 800 "$work/rerun.log")"
  waited=$(($(now_ms) - started))
  grep -q "waiting for" "$work/rerun.log" && fail "disk of $size KiB: the rerun waited: $(grep "waiting for" "$work/rerun.log")"
  ((waited > rerun_bound_ms)) && fail "disk of $size KiB: the rerun took $waited ms"
  check_results "disk of $size KiB" "$results"
  echo "disk of $size KiB ($disk): first run exit $rc${stopped:+ (${stopped:0:160})}; rerun $waited ms"
  stopped=
done
if [[ $disk == tmpfs ]]; then
  ((seen_checkpoint)) || fail "no size made a checkpoint meet the full disk"
  ((seen_case_file)) || fail "no size made a case file meet the full disk"
  ((seen_database)) || fail "no size made the database meet the full disk"
fi

# ---- 2. signals ------------------------------------------------------------------------------------
for attempt in 1 2 3 4 5 6; do
  results=$work/signalled-$attempt
  signals=$((attempt % 3 == 0 ? 2 : 1))
  delay=$(printf '0.%03d' $((RANDOM % 500 + 20)))
  # triax itself in the background (not a function's subshell, which would get the signal)
  "$triax" study run "$study" --results "$results" --checkpoint-interval 20000 --threads 2 --lease 600 \
    >"$work/signalled.log" 2>&1 &
  pid=$!
  sleep "$delay"
  kill -INT "$pid" 2>/dev/null
  ((signals == 2)) && sleep 0.01 && kill -INT "$pid" 2>/dev/null
  wait "$pid"
  rc=$?
  case $rc in
    0) ;;  # it had finished
    130)
      if ((signals == 1)); then
        grep -q "run the same command again" "$work/signalled.log" ||
          fail "SIGINT after $delay s: no word on how to continue: $(tail -c 400 "$work/signalled.log")"
        [[ -z $(find "$results" -name '*.tmp') ]] || fail "SIGINT after $delay s: left a temporary file"
      fi
      ;;
    *) fail "SIGINT ×$signals after $delay s: exit status $rc: $(tail -c 600 "$work/signalled.log")" ;;
  esac
  started=$(now_ms)
  run_study "$results" 2 20000 >"$work/after-signal.log" 2>&1 ||
    fail "the run after SIGINT ×$signals failed: $(tail -c 800 "$work/after-signal.log")"
  waited=$(($(now_ms) - started))
  grep -q "waiting for" "$work/after-signal.log" && fail "the run after SIGINT ×$signals waited for leases"
  ((waited > rerun_bound_ms)) && fail "the run after SIGINT ×$signals took $waited ms"
  check_results "after SIGINT ×$signals at $delay s" "$results"
  echo "SIGINT ×$signals after $delay s: exit status $rc; the next run took $waited ms$(grep -c "continuing from its checkpoint\|is gone" "$work/after-signal.log" | sed 's/^0$//; s/^[1-9].*/, continuing the interrupted nodes/')"
done

# ---- 3. malformed study files ----------------------------------------------------------------------
bad=$work/bad
mkdir -p "$bad"
# A study file: the tiny study with `edit` (Python statements on the text `s`) applied.
variant() {  # name, edit
  python3 -c "import sys; s = open(sys.argv[1]).read(); $2; open(sys.argv[2], 'w').write(s)" "$study" "$bad/$1.toml"
}
refused() {  # name, expected text (grep -E); the study file is $bad/<name>.toml or a folder
  local name=$1 expected=$2 file=$bad/$1.toml
  local rc took
  # CPU time (user + system, ms), not wall time: the machine may be shared.
  took=$( (TIMEFORMAT='%3U %3S'; time "$triax" study run "$file" --results "$bad/results-$name" >"$bad/$name.out" \
    2>"$bad/$name.err"; echo "rc $?" >"$bad/$name.rc") 2>&1 | awk '{printf "%d", ($1 + $2) * 1000}')
  rc=$(cut -d' ' -f2 "$bad/$name.rc")
  [[ $rc -eq 2 ]] || fail "$name: exit status $rc, expected 2 (refused): $(head -c 400 "$bad/$name.err")"
  grep -qE "$expected" "$bad/$name.err" || fail "$name: the message lacks /$expected/: $(head -c 400 "$bad/$name.err")"
  (($(stat -c %s "$bad/$name.err") < 4096)) || fail "$name: a message of $(stat -c %s "$bad/$name.err") bytes"
  ((took < 5000)) || fail "$name: refused only after $took ms of CPU time"
  [[ ! -e $bad/results-$name ]] || fail "$name: the refusal created $bad/results-$name"
  [[ -z $(find "$work" -maxdepth 2 -name 'escaped*') ]] || fail "$name: a file was written outside the results folder"
}
variant huge-count "s = s.replace('particle_count = 160', 'particle_count = 1000000000000')"
refused huge-count "particle_count = 1000000000000: must be in \[1, 1e\+09\]"
variant beyond-memory "s = s.replace('particle_count = 160', 'particle_count = 900000000')"
refused beyond-memory "particle_count = 900000000: .*GB of memory.*this machine's"
variant relative-name "s = s.replace('seed = 5', 'seed = 5\\nname = \"../../escaped\"')"
refused relative-name "base.name = \"\.\./\.\./escaped\": must be a plain file name"
variant absolute-name "s = s.replace('seed = 5', 'seed = 5\\nname = \"$work/escaped\"')"
refused absolute-name "base.name = .*must be a plain file name"
variant long-name "s = s.replace('seed = 5', 'seed = 5\\nname = \"' + 'n' * 300 + '\"')"
refused long-name "is 300 bytes long; at most 200"
seeds() {  # Python expression of i, keep base.seed (True/False), count
  echo "s = (s if $2 else s.replace('seed = 5\\n', '')).replace('bond_strength = [0, 20]', 'bond_strength = [0]\\nseed = [' + ', '.join(str($1) for i in range($3)) + ']')"
}
variant long-axis "$(seeds i False 100001)"
refused long-axis "an axis of 100001 values makes more than 100000 cases"
variant axis-and-base "$(seeds i True 50000)"
refused axis-and-base "seed is also set in \[base\]"
variant many-bad-values "$(seeds -i-1 False 20000)"
refused many-bad-values "matrix.seed\[[0-9]+\] = -[0-9]+: must be ≥ 0"
variant endless-shear "s = s.replace('final_axial_strain = 0.1', 'final_axial_strain = 0.1\\nshear_strain_rate = 1e-12')"
refused endless-shear "shear_strain_rate = 1e-12 .* time steps"
variant endless-stage "s = s.replace('equilibration_steps = 500', 'equilibration_steps = 100000000000')"
refused endless-stage "equilibration_steps = 100000000000: must be in \[1, 1e\+09\]"
mkdir -p "$bad/folder.toml"
refused folder "is a folder, not a study file"
variant seeds "$(seeds i False 20000)"
took=$( (TIMEFORMAT='%3U %3S'; time "$triax" study estimate "$bad/seeds.toml" --results "$bad/estimate" >/dev/null \
  2>"$bad/estimate.err" || echo "failed" >"$bad/estimate.failed") 2>&1 | awk '{printf "%d", ($1 + $2) * 1000}')
[[ -e $bad/estimate.failed ]] && fail "estimate of 20000 seeds failed: $(head -c 300 "$bad/estimate.err")"
((took < 30000)) || fail "study estimate of 20000 seeds took $took ms of CPU time"
echo "malformed study files: refused; estimate of 20000 seeds $took ms of CPU time"

# ---- 4. other hostile inputs -----------------------------------------------------------------------
other=$work/other
mkdir -p "$other"
# A damaged database: its schema page overwritten with zeros halfway.
cp "$work/reference/tiny.sqlite" "$other/damaged.sqlite"
dd if=/dev/zero of="$other/damaged.sqlite" bs=1024 seek=8 count=16 conv=notrunc status=none
"$triax" report "$other/damaged.sqlite" >"$other/report.out" 2>"$other/report.err" &&
  fail "report of a damaged database succeeded"
grep -q "Traceback" "$other/report.err" && fail "report of a damaged database: a Python traceback"
grep -qF "$other/damaged.sqlite" "$other/report.err" || fail "report: the message does not name the file: $(head -c 300 "$other/report.err")"
[[ -e $other/damaged-report-figures || -e $other/damaged-figures ]] && fail "report of a damaged database left a figures folder"
: >"$other/empty.sqlite"
"$triax" fit "$other/empty.sqlite" >/dev/null 2>"$other/fit.err" && fail "fit of a 0-byte file succeeded"
[[ $(stat -c %s "$other/empty.sqlite") == 0 ]] || fail "fit gave a 0-byte file a schema"
printf '# cell 1e-3 1e-3 1e-3\nx,y,z,radius\n1e-4,2e-4,3e-4,1e-4\n1e-4,2e-4,3e-4,1e-4\n' >"$other/coincident.csv"
for format in "" --json; do
  "$triax" inspect "$other/coincident.csv" $format >"$other/inspect.out" 2>"$other/inspect.err" &&
    fail "inspect $format of coincident spheres succeeded"
  [[ -s $other/inspect.out ]] && fail "inspect $format of coincident spheres printed: $(head -c 200 "$other/inspect.out")"
  grep -q "same centre" "$other/inspect.err" || fail "inspect $format: $(head -c 300 "$other/inspect.err")"
done
"$triax" contact-curve --radius1 1e300 --radius2 1e300 --from 0 --to 1e299 --points 3 >"$other/curve.out" 2>"$other/curve.err" &&
  fail "contact-curve with radii of 1e300 m succeeded"
grep -qiE "inf|nan" "$other/curve.out" && fail "contact-curve printed non-finite rows"
mkdir -p "$other/case-folder.toml"
"$triax" run "$other/case-folder.toml" --out "$other/out" >/dev/null 2>"$other/run.err" && fail "run of a folder succeeded"
grep -q "is a folder, not a case file" "$other/run.err" || fail "run of a folder: $(head -c 300 "$other/run.err")"
echo "other inputs: damaged database, empty database, coincident spheres, huge radii, a folder: refused"

if ((failures > 0)); then
  echo "$failures failures"
  exit 1
fi
echo PASS
