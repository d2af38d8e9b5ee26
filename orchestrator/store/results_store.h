#pragma once
// The results database of a study (docs/database.md): the stage graph and the state of each of
// its nodes, the study definitions that use them, and the results of finished cases. Several
// worker processes share one file: a node is claimed under a lease before it runs, and a finished
// case is recorded in one transaction, so a crash at any moment leaves either all of a completion
// or none of it.
//
// Callers decide the file (by convention results/<study>.sqlite). Times are unix seconds (REAL) for
// leases and ISO-8601 UTC text ("2024-05-01T12:34:56Z") for people.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/protocol/stage_loop.h"
#include "orchestrator/store/case_records.h"
#include "orchestrator/store/sqlite_connection.h"
#include "orchestrator/store/store_error.h"
#include "orchestrator/study/node_kind.h"

namespace triax {

enum class NodeStatus { pending, running, done, failed };

/// "pending", "running", "done", "failed": the text stored in nodes.status.
const char* to_string(NodeStatus status);

/// What a study definition says about one node of the stage graph.
struct NodeSpec {
  std::string key;  ///< content hash of everything the node's result depends on
  NodeKind kind = NodeKind::triaxial_case;
  std::string study;            ///< the study registering it (nodes.study keeps the first one)
  std::string label;            ///< for people, e.g. "loose-G20-p300"
  std::string parameters_json;  ///< canonical parameters; '' stores '{}'
  std::string depends_on;       ///< key of the node it starts from; '' = none
  std::string output_path;      ///< where its result file goes (absolute, or relative to the working
                                ///< directory; stored relative to the database's folder); '' = none
  std::string checkpoint_path;  ///< where it checkpoints (as output_path); '' = none
};

/// A row of `nodes`. Empty strings stand for NULL.
struct NodeRecord {
  std::string key;
  NodeKind kind = NodeKind::triaxial_case;
  std::string study;
  std::string label;
  std::string parameters_json;
  std::string depends_on;
  NodeStatus status = NodeStatus::pending;
  std::int64_t attempts = 0;            ///< claims so far
  std::string failure;                  ///< why the last attempt failed
  std::string lease_owner;              ///< the worker holding a running node
  std::optional<double> lease_expires;  ///< unix time, s
  std::string started_at;               ///< ISO-8601 UTC, of the last claim
  std::string finished_at;              ///< ISO-8601 UTC
  std::optional<double> wall_seconds;   ///< wall time of the last attempt, s
  std::string output_path;              ///< relative to the database's folder (located() opens it)
  std::string checkpoint_path;          ///< relative to the database's folder
};

/// How an attempt at a node ended well.
struct NodeOutcome {
  double wall_seconds = 0.0;  ///< s
  std::string output_path;    ///< as NodeSpec::output_path; '' keeps the stored one
};

/// A row of `fits` (the analysis stage's; see docs/database.md for the conventions).
struct FitRecord {
  std::string density;                  ///< "loose", "medium_dense" or "pooled"
  std::optional<double> bond_strength;  ///< Γ, J/m²; absent for fits over Γ
  std::string parameter;                ///< name with its unit, e.g. "phi_deg", "c_pa", "lambda"
  std::optional<double> value;
  std::optional<double> standard_error;  ///< same unit as value
  std::optional<double> r_squared;
  std::optional<std::int64_t> n;  ///< points fitted
  std::string details_json;       ///< '' stores '{}'
};

/// A row of `correlations`.
struct CorrelationRecord {
  std::string density;
  std::string form;               ///< e.g. "power", "quadratic"
  std::string coefficients_json;  ///< '' stores '{}'
  std::string quality_json;       ///< '' stores '{}'
  bool chosen = false;
};

/// The answer of query(): column names and rows of text (NULL as '', reals in shortest exact form).
struct QueryResult {
  std::vector<std::string> columns;
  std::vector<std::vector<std::string>> rows;
};

/// How a database keeps its transactions atomic (PRAGMA journal_mode).
enum class Journal {
  wal,       ///< write-ahead log: readers never block the writer; needs memory shared by its users,
             ///< so every user must be on one machine
  rollback,  ///< rollback journal: no shared memory; for a file that processes on different
             ///< machines use one after another (a cluster study's database and shards, docs/cluster.md)
};

/// What fold_shard changed: nodes whose state it copied.
struct ShardFold {
  std::int64_t done = 0;    ///< nodes (with their case rows) that became done
  std::int64_t failed = 0;  ///< nodes that became failed
  [[nodiscard]] bool changed() const { return done + failed > 0; }
};

struct StoreOptions {
  /// The journal to switch the file to; none: keep the file's own (WAL for a new file).
  std::optional<Journal> journal;
  double busy_timeout_seconds = 30.0;  ///< how long a writer waits for another one's lock, s
  /// Unix time, s. Empty: the system clock. Tests inject one to expire leases.
  std::function<double()> clock;
  /// False: an existing file that is not yet a results database (no tables, as a 0-byte file) is
  /// refused instead of getting the schema; for commands that read results (`triax fit`).
  bool create_schema = true;
  /// Test hook: runs inside a completion's transaction after every row is written, before COMMIT.
  std::function<void()> before_completion_commit;
};

/// One connection to a results database. Move-only; not thread-safe (one store per thread, as many
/// as wanted per file). Every method throws StoreError naming the file.
class ResultsStore {
 public:
  /// Opens `path` for reading and writing, creating the file, its parent folders and the schema
  /// when absent. Fails on a database of a newer schema version.
  static ResultsStore open(const std::filesystem::path& path, StoreOptions options = {});
  /// Opens an existing database that this connection can never change (SQLITE_OPEN_READONLY and
  /// PRAGMA query_only), for `triax query` and reports.
  static ResultsStore open_read_only(const std::filesystem::path& path, StoreOptions options = {});

