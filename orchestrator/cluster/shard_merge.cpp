#include "orchestrator/cluster/shard_merge.h"

#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <thread>

#include <fmt/format.h>

#include "orchestrator/cluster/submission.h"
#include "orchestrator/scheduling/task_progress.h"
#include "orchestrator/store/sqlite_connection.h"

namespace triax::cluster {
namespace {

/// A private temporary folder, removed with its contents.
class TemporaryFolder {
 public:
  TemporaryFolder() {
    std::string pattern = (std::filesystem::temp_directory_path() / "triax-merge-XXXXXX").string();
    if (!mkdtemp(pattern.data())) throw std::runtime_error("cannot create a temporary folder for the merge");
    path_ = pattern;
  }
  ~TemporaryFolder() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TemporaryFolder(const TemporaryFolder&) = delete;
  TemporaryFolder& operator=(const TemporaryFolder&) = delete;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// Copies the shard and its journal (if any) into `folder`; returns the copy's path.
std::filesystem::path copy_shard(const std::filesystem::path& shard, const std::filesystem::path& folder) {
  const std::filesystem::path copy = folder / shard.filename();
  // The journal first: were the writer alive, a commit writes its journal before the file.
  for (const char* suffix : {"-journal", "-wal"}) {
    const std::filesystem::path side = shard.string() + suffix;
    if (std::filesystem::exists(side))
      std::filesystem::copy_file(side, copy.string() + suffix, std::filesystem::copy_options::overwrite_existing);
  }
  std::filesystem::copy_file(shard, copy, std::filesystem::copy_options::overwrite_existing);
  return copy;
}

/// Rolls back a transaction the task left unfinished (in the copy) and checks the copy is whole.
std::string settle_copy(const std::filesystem::path& copy) {
  sqlite::Connection connection(copy, sqlite::Connection::Mode::read_write_create, 5.0);
  const std::string check = connection.scalar_text("PRAGMA quick_check").value_or("");
  if (check != "ok")
    return fmt::format("its copy fails SQLite's check ({}); merge again once its task has ended", check);
  return {};
}

}  // namespace

MergeReport merge_shards(ResultsStore& study, const std::filesystem::path& cluster, const LivenessCheck& live) {
  MergeReport report;
  for (const std::filesystem::path& submission : submission_folders(cluster)) {
    std::vector<std::filesystem::path> shards;
    std::error_code error;
    for (const auto& entry : std::filesystem::directory_iterator(submission / "shards", error))
      if (entry.path().extension() == ".sqlite") shards.push_back(entry.path());
    // The preparations before the cases that start from them, then by name.
    std::sort(shards.begin(), shards.end(), [](const std::filesystem::path& a, const std::filesystem::path& b) {
      const bool a_prepares = a.stem().string().rfind("prepare", 0) == 0,
                 b_prepares = b.stem().string().rfind("prepare", 0) == 0;
      return a_prepares != b_prepares ? a_prepares : a < b;
    });
    for (const std::filesystem::path& shard : shards) {
      ShardOutcome outcome;
      outcome.shard = shard;
      if (live && live(submission, shard.stem().string())) {
        outcome.why = "its task is still running; a later merge folds it";
      } else {
        try {
          TemporaryFolder scratch;
          const std::filesystem::path copy = copy_shard(shard, scratch.path());
          outcome.why = settle_copy(copy);
          if (outcome.why.empty()) {
            outcome.fold = study.fold_shard(copy, shard.parent_path());
            outcome.folded = true;
          }
        } catch (const StoreError& e) {
          outcome.why = e.what();
        } catch (const std::filesystem::filesystem_error& e) {
          outcome.why = e.what();
        }
      }
      report.total.done += outcome.fold.done;
      report.total.failed += outcome.fold.failed;
      report.shards.push_back(std::move(outcome));
    }
  }
  return report;
}

LivenessCheck slurm_liveness(double completing_wait_seconds, double stale_seconds) {
  // The states of a submission's jobs, asked once per submission (nothing: Slurm did not answer).
  using States = std::optional<std::map<std::string, JobState>>;
  auto known = std::make_shared<std::map<std::filesystem::path, States>>();
  const bool slurm = find_on_path("squeue").has_value();
  return [=](const std::filesystem::path& submission, const std::string& share) {
    const std::vector<SubmittedJob> jobs = read_jobs(submission);
    const std::string job = job_of_share(jobs, share);
    const auto ask = [&] {
      std::vector<std::string> ids;
      for (const SubmittedJob& submitted : jobs) ids.push_back(submitted.job_id);
      return (*known)[submission] = job_states(ids);
    };
    if (!job.empty() && slurm) {
      States states = known->count(submission) ? known->at(submission) : ask();
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(completing_wait_seconds);
      while (states) {
        const auto found = states->find(job);
        if (found == states->end() || !is_live(found->second.state)) return false;
        // COMPLETING: the task's processes are being ended; wait for them rather than copy a
        // file that may still change.
        if (found->second.state.rfind("COMPLETING", 0) != 0 || std::chrono::steady_clock::now() > deadline) return true;
        std::this_thread::sleep_for(std::chrono::seconds(1));
        states = ask();
      }
    }
    // No Slurm to ask: live while its progress file says running and changed lately.
    const std::optional<TaskProgress> progress = read_task_progress(progress_path(submission, share));
    return progress && progress->state == "running" && unix_now() - progress->updated_unix < stale_seconds;
  };
}

}  // namespace triax::cluster
