#pragma once
// A thin RAII layer over the sqlite3 C API: one connection, its prepared statements and its
// transactions. Every failure is thrown as StoreError naming the database file, what was being
// done and SQLite's own message. Not thread-safe: one Connection per thread (a transaction spans
// several calls, so sharing a connection would interleave them).
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "orchestrator/store/store_error.h"

struct sqlite3;
struct sqlite3_stmt;

namespace triax::sqlite {

class Connection;

/// One prepared statement. Parameters are numbered from 1, columns from 0 (as in SQLite).
class Statement {
 public:
  Statement(const Connection& connection, std::string_view sql);
  ~Statement();
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int index, double value);
  Statement& bind(int index, std::int64_t value);
  Statement& bind(int index, int value) { return bind(index, static_cast<std::int64_t>(value)); }
  Statement& bind(int index, std::string_view text);
  Statement& bind(int index, const char* text) { return bind(index, std::string_view(text)); }
  Statement& bind(int index, const std::string& text) { return bind(index, std::string_view(text)); }
  Statement& bind_null(int index);
  /// NULL when absent.
  Statement& bind(int index, const std::optional<double>& value);
  /// NULL when empty: the store keeps "no text" as NULL, never as ''.
  Statement& bind_text_or_null(int index, std::string_view text);

  /// Runs to the next row; false when the statement is done.
  bool step();
  /// Runs to completion, ignoring any rows.
  void run();
  /// Rewinds for another execution with new bindings.
  void reset();

  [[nodiscard]] int column_count() const;
  [[nodiscard]] std::string column_name(int column) const;
  [[nodiscard]] bool is_null(int column) const;
  [[nodiscard]] double column_double(int column) const;
  [[nodiscard]] std::int64_t column_int64(int column) const;
  /// '' for NULL.
  [[nodiscard]] std::string column_text(int column) const;
  [[nodiscard]] std::optional<double> column_optional_double(int column) const;
  /// The value as a person reads it: integers in decimal, reals in their shortest exact form,
  /// text as is, blobs as x'hex', NULL as ''.
  [[nodiscard]] std::string column_display_text(int column) const;
  /// True when the statement cannot change the database (sqlite3_stmt_readonly).
  [[nodiscard]] bool is_read_only() const;

 private:
  [[noreturn]] void fail(std::string_view doing, int result_code) const;
  sqlite3* database_ = nullptr;
  sqlite3_stmt* statement_ = nullptr;
  std::filesystem::path path_;  // for errors
  std::string sql_;             // for errors
};

class Connection {
 public:
  enum class Mode { read_write_create, read_only };

  /// Opens (read_write_create: creating the file if absent). A statement that finds the database
  /// locked by another connection retries for up to busy_timeout_seconds before failing.
  Connection(const std::filesystem::path& path, Mode mode, double busy_timeout_seconds);
  ~Connection();
  Connection(Connection&& other) noexcept;
  Connection& operator=(Connection&& other) noexcept;
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  /// Runs one or more statements that return no rows of interest.
  void execute(std::string_view sql);
  [[nodiscard]] Statement prepare(std::string_view sql) const { return Statement(*this, sql); }
  /// The value of the first column of the first row (or nothing when there is no row).
  [[nodiscard]] std::optional<std::string> scalar_text(std::string_view sql) const;

  /// Rows changed by the last INSERT, UPDATE or DELETE.
  [[nodiscard]] std::int64_t changes() const;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }
  [[nodiscard]] Mode mode() const { return mode_; }
  [[nodiscard]] sqlite3* handle() const { return database_; }

  /// Throws StoreError "<path>: <doing>: <SQLite's message> (<error name>)".
  [[noreturn]] void fail(std::string_view doing, int result_code) const;

 private:
  struct BusyWait;
  sqlite3* database_ = nullptr;
  std::filesystem::path path_;
  Mode mode_ = Mode::read_only;
  std::unique_ptr<BusyWait> busy_wait_;  // on the heap: SQLite keeps its address
};

/// How hard a commit insists on reaching the disk (PRAGMA synchronous in WAL mode).
enum class Durability {
  /// synchronous=NORMAL: a commit survives a crash of the process, and the database stays
  /// consistent after a power loss, which may however undo the last few commits.
  normal,
  /// synchronous=FULL: the commit is on the disk (the WAL is fsynced) when commit() returns.
  full,
};

/// BEGIN IMMEDIATE ... COMMIT, rolled back when destroyed uncommitted (an exception on the way).
/// IMMEDIATE takes the write lock at BEGIN: two writers wait for each other (busy timeout)
/// instead of both reading a row and both deciding to change it.
class Transaction {
 public:
  explicit Transaction(Connection& connection, Durability durability = Durability::normal);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  void restore_durability() noexcept;
  Connection& connection_;
  Durability durability_;
  bool open_ = false;
};

}  // namespace triax::sqlite
