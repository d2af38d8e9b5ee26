#pragma once
// Slurm's client commands as the cluster runner uses them: sbatch to submit, squeue, sacct and
// scontrol to ask about jobs. Every call runs the real command (no shell) and reads its output.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace triax::cluster {

/// What a finished command said.
struct CommandOutput {
  int exit_code = -1;  ///< its exit status; -1 when it could not be started or was killed
  std::string out, err;
};

/// Runs `argv` (argv[0] found on PATH) to its end. Never throws for the command's own failure.
CommandOutput run_command(const std::vector<std::string>& argv);

/// The file `program` names on PATH, or nothing.
std::optional<std::filesystem::path> find_on_path(const std::string& program);

/// Why Slurm cannot be used from here ('' when sbatch, squeue and scancel are all on PATH).
std::string missing_slurm_commands();

/// Submits `script` with `options` (e.g. "--dependency=afterok:12") and returns the job id.
/// Throws std::runtime_error with sbatch's own message when it refuses.
std::string sbatch(const std::filesystem::path& script, const std::vector<std::string>& options);

/// Cancels the jobs (scancel); errors are ignored, as the jobs may have ended.
void scancel(const std::vector<std::string>& job_ids);

/// What Slurm knows of a job or an array task.
struct JobState {
  std::string state;   ///< PENDING, RUNNING, COMPLETED, CANCELLED, FAILED, TIMEOUT, …
  std::string reason;  ///< why it waits, or its node list when running ('' if not known)
  std::string source;  ///< which command said so: squeue, sacct or scontrol
};

/// States by job id ("12" for a job, "12_3" for an array task) of the jobs `job_ids` and their
/// array tasks: squeue for jobs in the queue, then sacct where accounting is on, then scontrol for
/// jobs that ended recently. Jobs none of them knows are absent (they ended long ago). Nothing
/// when squeue did not answer (no controller): then no one can tell which jobs still run.
std::optional<std::map<std::string, JobState>> job_states(const std::vector<std::string>& job_ids);

/// True for a state in which the job may still run (PENDING, RUNNING, CONFIGURING, …).
bool is_live(const std::string& state);

}  // namespace triax::cluster
