#include "orchestrator/scheduling/study_runner.h"

#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <fmt/format.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include "engine/io/checkpoint_file.h"
#include "engine/io/output_file_error.h"
#include "engine/protocol/triaxial_run.h"
#include "orchestrator/format/duration_text.h"
#include "orchestrator/format/json_writer.h"
#include "orchestrator/scheduling/case_recording.h"
#include "orchestrator/scheduling/task_progress.h"
#include "orchestrator/store/case_records.h"
#include "orchestrator/store/results_store.h"
#include "orchestrator/store/store_error.h"
#include "orchestrator/study/stage_graph.h"
#include "orchestrator/study/study_file.h"

namespace triax {
namespace {

using Clock = std::chrono::steady_clock;

std::string short_key(const std::string& key) { return key.substr(0, 12); }

struct Paths {
  explicit Paths(const std::filesystem::path& results_dir)
      : preparations(results_dir / "preparations"), cases(results_dir / "cases") {}
  std::filesystem::path preparations, cases;
  std::filesystem::path prepared_sample(const std::string& key) const {
    return preparations / (short_key(key) + ".prepared");
  }
  std::filesystem::path checkpoint(const std::string& label, const std::string& key) const {
    return cases / (label + "-" + short_key(key) + ".checkpoint");
  }
  std::filesystem::path output(const std::string& label, const std::string& key) const {
    return cases / (label + "-" + short_key(key) + ".h5");
  }
};

std::string host_name() {
  char host[256] = {0};
  gethostname(host, sizeof host - 1);
  return host;
}

std::string owner_name() {
  return fmt::format("{}:{}:{}", host_name(), ::getpid(), std::chrono::system_clock::now().time_since_epoch().count());
}

/// The progress record of this process's run: its task, host, pid, Slurm job and start.
TaskProgress progress_of_this_process(const StudyRunOptions& options) {
  TaskProgress progress;
  progress.task = options.task_name;
  progress.host = host_name();
  progress.pid = ::getpid();
  if (const char* job = std::getenv("SLURM_JOB_ID")) progress.job_id = job;
  progress.nodes = static_cast<std::int64_t>(options.share.size());
  progress.started_unix = unix_now();
  return progress;
}

/// The run's database, in the journal mode the run asks for.
ResultsStore open_database(const StudyRunOptions& options) {
  StoreOptions store_options;
  store_options.journal = options.journal;
  return ResultsStore::open(options.database_path, store_options);
}

/// Shared by the workers of one run.
struct Shared {
  Shared(const StudyRunOptions& run_options, const StageGraph& stage_graph, const StudyDefinition& definition,
         Paths folders, std::string worker, int cores)
      : options(run_options),
        graph(stage_graph),
        study(definition),
        paths(std::move(folders)),
        owner(std::move(worker)),
        threads(cores) {}

  const StudyRunOptions& options;
  const StageGraph& graph;
  const StudyDefinition& study;
  Paths paths;
  std::string owner;
  int threads;
  std::atomic<int> active{0};  ///< nodes running in this process
  std::mutex report_mutex;
  std::atomic<std::int64_t> completed{0}, failed_now{0};
  double preparation_core_seconds = 0.0, case_core_seconds = 0.0;
  Clock::time_point started = Clock::now();
  Clock::time_point last_start = Clock::now();
  double busy_core_seconds_at_last_start = 0.0;
  std::atomic<bool> stop{false};     ///< no new node starts; running ones checkpoint and stop
  std::string stop_reason;           ///< why the run stopped early (an I/O failure), under report_mutex
  std::set<std::string> waits_said;  ///< leases of others this run has said it waits for, under report_mutex

  [[nodiscard]] bool stop_requested() const {
    return stop.load() || (options.stop_requested && options.stop_requested());
  }

  struct Running {
    std::string label;
    StageId stage = StageId::generation;
    double strain = 0.0, final_strain = 0.0;
  };
  std::map<std::string, Running> running;  // by key, under report_mutex
  std::int64_t total = 0, done_before = 0;

