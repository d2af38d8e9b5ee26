#!/usr/bin/env bash
# What running a study as Slurm jobs costs beside running it on this machine (docs/cluster.md):
#   - the study's wall time with `triax study run` and with `triax study submit --slurm`, the latter
#     from the submission to the end of the merge job;
#   - each array task's overhead: from submission, or from the end of the jobs it depends on, to
#     the start of its run, and its run itself;
#   - the merge job's wait after the last case, and its own merge time.
# Usage: scripts/cluster-overhead.sh [STUDY] [TASKS] [CPUS_PER_TASK]
#        (default: studies/quick.toml, 3 tasks, 1 core each; the local run uses every core)
# Needs Slurm's commands and a running cluster (a one-node one: tests/cluster/one_node_cluster.sh start DIR).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
triax=$here/build/release/orchestrator/triax
study=$(realpath "${1:-$here/studies/quick.toml}")
tasks=${2:-3}
cpus=${3:-1}
work=$(mktemp -d "${TMPDIR:-/tmp}/triax-overhead-XXXXXX")
trap 'rm -rf "$work"' EXIT
cd "$work"
now() { date +%s.%N; }

t0=$(now)
"$triax" study run "$study" --results local >local.log 2>&1
t1=$(now)
"$triax" study submit "$study" --slurm --tasks "$tasks" --cpus-per-task "$cpus" --results cluster >submit.log
t2=$(now)
folder=$(dirname "$(ls cluster/*.cluster/001/plan.tsv)")
ids=$(cut -f2 "$folder/jobs.tsv" | paste -sd, -)
while [[ -n $(squeue -h -j "$ids" -o %i 2>/dev/null) ]]; do sleep 0.1; done
t3=$(now)
merge_id=$(awk '$1 == "merge" {print $2}' "$folder/jobs.tsv")
merge_start=$(date -d "$(scontrol -o show job "$merge_id" | grep -o 'StartTime=[^ ]*' | cut -d= -f2)" +%s || echo 0)

/usr/bin/python3 - "$folder" "$t0" "$t1" "$t2" "$t3" "$merge_start" <<'PY'
import glob, os, re, statistics, sys
folder, t0, t1, t2, t3, merge_start = sys.argv[1], *map(float, sys.argv[2:])
jobs = {}
for line in open(os.path.join(folder, "jobs.tsv")):
    part, job, submitted, size = line.split("\t")
    jobs[part] = float(submitted)
def progress(path):
    return dict(l.rstrip("\n").split("=", 1) for l in open(path) if "=" in l)
tasks = {os.path.basename(p)[:-9]: progress(p) for p in sorted(glob.glob(os.path.join(folder, "shards", "*.progress")))}
print(f"local run (triax study run, all cores):      {t1 - t0:7.2f} s")
print(f"as Slurm jobs (submit until the merge ended):  {t3 - t2:7.2f} s   (sbatch calls {t2 - t1:.2f} s)")
prepare_end = max((float(p["updated_unix"]) for n, p in tasks.items() if n.startswith("prepare")), default=jobs.get("prepare", t2))
case_end = max((float(p["updated_unix"]) for n, p in tasks.items() if n.startswith("cases")), default=prepare_end)
print(f"{'task':12} {'from':>24} {'to start':>9} {'run':>8}")
waits = []
for name, p in tasks.items():
    start, end = float(p["started_unix"]), float(p["updated_unix"])
    if name.startswith("prepare"):
        origin, label = jobs["prepare"], "submission"
    else:
        origin, label = max(prepare_end, jobs["cases"]), "end of the preparations"
    waits.append(start - origin)
    print(f"{name:12} {label:>24} {start - origin:8.2f}s {end - start:7.2f}s")
print(f"median wait to start: {statistics.median(waits):.2f} s (a task may also wait for a free core)")
if merge_start:
    print(f"merge job: started {merge_start - case_end:.1f} s after the last case ended (scontrol, 1 s resolution)")
log = open(glob.glob(os.path.join(folder, "logs", "merge-*.log"))[0]).read()
m = re.search(r"\((\d+) shards in ([0-9.]+) s\)", log)
if m:
    print(f"merge of {m.group(1)} shards: {float(m.group(2)):.3f} s")
PY