  ResultsStore(ResultsStore&&) noexcept = default;
  ResultsStore& operator=(ResultsStore&&) noexcept = default;
  ResultsStore(const ResultsStore&) = delete;
  ResultsStore& operator=(const ResultsStore&) = delete;
  ~ResultsStore() = default;

  /// Reads every page of the file (PRAGMA quick_check); throws StoreError naming the first damage
  /// found, before a report or a script reads a damaged file halfway.
  void verify() const;

  [[nodiscard]] const std::filesystem::path& path() const { return connection_.path(); }
  [[nodiscard]] bool read_only() const { return connection_.mode() == sqlite::Connection::Mode::read_only; }

  // ---- the stage graph ---------------------------------------------------------------------------

  /// Records a study and its nodes in one transaction: the study row (its definition replaced when
  /// it exists), every node via upsert_node, and the study's membership, in the order given
  /// (nodes dropped from the definition leave the study but stay in the database).
  void register_study(std::string_view name, const std::filesystem::path& definition_path,
                      std::string_view definition_text, const std::vector<NodeSpec>& nodes);

  /// Inserts the node if absent. A pending or failed node gets the spec's label, parameters,
  /// dependency and paths; a running or done one is left alone. Returns the stored node. Throws when
  /// the stored node has another kind (the same key for different work).
  NodeRecord upsert_node(const NodeSpec& node);

  [[nodiscard]] std::optional<NodeRecord> node(std::string_view key) const;
  /// The nodes of a study in the order it registered them.
  [[nodiscard]] std::vector<NodeRecord> nodes(std::string_view study) const;

  // ---- leases ------------------------------------------------------------------------------------

  /// Atomically moves a pending node, or a running one whose lease has expired, to running under
  /// `owner` until now + lease_seconds, counting an attempt. Nothing when the node is done, failed,
  /// held by a live lease, or unknown. Two connections never both get it.
  std::optional<NodeRecord> claim_node(std::string_view key, std::string_view owner, double lease_seconds);
  /// claim_node of the first node of `study` (in registration order) that is claimable and whose
  /// dependency, if any, is done.
  std::optional<NodeRecord> claim_next(std::string_view study, std::string_view owner, double lease_seconds);
  /// Extends `owner`'s lease to now + lease_seconds. False when the owner no longer holds the node
  /// (its lease expired and another worker claimed it, or it was reset): stop working on it.
  [[nodiscard]] bool renew_lease(std::string_view key, std::string_view owner, double lease_seconds);
  /// Gives a node `owner` holds back: it becomes pending again, to be continued (from its
  /// checkpoint) by the next claim, without waiting for its lease to expire. `reason`, when not
  /// empty, is kept in `failure` for people (why it stopped). Throws LeaseLost when `owner` does not
  /// hold it.
  void release_node(std::string_view key, std::string_view owner, std::string_view reason = {});
  /// Marks a node `owner` holds as failed with `reason`. Throws LeaseLost when it does not hold it.
  void release_failed(std::string_view key, std::string_view owner, std::string_view reason,
                      std::optional<double> wall_seconds = std::nullopt);

  /// Records a finished case in ONE transaction, committed durably (synchronous=FULL): the node
  /// becomes done and its cases, case_summaries and case_curves rows are written (replacing any
  /// left by an earlier completion). `curve` is stored as given: down-sample it first
  /// (downsample_shear_curve). Throws LeaseLost when `owner` does not hold the node, StoreError
  /// when the node is not a case.
  void complete_case(std::string_view key, std::string_view owner, const CaseRecord& record,
                     const SummaryRecord& summary, std::span<const SeriesRow> curve, const NodeOutcome& outcome);
  /// Marks a preparation or analysis node done (cases go through complete_case). Throws LeaseLost
  /// when `owner` does not hold it.
  void complete_node(std::string_view key, std::string_view owner, const NodeOutcome& outcome);