  void say(const std::string& line, bool transient) {
    if (options.report) options.report(line, transient);
  }
};

/// Files a crash or a kill can leave beside a node's results: a checkpoint's temporary file
/// (an interrupted commit) is never read, so it goes.
void remove_debris(const std::filesystem::path& checkpoint) {
  std::error_code ignored;
  std::filesystem::remove(checkpoint.string() + ".tmp", ignored);
}

/// The lease renewal, progress and stop hooks of a node's run.
/// The run's warnings are collected in `warnings`, stored with the node once it is done.
RunOptions node_run_options(Shared& shared, ResultsStore& store, const NodeRecord& node, const CaseDescription& d,
                            std::vector<CaseWarningRecord>& warnings) {
  RunOptions run;
  run.threads = 1;
  run.hooks.record_interval = d.record_interval > 0 ? d.record_interval : 1000;
  run.checkpoint_interval = shared.options.checkpoint_interval;
  // The tail of a sweep: when fewer nodes run than there are cores, a node takes the spare ones.
  run.hooks.thread_budget = [&shared] { return std::max(1, shared.threads / std::max(1, shared.active.load())); };
  const double renew_every = shared.options.lease_seconds / 5.0;
  auto keep_lease = [&shared, &store, node, renew_every, last_renew = Clock::now()]() mutable {
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last_renew).count() < renew_every) return;
    last_renew = now;
    if (!store.renew_lease(node.key, shared.owner, shared.options.lease_seconds))
      throw LeaseLost(store.path(), fmt::format("lost the lease on {} ({})", node.label, node.key));
  };
  run.hooks.progress = [&shared, keep_lease, key = node.key](const Progress& p) mutable {
    keep_lease();
    std::lock_guard lock(shared.report_mutex);
    auto& r = shared.running[key];
    r.stage = p.stage;
    r.strain = p.axial_strain;
    r.final_strain = p.final_axial_strain;
  };
  run.stage_started = [&shared, keep_lease, key = node.key](StageId stage) mutable {
    keep_lease();
    std::lock_guard lock(shared.report_mutex);
    shared.running[key].stage = stage;
  };
  run.hooks.stop_requested = [&shared] { return shared.stop_requested(); };
  run.hooks.warning = [&shared, &warnings, key = node.key, label = node.label](const std::string& message) {
    warnings.push_back(run_warning_record(key, message));
    shared.say(fmt::format("{}: warning: {}", label, message), false);
  };
  return run;
}

/// A preparation: its prepared sample, from its checkpoint when a valid one is there.
void run_preparation(Shared& shared, ResultsStore& store, const NodeRecord& node, const CaseDescription& d,
                     RunOptions& run, const std::vector<CaseWarningRecord>& warnings, Clock::time_point started) {
  run.prepared_sample_path = shared.paths.prepared_sample(node.key);
  run.checkpoint_path = shared.paths.preparations / (short_key(node.key) + ".checkpoint");
  run.stop_after_preparation = true;
  remove_debris(run.checkpoint_path);
  if (std::filesystem::exists(run.checkpoint_path)) {
    if (const std::string damage = checkpoint_damage(run.checkpoint_path); !damage.empty()) {
      shared.say(fmt::format("{}: its checkpoint cannot be continued from ({}); starting it again", node.label, damage),
                 false);
      std::filesystem::remove(run.checkpoint_path);
    }
  }
  const CaseSummary prepared = run_triaxial_test(d, run);
  shared.say(fmt::format("{}: {}", node.label, describe(prepared.preparation)), false);
  std::filesystem::remove(run.checkpoint_path);
  const double wall = std::chrono::duration<double>(Clock::now() - started).count();
  store.complete_node(node.key, shared.owner, {wall, run.prepared_sample_path.string()});
  store.replace_run_warnings(node.key, warnings);
}

