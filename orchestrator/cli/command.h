#pragma once
// The subcommands of `triax`. Each takes its arguments (after the subcommand name) and returns
// the process exit code; errors for the user are thrown as UsageError.
#include <chrono>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace triax::cli {

/// A wrong command line: `triax` prints the message and the command's usage on stderr, rc 2.
class UsageError : public std::runtime_error {
 public:
  explicit UsageError(const std::string& message, std::string_view usage = {})
      : std::runtime_error(message), usage_(usage) {}
  /// The command's usage text, or "" when the message stands alone.
  [[nodiscard]] const std::string& usage() const { return usage_; }

 private:
  std::string usage_;
};

using Arguments = std::vector<std::string>;

struct Command {
  std::string_view name;
  std::string_view summary;
  std::function<int(const Arguments&)> run;
};

/// Every command, in the order `triax --help` lists them. "study" dispatches to study_commands().
const std::vector<Command>& commands();
/// The `triax study` commands (run, status, estimate, submit, merge, export, task).
const std::vector<Command>& study_commands();

int inspect_command(const Arguments& args);
int bench_command(const Arguments& args);
int stability_command(const Arguments& args);
int run_command(const Arguments& args);
int study_command(const Arguments& args);
int study_run(const Arguments& args);
int study_status(const Arguments& args);
int study_estimate(const Arguments& args);
int study_export(const Arguments& args);
/// A study runner's report (StudyRunOptions::report) onto stderr: on a terminal the status line is
/// rewritten in place at most once a second; in a log it is a new line at most every `log_interval`.
std::function<void(const std::string& line, bool transient)> progress_reporter(std::chrono::seconds log_interval);

// The cluster runner's parts of `triax study` (cluster_command.cpp, docs/cluster.md).
int study_submit(const Arguments& args);
int study_task(const Arguments& args);
int study_merge(const Arguments& args);
/// The latest cluster submission of the study database `db`: its jobs, their states, the shards'
/// progress. Prints nothing when the study never ran on a cluster.
void print_cluster_status(const std::filesystem::path& db);
/// Throws UsageError when the study of database `db` has jobs in Slurm's queue (`doing`: what to
/// do once they ended, for the message).
void refuse_while_cluster_jobs_run(const std::filesystem::path& db, const std::string& doing);
int query_command(const Arguments& args);
int contact_curve_command(const Arguments& args);
int fit_command(const Arguments& args);
int calibrate_command(const Arguments& args);
int plot_command(const Arguments& args);
int report_command(const Arguments& args);
int export_command(const Arguments& args);

}  // namespace triax::cli
