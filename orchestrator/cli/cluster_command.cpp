// `triax study submit|task|merge` and the cluster part of `triax study status`: a study run as
// Slurm jobs, each writing its own shard, folded into the study database (docs/cluster.md).
#include <signal.h>
#include <unistd.h>

#include <atomic>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>

#include <fmt/format.h>

#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/cli/table.h"
#include "orchestrator/cluster/shard_merge.h"
#include "orchestrator/cluster/slurm.h"
#include "orchestrator/cluster/submission.h"
#include "orchestrator/scheduling/study_runner.h"
#include "orchestrator/scheduling/task_progress.h"
#include "orchestrator/store/results_store.h"
#include "orchestrator/study/case_file.h"
#include "orchestrator/study/stage_graph.h"
#include "orchestrator/study/study_file.h"

namespace triax::cli {
namespace {

using cluster::SubmissionPlan;
using cluster::SubmittedJob;

// SIGTERM (scancel, a job's time limit; SIGKILL follows after Slurm's KillWait) or SIGINT: the
// running cases checkpoint at their next record and the task ends.
std::atomic<bool> termination_requested{false};
static_assert(std::atomic<bool>::is_always_lock_free, "set from a signal handler");
extern "C" void request_termination(int) { termination_requested.store(true); }

void stop_on_termination_signals() {
  struct sigaction action {};
  action.sa_handler = request_termination;
  action.sa_flags = SA_RESTART;
  sigemptyset(&action.sa_mask);
  sigaction(SIGTERM, &action, nullptr);
  sigaction(SIGINT, &action, nullptr);
}

/// Prints what a merge did, one line per shard.
void print_merge(const cluster::MergeReport& report, const std::filesystem::path& cluster_dir) {
  for (const cluster::ShardOutcome& shard : report.shards) {
    const std::string name = std::filesystem::relative(shard.shard, cluster_dir).string();
    if (shard.folded)
      fmt::print("merged {}: {} done, {} failed{}\n", name, shard.fold.done, shard.fold.failed,
                 shard.fold.changed() ? "" : " (nothing new)");
    else
      fmt::print("left {}: {}\n", name, shard.why);
  }
}

/// What Slurm knows of the jobs of every submission of `cluster_dir`, asked once. Throws UsageError
/// when Slurm does not answer: then no one can tell whether they still run.
std::map<std::string, cluster::JobState> states_of_submissions(const std::filesystem::path& cluster_dir) {
  std::vector<std::string> ids;
  for (const std::filesystem::path& folder : cluster::submission_folders(cluster_dir))
    for (const SubmittedJob& job : cluster::read_jobs(folder)) ids.push_back(job.job_id);
  auto states = cluster::job_states(ids);
  if (!states)
    throw UsageError(
        "Slurm's controller does not answer (squeue fails), so whether the study's jobs still run "
        "cannot be told; try again when it answers");
  return std::move(*states);
}

/// The live state of job or array task `id`, or nothing.
std::optional<std::string> live_state(const std::map<std::string, cluster::JobState>& states, const std::string& id) {
  const auto found = states.find(id);
  if (found == states.end() || !cluster::is_live(found->second.state)) return std::nullopt;
  return found->second.state;
}

/// Throws UsageError when a merge job of the study (other than this process's own job) is running:
/// two merges would write the study database from two machines at once.
void refuse_while_merging(const std::filesystem::path& cluster_dir, const std::filesystem::path& db) {
  if (!cluster::find_on_path("squeue")) return;
  const char* own = std::getenv("SLURM_JOB_ID");
  const std::map<std::string, cluster::JobState> states = states_of_submissions(cluster_dir);
  for (const std::filesystem::path& folder : cluster::submission_folders(cluster_dir))
    for (const SubmittedJob& job : cluster::read_jobs(folder)) {
      if (job.part != "merge" || (own && job.job_id == own)) continue;
      const std::optional<std::string> state = live_state(states, job.job_id);
      if (state && *state != "PENDING")
        throw UsageError(fmt::format("the merge job {} of {} is {}: let it finish (it merges the same shards)",
                                     job.job_id, db.string(), *state));
    }
}

/// Throws UsageError naming the study's submissions whose jobs are still in Slurm's queue, if any
/// (where Slurm's commands exist).
void refuse_while_jobs_run(const std::filesystem::path& cluster_dir, const std::filesystem::path& db,
                           const std::string& doing) {
  if (!cluster::find_on_path("squeue") || cluster::submission_folders(cluster_dir).empty()) return;
  const std::map<std::string, cluster::JobState> states = states_of_submissions(cluster_dir);
  std::string list;
  for (const std::filesystem::path& folder : cluster::submission_folders(cluster_dir)) {
    std::string listed;  // "12_1 RUNNING, 13 PENDING"
    for (const SubmittedJob& job : cluster::read_jobs(folder))
      for (const auto& [id, state] : states)
        if ((id == job.job_id || id.rfind(job.job_id + "_", 0) == 0) && live_state(states, id))
          listed += fmt::format("{}{} {}", listed.empty() ? "" : ", ", id, state.state);
    if (!listed.empty()) list += fmt::format("\n  submission {} ({})", folder.filename().string(), listed);
  }
  if (list.empty()) return;
  throw UsageError(
      fmt::format("{} still has jobs in Slurm's queue:{}\nWait for them to end (triax study status {}) "
                  "or cancel them (scancel), then {}: the study's cases must not run twice at once, "
                  "nor its database be written from two machines.",
                  db.string(), list, db.string(), doing));
}

/// Nodes of the study to run: cases neither done, nor failed (unless retried), nor held by a live
/// lease of a runner on the study database (`triax study run`), and the preparations they need
/// that are not done. `blocked` gets the labels of the cases left out that are not done.
std::set<std::string> nodes_to_run(const StageGraph& graph, const std::map<std::string, NodeStatus>& status,
                                   bool retry_failed, const std::filesystem::path& results,
                                   std::vector<std::string>& blocked) {
  const auto state = [&](const std::string& key) {
    const auto found = status.find(key);
    const NodeStatus stored = found == status.end() ? NodeStatus::pending : found->second;
    // A preparation recorded done whose prepared sample has gone is made again.
    if (stored == NodeStatus::done && graph.find(key)->kind == NodeKind::preparation &&
        !std::filesystem::exists(prepared_sample_path(results, key)))
      return NodeStatus::pending;
    return stored;
  };
  std::set<std::string> run;
  for (const StageNode* node : graph.of_kind(NodeKind::triaxial_case)) {
    const NodeStatus own = state(node->key);
    if (own == NodeStatus::done || (own == NodeStatus::failed && !retry_failed)) continue;
    if (own == NodeStatus::running) {  // expired leases were reset before: this one is live
      blocked.push_back(node->label + " (being run by `triax study run` on the study database)");
      continue;
    }
    bool startable = true;
    std::string why;
    for (const std::string& dependency : node->depends_on) {
      const NodeStatus of_dependency = state(dependency);
      if (of_dependency == NodeStatus::failed && !retry_failed) {
        startable = false;
        why = "its preparation failed; --retry-failed runs it again";
      } else if (of_dependency == NodeStatus::running) {
        startable = false;
        why = "its preparation is being made by `triax study run` on the study database";
      } else if (of_dependency != NodeStatus::done) {
        run.insert(dependency);
      }
    }
    if (startable)
      run.insert(node->key);
    else
      blocked.push_back(fmt::format("{} ({})", node->label, why));
  }
  return run;
}

/// The study database of a cluster run keeps a rollback journal: the merge job writes it from a
/// compute node, while the login node reads it (docs/cluster.md).
StoreOptions cluster_database_options() {
  StoreOptions options;
  options.journal = Journal::rollback;
  return options;
}

std::filesystem::path this_executable() {
  std::error_code error;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", error);
  if (error) throw std::runtime_error("cannot find this triax executable (/proc/self/exe) for the job scripts");
  return self;
}

const CommandLine kSubmitLine{
    "usage: triax study submit FILE --slurm [--tasks N] [--cpus-per-task C] [--partition P] [--time T]\n"
    "                          [--dry-run] [--retry-failed] [--db PATH] [--results DIR]\n"
    "                          [--checkpoint-interval STEPS]\n"
    "  Runs the study as Slurm jobs (docs/cluster.md): the preparations still missing as an array job,\n"
    "  the cases still missing as an array job of N tasks (default: one per case, at most 64) that\n"
    "  starts once they succeeded, and a last job that merges the tasks' shards into the study database\n"
    "  and fits. Finished shards of earlier submissions are merged first, so a resubmission runs only what\n"
    "  is missing (interrupted cases continue from their checkpoints).\n"
    "  --cpus-per-task C  cores (TBB threads) of each job (default 1)\n"
    "  --partition P      Slurm partition (default: the cluster's)\n"
    "  --time T           time limit of each job, Slurm's notation, e.g. 2:00:00 (default: the partition's)\n"
    "  --dry-run          print the plan and the batch scripts; write and submit nothing\n",
    {"tasks", "cpus-per-task", "partition", "time", "db", "results", "checkpoint-interval"},
    {"slurm", "dry-run", "retry-failed"},
    1,
    1,
    "expected one study file"};

const CommandLine kTaskLine{
    "usage: triax study task SUBMISSION_FOLDER --part prepare|cases [--index I] [--threads N]\n"
    "  One job of a cluster submission, as its batch script runs it (docs/cluster.md): the share of\n"
    "  plan.tsv named by --part and --index, on a TBB pool of N threads, into its own shard database.\n",
    {"part", "index", "threads"},
    {},
    1,
    1,
    "expected a submission folder"};

const CommandLine kMergeLine{
    "usage: triax study merge FILE|DB [--db PATH] [--results DIR] [--fit]\n"
    "  Folds the shard databases of the study's finished cluster tasks into its database, by content\n"
    "  key (docs/cluster.md): running it again changes nothing. Shards of tasks still in Slurm's queue\n"
    "  are left for a later merge. --fit: then run the analysis (`triax fit`) once every case is done,\n"
    "  if the merge brought anything new or the study has no fits yet.\n",
    {"db", "results"},
    {"fit"},
    1,
    1,
    "expected a study file or its database"};

}  // namespace

namespace {

/// What `triax study submit` was asked, checked.
struct SubmitRequest {
  std::filesystem::path study_file;
  long long tasks = 0;  ///< array tasks of the cases (0: one per case, at most 64)
  long long cpus_per_task = 1;
  long long checkpoint_interval = 50000;  ///< steps
  bool dry_run = false;
  bool retry_failed = false;
  std::string partition, time_limit;  ///< Slurm's, "" for the cluster's defaults
};

SubmitRequest read_submit_request(const OptionReader& options) {
  if (!options.flag("slurm"))
    throw UsageError("say which scheduler: --slurm (the one triax submits to; `triax study run` runs on this machine)",
                     kSubmitLine.usage);
  SubmitRequest request;
  request.study_file = options.positionals()[0];
  request.tasks = options.integer("tasks", 0);
  if (request.tasks < 0 || request.tasks > 100000)
    throw UsageError(fmt::format(
        "--tasks = {}: give 1 to 100000 array tasks (or leave it out: one per case, at most 64)", request.tasks));
  request.cpus_per_task = options.integer("cpus-per-task", 1);
  if (request.cpus_per_task < 1 || request.cpus_per_task > 1024)
    throw UsageError(fmt::format("--cpus-per-task = {}: give 1 to 1024 cores", request.cpus_per_task));
  request.checkpoint_interval = options.integer("checkpoint-interval", 50000);
  if (request.checkpoint_interval < 1)
    throw UsageError(fmt::format("--checkpoint-interval = {}: give at least 1 step", request.checkpoint_interval));
  request.dry_run = options.flag("dry-run");
  request.retry_failed = options.flag("retry-failed");
  request.partition = options.value("partition").value_or("");
  request.time_limit = options.value("time").value_or("");
  return request;
}

/// Where a submission's study keeps its results.
struct StudyPlace {
  std::filesystem::path db, results, cluster_dir;
};

/// The state to plan from: the study database with every finished shard folded in (a dry run
/// reads the database as it is and folds nothing).
std::map<std::string, NodeStatus> status_to_plan_from(const SubmitRequest& request, const StudyDefinition& study,
                                                      const StageGraph& graph, const StudyPlace& place) {
  std::map<std::string, NodeStatus> status;
  if (!request.dry_run) {
    ResultsStore store = ResultsStore::open(place.db, cluster_database_options());
    const cluster::MergeReport merged = cluster::merge_shards(store, place.cluster_dir, cluster::slurm_liveness());
    print_merge(merged, place.cluster_dir);
    store.register_study(study.name, request.study_file, study.source_text, node_specs(study, graph, place.results));
    if (request.retry_failed) store.reset_failed(study.name);
    store.reset_interrupted();
    for (const NodeRecord& node : store.nodes(study.name)) status[node.key] = node.status;
  } else if (std::filesystem::exists(place.db)) {
    for (const NodeRecord& node : ResultsStore::open_read_only(place.db).nodes(study.name)) {
      const bool expired =
          node.status == NodeStatus::running && node.lease_expires && *node.lease_expires <= unix_now();
      status[node.key] = expired ? NodeStatus::pending : node.status;  // as reset_interrupted would
    }
    if (!cluster::submission_folders(place.cluster_dir).empty())
      fmt::print(
          "(dry run: the shards of earlier submissions are not merged, so their finished nodes count as "
          "missing here)\n");
  }
  return status;
}

void print_nothing_to_submit(const StudyDefinition& study, const StageGraph& graph,
                             const std::map<std::string, NodeStatus>& status, std::size_t blocked) {
  std::size_t done = 0, failed = 0;
  for (const StageNode* node : graph.of_kind(NodeKind::triaxial_case)) {
    const auto found = status.find(node->key);
    if (found == status.end()) continue;
    done += found->second == NodeStatus::done ? 1 : 0;
    failed += found->second == NodeStatus::failed ? 1 : 0;
  }
  fmt::print("study {}: nothing to submit: {} of {} cases are done{}{}.\n", study.name, done,
             graph.of_kind(NodeKind::triaxial_case).size(),
             failed > 0 ? fmt::format(", {} failed (--retry-failed runs them again)", failed) : "",
             blocked == 0 ? "" : fmt::format(", {} cannot start yet", blocked));
}

/// A submission planned: its folder, the tasks' shares, the Slurm settings and the batch scripts.
struct PlannedSubmission {
  std::filesystem::path folder;
  SubmissionPlan plan;
  cluster::SlurmSettings settings;
  cluster::JobScripts scripts;
  std::size_t cases_to_run = 0;
};

PlannedSubmission plan_submission(const SubmitRequest& request, const StudyDefinition& study, const StageGraph& graph,
                                  const StudyPlace& place, const std::set<std::string>& to_run) {
  PlannedSubmission planned;
  for (const std::string& key : to_run)
    planned.cases_to_run += graph.find(key)->kind == NodeKind::triaxial_case ? 1 : 0;
  const int tasks = request.tasks > 0
                        ? static_cast<int>(request.tasks)
                        : static_cast<int>(std::min<std::size_t>(std::max<std::size_t>(planned.cases_to_run, 1), 64));
  planned.plan = cluster::plan_shares(graph, to_run, tasks);
  planned.folder = cluster::next_submission_folder(place.cluster_dir);
  SubmissionPlan& plan = planned.plan;
  plan.study = study.name;
  plan.study_file = planned.folder / "study.toml";
  plan.database = place.db;
  plan.results_dir = place.results;
  plan.threads = static_cast<int>(request.cpus_per_task);
  plan.checkpoint_interval = request.checkpoint_interval;
  cluster::SlurmSettings& settings = planned.settings;
  settings.triax = this_executable();
  settings.folder = planned.folder;
  settings.working_dir = std::filesystem::current_path();
  settings.partition = request.partition;
  settings.time_limit = request.time_limit;
  settings.cpus_per_task = static_cast<int>(request.cpus_per_task);
  planned.scripts = cluster::job_scripts(plan, settings);
  return planned;
}

/// The shares of the plan, one row per array task, with their estimated cost.
void print_plan(const PlannedSubmission& planned, const StudyDefinition& study, std::size_t nodes_to_run,
                std::size_t case_count) {
  const SubmissionPlan& plan = planned.plan;
  QueryResult table;
  table.columns = {"share", "nodes", "estimated_core_s"};
  for (std::size_t t = 0; t < plan.preparations.size(); ++t)
    table.rows.push_back({cluster::share_name(cluster::Part::prepare, static_cast<int>(t)),
                          std::to_string(plan.preparations[t].size()),
                          fmt::format("{:.3g}", plan.preparation_core_seconds[t])});
  for (std::size_t t = 0; t < plan.cases.size(); ++t)
    table.rows.push_back({cluster::share_name(cluster::Part::cases, static_cast<int>(t)),
                          std::to_string(plan.cases[t].size()), fmt::format("{:.3g}", plan.case_core_seconds[t])});
  fmt::print("study {}: {} preparations and {} of {} cases to run, as submission {}\n", study.name,
             nodes_to_run - planned.cases_to_run, planned.cases_to_run, case_count, planned.folder.string());
  print_table(table, false);
}

void print_dry_run(const PlannedSubmission& planned) {
  const SubmissionPlan& plan = planned.plan;
  if (!plan.preparations.empty())
    fmt::print("\n---- prepare.sbatch (sbatch prepare.sbatch)\n{}", planned.scripts.prepare);
  if (!plan.cases.empty())
    fmt::print("\n---- cases.sbatch (sbatch{} cases.sbatch)\n{}",
               plan.preparations.empty() ? "" : " --dependency=afterok:<prepare> --kill-on-invalid-dep=yes",
               planned.scripts.cases);
  fmt::print("\n---- merge.sbatch (sbatch --dependency=afterany:<the jobs above> merge.sbatch)\n{}",
             planned.scripts.merge);
  fmt::print("\n(dry run: nothing written, nothing submitted)\n");
}

/// The submission's folder: its logs and shards folders, its own copy of the study file, the plan.
void write_submission_folder(const PlannedSubmission& planned, const StudyDefinition& study) {
  std::filesystem::create_directories(planned.folder / "logs");
  std::filesystem::create_directories(planned.folder / "shards");
  std::ofstream copy(planned.plan.study_file);
  copy << study.source_text;
  if (!copy.flush()) throw std::runtime_error(fmt::format("{}: cannot write", planned.plan.study_file.string()));
  cluster::write_plan(planned.folder / "plan.tsv", planned.plan);
}

/// Writes the batch scripts and submits them (preparations, cases after them, the merge after
/// both), recording each job in the folder. Returns the job ids; on a failure cancels the jobs
/// already submitted and throws.
std::vector<std::string> submit_jobs(const PlannedSubmission& planned) {
  const SubmissionPlan& plan = planned.plan;
  const std::filesystem::path& folder = planned.folder;
  const auto write_script = [&](const char* name, const std::string& text) {
    const std::filesystem::path path = folder / name;
    std::ofstream out(path);
    out << text;
    if (!out.flush()) throw std::runtime_error(fmt::format("{}: cannot write", path.string()));
    std::filesystem::permissions(path, std::filesystem::perms::owner_exec, std::filesystem::perm_options::add);
    return path;
  };
  std::vector<std::string> submitted;
  try {
    std::string after;  // the jobs the merge waits for
    std::string prepare_id;
    if (!plan.preparations.empty()) {
      prepare_id = cluster::sbatch(write_script("prepare.sbatch", planned.scripts.prepare), {});
      submitted.push_back(prepare_id);
      cluster::append_job(folder, {"prepare", prepare_id, unix_now(), static_cast<int>(plan.preparations.size())});
      after += ":" + prepare_id;
    }
    if (!plan.cases.empty()) {
      std::vector<std::string> dependency;
      if (!prepare_id.empty()) dependency = {"--dependency=afterok:" + prepare_id, "--kill-on-invalid-dep=yes"};
      const std::string cases_id = cluster::sbatch(write_script("cases.sbatch", planned.scripts.cases), dependency);
      submitted.push_back(cases_id);
      cluster::append_job(folder, {"cases", cases_id, unix_now(), static_cast<int>(plan.cases.size())});
      after += ":" + cases_id;
    }
    const std::string merge_id =
        cluster::sbatch(write_script("merge.sbatch", planned.scripts.merge), {"--dependency=afterany" + after});
    submitted.push_back(merge_id);
    cluster::append_job(folder, {"merge", merge_id, unix_now(), 0});
  } catch (const std::exception& e) {
    cluster::scancel(submitted);
    throw std::runtime_error(fmt::format(
        "{}\n{}", e.what(),
        submitted.empty() ? "nothing was submitted"
                          : fmt::format("cancelled the jobs already submitted ({})", fmt::join(submitted, ", "))));
  }
  return submitted;
}

}  // namespace

int study_submit(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kSubmitLine);
  if (!read) return 0;
  const SubmitRequest request = read_submit_request(*read);
  const StudyDefinition study = read_study_file(request.study_file);
  if (!request.dry_run) {
    const std::string missing = cluster::missing_slurm_commands();
    if (!missing.empty()) {
      fmt::print(stderr, "triax study submit --slurm: {}\n", missing);
      return 2;
    }
  }
  const StageGraph graph = expand(study);
  StudyPlace place;
  place.db = std::filesystem::absolute(study_database(request.study_file.string(), *read));
  place.results = std::filesystem::absolute(read->value("results").value_or("results"));
  place.cluster_dir = cluster::cluster_folder(place.db);
  refuse_while_jobs_run(place.cluster_dir, place.db, "submit again");