/// Runs one node (claimed by `owner`) to its end.
void run_node(Shared& shared, ResultsStore& store, const NodeRecord& node) {
  const StageNode* stage_node = shared.graph.find(node.key);
  if (!stage_node || !stage_node->description)
    throw std::runtime_error(fmt::format("node {} is not part of this study's graph", node.key));
  const CaseDescription& d = *stage_node->description;
  const auto started = Clock::now();
  std::vector<CaseWarningRecord> warnings;
  RunOptions run = node_run_options(shared, store, node, d, warnings);
  if (stage_node->kind == NodeKind::preparation) return run_preparation(shared, store, node, d, run, warnings, started);

  const std::string preparation_key = stage_node->depends_on.empty() ? std::string() : stage_node->depends_on.front();
  run.prepared_sample_path = shared.paths.prepared_sample(preparation_key);
  if (std::filesystem::exists(run.prepared_sample_path)) {
    // Without it the case runs its preparation itself first.
    if (const std::string damage = checkpoint_damage(run.prepared_sample_path); !damage.empty()) {
      shared.say(fmt::format("{}: its prepared sample cannot be read ({}); the case prepares its sample itself",
                             node.label, damage),
                 false);
      std::filesystem::remove(run.prepared_sample_path);
    }
  }
  run.checkpoint_path = shared.paths.checkpoint(node.label, node.key);
  const std::filesystem::path h5_path = shared.paths.output(node.label, node.key);
  bool continuing = false;
  CaseOutput output = open_case_output_to_continue(
      h5_path, run.checkpoint_path, d, {{"name", node.label}, {"study", shared.study.name}, {"key", node.key}},
      [&](const std::string& why) { shared.say(fmt::format("{}: {}", node.label, why), false); }, continuing);
  if (continuing)
    run.resumed = [&](std::int64_t step, std::size_t) {
      shared.say(fmt::format("{}: continuing from its checkpoint at step {}", node.label, step), false);
    };
  record_into(output, d, run);
  std::vector<SeriesRow> rows;
  const CaseSummary summary = run_triaxial_test(d, run, &rows);
  record_preparation(output, summary.preparation);
  output.close();  // the HDF5 file is complete before the database says the case is done
  const double wall = std::chrono::duration<double>(Clock::now() - started).count();
  store.complete_case(node.key, shared.owner, make_case_record(d), make_summary_record(summary, rows),
                      downsample_shear_curve(rows), {wall, h5_path.string()});
  store.replace_run_warnings(node.key, warnings);
  std::filesystem::remove(run.checkpoint_path);
}

/// "  [label stage εa 0.123/0.25]" per running node; the caller holds report_mutex.
std::string running_text(const Shared& shared) {
  std::string running;
  for (const auto& [key, r] : shared.running) {
    running += fmt::format("  [{} {}", r.label, stage_name(r.stage));
    if (r.stage == StageId::shear) running += fmt::format(" εa {:.3f}/{:.2f}", r.strain, r.final_strain);
    running += "]";
  }
  return running;
}

void status_line(Shared& shared) {
  std::lock_guard lock(shared.report_mutex);
  const double elapsed = std::chrono::duration<double>(Clock::now() - shared.started).count();
  const std::int64_t done = shared.done_before + shared.completed.load();
  const std::int64_t remaining = shared.total - done - shared.failed_now.load();
  std::string eta = "?";
  if (shared.completed > 0 && remaining > 0) {
    const double per_node = elapsed / static_cast<double>(shared.completed);
    eta = duration_text(per_node * static_cast<double>(remaining));
  }
  const std::string running = running_text(shared);
  shared.say(fmt::format("{}/{} nodes done, {} failed, elapsed {:.0f}s, ETA {}{}", done, shared.total,
                         shared.failed_now.load(), elapsed, eta, running),
             true);
}

/// A failure of the machine rather than of the case: a file or the database that cannot be
/// written or read (a full disk, permissions, a failing device). The case is not at fault, so it
/// goes back to pending, and the run stops: the next run, once the cause is gone, continues it.
bool is_io_failure(const std::exception& e) {
  return dynamic_cast<const OutputFileError*>(&e) || dynamic_cast<const CheckpointError*>(&e) ||
         dynamic_cast<const std::filesystem::filesystem_error*>(&e) ||
         (dynamic_cast<const StoreError*>(&e) && !dynamic_cast<const LeaseLost*>(&e));
}

