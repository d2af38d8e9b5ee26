// `triax study run|status|export`: the product's main job, a whole parameter study.
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include <fmt/format.h>

#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/cli/table.h"
#include "orchestrator/scheduling/cost_estimate.h"
#include "orchestrator/scheduling/study_runner.h"
#include "orchestrator/store/results_store.h"
#include "orchestrator/study/case_file.h"
#include "orchestrator/study/stage_graph.h"
#include "orchestrator/study/study_file.h"

namespace triax::cli {

std::filesystem::path study_database(const std::string& file_or_db, const OptionReader& options) {
  if (options.value("db")) return *options.value("db");
  const std::filesystem::path path(file_or_db);
  if (path.extension() == ".sqlite" || path.extension() == ".db") return path;
  const std::filesystem::path results = options.value("results") ? *options.value("results") : "results";
  return default_database_path(path, results);
}

std::function<void(const std::string& line, bool transient)> progress_reporter(std::chrono::seconds log_interval) {
  const bool terminal = isatty(fileno(stderr)) != 0;
  const std::chrono::seconds interval = terminal ? std::chrono::seconds(1) : log_interval;
  return [terminal, interval, last = std::chrono::steady_clock::now() - std::chrono::hours(1)](const std::string& line,
                                                                                               bool transient) mutable {
    const auto now = std::chrono::steady_clock::now();
    if (transient && now - last < interval) return;
    if (transient) last = now;
    if (terminal)
      fmt::print(stderr, "\r\033[K{}{}", line, transient ? "" : "\n");
    else
      fmt::print(stderr, "{}\n", line);
  };
}

namespace {

// Ctrl-C or SIGTERM during `triax study run`: the running cases checkpoint at their next record,
// give their nodes back and the run ends; the handler is reset, so a second signal stops at once.
std::atomic<bool> stop_signalled{false};
static_assert(std::atomic<bool>::is_always_lock_free, "set from a signal handler");
extern "C" void request_stop(int) {
  stop_signalled.store(true);
  constexpr char kSaid[] =
      "\ntriax: stopping: each running case checkpoints at its next record (a signal again stops at once)\n";
  [[maybe_unused]] const ssize_t ignored = ::write(STDERR_FILENO, kSaid, sizeof kSaid - 1);
}

void stop_cleanly_on_signals() {
  struct sigaction action {};
  action.sa_handler = request_stop;
  action.sa_flags = SA_RESTART | SA_RESETHAND;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

const CommandLine kStudyRunLine{
    "usage: triax study run FILE [--threads N] [--db PATH] [--results DIR] [--retry-failed]\n"
    "                            [--checkpoint-interval STEPS] [--lease SECONDS]\n"
    "  Runs or continues the study: finished nodes are cache hits, interrupted ones continue from\n"
    "  their checkpoint, failed ones run again only with --retry-failed. A node being run is held\n"
    "  under a lease (default 30 s, renewed while it runs); after a crash its node is taken up again\n"
    "  once the lease has expired. Study files: docs/study-file.md.\n",
    {"threads", "db", "results", "checkpoint-interval", "lease"},
    {"retry-failed"},
    1,
    1,
    "expected one study file"};

const CommandLine kStudyStatusLine{
    "usage: triax study status FILE|DB [--db PATH] [--results DIR] [--csv]\n"
    "  A table of the study's nodes: state, attempts, wall time, failure; for a study run on a\n"
    "  cluster, also its latest submission's jobs, their Slurm states and the shards' progress.\n",
    {"db", "results"},
    {"csv"},
    1,
    1,
    "expected a study file or a database"};

const CommandLine kStudyEstimateLine{
    "usage: triax study estimate FILE [--threads N] [--db PATH] [--results DIR] [--csv]\n"
    "  Before running: each node's steps and core time, the study's wall time on N threads (nodes\n"
    "  already done in the database cost nothing), and the expected error of its fidelity presets\n"
    "  against paper fidelity (docs/cost-estimate.md).\n",
    {"threads", "db", "results"},
    {"csv"},
    1,
    1,
    "expected one study file"};

const CommandLine kStudyExportLine{
    "usage: triax study export DB DIR\n  Writes every table of the database as DIR/<table>.csv.\n",
    {},
    {},
    2,
    2,
    "expected a database and a folder"};

const CommandLine kQueryLine{
    "usage: triax query DB \"SQL\" [--csv]\n"
    "  Runs one SQL statement on a read-only connection and prints a table (or CSV).\n"
    "  The tables are described in docs/database.md.\n",
    {},
    {"csv"},
    2,
    2,
    "expected a database and one SQL statement"};

/// `triax study --help`: the study commands of the table.
std::string study_usage() {
  std::string text = "usage: triax study COMMAND [ARGS]\n";
  for (const Command& c : study_commands()) text += fmt::format("  {:<9} {}\n", c.name, c.summary);
  return text + "`triax study COMMAND --help` describes a command.\n";
}

/// `requested` threads, 0 meaning all cores.
int thread_count(int requested) {
  return requested > 0 ? requested : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

/// The estimate of `graph` on `threads` cores, its nodes already done in `db` (if it exists) costing nothing.
StudyEstimate estimate_against(const StageGraph& graph, const std::filesystem::path& db, int threads) {
  std::set<std::string> done;
  if (std::filesystem::exists(db))
    for (const auto& row : ResultsStore::open_read_only(db).query("SELECT key FROM nodes WHERE status = 'done'").rows)
      done.insert(row[0]);
  return estimate_study(graph, done, threads);
}

}  // namespace

int study_run(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kStudyRunLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  StudyRunOptions run;
  run.study_path = options.positionals()[0];
  run.results_dir = options.value("results") ? *options.value("results") : "results";
  if (options.value("db")) run.database_path = *options.value("db");
  run.threads = static_cast<int>(options.integer("threads", 0));
  if (run.threads < 0) throw UsageError("--threads must be at least 1 (0 = all cores)");
  run.retry_failed = options.flag("retry-failed");
  run.checkpoint_interval = options.integer("checkpoint-interval", 50000);
  run.lease_seconds = options.number("lease", 30.0);
  if (!(run.lease_seconds >= 1.0)) throw UsageError("--lease must be at least 1 s");
  const bool terminal = isatty(fileno(stderr)) != 0;
  run.report = progress_reporter(std::chrono::seconds(30));
  run.stop_requested = [] { return stop_signalled.load(std::memory_order_relaxed); };
  stop_cleanly_on_signals();
  refuse_while_cluster_jobs_run(std::filesystem::absolute(study_database(run.study_path.string(), options)),
                                "run it here");
  try {  // the estimate before the run: a failure here only leaves it out
    const int threads = thread_count(run.threads);
    const StudyEstimate estimate = estimate_against(expand(read_study_file(run.study_path)),
                                                    study_database(run.study_path.string(), options), threads);
    fmt::print(stderr, "estimated {} on {} threads for {} nodes to run (between {} and {}; triax study estimate)\n",
               duration_text(estimate.wall_seconds.typical), threads,
               estimate.nodes.size() - static_cast<std::size_t>(estimate.cached),
               duration_text(estimate.wall_seconds.low), duration_text(estimate.wall_seconds.high));
  } catch (const std::exception&) {
  }
  const StudyRunReport report = run_study(run);
  if (terminal) fmt::print(stderr, "\n");
  fmt::print("study {}: {} nodes, {} done before, {} completed now, {} failed, {} left\n",
             run.study_path.stem().string(), report.nodes, report.already_done, report.completed, report.failed,
             report.left);
  fmt::print(
      "wall {:.1f} s on {} threads; preparations {:.1f} core·s, cases {:.1f} core·s; CPU {:.1f} s "
      "({:.0f}% of the cores' time); busy until the last node started: {:.0f}%\n",
      report.wall_seconds, report.threads, report.preparation_core_seconds, report.case_core_seconds,
      report.cpu_seconds, 100.0 * report.cpu_seconds / std::max(1e-9, report.wall_seconds * report.threads),
      100.0 * report.busy_until_last_start);
  if (!report.stop_reason.empty()) {
    fmt::print(stderr,
               "the run stopped: {}\nOnce that is fixed, run the same command again: it continues where this "
               "run stopped.\n",
               report.stop_reason);
    return 1;
  }
  if (report.stopped) {
    fmt::print(stderr,
               "stopped by a signal: the cases that were running are checkpointed; run the same command "
               "again to continue them.\n");
    return 128 + SIGINT;
  }
  return report.failed > 0 ? 1 : 0;
}

int study_status(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kStudyStatusLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path db = study_database(options.positionals()[0], options);
  if (!std::filesystem::exists(db)) throw UsageError(fmt::format("no database {} (run the study first)", db.string()));
  const ResultsStore store = ResultsStore::open_read_only(db);
  const QueryResult result = store.query(
      "SELECT s.study, n.label, n.kind, n.status, n.attempts, CASE WHEN n.wall_seconds IS NULL THEN '' ELSE "
      "printf('%.1f', n.wall_seconds) END AS wall_s, n.started_at, "
      "n.finished_at, n.failure FROM nodes n JOIN study_nodes s ON s.key = n.key "
      "ORDER BY s.study, s.position");
  if (!options.flag("csv")) print_cluster_status(db);
  print_table(result, options.flag("csv"));
  const bool has_warnings =
      !store.query("SELECT 1 FROM sqlite_schema WHERE type = 'table' AND name = 'case_warnings'").rows.empty();
  if (options.flag("csv") || !has_warnings) return 0;
  // The run's warnings (on the case or the preparation it started from) and the analysis' verdicts.
  const QueryResult warnings = store.query(
      "SELECT s.study, n.label, w.source, w.affects, w.rule, CASE WHEN w.invalidates = 1 THEN 'refused' ELSE 'noted' "
      "END AS verdict, w.message FROM study_nodes s JOIN nodes n ON n.key = s.key "
      "JOIN case_warnings w ON w.key = n.key AND (w.study IS NULL OR w.study = s.study) "
      "ORDER BY s.study, s.position, w.source DESC, w.affects");
  if (warnings.rows.empty()) return 0;
  fmt::print("\nwarnings ({} rows; refused: not used by the fits; docs/analysis.md, Validity):\n",
             warnings.rows.size());
  print_table(warnings, false);
  return 0;
}

namespace {

/// The measured accuracy of each fidelity the study uses (accuracy_band): paper's seed scatter,
/// a preset's or a paper variant's measured difference, or that it was not measured.
void print_fidelity_error_bands(const StageGraph& graph) {
  std::map<std::string, AccuracyBand> bands;
  for (const StageNode* node : graph.of_kind(NodeKind::triaxial_case)) {
    AccuracyBand band = accuracy_band(node->description->fidelity);
    bands.emplace(band.label, band);
  }
  const auto values = [](const FidelityErrorBand& b) {
    return fmt::format("peak q {:.1f}%, εa at peak {:.3f}, critical e {:.4f}, φ' {:.2f}°, c' {:.1f} kPa, λ {:.4f}",
                       100.0 * b.peak_q_relative, b.peak_strain, b.critical_void_ratio, b.phi_deg, b.c_prime_kpa,
                       b.lambda);
  };
  for (const auto& [label, band] : bands) {
    switch (band.kind) {
      case AccuracyBand::Kind::paper:
        if (band.band) fmt::print("fidelity paper: seed-to-seed scatter (RMS) of {}\n", values(*band.band));
        fmt::print(
            "fidelity paper: its shear at c = {:g} differs from c = 0.2 on the same samples by (RMS) {} "
            "(docs/fidelity.md)\n",
            Fidelity{}.shear_time_step_factor, values(paper_shear_step_error()));
        break;
      case AccuracyBand::Kind::measured:
        fmt::print("fidelity {}: measured difference (RMS) from {} of {} (docs/fidelity.md)\n", label,
                   band.against_c02 ? "the shear at c = 0.2 on the same samples" : "paper fidelity",
                   values(*band.band));
        break;
      case AccuracyBand::Kind::unmeasured:
        fmt::print("fidelity {}: its difference from paper fidelity has not been measured (docs/fidelity.md)\n", label);
        break;
    }
  }
}

}  // namespace

int study_estimate(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kStudyEstimateLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path file = options.positionals()[0];
  const StudyDefinition study = read_study_file(file);
  const StageGraph graph = expand(study);
  const std::filesystem::path db = study_database(file.string(), options);
  const long long requested = options.integer("threads", 0);
  if (requested < 0) throw UsageError("--threads must be at least 1 (0 = all cores)");
  const int threads = thread_count(static_cast<int>(requested));
  const StudyEstimate estimate = estimate_against(graph, db, threads);
  QueryResult table;
  table.columns = {"node", "kind", "spheres", "steps", "core_s", "range_core_s", "cached"};
  for (const NodeEstimate& node : estimate.nodes)
    table.rows.push_back(
        {node.label, node.kind == NodeKind::preparation ? "preparation" : "case", std::to_string(node.particles),
         fmt::format("{:.3g}", node.steps.typical), fmt::format("{:.0f}", node.core_seconds.typical),
         fmt::format("{:.0f}–{:.0f}", node.core_seconds.low, node.core_seconds.high), node.cached ? "yes" : ""});
  print_table(table, options.flag("csv"));
  if (options.flag("csv")) return 0;
  fmt::print(
      "\nstudy {}: {} nodes to run ({} cached in {}); on {} threads about {} (between {} and {}),\n"
      "{:.0f} core·s. Shear steps are exact; the servo-controlled stages stop between a floor and a budget.\n"
      "Cost model and its check against a measured run: docs/cost-estimate.md.\n",
      study.name, estimate.nodes.size() - static_cast<std::size_t>(estimate.cached), estimate.cached, db.string(),
      threads, duration_text(estimate.wall_seconds.typical), duration_text(estimate.wall_seconds.low),
      duration_text(estimate.wall_seconds.high), estimate.core_seconds.typical);
  print_fidelity_error_bands(graph);
  return 0;
}

int study_export(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kStudyExportLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const ResultsStore store = ResultsStore::open_read_only(options.positionals()[0]);
  const std::filesystem::path dir = options.positionals()[1];
  std::filesystem::create_directories(dir);
  const QueryResult tables = store.query("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name");
  for (const auto& row : tables.rows) {
    const QueryResult table = store.query(fmt::format("SELECT * FROM \"{}\"", row[0]));
    std::ofstream out(dir / (row[0] + ".csv"));
    write_csv(table, out);
    fmt::print("{}/{}.csv ({} rows)\n", dir.string(), row[0], table.rows.size());
  }
  return 0;
}

int study_command(const Arguments& args) {
  if (args.empty()) throw UsageError("expected a study command", study_usage());
  if (args[0] == "--help") {
    fmt::print("{}", study_usage());
    return 0;
  }
  const Arguments rest(args.begin() + 1, args.end());
  for (const Command& command : study_commands())
    if (command.name == args[0]) return command.run(rest);
  throw UsageError(fmt::format("unknown study command '{}'", args[0]), study_usage());
}

int query_command(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kQueryLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path db = options.positionals()[0];
  if (!std::filesystem::exists(db)) throw UsageError(fmt::format("no database {}", db.string()));
  const ResultsStore store = ResultsStore::open_read_only(db);
  print_table(store.query(options.positionals()[1]), options.flag("csv"));
  return 0;
}

}  // namespace triax::cli
