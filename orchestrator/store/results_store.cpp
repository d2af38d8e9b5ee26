#include "orchestrator/store/results_store.h"

#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
#include <system_error>
#include <utility>

#include <fmt/format.h>

#include "orchestrator/format/json_writer.h"
#include "orchestrator/store/schema.h"

namespace triax {
namespace {

using sqlite::Connection;
using sqlite::Durability;
using sqlite::Statement;
using sqlite::Transaction;

/// The folder a database's stored paths are relative to: the one it is in.
std::filesystem::path database_folder(const std::filesystem::path& database) {
  return std::filesystem::absolute(database).parent_path();
}

// The columns of a NodeRecord, in the order read_node reads them.
constexpr const char* kNodeColumns[] = {
    "key",         "kind",         "study",       "label",          "parameters_json", "depends_on",
    "status",      "attempts",     "failure",     "lease_owner",    "lease_expires",   "started_at",
    "finished_at", "wall_seconds", "output_path", "checkpoint_path"};

std::string node_columns(std::string_view table_prefix = {}) {
  std::string list;
  for (const char* column : kNodeColumns) {
    if (!list.empty()) list += ", ";
    list += fmt::format("{}{}", table_prefix, column);
  }
  return list;
}

NodeKind parse_kind(const std::filesystem::path& database, const std::string& text) {
  for (const NodeKind kind : {NodeKind::preparation, NodeKind::triaxial_case, NodeKind::analysis})
    if (text == stored_text(kind)) return kind;
  throw StoreError(database, fmt::format("unknown node kind '{}'", text));
}

NodeStatus parse_status(const std::filesystem::path& database, const std::string& text) {
  for (const NodeStatus status : {NodeStatus::pending, NodeStatus::running, NodeStatus::done, NodeStatus::failed})
    if (text == to_string(status)) return status;
  throw StoreError(database, fmt::format("unknown node status '{}'", text));
}

NodeRecord read_node(const Statement& row, const std::filesystem::path& database) {
  NodeRecord node;
  node.key = row.column_text(0);
  node.kind = parse_kind(database, row.column_text(1));
  node.study = row.column_text(2);
  node.label = row.column_text(3);
  node.parameters_json = row.column_text(4);
  node.depends_on = row.column_text(5);
  node.status = parse_status(database, row.column_text(6));
  node.attempts = row.column_int64(7);
  node.failure = row.column_text(8);
  node.lease_owner = row.column_text(9);
  node.lease_expires = row.column_optional_double(10);
  node.started_at = row.column_text(11);
  node.finished_at = row.column_text(12);
  node.wall_seconds = row.column_optional_double(13);
  node.output_path = row.column_text(14);
  node.checkpoint_path = row.column_text(15);
  return node;
}

std::optional<NodeRecord> read_node_by_key(const Connection& connection, std::string_view key) {
  Statement statement = connection.prepare(fmt::format("SELECT {} FROM nodes WHERE key = ?1", node_columns()));
  statement.bind(1, key);
  if (!statement.step()) return std::nullopt;
  return read_node(statement, connection.path());
}

/// A JSON array of numbers; a NaN or an infinity (not JSON) becomes null.
std::string json_number_array(const std::vector<double>& values) { return json::Writer().value(values).text(); }

std::string or_empty_object(std::string_view json) { return json.empty() ? "{}" : std::string(json); }

void require_lease_arguments(const std::filesystem::path& database, std::string_view owner, double lease_seconds) {
  if (owner.empty()) throw StoreError(database, "a lease needs an owner name (e.g. host:pid); got ''");
  if (!(lease_seconds > 0.0) || !std::isfinite(lease_seconds))
    throw StoreError(database,
                     fmt::format("lease_seconds = {}: a lease lasts a finite, positive time (s)", lease_seconds));
}

void require_study(const Connection& connection, std::string_view study) {
  Statement statement = connection.prepare("SELECT 1 FROM studies WHERE name = ?1");
  statement.bind(1, study);
  if (statement.step()) return;
  std::string known;
  Statement names = connection.prepare("SELECT name FROM studies ORDER BY name");
  while (names.step()) known += (known.empty() ? "" : ", ") + names.column_text(0);
  throw StoreError(connection.path(),
                   fmt::format("no study '{}' in this database (studies: {})", study, known.empty() ? "none" : known));
}

/// `given` (absolute, or relative to the working directory) relative to `folder`; '' stays ''.
std::string relative_to(const std::filesystem::path& folder, std::string_view given) {
  if (given.empty()) return {};
  const std::filesystem::path target = std::filesystem::weakly_canonical(std::filesystem::absolute(given));
  const std::filesystem::path relative = target.lexically_relative(std::filesystem::weakly_canonical(folder));
  return relative.empty() ? target.string() : relative.generic_string();
}

/// The body of upsert_node, inside the caller's transaction.
void upsert_in_transaction(Connection& connection, const NodeSpec& node_given) {
  NodeSpec node = node_given;
  const std::filesystem::path folder = database_folder(connection.path());
  node.output_path = relative_to(folder, node.output_path);
  node.checkpoint_path = relative_to(folder, node.checkpoint_path);
  if (node.key.empty()) throw StoreError(connection.path(), fmt::format("node '{}' has an empty key", node.label));
  if (node.study.empty()) throw StoreError(connection.path(), fmt::format("node {} names no study", node.key));
  Statement existing = connection.prepare("SELECT kind FROM nodes WHERE key = ?1");
  existing.bind(1, node.key);
  if (existing.step() && existing.column_text(0) != stored_text(node.kind))
    throw StoreError(connection.path(),
                     fmt::format("node {} ('{}') is stored as a {} node, but study '{}' declares it a {} node: one key "
                                 "must always name the same work",
                                 node.key, node.label, existing.column_text(0), node.study, stored_text(node.kind)));
  Statement upsert = connection.prepare(R"sql(
    INSERT INTO nodes (key, kind, study, label, parameters_json, depends_on, output_path, checkpoint_path)
    VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)
    ON CONFLICT (key) DO UPDATE SET
      label = excluded.label, parameters_json = excluded.parameters_json, depends_on = excluded.depends_on,
      output_path = excluded.output_path, checkpoint_path = excluded.checkpoint_path
    WHERE nodes.status IN ('pending', 'failed'))sql");
  upsert.bind(1, node.key)
      .bind(2, stored_text(node.kind))
      .bind(3, node.study)
      .bind(4, node.label)
      .bind(5, or_empty_object(node.parameters_json))
      .bind_text_or_null(6, node.depends_on)
      .bind_text_or_null(7, node.output_path)
      .bind_text_or_null(8, node.checkpoint_path);
  upsert.run();
}

/// The deferred foreign key on depends_on would only say "FOREIGN KEY constraint failed" at COMMIT:
/// name the node and its missing dependency instead.
void require_known_dependencies(const Connection& connection) {
  Statement orphan = connection.prepare(R"sql(
    SELECT n.key, n.label, n.depends_on FROM nodes AS n
    WHERE n.depends_on IS NOT NULL AND NOT EXISTS (SELECT 1 FROM nodes AS d WHERE d.key = n.depends_on)
    LIMIT 1)sql");
  if (orphan.step())
    throw StoreError(connection.path(),
                     fmt::format("node {} ('{}') depends on node {}, which is not in the database: register the "
                                 "node it starts from too",
                                 orphan.column_text(0), orphan.column_text(1), orphan.column_text(2)));
}

}  // namespace