/// "host:pid:clock", as owner_name() writes it: true when the process is on this machine and has exited.
bool owner_is_gone(const std::string& owner) {
  const std::size_t last = owner.rfind(':');
  if (last == std::string::npos || last == 0) return false;
  const std::size_t middle = owner.rfind(':', last - 1);
  if (middle == std::string::npos || owner.substr(0, middle) != host_name()) return false;
  const std::string pid_text = owner.substr(middle + 1, last - middle - 1);
  if (pid_text.empty() || pid_text.find_first_not_of("0123456789") != std::string::npos) return false;
  const pid_t pid = static_cast<pid_t>(std::stoll(pid_text));
  if (pid <= 0 || pid == ::getpid()) return false;
  return ::kill(pid, 0) != 0 && errno == ESRCH;
}

/// Nodes left running by a process of this machine that was killed are taken up at once, without
/// waiting for their leases to expire; says so.
void take_up_abandoned(Shared& shared, ResultsStore& store) {
  const double now = unix_now();
  for (const NodeRecord& n : store.reset_abandoned(owner_is_gone))
    shared.say(fmt::format("{}: its runner {} is gone (its lease had {:.0f} s left); taking it up now", n.label,
                           n.lease_owner, std::max(0.0, n.lease_expires.value_or(now) - now)),
               false);
}

/// Nothing claimable: fails the cases whose preparation failed, and says once per node which
/// leases of other runners it waits for. False when nothing is left to wait for.
bool wait_for_others(Shared& shared, ResultsStore& store) {
  take_up_abandoned(shared, store);
  store.reset_interrupted();
  bool waiting = false;
  const std::vector<NodeRecord> nodes = store.nodes(shared.study.name);
  std::map<std::string, NodeStatus> status;
  for (const NodeRecord& n : nodes) status[n.key] = n.status;
  const double now = unix_now();
  for (const NodeRecord& n : nodes) {
    if (n.status == NodeStatus::pending && !n.depends_on.empty() && status[n.depends_on] == NodeStatus::failed) {
      // Its preparation failed: the case cannot run; say so instead of waiting for ever.
      if (store.claim_node(n.key, shared.owner, shared.options.lease_seconds)) {
        store.release_failed(n.key, shared.owner, "its preparation failed (see that node's failure)");
        ++shared.failed_now;
      }
      continue;
    }
    if (n.status == NodeStatus::pending || n.status == NodeStatus::running) waiting = true;
    if (n.status != NodeStatus::running || n.lease_owner == shared.owner) continue;
    std::lock_guard lock(shared.report_mutex);
    if (!shared.waits_said.insert(n.key + n.lease_owner).second) continue;
    shared.say(fmt::format("waiting for {}: another runner, {}, holds it (its lease runs {:.0f} s more; a runner "
                           "that is gone loses it then)",
                           n.label, n.lease_owner, std::max(0.0, n.lease_expires.value_or(now) - now)),
               false);
  }
  return waiting;
}

/// Runs one claimed node and records how it ended.
void work_on(Shared& shared, ResultsStore& store, const NodeRecord& node) {
  const auto started = Clock::now();
  const auto give_back = [&](const std::string& reason) {
    try {
      store.release_node(node.key, shared.owner, reason);
    } catch (const std::exception& inner) {  // its lease expires instead
      shared.say(fmt::format("{}: could not give it back: {}", node.label, inner.what()), false);
    }
  };
  try {
    run_node(shared, store, node);
    ++shared.completed;
    shared.say(
        fmt::format("done {} ({:.1f} s)", node.label, std::chrono::duration<double>(Clock::now() - started).count()),
        false);
  } catch (const LeaseLost& e) {
    shared.say(fmt::format("{}: {}", node.label, e.what()), false);
  } catch (const RunStopped& e) {
    // Pending again: the next run continues it from the checkpoint just written, at once.
    shared.stop = true;
    shared.say(fmt::format("{}: {}", node.label, e.what()), false);
    give_back({});
  } catch (const std::exception& e) {
    const double wall = std::chrono::duration<double>(Clock::now() - started).count();
    if (is_io_failure(e)) {
      shared.stop = true;
      {
        std::lock_guard lock(shared.report_mutex);
        if (shared.stop_reason.empty()) shared.stop_reason = fmt::format("{}: {}", node.label, e.what());
      }
      shared.say(fmt::format("stopped {}: {}", node.label, e.what()), false);
      give_back(fmt::format("stopped by an I/O failure (continued by the next run): {}", e.what()));
      return;
    }
    ++shared.failed_now;
    shared.say(fmt::format("failed {}: {}", node.label, e.what()), false);
    try {
      store.release_failed(node.key, shared.owner, e.what(), wall);
    } catch (const std::exception& inner) {
      shared.say(fmt::format("{}: could not record the failure: {}", node.label, inner.what()), false);
    }
  }
}

