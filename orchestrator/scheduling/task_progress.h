#pragma once
// A runner's progress as a small text file of `name=value` lines, rewritten whole every few
// seconds, so that a person or `triax study status` can follow a cluster task without opening
// its database (docs/cluster.md).
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

namespace triax {

struct TaskProgress {
  std::string task;           ///< which share, e.g. "prepare-000" or "cases-002"
  std::string state;          ///< "running", "finished" or "failed"
  std::string host;           ///< machine it runs on
  std::int64_t pid = 0;       ///< its process id there
  std::string job_id;         ///< SLURM_JOB_ID; '' outside Slurm
  std::int64_t nodes = 0;     ///< nodes of its share
  std::int64_t done = 0;      ///< of them done (before this run or by it)
  std::int64_t failed = 0;    ///< of them failed
  std::string running;        ///< what runs now, for people
  std::string message;        ///< why it failed ('' otherwise)
  double started_unix = 0.0;  ///< when the run began, unix s
  double updated_unix = 0.0;  ///< when the file was written, unix s
};

/// Writes `progress` to `path` through a temporary file renamed into place: a reader sees the
/// previous file or this one, never a part. Throws std::runtime_error naming the file.
void write_task_progress(const std::filesystem::path& path, const TaskProgress& progress);

/// The progress in `path`, or nothing when there is no such file. Unknown names are ignored.
std::optional<TaskProgress> read_task_progress(const std::filesystem::path& path);

/// Now, in unix seconds.
double unix_now();

}  // namespace triax