  const std::map<std::string, NodeStatus> status = status_to_plan_from(request, study, graph, place);
  std::vector<std::string> blocked;
  const std::set<std::string> to_run = nodes_to_run(graph, status, request.retry_failed, place.results, blocked);
  for (const std::string& label : blocked) fmt::print("not submitted: {}\n", label);
  if (to_run.empty()) {
    print_nothing_to_submit(study, graph, status, blocked.size());
    return 0;
  }
  const PlannedSubmission planned = plan_submission(request, study, graph, place, to_run);
  print_plan(planned, study, to_run.size(), graph.of_kind(NodeKind::triaxial_case).size());
  if (request.dry_run) {
    print_dry_run(planned);
    return 0;
  }
  write_submission_folder(planned, study);
  std::vector<std::string> submitted;
  try {
    submitted = submit_jobs(planned);
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "{}\n", e.what());
    return 1;
  }
  fmt::print("submitted: {}\nfollow it with: {} study status {}\n", fmt::join(submitted, ", "),
             planned.settings.triax.string(), place.db.string());
  return 0;
}

int study_task(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kTaskLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path folder = std::filesystem::absolute(options.positionals()[0]);
  const SubmissionPlan plan = cluster::read_plan(folder / "plan.tsv");
  const std::string part_name = options.value("part").value_or("");
  if (part_name != "prepare" && part_name != "cases")
    throw UsageError(fmt::format("--part = '{}': give prepare or cases", part_name));
  const cluster::Part part = part_name == "prepare" ? cluster::Part::prepare : cluster::Part::cases;
  const std::vector<std::vector<std::string>>& shares = part == cluster::Part::prepare ? plan.preparations : plan.cases;
  const long long index = options.integer("index", -1);
  if (index < 0 || index >= static_cast<long long>(shares.size()))
    throw UsageError(fmt::format("--index = {}: the {} job of this submission has array tasks 0 to {}", index,
                                 part_name, static_cast<long long>(shares.size()) - 1));
  StudyRunOptions run;
  run.share = shares[static_cast<std::size_t>(index)];
  const std::string share = cluster::share_name(part, static_cast<int>(index));
  run.study_path = plan.study_file;
  run.results_dir = plan.results_dir;
  run.database_path = cluster::shard_path(folder, share);
  run.journal = Journal::rollback;
  run.progress_path = cluster::progress_path(folder, share);
  run.task_name = share;
  run.threads = static_cast<int>(options.integer("threads", plan.threads));
  run.checkpoint_interval = plan.checkpoint_interval;
  run.report = progress_reporter(std::chrono::seconds(10));
  run.stop_requested = [] { return termination_requested.load(std::memory_order_relaxed); };
  stop_on_termination_signals();
  fmt::print(stderr, "{} of submission {}: {} nodes on {} threads, shard {}\n", share, folder.string(),
             run.share.size(), run.threads, run.database_path.string());
  StudyRunReport report;
  try {
    report = run_study(run);
  } catch (const std::exception& e) {  // run_study wrote it into the progress file too
    fmt::print(stderr, "{}: {}\n", share, e.what());
    return 1;
  }
  fmt::print(stderr, "{}: {} nodes, {} done before, {} completed now, {} failed, {} left; wall {:.1f} s\n", share,
             report.nodes, report.already_done, report.completed, report.failed, report.left, report.wall_seconds);
  if (!report.stop_reason.empty()) {  // a full disk, a permission: the nodes it ran are pending again
    fmt::print(stderr, "{}: the task stopped: {}\n", share, report.stop_reason);
    return 1;
  }
  if (report.stopped) {
    fmt::print(stderr,
               "{}: stopped by a signal; the cases it was running are checkpointed, and submitting the "
               "study again continues them\n",
               share);
    return 128 + SIGTERM;
  }
  return report.failed > 0 || report.left > 0 ? 1 : 0;
}