  /// A node whose result was made elsewhere (the preparation a cluster task starts from, whose
  /// prepared sample exists): a pending node becomes done without counting an attempt, so that
  /// fold_shard leaves it alone. A node in any other state is not changed.
  void mark_done_elsewhere(std::string_view key, std::string_view output_path);

  /// Folds a cluster task's shard database into this one, in one durable transaction
  /// (docs/cluster.md): for each node the shard ran itself (attempts ≥ 1), a done node not done
  /// here is copied with its case rows, and a failed node that is pending or failed here takes the
  /// shard's failure if the shard's attempt ended after this node's last attempt here ended (or,
  /// unfinished, began). A done node here is never changed; nodes unknown here are added (without
  /// a dependency this database does not know, and in no study). Folding the same shard again changes nothing. `shard`
  /// must not be written meanwhile: pass a private copy, and as `shard_folder` the folder of the
  /// shard it copies, which the shard's stored paths are relative to (default: `shard`'s own folder);
  /// they are stored relative to this database's folder. The run's warnings of the folded nodes come
  /// with them. Throws StoreError when it is not a results database of this schema version.
  ShardFold fold_shard(const std::filesystem::path& shard, const std::filesystem::path& shard_folder = {});

  /// --retry-failed: the failed nodes of `study` become pending again (their failure and
  /// finished_at stay, for people and for fold_shard). Returns how many.
  std::int64_t reset_failed(std::string_view study);
  /// Running nodes whose lease has expired, whoever held them, become pending again (their worker
  /// died). Returns how many.
  std::int64_t reset_interrupted();
  /// Running nodes held by an owner of whom `gone(owner)` says that it no longer exists (a process
  /// on this machine that was killed) become pending again at once, whatever their lease. Returns
  /// the nodes as they were (their owner and lease expiry), for a message.
  std::vector<NodeRecord> reset_abandoned(const std::function<bool(const std::string& owner)>& gone);

  // ---- the analysis stage ------------------------------------------------------------------------

  /// Replaces the study's fits of `fit_kind` by `fits`, in one transaction.
  void replace_fits(std::string_view study, std::string_view fit_kind, const std::vector<FitRecord>& fits);
  /// Replaces the study's correlations of `kind` by `correlations`, in one transaction.
  void replace_correlations(std::string_view study, std::string_view kind,
                            const std::vector<CorrelationRecord>& correlations);

  /// Replaces the warnings the run of case `key` raised (source 'run'), in one transaction.
  void replace_run_warnings(std::string_view key, const std::vector<CaseWarningRecord>& warnings);
  /// Replaces the analysis' verdicts on the cases of `study` (source 'analysis'), in one transaction.
  void replace_analysis_warnings(std::string_view study, const std::vector<CaseWarningRecord>& warnings);

  // ---- reading -----------------------------------------------------------------------------------

  /// Runs one SQL statement and returns its columns and rows. On a read-only store a statement that
  /// would write is refused with a StoreError saying so.
  [[nodiscard]] QueryResult query(std::string_view sql) const;

  /// A stored path (output_path, checkpoint_path: relative to the database's folder) as a path
  /// that opens from the working directory; '' stays ''.
  [[nodiscard]] std::filesystem::path located(std::string_view stored_path) const;

 private:
  ResultsStore(sqlite::Connection connection, StoreOptions options);
  [[nodiscard]] double now() const;
  void require_writable(std::string_view doing) const;
  /// Ends the holder's lease on `key` with `status`; throws LeaseLost when `owner` does not hold it.
  void finish_held_node(std::string_view key, std::string_view owner, std::string_view status, std::string_view failure,
                        std::optional<double> wall_seconds, std::string_view output_path);
  /// fold_shard's part: the folded nodes' paths, relative to `shard_folder` in the shard, made
  /// relative to this database's folder.
  void rebase_folded_paths(const std::filesystem::path& shard_folder);
  [[noreturn]] void throw_lease_lost(std::string_view key, std::string_view owner, std::string_view doing) const;
  std::optional<NodeRecord> claim_in_transaction(std::string_view key, std::string_view owner, double lease_seconds);

  sqlite::Connection connection_;
  StoreOptions options_;
};

/// ISO-8601 UTC text of a unix time ("2024-05-01T12:34:56Z").
std::string iso_utc(double unix_seconds);

}  // namespace triax