const char* to_string(NodeStatus status) {
  switch (status) {
    case NodeStatus::pending:
      return "pending";
    case NodeStatus::running:
      return "running";
    case NodeStatus::done:
      return "done";
    case NodeStatus::failed:
      return "failed";
  }
  return "?";
}

std::string iso_utc(double unix_seconds) {
  const auto whole_seconds = static_cast<std::time_t>(std::floor(unix_seconds));
  std::tm utc{};
  gmtime_r(&whole_seconds, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

// ---- opening -------------------------------------------------------------------------------------

ResultsStore::ResultsStore(Connection connection, StoreOptions options)
    : connection_(std::move(connection)), options_(std::move(options)) {}

ResultsStore ResultsStore::open(const std::filesystem::path& path, StoreOptions options) {
  if (path.has_parent_path()) {
    std::error_code error;
    std::filesystem::create_directories(path.parent_path(), error);
    if (error)
      throw StoreError(path,
                       fmt::format("cannot create the folder {}: {}", path.parent_path().string(), error.message()));
  }
  Connection connection(path, Connection::Mode::read_write_create, options.busy_timeout_seconds);
  // Refuse a newer database before changing anything in it, its journal mode included.
  const int version = stored_schema_version(connection);
  require_known_schema_version(connection, version);
  if (version == 0 && !options.create_schema)
    throw StoreError(path, "not a triax results database: it has no tables (run a study into it first)");
  // WAL for a new file: readers never block the writer, and a commit is one append to the log. A
  // rollback journal needs no memory shared between processes, so a file used from several
  // machines one after another keeps one (docs/cluster.md).
  const std::string current = connection.scalar_text("PRAGMA journal_mode").value_or("");
  const Journal wanted = options.journal.value_or(version == 0 || current == "wal" ? Journal::wal : Journal::rollback);
  const char* mode = wanted == Journal::wal ? "wal" : "delete";
  const std::string journal_mode = connection.scalar_text(fmt::format("PRAGMA journal_mode = {}", mode)).value_or("");
  if (journal_mode != mode)
    throw StoreError(path, wanted == Journal::wal
                               ? fmt::format("cannot switch the database to WAL journal mode (it stays in '{}' mode); "
                                             "WAL needs a local file system with shared memory, not a network share",
                                             journal_mode)
                               : fmt::format("cannot switch the database to a rollback journal (it stays in '{}' "
                                             "mode): is another process using it?",
                                             journal_mode));
  // NORMAL: a commit is atomic and survives a crash of the process; only a power loss can undo the
  // latest commits. Completions raise it to FULL (sqlite::Durability).
  connection.execute("PRAGMA synchronous = NORMAL");
  connection.execute("PRAGMA foreign_keys = ON");
  create_or_upgrade_schema(connection);
  return ResultsStore(std::move(connection), std::move(options));
}

ResultsStore ResultsStore::open_read_only(const std::filesystem::path& path, StoreOptions options) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error))
    throw StoreError(path, "no results database here: run the study first, or check the path");
  Connection connection(path, Connection::Mode::read_only, options.busy_timeout_seconds);
  // query_only on top of SQLITE_OPEN_READONLY: also refuses writes to ATTACHed or temporary tables.
  connection.execute("PRAGMA query_only = ON");
  const int version = stored_schema_version(connection);
  if (version == 0) throw StoreError(path, "not a triax results database: it has no tables");
  require_known_schema_version(connection, version);
  return ResultsStore(std::move(connection), std::move(options));
}