void worker(Shared& shared) {
  ResultsStore store = open_database(shared.options);
  while (!shared.stop_requested()) {
    std::optional<NodeRecord> node = store.claim_next(shared.study.name, shared.owner, shared.options.lease_seconds);
    if (!node) {
      // Nothing claimable: the study is finished, or waits on nodes other workers (or another
      // runner, or an expired lease) hold.
      if (!wait_for_others(shared, store)) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      continue;
    }
    {
      std::lock_guard lock(shared.report_mutex);
      shared.running[node->key] = {node->label, StageId::generation, 0.0, 0.0};
      shared.busy_core_seconds_at_last_start = shared.preparation_core_seconds + shared.case_core_seconds;
      shared.last_start = Clock::now();
    }
    ++shared.active;
    const auto started = Clock::now();
    work_on(shared, store, *node);
    --shared.active;
    const double wall = std::chrono::duration<double>(Clock::now() - started).count();
    std::lock_guard lock(shared.report_mutex);
    shared.running.erase(node->key);
    (node->kind == NodeKind::preparation ? shared.preparation_core_seconds : shared.case_core_seconds) += wall;
  }
}

/// A worker whose own database fails (a full disk, a lost file) ends the run with the reason.
void guarded_worker(Shared& shared) {
  try {
    worker(shared);
  } catch (const std::exception& e) {
    shared.stop = true;
    std::lock_guard lock(shared.report_mutex);
    if (shared.stop_reason.empty()) shared.stop_reason = e.what();
  }
}

double process_cpu_seconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

/// Records the study's nodes, or a share's, in the database and counts them into `shared`. A
/// share's nodes come with the preparations they start from, which must have been made elsewhere:
/// returns those. Throws when one is missing.
std::set<std::string> register_nodes(Shared& shared, const StudyDefinition& study, const StageGraph& graph) {
  std::vector<NodeSpec> specs = node_specs(study, graph, shared.options.results_dir);
  // A share: its nodes, and the preparations they start from, which were made elsewhere.
  std::set<std::string> share(shared.options.share.begin(), shared.options.share.end()), made_elsewhere;
  if (!share.empty()) {
    for (const std::string& key : share) {
      const StageNode* node = graph.find(key);
      if (!node)
        throw std::runtime_error(
            fmt::format("the share names node {}, which is not in the graph of study '{}'", key, study.name));
      for (const std::string& dependency : node->depends_on)
        if (!share.count(dependency)) made_elsewhere.insert(dependency);
    }
    std::erase_if(specs,
                  [&](const NodeSpec& spec) { return !share.count(spec.key) && !made_elsewhere.count(spec.key); });
  }
  ResultsStore store = open_database(shared.options);
  store.register_study(study.name, shared.options.study_path, study.source_text, specs);
  // A network file system may show a file written on another machine a little late.
  std::set<std::string> waiting_for = made_elsewhere;
  const auto give_up = Clock::now() + std::chrono::duration<double>(shared.options.prepared_sample_wait_seconds);
  for (bool first = true; !waiting_for.empty() && (first || Clock::now() < give_up); first = false) {
    if (!first) std::this_thread::sleep_for(std::chrono::seconds(1));
    std::erase_if(waiting_for, [&](const std::string& key) {
      const std::filesystem::path sample = shared.paths.prepared_sample(key);
      if (!std::filesystem::exists(sample)) return false;
      store.mark_done_elsewhere(key, sample.string());
      return true;
    });
  }
  std::string missing;
  for (const std::string& key : waiting_for)
    missing += fmt::format("\n  {} ({}): no {}", graph.find(key)->label, short_key(key),
                           shared.paths.prepared_sample(key).string());
  if (!missing.empty())
    throw std::runtime_error(
        fmt::format("the preparations this share starts from are not there:{}\n"
                    "(did the preparations job fail, or were the files removed? submitting the "
                    "study again makes the missing ones)",
                    missing));
  if (shared.options.retry_failed) store.reset_failed(study.name);
  take_up_abandoned(shared, store);
  store.reset_interrupted();
  for (const NodeRecord& n : store.nodes(study.name)) {
    if (made_elsewhere.count(n.key)) continue;
    ++shared.total;
    if (n.status == NodeStatus::done) ++shared.done_before;
  }
  return made_elsewhere;
}

}  // namespace

