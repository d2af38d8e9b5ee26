#include "orchestrator/scheduling/study_runner.h"

#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <fmt/format.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include "engine/protocol/triaxial_run.h"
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
      : options(run_options), graph(stage_graph), study(definition), paths(std::move(folders)),
        owner(std::move(worker)), threads(cores) {}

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
  std::atomic<bool> stop{false};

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

/// Runs one node (claimed by `owner`) to its end; returns its wall time.
void run_node(Shared& shared, ResultsStore& store, const NodeRecord& node) {
  const StageNode* stage_node = shared.graph.find(node.key);
  if (!stage_node || !stage_node->description)
    throw std::runtime_error(fmt::format("node {} is not part of this study's graph", node.key));
  const CaseDescription& d = *stage_node->description;
  const auto started = Clock::now();
  auto last_renew = started;
  RunOptions run;
  run.threads = 1;
  run.hooks.record_interval = d.record_interval > 0 ? d.record_interval : 1000;
  run.checkpoint_interval = shared.options.checkpoint_interval;
  // The tail of a sweep: when fewer nodes run than there are cores, a node takes the spare ones.
  run.hooks.thread_budget = [&] { return std::max(1, shared.threads / std::max(1, shared.active.load())); };
  const double renew_every = shared.options.lease_seconds / 5.0;
  auto keep_lease = [&] {
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last_renew).count() < renew_every) return;
    last_renew = now;
    if (!store.renew_lease(node.key, shared.owner, shared.options.lease_seconds))
      throw LeaseLost(store.path(), fmt::format("lost the lease on {} ({})", node.label, node.key));
  };
  run.hooks.progress = [&](const Progress& p) {
    keep_lease();
    std::lock_guard lock(shared.report_mutex);
    auto& r = shared.running[node.key];
    r.stage = p.stage;
    r.strain = p.axial_strain;
    r.final_strain = p.final_axial_strain;
  };
  run.stage_started = [&](StageId stage) {
    keep_lease();
    std::lock_guard lock(shared.report_mutex);
    shared.running[node.key].stage = stage;
  };
  if (shared.options.stop_requested) run.hooks.stop_requested = shared.options.stop_requested;
  run.hooks.warning = [&](const std::string& message) { shared.say(fmt::format("{}: warning: {}", node.label, message), false); };

  if (stage_node->kind == NodeKind::preparation) {
    run.prepared_sample_path = shared.paths.prepared_sample(node.key);
    run.checkpoint_path = shared.paths.preparations / (short_key(node.key) + ".checkpoint");
    run.stop_after_preparation = true;
    const CaseSummary prepared = run_triaxial_test(d, run);
    shared.say(fmt::format("{}: {}", node.label, describe(prepared.preparation)), false);
    std::filesystem::remove(run.checkpoint_path);
    const double wall = std::chrono::duration<double>(Clock::now() - started).count();
    store.complete_node(node.key, shared.owner, {wall, run.prepared_sample_path.string()});
    return;
  }

  const std::string preparation_key = stage_node->depends_on.empty() ? std::string() : stage_node->depends_on.front();
  run.prepared_sample_path = shared.paths.prepared_sample(preparation_key);
  run.checkpoint_path = shared.paths.checkpoint(node.label, node.key);
  const std::filesystem::path h5_path = shared.paths.output(node.label, node.key);
  const bool resuming = std::filesystem::exists(run.checkpoint_path) && std::filesystem::exists(h5_path);
  if (!resuming) std::filesystem::remove(run.checkpoint_path);
  if (resuming)
    run.resumed = [&](std::int64_t step) {
      shared.say(fmt::format("{}: continuing from its checkpoint at step {}", node.label, step), false);
    };
  CaseOutput output = open_case_output(h5_path, resuming, d,
                                       {{"name", node.label}, {"study", shared.study.name}, {"key", node.key}});
  record_into(output, d, run);
  std::vector<SeriesRow> rows;
  const CaseSummary summary = run_triaxial_test(d, run, &rows);
  record_preparation(output, summary.preparation);
  output.close();  // the HDF5 file is complete before the database says the case is done
  const double wall = std::chrono::duration<double>(Clock::now() - started).count();
  store.complete_case(node.key, shared.owner, make_case_record(d), make_summary_record(summary, rows),
                      downsample_shear_curve(rows), {wall, h5_path.string()});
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
    const double seconds = per_node * static_cast<double>(remaining);
    const auto s = static_cast<long long>(seconds);
    eta = s >= 3600 ? fmt::format("{}h{:02}m", s / 3600, s / 60 % 60) : fmt::format("{}m{:02}s", s / 60, s % 60);
  }
  const std::string running = running_text(shared);
  shared.say(fmt::format("{}/{} nodes done, {} failed, elapsed {:.0f}s, ETA {}{}", done, shared.total,
                         shared.failed_now.load(), elapsed, eta, running),
             true);
}