void ResultsStore::verify() const {
  const QueryResult check = query("PRAGMA quick_check");
  if (check.rows.empty() || check.rows[0].empty())
    throw StoreError(path(), "damaged: the integrity check gave no answer");
  if (check.rows[0][0] != "ok")
    throw StoreError(
        path(),
        fmt::format("damaged: {}{}", check.rows[0][0],
                    check.rows.size() > 1 ? fmt::format(" (and {} more problems)", check.rows.size() - 1) : ""));
}

double ResultsStore::now() const {
  if (options_.clock) return options_.clock();
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

void ResultsStore::require_writable(std::string_view doing) const {
  if (read_only()) throw StoreError(path(), fmt::format("cannot {}: the database is open read-only", doing));
}

// ---- the stage graph -----------------------------------------------------------------------------

void ResultsStore::register_study(std::string_view name, const std::filesystem::path& definition_path,
                                  std::string_view definition_text, const std::vector<NodeSpec>& nodes) {
  require_writable(fmt::format("register study '{}'", name));
  if (name.empty()) throw StoreError(path(), "a study needs a name; got ''");
  Transaction transaction(connection_);
  Statement study = connection_.prepare(R"sql(
    INSERT INTO studies (name, definition_path, definition_text, created_at) VALUES (?1, ?2, ?3, ?4)
    ON CONFLICT (name) DO UPDATE SET
      definition_path = excluded.definition_path, definition_text = excluded.definition_text)sql");
  study.bind(1, name).bind(2, definition_path.string()).bind(3, definition_text).bind(4, iso_utc(now()));
  study.run();
  Statement forget = connection_.prepare("DELETE FROM study_nodes WHERE study = ?1");
  forget.bind(1, name);
  forget.run();
  Statement member =
      connection_.prepare("INSERT INTO study_nodes (study, key, position) VALUES (?1, ?2, ?3) ON CONFLICT DO NOTHING");
  std::int64_t position = 0;
  for (const NodeSpec& spec : nodes) {
    NodeSpec node = spec;
    node.study = std::string(name);
    upsert_in_transaction(connection_, node);
    member.reset();
    member.bind(1, name).bind(2, node.key).bind(3, position++);
    member.run();
  }
  require_known_dependencies(connection_);
  transaction.commit();
}

NodeRecord ResultsStore::upsert_node(const NodeSpec& node) {
  require_writable(fmt::format("record node {}", node.key));
  Transaction transaction(connection_);
  upsert_in_transaction(connection_, node);
  require_known_dependencies(connection_);
  std::optional<NodeRecord> stored = read_node_by_key(connection_, node.key);
  transaction.commit();
  return std::move(*stored);
}

std::optional<NodeRecord> ResultsStore::node(std::string_view key) const { return read_node_by_key(connection_, key); }

std::vector<NodeRecord> ResultsStore::nodes(std::string_view study) const {
  Statement statement = connection_.prepare(
      fmt::format("SELECT {} FROM study_nodes AS member JOIN nodes AS n ON n.key = member.key WHERE member.study = ?1 "
                  "ORDER BY member.position",
                  node_columns("n.")));
  statement.bind(1, study);
  std::vector<NodeRecord> found;
  while (statement.step()) found.push_back(read_node(statement, path()));
  return found;
}

// ---- leases --------------------------------------------------------------------------------------

std::optional<NodeRecord> ResultsStore::claim_in_transaction(std::string_view key, std::string_view owner,
                                                             double lease_seconds) {
  const double claimed_at = now();
  Statement claim = connection_.prepare(fmt::format(R"sql(
    UPDATE nodes SET status = 'running', lease_owner = ?2, lease_expires = ?3, attempts = attempts + 1,
                     started_at = ?4, finished_at = NULL, wall_seconds = NULL, failure = NULL
    WHERE key = ?1 AND (status = 'pending' OR (status = 'running' AND lease_expires <= ?5))
    RETURNING {})sql",
                                                    node_columns()));
  claim.bind(1, key)
      .bind(2, owner)
      .bind(3, claimed_at + lease_seconds)
      .bind(4, iso_utc(claimed_at))
      .bind(5, claimed_at);
  if (!claim.step()) return std::nullopt;
  NodeRecord claimed = read_node(claim, path());
  claim.run();  // RETURNING: the update completes with the statement
  return claimed;
}

