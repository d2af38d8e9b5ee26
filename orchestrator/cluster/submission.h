#pragma once
// One submission of a study to Slurm (docs/cluster.md): which nodes each job runs (the plan),
// the batch scripts that run them, the job ids Slurm gave, and where each job's shard, progress
// and log files go. Plain files in one numbered folder per submission, next to the study's
// results: results/<study>.cluster/001/.
#include <cstdint>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "orchestrator/study/stage_graph.h"

namespace triax::cluster {

/// What one submission runs.
struct SubmissionPlan {
  std::string study;                         ///< study name
  std::filesystem::path study_file;          ///< the submission's own copy of the study file
  std::filesystem::path database;            ///< the study database the merge folds into
  std::filesystem::path results_dir;         ///< prepared samples, HDF5 files and checkpoints
  int threads = 1;                           ///< TBB threads of each job (its --cpus-per-task)
  std::int64_t checkpoint_interval = 50000;  ///< steps between checkpoints within a stage
  /// Keys of the preparations of array task 0, 1, … of the preparations job.
  std::vector<std::vector<std::string>> preparations;
  std::vector<double> preparation_core_seconds;  ///< each task's estimated work, core·s
  std::vector<std::vector<std::string>> cases;   ///< keys of the cases of array task 0, 1, … of the cases job
  std::vector<double> case_core_seconds;         ///< each task's estimated work, core·s
};

/// The two array jobs of a submission.
enum class Part { prepare, cases };
const char* to_string(Part part);

/// Deals the nodes of `to_run` (keys of `graph`) to the tasks of two array jobs: its preparations
/// to at most `tasks` tasks of the preparations job, its cases to at most `tasks` tasks of the
/// cases job (never more tasks than nodes), by longest processing time first — each node, from
/// the most expensive estimate down, to the task with the least work so far, the lower task on a
/// tie. The estimate is the cost model's (docs/cost-estimate.md). Within a task the nodes keep the
/// study's order. Deterministic: the same graph, set and count give the same plan.
SubmissionPlan plan_shares(const StageGraph& graph, const std::set<std::string>& to_run, int tasks);

/// plan.tsv of a submission: `name<TAB>value` lines, then one `prepare<TAB>task<TAB>key` or
/// `cases<TAB>task<TAB>key` line per node.
void write_plan(const std::filesystem::path& path, const SubmissionPlan& plan);
/// Reads a plan; throws std::runtime_error naming the file and line when it is malformed.
SubmissionPlan read_plan(const std::filesystem::path& path);

/// How the jobs ask Slurm for resources.
struct SlurmSettings {
  std::filesystem::path triax;        ///< the executable the jobs run (absolute)
  std::filesystem::path folder;       ///< the submission folder (absolute)
  std::filesystem::path working_dir;  ///< the jobs' working folder (absolute)
  std::string partition;              ///< '' = the cluster's default partition
  std::string time_limit;             ///< per job, in Slurm's notation (e.g. "2:00:00"); '' = the partition's
  int cpus_per_task = 1;              ///< cores of each job, its TBB pool's threads
};

struct JobScripts {
  std::string prepare;  ///< the preparations, an array job
  std::string cases;    ///< the cases, an array job
  std::string merge;    ///< merge the shards, then fit once the study is complete
};

/// The three batch scripts. Dependencies are given to sbatch when submitting, since they name the
/// ids of the jobs before.
JobScripts job_scripts(const SubmissionPlan& plan, const SlurmSettings& settings);

/// A submitted job, as jobs.tsv keeps it.
struct SubmittedJob {
  std::string part;             ///< "prepare", "cases" or "merge"
  std::string job_id;           ///< Slurm's id (the array's id for an array job)
  double submitted_unix = 0.0;  ///< when sbatch accepted it, unix s
  int array_size = 0;           ///< tasks of an array job; 0 for the merge
};

/// Appends one job to <folder>/jobs.tsv (each as soon as sbatch accepts it).
void append_job(const std::filesystem::path& folder, const SubmittedJob& job);
/// The jobs of a submission, in the order they were submitted.
std::vector<SubmittedJob> read_jobs(const std::filesystem::path& folder);

/// The folder of a study database's cluster runs: results/quick.sqlite → results/quick.cluster.
std::filesystem::path cluster_folder(const std::filesystem::path& database);
/// Its submission folders (001, 002, …) in order.
std::vector<std::filesystem::path> submission_folders(const std::filesystem::path& cluster);
/// The number after the last submission's, as a folder name (e.g. ".../003").
std::filesystem::path next_submission_folder(const std::filesystem::path& cluster);

/// The share of array task `task` of `part`: "prepare-000", "cases-007".
std::string share_name(Part part, int task);
/// The Slurm id of a share's array task in the jobs of its submission ("12_7"), or ''.
std::string job_of_share(const std::vector<SubmittedJob>& jobs, const std::string& share);
std::filesystem::path shard_path(const std::filesystem::path& folder, const std::string& share);
std::filesystem::path progress_path(const std::filesystem::path& folder, const std::string& share);

/// `text` quoted for a POSIX shell.
std::string shell_quoted(const std::string& text);

}  // namespace triax::cluster
