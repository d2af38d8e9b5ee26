#pragma once
// Runs a study: expands it into its stage graph, records the graph in the results database, and
// works through the runnable nodes on a TBB thread pool — preparations first, then the cases
// that start from them — claiming each node under a lease so that several runners can share one
// database, checkpointing so that a killed run resumes, and committing each finished case in one
// transaction after its HDF5 file is complete.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "orchestrator/store/results_store.h"
#include "orchestrator/study/stage_graph.h"

namespace triax {

struct StudyRunOptions {
  std::filesystem::path study_path;
  std::filesystem::path database_path;  ///< empty: <results_dir>/<study>.sqlite
  std::filesystem::path results_dir = "results";
  int threads = 0;                           ///< cores to use (0: all)
  bool retry_failed = false;                 ///< failed nodes run again
  double lease_seconds = 30.0;               ///< a worker renews its lease at a fifth of this, s
  std::int64_t checkpoint_interval = 50000;  ///< steps between checkpoints within a stage
  /// Progress lines for people; `interactive` = a terminal (rewrite one line) or a log.
  std::function<void(const std::string& line, bool transient)> report;

  // A cluster task (docs/cluster.md):
  /// Keys of the only nodes to run; empty: the whole study. The preparations they start from and
  /// that are not in the share must have their prepared samples under results_dir already.
  std::vector<std::string> share;
  std::optional<Journal> journal;       ///< none: keep the database's own; rollback for a task's shard
  std::filesystem::path progress_path;  ///< empty: none; else rewritten every 2 s (TaskProgress)
  std::string task_name;                ///< written into the progress file, e.g. "cases-002"
  /// How long to look for the prepared samples a share starts from (a network file system may show
  /// a file written on another machine late), s.
  double prepared_sample_wait_seconds = 30.0;
  /// Polled while nodes run: true = each running node checkpoints at its next record and stops
  /// (it becomes pending again, its lease released, to be continued by the next run at once), and
  /// no new node starts.
  std::function<bool()> stop_requested;
};

struct StudyRunReport {
  std::int64_t nodes = 0;         ///< in the study's graph (preparations + cases)
  std::int64_t already_done = 0;  ///< cache hits: done before this run started
  std::int64_t completed = 0;     ///< finished by this run
  std::int64_t failed = 0;        ///< failed during this run or earlier (not retried)
  std::int64_t left = 0;          ///< neither done nor failed at the end (held by another runner)
  bool stopped = false;           ///< stop_requested, or an I/O failure, ended the run early
  /// Why the run stopped early, when it was not asked to: the file or database and the cause (a
  /// full disk, permissions). The nodes it was running are pending again, for the next run.
  std::string stop_reason;
  double wall_seconds = 0.0;
  double preparation_core_seconds = 0.0;  ///< wall time × threads spent in preparations
  double case_core_seconds = 0.0;         ///< wall time × threads spent in cases
  double cpu_seconds = 0.0;               ///< process CPU time (user + system)
  double busy_until_last_start = 0.0;     ///< core utilisation until the last node started, 0–1
  int threads = 0;
};

/// Runs (or continues) the study. Throws CaseFileError for an invalid study file (before any
/// database is touched) and StoreError for database failures.
StudyRunReport run_study(const StudyRunOptions& options);

/// The nodes of `graph` as the results database records them (the fit excepted: `triax fit`
/// runs the analysis), with their result files under `results_dir`.
std::vector<NodeSpec> node_specs(const StudyDefinition& study, const StageGraph& graph,
                                 const std::filesystem::path& results_dir);

/// Where the prepared sample of the preparation `key` is kept under `results_dir`.
std::filesystem::path prepared_sample_path(const std::filesystem::path& results_dir, const std::string& key);

/// Default database path of a study file: <results_dir>/<study name>.sqlite.
std::filesystem::path default_database_path(const std::filesystem::path& study_path,
                                            const std::filesystem::path& results_dir);

}  // namespace triax