std::optional<NodeRecord> ResultsStore::claim_node(std::string_view key, std::string_view owner, double lease_seconds) {
  require_writable(fmt::format("claim node {}", key));
  require_lease_arguments(path(), owner, lease_seconds);
  Transaction transaction(connection_);
  std::optional<NodeRecord> claimed = claim_in_transaction(key, owner, lease_seconds);
  transaction.commit();
  return claimed;
}

std::optional<NodeRecord> ResultsStore::claim_next(std::string_view study, std::string_view owner,
                                                   double lease_seconds) {
  require_writable(fmt::format("claim a node of study '{}'", study));
  require_lease_arguments(path(), owner, lease_seconds);
  Transaction transaction(connection_);
  Statement next = connection_.prepare(R"sql(
    SELECT n.key FROM study_nodes AS member
      JOIN nodes AS n ON n.key = member.key
      LEFT JOIN nodes AS dependency ON dependency.key = n.depends_on
    WHERE member.study = ?1
      AND (n.status = 'pending' OR (n.status = 'running' AND n.lease_expires <= ?2))
      AND (n.depends_on IS NULL OR dependency.status = 'done')
    ORDER BY member.position LIMIT 1)sql");
  next.bind(1, study).bind(2, now());
  std::optional<NodeRecord> claimed;
  if (next.step()) {
    const std::string key = next.column_text(0);
    next.run();
    claimed = claim_in_transaction(key, owner, lease_seconds);
  }
  transaction.commit();
  return claimed;
}

bool ResultsStore::renew_lease(std::string_view key, std::string_view owner, double lease_seconds) {
  require_writable(fmt::format("renew the lease on node {}", key));
  require_lease_arguments(path(), owner, lease_seconds);
  Statement renew = connection_.prepare(
      "UPDATE nodes SET lease_expires = ?3 WHERE key = ?1 AND status = 'running' AND lease_owner = ?2");
  renew.bind(1, key).bind(2, owner).bind(3, now() + lease_seconds);
  renew.run();
  return connection_.changes() == 1;
}

void ResultsStore::throw_lease_lost(std::string_view key, std::string_view owner, std::string_view doing) const {
  const std::optional<NodeRecord> stored = read_node_by_key(connection_, key);
  if (!stored) throw StoreError(path(), fmt::format("cannot {} node {}: no such node", doing, key));
  const std::string holder =
      stored->status == NodeStatus::running ? fmt::format(", held by {}", stored->lease_owner) : "";
  throw LeaseLost(path(), fmt::format("cannot {} node {} ('{}'): {} no longer holds it; it is {}{}", doing, key,
                                      stored->label, owner, to_string(stored->status), holder));
}

void ResultsStore::finish_held_node(std::string_view key, std::string_view owner, std::string_view status,
                                    std::string_view failure, std::optional<double> wall_seconds,
                                    std::string_view output_path) {
  Statement finish = connection_.prepare(R"sql(
    UPDATE nodes SET status = ?3, lease_owner = NULL, lease_expires = NULL, finished_at = ?4, wall_seconds = ?5,
                     failure = ?6, output_path = coalesce(?7, output_path)
    WHERE key = ?1 AND status = 'running' AND lease_owner = ?2)sql");
  finish.bind(1, key).bind(2, owner).bind(3, status).bind(4, iso_utc(now())).bind(5, wall_seconds);
  finish.bind_text_or_null(6, failure).bind_text_or_null(7, relative_to(database_folder(path()), output_path));
  finish.run();
  if (connection_.changes() != 1) throw_lease_lost(key, owner, status == "failed" ? "mark as failed" : "complete");
}

void ResultsStore::release_failed(std::string_view key, std::string_view owner, std::string_view reason,
                                  std::optional<double> wall_seconds) {
  require_writable(fmt::format("mark node {} as failed", key));
  Transaction transaction(connection_);
  finish_held_node(key, owner, "failed", reason.empty() ? "failed (no reason given)" : reason, wall_seconds, {});
  transaction.commit();
}

void ResultsStore::release_node(std::string_view key, std::string_view owner, std::string_view reason) {
  require_writable(fmt::format("release node {}", key));
  Transaction transaction(connection_);
  Statement release = connection_.prepare(R"sql(
    UPDATE nodes SET status = 'pending', lease_owner = NULL, lease_expires = NULL, failure = coalesce(?3, failure)
    WHERE key = ?1 AND status = 'running' AND lease_owner = ?2)sql");
  release.bind(1, key).bind(2, owner).bind_text_or_null(3, reason);
  release.run();
  if (connection_.changes() != 1) throw_lease_lost(key, owner, "release");
  transaction.commit();
}