void worker(Shared& shared) {
  ResultsStore store = open_database(shared.options);
  while (!shared.stop && !(shared.options.stop_requested && shared.options.stop_requested())) {
    std::optional<NodeRecord> node = store.claim_next(shared.study.name, shared.owner, shared.options.lease_seconds);
    if (!node) {
      // Nothing claimable: the study is finished, or waits on nodes other workers (or another
      // runner, or an expired lease) hold.
      store.reset_interrupted();
      bool waiting = false;
      const std::vector<NodeRecord> nodes = store.nodes(shared.study.name);
      std::map<std::string, NodeStatus> status;
      for (const NodeRecord& n : nodes) status[n.key] = n.status;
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
      }
      if (!waiting) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      continue;
    }
    {
      std::lock_guard lock(shared.report_mutex);
      shared.running[node->key] = {node->label, StageId::generation, 0.0, 0.0};
      const auto now = Clock::now();
      shared.busy_core_seconds_at_last_start =
          shared.preparation_core_seconds + shared.case_core_seconds;
      shared.last_start = now;
    }
    ++shared.active;
    const auto started = Clock::now();
    try {
      run_node(shared, store, *node);
      ++shared.completed;
      shared.say(fmt::format("done {} ({:.1f} s)", node->label,
                             std::chrono::duration<double>(Clock::now() - started).count()),
                 false);
    } catch (const LeaseLost& e) {
      shared.say(fmt::format("{}: {}", node->label, e.what()), false);
    } catch (const RunStopped& e) {
      // Left running under its lease: the next run continues it from the checkpoint just written.
      shared.stop = true;
      shared.say(fmt::format("{}: {}", node->label, e.what()), false);
    } catch (const std::exception& e) {
      ++shared.failed_now;
      const double wall = std::chrono::duration<double>(Clock::now() - started).count();
      shared.say(fmt::format("failed {}: {}", node->label, e.what()), false);
      try {
        store.release_failed(node->key, shared.owner, e.what(), wall);
      } catch (const std::exception& inner) {
        shared.say(fmt::format("{}: could not record the failure: {}", node->label, inner.what()), false);
      }
    }
    --shared.active;
    const double wall = std::chrono::duration<double>(Clock::now() - started).count();
    std::lock_guard lock(shared.report_mutex);
    shared.running.erase(node->key);
    (node->kind == NodeKind::preparation ? shared.preparation_core_seconds : shared.case_core_seconds) += wall;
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
        throw std::runtime_error(fmt::format("the share names node {}, which is not in the graph of study '{}'", key,
                                             study.name));
      for (const std::string& dependency : node->depends_on)
        if (!share.count(dependency)) made_elsewhere.insert(dependency);
    }
    std::erase_if(specs, [&](const NodeSpec& spec) { return !share.count(spec.key) && !made_elsewhere.count(spec.key); });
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
    throw std::runtime_error(fmt::format("the preparations this share starts from are not there:{}\n"
                                         "(did the preparations job fail, or were the files removed? submitting the "
                                         "study again makes the missing ones)",
                                         missing));
  if (shared.options.retry_failed) store.reset_failed(study.name);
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
    spec.parameters_json = fmt::format("{{\"canonical\": \"{}\"}}", [&] {
      std::string escaped;
      for (char c : n.canonical_text) escaped += c == '\n' ? std::string("\\n") : c == '"' ? std::string("\\\"") : std::string(1, c);
      return escaped;
    }());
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

