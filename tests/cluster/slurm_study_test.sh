#!/usr/bin/env bash
# A study on a real one-node Slurm cluster (docs/cluster.md), against a local run of the same study:
#   1. submitted as arrays of 3 tasks, the merged database holds the local run's results, bit for bit;
#   2. one array task cancelled mid-case (scancel), the study resubmitted: only the missing cases run,
#      the cancelled case continues from the checkpoint its task wrote on SIGTERM, and the results are
#      complete and equal again;
#   3. merging again changes neither the content nor a byte of the database;
# and while a submission's jobs are queued, neither a second submission nor a local run starts.
# Usage: slurm_study_test.sh TRIAX SOURCE_DIR. Needs root and Slurm (slurm-wlm, munge); the cluster
# is started by tests/cluster/one_node_cluster.sh. Where root or Slurm is missing the test is
# skipped (exit 77), except under CI=true, where it fails. The verdict is the test's alone: a
# failure to stop the cluster or to remove the work folder afterwards is reported, never turned
# into a failure, and never hides one.
set -euo pipefail
triax=$(realpath "$1")
source_dir=$(realpath "$2")
study=$source_dir/tests/cluster/small-study.toml
compare=$source_dir/tests/cluster/compare_databases.py
starter=$source_dir/tests/cluster/one_node_cluster.sh

unavailable() {
  if [[ ${CI:-} == true ]]; then echo "FAIL: $1 (CI must run this test)"; exit 1; fi
  echo "SKIP: $1"; exit 77
}
[[ -f $starter ]] || unavailable "no cluster starter at $starter"
for program in slurmctld slurmd munged sbatch squeue scancel; do
  command -v "$program" >/dev/null || unavailable "$program is not installed (apt-get install slurm-wlm munge)"
done
[[ $(id -u) == 0 ]] || unavailable "the one-node cluster starts as root"