void ResultsStore::complete_case(std::string_view key, std::string_view owner, const CaseRecord& record,
                                 const SummaryRecord& summary, std::span<const SeriesRow> curve,
                                 const NodeOutcome& outcome) {
  require_writable(fmt::format("complete case {}", key));
  if (record.seed > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
    throw StoreError(
        path(), fmt::format("case {}: seed = {} does not fit a SQLite integer (at most 2^63 - 1)", key, record.seed));
  // FULL: a completion stands for hours of computing and happens rarely, so one fsync is cheap.
  Transaction transaction(connection_, Durability::full);
  const std::optional<NodeRecord> stored = read_node_by_key(connection_, key);
  if (stored && stored->kind != NodeKind::triaxial_case)
    throw StoreError(path(), fmt::format("node {} ('{}') is a {} node, not a case: complete it with complete_node", key,
                                         stored->label, stored_text(stored->kind)));
  finish_held_node(key, owner, "done", {}, outcome.wall_seconds, outcome.output_path);

  for (const char* table : {"case_curves", "case_summaries", "cases"}) {
    Statement earlier = connection_.prepare(fmt::format("DELETE FROM {} WHERE key = ?1", table));
    earlier.bind(1, key);
    earlier.run();
  }
  Statement case_row = connection_.prepare(R"sql(
    INSERT INTO cases (key, density, confining_pressure_pa, bond_strength_j_m2, seed, particle_count, fidelity,
                       shear_strain_rate, code_version, build_type, host, started_at, finished_at)
    VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11,
            coalesce(?12, (SELECT started_at FROM nodes WHERE key = ?1)), coalesce(?13, ?14)))sql");
  case_row.bind(1, key)
      .bind(2, record.density)
      .bind(3, record.confining_pressure_pa)
      .bind(4, record.bond_strength_j_m2)
      .bind(5, static_cast<std::int64_t>(record.seed))
      .bind(6, record.particle_count)
      .bind(7, record.fidelity)
      .bind(8, record.shear_strain_rate)
      .bind(9, record.code_version)
      .bind(10, record.build_type)
      .bind(11, record.host)
      .bind_text_or_null(12, record.started_at)
      .bind_text_or_null(13, record.finished_at)
      .bind(14, iso_utc(now()));
  case_row.run();

  Statement summary_row = connection_.prepare(R"sql(
    INSERT INTO case_summaries (key, void_ratio_start_of_shear, bonds_created, bonds_broken, bonds_broken_before_peak,
                                bonds_broken_after_peak, peak_q_pa, peak_sigma1_pa, peak_sigma3_pa, peak_p_pa,
                                peak_axial_strain, critical_p_pa, critical_q_pa, critical_void_ratio,
                                critical_q_slope_pa, critical_e_slope, total_steps, stage_seconds_json,
                                prepared_void_ratio, prepared_contacts, preparation_generation_friction,
                                preparation_gas_velocity, preparation_trim_friction, preparation_steps,
                                preparation_trim_steps)
    VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20, ?21, ?22, ?23,
            ?24, ?25))sql");
  summary_row.bind(1, key)
      .bind(2, summary.void_ratio_start_of_shear)
      .bind(3, summary.bonds_created)
      .bind(4, summary.bonds_broken)
      .bind(5, summary.bonds_broken_before_peak)
      .bind(6, summary.bonds_broken_after_peak)
      .bind(7, summary.peak_q_pa)
      .bind(8, summary.peak_sigma1_pa)
      .bind(9, summary.peak_sigma3_pa)
      .bind(10, summary.peak_p_pa)
      .bind(11, summary.peak_axial_strain)
      .bind(12, summary.critical_p_pa)
      .bind(13, summary.critical_q_pa)
      .bind(14, summary.critical_void_ratio)
      .bind(15, summary.critical_q_slope_pa)
      .bind(16, summary.critical_e_slope)
      .bind(17, summary.total_steps)
      .bind(18, json_number_array(summary.stage_seconds))
      .bind(19, summary.preparation.void_ratio)
      .bind(20, summary.preparation.contacts)
      .bind(21, summary.preparation.generation_friction)
      .bind(22, summary.preparation.gas_velocity)
      .bind(23, summary.preparation.trim_friction)
      .bind(24, summary.preparation.steps)
      .bind(25, summary.preparation.trim_steps);
  summary_row.run();

  Statement curve_row = connection_.prepare(R"sql(
    INSERT INTO case_curves (key, row, axial_strain, volumetric_strain, p_pa, q_pa, void_ratio, bonds_intact,
                             contacts, coordination)
    VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10))sql");
  std::int64_t row_number = 0;
  for (const SeriesRow& row : curve) {
    curve_row.reset();
    curve_row.bind(1, key)
        .bind(2, row_number++)
        .bind(3, row.axial_strain)
        .bind(4, row.volumetric_strain)
        .bind(5, row.mean_stress)
        .bind(6, row.deviator_stress)
        .bind(7, row.void_ratio)
        .bind(8, row.bonds_intact)
        .bind(9, row.contacts)
        .bind(10, row.coordination);
    curve_row.run();
  }
  if (options_.before_completion_commit) options_.before_completion_commit();
  transaction.commit();
}