/// run_study without recording its failure.
StudyRunReport run_unguarded(const StudyRunOptions& options_in) {
  StudyRunOptions options = options_in;
  const StudyDefinition study = read_study_file(options.study_path);  // validates before anything runs
  const StageGraph graph = expand(study);
  if (options.database_path.empty()) options.database_path = options.results_dir / (study.name + ".sqlite");
  const int threads = options.threads > 0 ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));

  Shared shared(options, graph, study, Paths(options.results_dir), owner_name(), threads);
  std::filesystem::create_directories(shared.paths.preparations);
  std::filesystem::create_directories(shared.paths.cases);

  TaskProgress progress = progress_of_this_process(options);
  std::mutex progress_mutex;  // one writer of the progress file at a time
  const auto write_progress = [&](const char* state) {
    if (options.progress_path.empty()) return;
    std::lock_guard writing(progress_mutex);
    {
      std::lock_guard lock(shared.report_mutex);
      progress.state = state;
      progress.nodes = shared.total;
      progress.done = shared.done_before + shared.completed.load();
      progress.failed = shared.failed_now.load();
      progress.running = running_text(shared);
      progress.updated_unix = unix_now();
    }
    write_task_progress(options.progress_path, progress);
  };
  const std::set<std::string> made_elsewhere = register_nodes(shared, study, graph);
  shared.say(fmt::format("study {}: {} nodes ({} done before), {} threads, database {}", study.name, shared.total,
                         shared.done_before, threads, options.database_path.string()),
             false);

  const auto started = Clock::now();
  const double cpu_before = process_cpu_seconds();
  // The monitor: a status line every second (the report decides what to show) and the progress file.
  std::mutex monitor_mutex;
  std::condition_variable monitor_wake;
  bool monitor_stop = false;
  std::thread monitor([&] {
    std::unique_lock lock(monitor_mutex);
    for (int tick = 0; !monitor_wake.wait_for(lock, std::chrono::seconds(1), [&] { return monitor_stop; }); ++tick) {
      try {  // a report that cannot be made must not end the run
        status_line(shared);
        if (tick % 2 == 0) write_progress("running");
      } catch (const std::exception& e) {
        try {
          shared.say(fmt::format("warning: {}", e.what()), false);
        } catch (const std::exception&) {
        }
      }
    }
  });
  const auto stop_monitor = [&] {
    {
      std::lock_guard lock(monitor_mutex);
      monitor_stop = true;
    }
    monitor_wake.notify_all();
    if (monitor.joinable()) monitor.join();
  };
  try {
    write_progress("running");
    tbb::task_arena arena(threads);
    arena.execute([&] {
      tbb::task_group workers;
      for (int w = 0; w < threads; ++w) workers.run([&] { worker(shared); });
      workers.wait();
    });
  } catch (...) {
    stop_monitor();
    throw;
  }
  stop_monitor();
  const bool stopped = shared.stop || (options.stop_requested && options.stop_requested() &&
                                        shared.done_before + shared.completed + shared.failed_now < shared.total);
  write_progress(stopped ? "stopped" : "finished");

  StudyRunReport report;
  report.threads = threads;
  report.wall_seconds = std::chrono::duration<double>(Clock::now() - started).count();
  report.cpu_seconds = process_cpu_seconds() - cpu_before;
  report.preparation_core_seconds = shared.preparation_core_seconds;
  report.case_core_seconds = shared.case_core_seconds;
  const double until_last_start = std::chrono::duration<double>(shared.last_start - started).count();
  report.busy_until_last_start =
      until_last_start > 0 ? shared.busy_core_seconds_at_last_start / (until_last_start * threads) : 1.0;
  ResultsStore store = open_database(options);
  for (const NodeRecord& n : store.nodes(study.name)) {
    if (made_elsewhere.count(n.key)) continue;
    ++report.nodes;
    if (n.status == NodeStatus::failed) ++report.failed;
    if (n.status == NodeStatus::pending || n.status == NodeStatus::running) ++report.left;
  }
  report.already_done = shared.done_before;
  report.completed = shared.completed;
  report.stopped = stopped;
  return report;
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