std::filesystem::path default_database_path(const std::filesystem::path& study_path,
                                            const std::filesystem::path& results_dir) {
  return results_dir / (read_study_file(study_path).name + ".sqlite");
}

std::vector<NodeSpec> node_specs(const StudyDefinition& study, const StageGraph& graph,
                                 const std::filesystem::path& results_dir) {
  const Paths paths(results_dir);
  std::vector<NodeSpec> specs;
  for (const StageNode& n : graph.nodes) {
    if (n.kind == NodeKind::analysis) continue;  // the analysis stage is run by `triax fit`
    NodeSpec spec;
    spec.key = n.key;
    spec.kind = n.kind;
    spec.study = study.name;
    spec.label = n.label;
    spec.parameters_json = node_parameters_json(n.canonical_text);  // every parameter for json_extract
    spec.depends_on = n.depends_on.empty() ? std::string() : n.depends_on.front();
    spec.output_path =
        n.kind == NodeKind::preparation ? paths.prepared_sample(n.key).string() : paths.output(n.label, n.key).string();
    specs.push_back(spec);
  }
  return specs;
}

std::filesystem::path prepared_sample_path(const std::filesystem::path& results_dir, const std::string& key) {
  return Paths(results_dir).prepared_sample(key);
}

namespace {

/// The progress file of a cluster task (none when options.progress_path is empty), rewritten from
/// the shared counters.
class ProgressWriter {
 public:
  ProgressWriter(const StudyRunOptions& options, Shared& shared)
      : options_(options), shared_(shared), progress_(progress_of_this_process(options)) {}

  void write(const char* state) {
    if (options_.progress_path.empty()) return;
    std::lock_guard writing(mutex_);
    {
      std::lock_guard lock(shared_.report_mutex);
      progress_.state = state;
      progress_.nodes = shared_.total;
      progress_.done = shared_.done_before + shared_.completed.load();
      progress_.failed = shared_.failed_now.load();
      progress_.running = running_text(shared_);
      progress_.updated_unix = unix_now();
    }
    write_task_progress(options_.progress_path, progress_);
  }

 private:
  const StudyRunOptions& options_;
  Shared& shared_;
  TaskProgress progress_;
  std::mutex mutex_;  // one writer of the progress file at a time
};

/// A status line every second (the report decides what to show) and the progress file every two,
/// on its own thread for as long as it lives.
class Monitor {
 public:
  Monitor(Shared& shared, ProgressWriter& progress)
      : thread_([this, &shared, &progress] { watch(shared, progress); }) {}
  Monitor(const Monitor&) = delete;
  Monitor& operator=(const Monitor&) = delete;
  ~Monitor() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