void ResultsStore::complete_node(std::string_view key, std::string_view owner, const NodeOutcome& outcome) {
  require_writable(fmt::format("complete node {}", key));
  Transaction transaction(connection_, Durability::full);
  const std::optional<NodeRecord> stored = read_node_by_key(connection_, key);
  if (stored && stored->kind == NodeKind::triaxial_case)
    throw StoreError(path(), fmt::format("node {} ('{}') is a case: complete it with complete_case so that its "
                                         "results are stored with it",
                                         key, stored->label));
  finish_held_node(key, owner, "done", {}, outcome.wall_seconds, outcome.output_path);
  if (options_.before_completion_commit) options_.before_completion_commit();
  transaction.commit();
}

std::int64_t ResultsStore::reset_failed(std::string_view study) {
  require_writable(fmt::format("reset the failed nodes of study '{}'", study));
  Transaction transaction(connection_);
  require_study(connection_, study);
  // The failure text stays until the next claim, so a person can still read why it failed.
  Statement reset = connection_.prepare(R"sql(
    UPDATE nodes SET status = 'pending'
    WHERE status = 'failed' AND key IN (SELECT key FROM study_nodes WHERE study = ?1))sql");
  reset.bind(1, study);
  reset.run();
  const std::int64_t count = connection_.changes();
  transaction.commit();
  return count;
}

std::int64_t ResultsStore::reset_interrupted() {
  require_writable("reset interrupted nodes");
  Transaction transaction(connection_);
  Statement reset = connection_.prepare(R"sql(
    UPDATE nodes SET status = 'pending', lease_owner = NULL, lease_expires = NULL
    WHERE status = 'running' AND lease_expires <= ?1)sql");
  reset.bind(1, now());
  reset.run();
  const std::int64_t count = connection_.changes();
  transaction.commit();
  return count;
}

std::vector<NodeRecord> ResultsStore::reset_abandoned(const std::function<bool(const std::string& owner)>& gone) {
  require_writable("reset nodes of processes that are gone");
  Transaction transaction(connection_);
  std::vector<NodeRecord> abandoned;
  {
    Statement running = connection_.prepare("SELECT key FROM nodes WHERE status = 'running' ORDER BY key");
    std::vector<std::string> keys;
    while (running.step()) keys.push_back(running.column_text(0));
    for (const std::string& key : keys) {
      std::optional<NodeRecord> node = read_node_by_key(connection_, key);
      if (node && !node->lease_owner.empty() && gone(node->lease_owner)) abandoned.push_back(std::move(*node));
    }
  }
  for (const NodeRecord& node : abandoned) {
    Statement reset = connection_.prepare(R"sql(
      UPDATE nodes SET status = 'pending', lease_owner = NULL, lease_expires = NULL
      WHERE key = ?1 AND status = 'running' AND lease_owner = ?2)sql");
    reset.bind(1, node.key).bind(2, node.lease_owner);
    reset.run();
  }
  transaction.commit();
  return abandoned;
}

void ResultsStore::mark_done_elsewhere(std::string_view key, std::string_view output_path) {
  require_writable(fmt::format("mark node {} as done elsewhere", key));
  Transaction transaction(connection_);
  Statement mark = connection_.prepare(
      "UPDATE nodes SET status = 'done', output_path = coalesce(?2, output_path) WHERE key = ?1 AND status = "
      "'pending'");
  mark.bind(1, key).bind_text_or_null(2, relative_to(database_folder(path()), output_path));
  mark.run();
  transaction.commit();
}