work=$(mktemp -d "${TMPDIR:-/tmp}/triax-slurm-XXXXXX")
state=$work/slurm-state
started_cluster=false
finish() {
  local code=$?
  set +e
  if $started_cluster; then
    bash "$starter" stop "$state" || echo "warning: stopping the one-node cluster failed (the test's verdict stands)"
  fi
  if [[ $code != 0 ]]; then
    echo "---- logs of the failed run:"
    tail -n 30 "$work"/*/*.cluster/*/logs/*.log 2>/dev/null
    echo "---- logs of the one-node cluster:"
    tail -n 30 "$state"/*.log 2>/dev/null
  fi
  rm -rf "$work" || echo "warning: could not remove $work (the test's verdict stands)"
  exit "$code"
}
trap finish EXIT
if ! scontrol ping >/dev/null 2>&1; then
  started_cluster=true  # before the start: a start that fails half-way is stopped too
  bash "$starter" start "$state" >/dev/null || { echo "FAIL: the one-node cluster did not start (exit $?)"; exit 1; }
fi
cd "$work"

fail() { echo "FAIL: $*"; exit 1; }

# The jobs of a submission folder, from its jobs.tsv.
jobs_of() { cut -f2 "$1/jobs.tsv" | paste -sd, -; }
# Waits until none of the jobs of submission folder $1 is in the queue (at most $2 s).
wait_for_jobs() {
  local ids; ids=$(jobs_of "$1")
  for _ in $(seq "$2"); do
    [[ -z $(squeue -h -j "$ids" -o %i 2>/dev/null) ]] && return 0
    sleep 1
  done
  squeue; fail "the jobs $ids did not end within $2 s"
}

echo "== local reference: triax study run"
"$triax" study run "$study" --results local --threads 2 >local.log 2>&1 || { cat local.log; fail "the local run failed"; }
"$triax" fit local/cluster-small.sqlite --quiet >/dev/null

echo "== 1. the study as arrays of 3 tasks"
t0=$(date +%s.%N)
"$triax" study submit "$study" --slurm --tasks 3 --results a --checkpoint-interval 20000 | tee submit-a.log
grep -q "cases-002" submit-a.log || fail "the plan has no third array task"
# While its jobs are queued, neither a second submission nor a local run may start on the study.
for attempt in "study submit $study --slurm --tasks 3 --results a" "study run $study --results a"; do
  if "$triax" $attempt >refused.log 2>&1; then fail "'triax $attempt' ran while the study's jobs were queued"; fi
  grep -q "still has jobs in Slurm's queue" refused.log || { cat refused.log; fail "'triax $attempt' did not say why"; }
done
[[ $(/usr/bin/python3 -c "import sqlite3; print(sqlite3.connect('a/cluster-small.sqlite').execute('PRAGMA journal_mode').fetchone()[0])") == delete ]] ||
  fail "the submitted study's database is not in rollback-journal mode"
wait_for_jobs a/cluster-small.cluster/001 300
t1=$(date +%s.%N)
echo "submitted to merged: $(awk "BEGIN {print $t1 - $t0}") s"
grep -h "" a/cluster-small.cluster/001/logs/merge-*.log
/usr/bin/python3 "$compare" local/cluster-small.sqlite a/cluster-small.sqlite
"$triax" study status a/cluster-small.sqlite | head -12

echo "== 3. merging again changes nothing"
before=$(sha256sum a/cluster-small.sqlite | cut -d' ' -f1)
/usr/bin/python3 "$compare" --dump a/cluster-small.sqlite >dump-before.txt
"$triax" study merge a/cluster-small.sqlite --fit | tee merge-again.log
grep -q "this merge brought 0 done and 0 failed" merge-again.log || fail "the second merge brought something"
/usr/bin/python3 "$compare" --dump a/cluster-small.sqlite >dump-after.txt
cmp -s dump-before.txt dump-after.txt || { diff dump-before.txt dump-after.txt | head; fail "the second merge changed the content"; }
[[ $(sha256sum a/cluster-small.sqlite | cut -d' ' -f1) == "$before" ]] || fail "the second merge changed the file's bytes"

echo "== 2. one array task cancelled mid-case, then resubmitted"
"$triax" study submit "$study" --slurm --tasks 3 --results b --checkpoint-interval 20000 >submit-b1.log
folder=b/cluster-small.cluster/001
cases_job=$(awk '$1 == "cases" {print $2}' "$folder/jobs.tsv")
victim=${cases_job}_1
# Cancel task 1 once it is shearing past a checkpoint of its current case.
cancelled=false
for _ in $(seq 600); do
  progress=$folder/shards/cases-001.progress
  if [[ -f $progress ]] && grep -q "^running=.*shear" "$progress" && compgen -G "b/cases/*.checkpoint" >/dev/null; then
    scancel "$victim"; cancelled=true; break
  fi
  sleep 0.2
done
$cancelled || fail "array task $victim never reached a shear with a checkpoint"
echo "cancelled $victim while it ran: $(grep '^running=' "$folder/shards/cases-001.progress")"
wait_for_jobs "$folder" 300
"$triax" study status b/cluster-small.sqlite | head -14 | tee status-b1.log
done_after_cancel=$("$triax" query b/cluster-small.sqlite "SELECT count(*) FROM nodes WHERE kind = 'case' AND status = 'done'" --csv | tail -1)
(( done_after_cancel < 6 )) || fail "all 6 cases are done although task 1 was cancelled"
echo "cases done after the cancel: $done_after_cancel of 6"

"$triax" study submit "$study" --slurm --tasks 3 --results b --checkpoint-interval 20000 | tee submit-b2.log
grep -q "0 preparations and $((6 - done_after_cancel)) of 6 cases to run" submit-b2.log ||
  fail "the resubmission does not run exactly the $((6 - done_after_cancel)) missing cases"
wait_for_jobs b/cluster-small.cluster/002 300
# scancel sends SIGTERM: the task checkpoints the step it is at and ends; the resubmission
# continues from that very step.
stopped_at=$(grep -ho "stopped on request at step [0-9]*" "$folder/logs/cases-${victim}.log" | grep -o "[0-9]*$" || true)
[[ -n $stopped_at ]] || fail "the cancelled task did not checkpoint on SIGTERM"
continued_at=$(grep -ho "continuing from its checkpoint at step [0-9]*" b/cluster-small.cluster/002/logs/cases-*.log |
  grep -o "[0-9]*$" || true)
echo "the cancelled task stopped at step $stopped_at; the resubmission continued from step $continued_at"
[[ $continued_at == "$stopped_at" ]] || fail "the resubmission did not continue from the cancelled task's checkpoint"
/usr/bin/python3 "$compare" local/cluster-small.sqlite b/cluster-small.sqlite

before=$(sha256sum b/cluster-small.sqlite | cut -d' ' -f1)
"$triax" study merge b/cluster-small.sqlite --fit >/dev/null
[[ $(sha256sum b/cluster-small.sqlite | cut -d' ' -f1) == "$before" ]] || fail "merging B again changed the file"
echo "PASS"