 private:
  void watch(Shared& shared, ProgressWriter& progress) {
    std::unique_lock lock(mutex_);
    for (int tick = 0; !wake_.wait_for(lock, std::chrono::seconds(1), [&] { return stop_; }); ++tick) {
      try {  // a report that cannot be made must not end the run
        status_line(shared);
        if (tick % 2 == 0) progress.write("running");
      } catch (const std::exception& e) {
        try {
          shared.say(fmt::format("warning: {}", e.what()), false);
        } catch (const std::exception&) {
        }
      }
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::thread thread_;  // last: starts once the members it uses exist
};

/// The workers, one per thread of the arena, until nothing is left to run or the run stops.
void run_workers(Shared& shared, int threads) {
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::task_group workers;
    for (int w = 0; w < threads; ++w) workers.run([&] { guarded_worker(shared); });
    workers.wait();
  });
}

/// The report of a run that ended: the counters, and the nodes' states in the database.
StudyRunReport final_report(const StudyRunOptions& options, const StudyDefinition& study, const Shared& shared,
                            const std::set<std::string>& made_elsewhere, Clock::time_point started, double cpu_before,
                            bool stopped) {
  StudyRunReport report;
  report.threads = shared.threads;
  report.wall_seconds = std::chrono::duration<double>(Clock::now() - started).count();
  report.cpu_seconds = process_cpu_seconds() - cpu_before;
  report.preparation_core_seconds = shared.preparation_core_seconds;
  report.case_core_seconds = shared.case_core_seconds;
  const double until_last_start = std::chrono::duration<double>(shared.last_start - started).count();
  report.busy_until_last_start =
      until_last_start > 0 ? shared.busy_core_seconds_at_last_start / (until_last_start * shared.threads) : 1.0;
  report.already_done = shared.done_before;
  report.completed = shared.completed;
  report.stopped = stopped;
  report.stop_reason = shared.stop_reason;
  try {
    ResultsStore store = open_database(options);
    for (const NodeRecord& n : store.nodes(study.name)) {
      if (made_elsewhere.count(n.key)) continue;
      ++report.nodes;
      if (n.status == NodeStatus::failed) ++report.failed;
      if (n.status == NodeStatus::pending || n.status == NodeStatus::running) ++report.left;
    }
  } catch (const StoreError&) {  // the database that stopped the run: count from this run's own tally
    if (report.stop_reason.empty()) throw;
    report.nodes = shared.total;
    report.failed = shared.failed_now;
    report.left = shared.total - shared.done_before - shared.completed - shared.failed_now;
  }
  return report;
}

/// run_study without recording its failure.
StudyRunReport run_unguarded(const StudyRunOptions& options_in) {
  StudyRunOptions options = options_in;
  const StudyDefinition study = read_study_file(options.study_path);  // validates before anything runs
  (void)case_author();                                                // as does the case files' author
  const StageGraph graph = expand(study);
  if (options.database_path.empty()) options.database_path = options.results_dir / (study.name + ".sqlite");
  const int threads =
      options.threads > 0 ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));

  Shared shared(options, graph, study, Paths(options.results_dir), owner_name(), threads);
  std::filesystem::create_directories(shared.paths.preparations);
  std::filesystem::create_directories(shared.paths.cases);
  const std::set<std::string> made_elsewhere = register_nodes(shared, study, graph);
  shared.say(fmt::format("study {}: {} nodes ({} done before), {} threads, database {}", study.name, shared.total,
                         shared.done_before, threads, options.database_path.string()),
             false);

  const auto started = Clock::now();
  const double cpu_before = process_cpu_seconds();
  ProgressWriter progress(options, shared);
  {
    Monitor monitor(shared, progress);
    progress.write("running");
    run_workers(shared, threads);
  }
  const bool stopped = shared.stop || (options.stop_requested && options.stop_requested() &&
                                       shared.done_before + shared.completed + shared.failed_now < shared.total);
  try {
    progress.write(stopped ? "stopped" : "finished");
  } catch (const std::exception& e) {
    if (shared.stop_reason.empty()) throw;
  }
  return final_report(options, study, shared, made_elsewhere, started, cpu_before, stopped);
}

}  // namespace

StudyRunReport run_study(const StudyRunOptions& options) {
  try {
    return run_unguarded(options);
  } catch (const std::exception& e) {
    if (!options.progress_path.empty()) {  // why, for `triax study status`
      TaskProgress failed = progress_of_this_process(options);
      failed.state = "failed";
      failed.message = e.what();
      failed.updated_unix = failed.started_unix;
      try {
        write_task_progress(options.progress_path, failed);
      } catch (const std::exception&) {  // the run's own error is the one to report
      }
    }
    throw;
  }
}

}  // namespace triax