ShardFold ResultsStore::fold_shard(const std::filesystem::path& shard, const std::filesystem::path& shard_folder) {
  require_writable(fmt::format("fold the shard {}", shard.string()));
  std::error_code error;
  if (!std::filesystem::is_regular_file(shard, error))
    throw StoreError(path(), fmt::format("cannot fold the shard {}: no such file", shard.string()));
  {
    sqlite::Connection probe(shard, sqlite::Connection::Mode::read_only, options_.busy_timeout_seconds);
    const int version = stored_schema_version(probe);
    if (version != kSchemaVersion)
      throw StoreError(path(), fmt::format("cannot fold the shard {}: its schema version is {}, this database's {}",
                                           shard.string(), version, kSchemaVersion));
  }
  Statement attach = connection_.prepare("ATTACH DATABASE ?1 AS shard");
  attach.bind(1, shard.string());
  attach.run();
  struct DetachShard {  // also when the fold throws
    Connection& connection;
    ~DetachShard() {
      try {
        connection.execute("DETACH DATABASE shard");
      } catch (const StoreError&) {  // nothing to do about it on the way out
      }
    }
  } detach{connection_};

  ShardFold fold;
  {
    Transaction transaction(connection_, Durability::full);
    connection_.execute(R"sql(
      DROP TABLE IF EXISTS temp.fold_done;
      DROP TABLE IF EXISTS temp.fold_failed;
      CREATE TEMP TABLE fold_done AS
        SELECT s.key FROM shard.nodes AS s LEFT JOIN main.nodes AS m ON m.key = s.key
        WHERE s.status = 'done' AND s.attempts >= 1 AND (m.key IS NULL OR m.status <> 'done');
      CREATE TEMP TABLE fold_failed AS
        SELECT s.key FROM shard.nodes AS s LEFT JOIN main.nodes AS m ON m.key = s.key
        WHERE s.status = 'failed' AND s.attempts >= 1
          AND (m.key IS NULL OR (m.status IN ('pending', 'failed')
                                 AND coalesce(m.finished_at, m.started_at, '') < coalesce(s.finished_at, '')));
      INSERT INTO main.nodes (key, kind, study, label, parameters_json, depends_on, output_path, checkpoint_path)
        SELECT s.key, s.kind, s.study, s.label, s.parameters_json,
               CASE WHEN s.depends_on IN (SELECT key FROM main.nodes) THEN s.depends_on END,
               s.output_path, s.checkpoint_path
        FROM shard.nodes AS s
        WHERE s.key IN (SELECT key FROM fold_done UNION SELECT key FROM fold_failed)
          AND s.key NOT IN (SELECT key FROM main.nodes);
      UPDATE main.nodes AS m SET
          status = s.status, attempts = m.attempts + s.attempts, failure = s.failure, lease_owner = NULL,
          lease_expires = NULL, started_at = s.started_at, finished_at = s.finished_at,
          wall_seconds = s.wall_seconds, output_path = coalesce(s.output_path, m.output_path)
        FROM shard.nodes AS s
        WHERE m.key = s.key AND m.key IN (SELECT key FROM fold_done UNION SELECT key FROM fold_failed);
      DELETE FROM main.case_curves WHERE key IN (SELECT key FROM fold_done);
      DELETE FROM main.case_summaries WHERE key IN (SELECT key FROM fold_done);
      DELETE FROM main.cases WHERE key IN (SELECT key FROM fold_done);
      INSERT INTO main.cases SELECT * FROM shard.cases WHERE key IN (SELECT key FROM fold_done);
      INSERT INTO main.case_summaries SELECT * FROM shard.case_summaries WHERE key IN (SELECT key FROM fold_done);
      INSERT INTO main.case_curves SELECT * FROM shard.case_curves WHERE key IN (SELECT key FROM fold_done);
    )sql");
    // The run's warnings of every folded node (the analysis' verdicts are made again by `triax fit`).
    const bool shard_has_warnings =
        connection_.scalar_text("SELECT 1 FROM shard.sqlite_schema WHERE type = 'table' AND name = 'case_warnings'")
            .has_value();
    if (shard_has_warnings)
      connection_.execute(R"sql(
        DELETE FROM main.case_warnings
        WHERE source = 'run' AND key IN (SELECT key FROM fold_done UNION SELECT key FROM fold_failed);
        INSERT INTO main.case_warnings (key, study, source, stage, affects, rule, invalidates, message)
          SELECT key, study, source, stage, affects, rule, invalidates, message FROM shard.case_warnings
          WHERE source = 'run' AND key IN (SELECT key FROM fold_done UNION SELECT key FROM fold_failed)
          ORDER BY rowid;
      )sql");
    rebase_folded_paths(shard_folder.empty() ? database_folder(shard) : std::filesystem::absolute(shard_folder));
    fold.done = std::stoll(connection_.scalar_text("SELECT count(*) FROM fold_done").value_or("0"));
    fold.failed = std::stoll(connection_.scalar_text("SELECT count(*) FROM fold_failed").value_or("0"));
    connection_.execute("DROP TABLE temp.fold_done; DROP TABLE temp.fold_failed");
    require_known_dependencies(connection_);
    if (fold.changed()) transaction.commit();
  }
  return fold;
}

void ResultsStore::rebase_folded_paths(const std::filesystem::path& shard_folder) {
  // The shard's paths are relative to its own folder (or absolute); ours to this database's.
  Statement folded = connection_.prepare(R"sql(
    SELECT key, output_path, checkpoint_path FROM shard.nodes
    WHERE key IN (SELECT key FROM fold_done UNION SELECT key FROM fold_failed) ORDER BY key)sql");
  Statement output = connection_.prepare("UPDATE main.nodes SET output_path = ?2 WHERE key = ?1");
  Statement checkpoint =
      connection_.prepare("UPDATE main.nodes SET checkpoint_path = ?2 WHERE key = ?1 AND checkpoint_path = ?3");
  const std::filesystem::path folder = database_folder(path());
  const auto rebased = [&](const std::string& stored) {
    const std::filesystem::path p(stored);
    return relative_to(folder, (p.is_absolute() ? p : shard_folder / p).string());
  };
  while (folded.step()) {
    const std::string key = folded.column_text(0), output_path = folded.column_text(1),
                      checkpoint_path = folded.column_text(2);
    if (!output_path.empty()) {
      output.reset();
      output.bind(1, key).bind(2, rebased(output_path));
      output.run();
    }
    if (!checkpoint_path.empty()) {
      checkpoint.reset();
      checkpoint.bind(1, key).bind(2, rebased(checkpoint_path)).bind(3, checkpoint_path);
      checkpoint.run();
    }
  }
}