int study_merge(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kMergeLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path db = study_database(options.positionals()[0], options);
  if (!std::filesystem::exists(db))
    throw UsageError(fmt::format("no database {}: `triax study submit` creates it", db.string()));
  const std::filesystem::path cluster_dir = cluster::cluster_folder(db);
  const std::vector<std::filesystem::path> submissions = cluster::submission_folders(cluster_dir);
  if (submissions.empty()) {
    fmt::print("{}: no cluster runs to merge (no submissions in {})\n", db.string(), cluster_dir.string());
    return 0;
  }
  // The study: that of the latest readable plan (a submission cut short may have none).
  std::string study;
  for (auto folder = submissions.rbegin(); folder != submissions.rend() && study.empty(); ++folder) {
    try {
      study = cluster::read_plan(*folder / "plan.tsv").study;
    } catch (const std::runtime_error&) {
    }
  }
  if (study.empty())
    throw UsageError(fmt::format("no readable plan.tsv in the submissions of {}", cluster_dir.string()));
  refuse_while_merging(cluster_dir, db);
  const auto started = std::chrono::steady_clock::now();
  cluster::MergeReport merged;
  std::int64_t cases = 0, done = 0, failed = 0;
  bool has_fits = false;
  {
    ResultsStore store = ResultsStore::open(db, cluster_database_options());
    merged = cluster::merge_shards(store, cluster_dir, cluster::slurm_liveness());
    for (const NodeRecord& node : store.nodes(study)) {
      if (node.kind != NodeKind::triaxial_case) continue;
      ++cases;
      done += node.status == NodeStatus::done ? 1 : 0;
      failed += node.status == NodeStatus::failed ? 1 : 0;
    }
    std::string quoted;  // the name as an SQL string literal
    for (char c : study) quoted += c == '\'' ? std::string("''") : std::string(1, c);
    has_fits = store.query(fmt::format("SELECT 1 FROM fits WHERE study = '{}' LIMIT 1", quoted)).rows.size() == 1;
  }
  print_merge(merged, cluster_dir);
  fmt::print(
      "study {}: {} of {} cases done, {} failed; this merge brought {} done and {} failed nodes "
      "({} shards in {:.3f} s)\n",
      study, done, cases, failed, merged.total.done, merged.total.failed, merged.shards.size(),
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
  std::int64_t unreadable = 0;  // finished shards that could not be folded: say so in the exit code
  for (const cluster::ShardOutcome& shard : merged.shards)
    if (!shard.folded && shard.why.find("still running") == std::string::npos) ++unreadable;
  if (unreadable > 0)
    fmt::print(stderr, "{} shards could not be merged (see above); their nodes run again with the next submission\n",
               unreadable);
  const int merged_code = unreadable > 0 ? 1 : 0;
  if (!options.flag("fit")) return merged_code;
  if (done < cases) {
    fmt::print("fit: not yet, {} cases are not done; `triax study submit` runs what is missing\n", cases - done);
    return merged_code;
  }
  if (!merged.total.changed() && has_fits) {
    fmt::print("fit: up to date (nothing new since the last fit)\n");
    return merged_code;
  }
  return std::max(merged_code, fit_command({db.string(), "--study", study, "--quiet"}));
}

void refuse_while_cluster_jobs_run(const std::filesystem::path& db, const std::string& doing) {
  refuse_while_jobs_run(cluster::cluster_folder(db), db, doing);
}

namespace {

/// "PENDING (Dependency)", "RUNNING", …
std::string state_text(const cluster::JobState& state) {
  return state.state == "PENDING" && !state.reason.empty() ? fmt::format("{} ({})", state.state, state.reason)
                                                           : state.state;
}

}  // namespace

void print_cluster_status(const std::filesystem::path& db) {
  const std::filesystem::path cluster_dir = cluster::cluster_folder(db);
  const std::vector<std::filesystem::path> submissions = cluster::submission_folders(cluster_dir);
  if (submissions.empty()) return;
  const std::filesystem::path folder = submissions.back();
  const std::vector<SubmittedJob> jobs = cluster::read_jobs(folder);
  std::vector<std::string> ids;
  for (const SubmittedJob& job : jobs) ids.push_back(job.job_id);
  const bool slurm = cluster::find_on_path("squeue").has_value();
  const auto answered = slurm ? cluster::job_states(ids) : std::nullopt;
  const std::map<std::string, cluster::JobState> states = answered.value_or(std::map<std::string, cluster::JobState>{});
  fmt::print("cluster: submission {} of {} ({}), {} jobs{}\n", folder.filename().string(), submissions.size(),
             folder.string(), jobs.size(),
             !slurm      ? "; Slurm's commands are not on PATH, states from the progress files"
             : !answered ? "; Slurm's controller does not answer, states from the progress files"
                         : "");
  QueryResult table;
  table.columns = {"job", "share", "state", "waited", "host", "nodes", "done", "failed", "running_or_note"};
  const auto add_row = [&](const SubmittedJob& job, const std::string& id, const std::string& share) {
    const std::optional<TaskProgress> progress = read_task_progress(cluster::progress_path(folder, share));
    std::string state = "?";
    const auto found = states.find(id);
    if (found != states.end()) {
      state = state_text(found->second);
    } else if (progress) {
      state =
          progress->state == "running" ? "ended without its final report (killed?)" : "ended (" + progress->state + ")";
    } else if (answered) {
      state = "not known to Slurm any more";
    }
    std::vector<std::string> row{id, share, state, "", "", "", "", "", ""};
    if (progress) {
      if (progress->started_unix > 0)
        row[3] = duration_text(std::max(0.0, progress->started_unix - job.submitted_unix));
      row[4] = progress->host;
      row[5] = std::to_string(progress->nodes);
      row[6] = std::to_string(progress->done);
      row[7] = std::to_string(progress->failed);
      row[8] = !progress->message.empty() ? progress->message : progress->running;
    }
    table.rows.push_back(std::move(row));
  };
  for (const SubmittedJob& job : jobs) {
    if (job.part == "prepare" || job.part == "cases") {
      const cluster::Part part = job.part == "prepare" ? cluster::Part::prepare : cluster::Part::cases;
      for (int t = 0; t < job.array_size; ++t)
        add_row(job, fmt::format("{}_{}", job.job_id, t), cluster::share_name(part, t));
    } else {
      const auto found = states.find(job.job_id);
      table.rows.push_back(
          {job.job_id, "merge", found != states.end() ? state_text(found->second) : "ended", "", "", "", "", "", ""});
    }
  }
  print_table(table, false);
  fmt::print("(the table below is the study database; shards reach it with `triax study merge`)\n\n");
}

}  // namespace triax::cli