std::filesystem::path ResultsStore::located(std::string_view stored_path) const {
  if (stored_path.empty()) return {};
  return (database_folder(path()) / std::filesystem::path(stored_path)).lexically_normal();
}

// ---- the analysis stage --------------------------------------------------------------------------

void ResultsStore::replace_fits(std::string_view study, std::string_view fit_kind, const std::vector<FitRecord>& fits) {
  require_writable(fmt::format("store the {} fits of study '{}'", fit_kind, study));
  Transaction transaction(connection_);
  require_study(connection_, study);
  Statement forget = connection_.prepare("DELETE FROM fits WHERE study = ?1 AND fit_kind = ?2");
  forget.bind(1, study).bind(2, fit_kind);
  forget.run();
  Statement insert = connection_.prepare(R"sql(
    INSERT INTO fits (study, fit_kind, density, bond_strength, parameter, value, standard_error, r_squared, n,
                      details_json)
    VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10))sql");
  for (const FitRecord& fit : fits) {
    insert.reset();
    insert.bind(1, study).bind(2, fit_kind).bind(3, fit.density).bind(4, fit.bond_strength).bind(5, fit.parameter);
    insert.bind(6, fit.value).bind(7, fit.standard_error).bind(8, fit.r_squared);
    if (fit.n)
      insert.bind(9, *fit.n);
    else
      insert.bind_null(9);
    insert.bind(10, or_empty_object(fit.details_json));
    insert.run();
  }
  transaction.commit();
}

namespace {

void insert_case_warnings(const Connection& connection, std::string_view study, std::string_view source,
                          const std::vector<CaseWarningRecord>& warnings) {
  Statement insert = connection.prepare(R"sql(
    INSERT INTO case_warnings (key, study, source, stage, affects, rule, invalidates, message)
    VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8))sql");
  for (const CaseWarningRecord& w : warnings) {
    insert.reset();
    insert.bind(1, w.key).bind_text_or_null(2, study).bind(3, source).bind(4, w.stage).bind(5, w.affects);
    insert.bind(6, w.rule).bind(7, w.invalidates ? 1 : 0).bind(8, w.message);
    insert.run();
  }
}

}  // namespace

void ResultsStore::replace_run_warnings(std::string_view key, const std::vector<CaseWarningRecord>& warnings) {
  require_writable(fmt::format("store the warnings of case {}", key));
  Transaction transaction(connection_);
  Statement forget = connection_.prepare("DELETE FROM case_warnings WHERE key = ?1 AND source = 'run'");
  forget.bind(1, key);
  forget.run();
  insert_case_warnings(connection_, "", "run", warnings);
  transaction.commit();
}

void ResultsStore::replace_analysis_warnings(std::string_view study, const std::vector<CaseWarningRecord>& warnings) {
  require_writable(fmt::format("store the analysis warnings of study '{}'", study));
  Transaction transaction(connection_);
  require_study(connection_, study);
  Statement forget = connection_.prepare("DELETE FROM case_warnings WHERE study = ?1 AND source = 'analysis'");
  forget.bind(1, study);
  forget.run();
  insert_case_warnings(connection_, study, "analysis", warnings);
  transaction.commit();
}

void ResultsStore::replace_correlations(std::string_view study, std::string_view kind,
                                        const std::vector<CorrelationRecord>& correlations) {
  require_writable(fmt::format("store the {} correlations of study '{}'", kind, study));
  Transaction transaction(connection_);
  require_study(connection_, study);
  Statement forget = connection_.prepare("DELETE FROM correlations WHERE study = ?1 AND kind = ?2");
  forget.bind(1, study).bind(2, kind);
  forget.run();
  Statement insert = connection_.prepare(R"sql(
    INSERT INTO correlations (study, kind, density, form, coefficients_json, quality_json, chosen)
    VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7))sql");
  for (const CorrelationRecord& correlation : correlations) {
    insert.reset();
    insert.bind(1, study).bind(2, kind).bind(3, correlation.density).bind(4, correlation.form);
    insert.bind(5, or_empty_object(correlation.coefficients_json)).bind(6, or_empty_object(correlation.quality_json));
    insert.bind(7, correlation.chosen ? 1 : 0);
    insert.run();
  }
  transaction.commit();
}

// ---- reading -------------------------------------------------------------------------------------

QueryResult ResultsStore::query(std::string_view sql) const {
  Statement statement = connection_.prepare(sql);
  if (read_only() && !statement.is_read_only())
    throw StoreError(path(), fmt::format("the database is open read-only (for queries): refusing a statement that "
                                         "would change it: {}",
                                         sql));
  QueryResult result;
  for (int column = 0; column < statement.column_count(); ++column)
    result.columns.push_back(statement.column_name(column));
  while (statement.step()) {
    std::vector<std::string>& row = result.rows.emplace_back();
    for (int column = 0; column < statement.column_count(); ++column)
      row.push_back(statement.column_display_text(column));
  }
  return result;
}

}  // namespace triax
