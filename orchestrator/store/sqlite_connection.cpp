#include "orchestrator/store/sqlite_connection.h"

#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <thread>
#include <utility>

#include <fmt/format.h>

namespace triax::sqlite {
namespace {

/// The statement on one line and not too long, to name it in an error.
std::string excerpt(std::string_view sql) {
  std::string line;
  for (const char c : sql) {
    const bool blank = c == '\n' || c == '\r' || c == '\t' || c == ' ';
    if (blank && (line.empty() || line.back() == ' ')) continue;
    line += blank ? ' ' : c;
  }
  while (!line.empty() && line.back() == ' ') line.pop_back();
  constexpr std::size_t kLongest = 160;
  if (line.size() > kLongest) line = line.substr(0, kLongest) + "...";
  return line;
}

/// For a database that cannot be written or opened: which of the file and its folder is not
/// writable. SQLite keeps its journal (-wal and -shm, or -journal) beside the database, so the
/// folder must be writable as well as the file.
std::string writability(const std::filesystem::path& path) {
  std::filesystem::path folder = path.parent_path();
  if (folder.empty()) folder = ".";
  if (::access(path.c_str(), F_OK) == 0 && ::access(path.c_str(), W_OK) != 0)
    return fmt::format("; the file is not writable ({})", std::strerror(errno));
  if (::access(folder.c_str(), W_OK) != 0)
    return fmt::format(
        "; its folder {} is not writable ({}): SQLite writes its journal files (-wal, -shm) beside the "
        "database, so the folder must be writable too",
        folder.string(), std::strerror(errno));
  return {};
}

[[noreturn]] void throw_error(sqlite3* database, const std::filesystem::path& path, std::string_view doing,
                              int result_code) {
  const char* message = database ? sqlite3_errmsg(database) : sqlite3_errstr(result_code);
  const char* code_name = sqlite3_errstr(result_code);
  const int primary = result_code & 0xff;
  const std::string where = primary == SQLITE_READONLY || primary == SQLITE_CANTOPEN ? writability(path) : "";
  if (std::string_view(message) == code_name) throw StoreError(path, fmt::format("{}: {}{}", doing, message, where));
  throw StoreError(path, fmt::format("{}: {} ({}){}", doing, message, code_name, where));
}

}  // namespace

// ---- Statement -----------------------------------------------------------------------------------

Statement::Statement(const Connection& connection, std::string_view sql)
    : database_(connection.handle()), path_(connection.path()), sql_(sql) {
  const char* tail = nullptr;
  const int result = sqlite3_prepare_v2(database_, sql_.data(), static_cast<int>(sql_.size()), &statement_, &tail);
  if (result != SQLITE_OK) throw_error(database_, path_, fmt::format("cannot prepare \"{}\"", excerpt(sql_)), result);
  if (statement_ == nullptr) throw StoreError(path_, fmt::format("no SQL statement in \"{}\"", excerpt(sql_)));
  // One statement per Statement: text after it would silently never run.
  const std::string_view rest(tail, static_cast<std::size_t>(sql_.data() + sql_.size() - tail));
  if (rest.find_first_not_of(" \t\r\n;") != std::string_view::npos) {
    sqlite3_finalize(statement_);
    statement_ = nullptr;
    throw StoreError(path_, fmt::format("one SQL statement at a time: \"{}\" follows the first one", excerpt(rest)));
  }
}

Statement::~Statement() { sqlite3_finalize(statement_); }

Statement::Statement(Statement&& other) noexcept
    : database_(std::exchange(other.database_, nullptr)),
      statement_(std::exchange(other.statement_, nullptr)),
      path_(std::move(other.path_)),
      sql_(std::move(other.sql_)) {}

Statement& Statement::operator=(Statement&& other) noexcept {
  if (this != &other) {
    sqlite3_finalize(statement_);
    database_ = std::exchange(other.database_, nullptr);
    statement_ = std::exchange(other.statement_, nullptr);
    path_ = std::move(other.path_);
    sql_ = std::move(other.sql_);
  }
  return *this;
}

void Statement::fail(std::string_view doing, int result_code) const {
  throw_error(database_, path_, fmt::format("{} \"{}\"", doing, excerpt(sql_)), result_code);
}

Statement& Statement::bind(int index, double value) {
  if (const int result = sqlite3_bind_double(statement_, index, value); result != SQLITE_OK)
    fail(fmt::format("cannot bind parameter {} of", index), result);
  return *this;
}

Statement& Statement::bind(int index, std::int64_t value) {
  if (const int result = sqlite3_bind_int64(statement_, index, value); result != SQLITE_OK)
    fail(fmt::format("cannot bind parameter {} of", index), result);
  return *this;
}

Statement& Statement::bind(int index, std::string_view text) {
  const int result = sqlite3_bind_text64(statement_, index, text.data(), text.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
  if (result != SQLITE_OK) fail(fmt::format("cannot bind parameter {} of", index), result);
  return *this;
}

Statement& Statement::bind_null(int index) {
  if (const int result = sqlite3_bind_null(statement_, index); result != SQLITE_OK)
    fail(fmt::format("cannot bind parameter {} of", index), result);
  return *this;
}

Statement& Statement::bind(int index, const std::optional<double>& value) {
  return value ? bind(index, *value) : bind_null(index);
}

Statement& Statement::bind_text_or_null(int index, std::string_view text) {
  return text.empty() ? bind_null(index) : bind(index, text);
}

bool Statement::step() {
  const int result = sqlite3_step(statement_);
  if (result == SQLITE_ROW) return true;
  if (result == SQLITE_DONE) return false;
  fail("cannot run", result);
}

void Statement::run() {
  while (step()) {
  }
}

void Statement::reset() {
  sqlite3_reset(statement_);
  sqlite3_clear_bindings(statement_);
}

int Statement::column_count() const { return sqlite3_column_count(statement_); }

std::string Statement::column_name(int column) const {
  const char* name = sqlite3_column_name(statement_, column);
  return name ? name : "";
}

bool Statement::is_null(int column) const { return sqlite3_column_type(statement_, column) == SQLITE_NULL; }

double Statement::column_double(int column) const { return sqlite3_column_double(statement_, column); }

std::int64_t Statement::column_int64(int column) const { return sqlite3_column_int64(statement_, column); }

std::string Statement::column_text(int column) const {
  const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(statement_, column));
  if (text == nullptr) return {};
  return std::string(text, static_cast<std::size_t>(sqlite3_column_bytes(statement_, column)));
}

std::optional<double> Statement::column_optional_double(int column) const {
  if (is_null(column)) return std::nullopt;
  return column_double(column);
}

std::string Statement::column_display_text(int column) const {
  switch (sqlite3_column_type(statement_, column)) {
    case SQLITE_NULL:
      return {};
    case SQLITE_INTEGER:
      return fmt::format("{}", column_int64(column));
    case SQLITE_FLOAT:
      return fmt::format("{}", column_double(column));  // shortest text that reads back to the same double
    case SQLITE_BLOB: {
      const auto* bytes = static_cast<const unsigned char*>(sqlite3_column_blob(statement_, column));
      const int size = sqlite3_column_bytes(statement_, column);
      std::string hex = "x'";
      for (int k = 0; k < size; ++k) hex += fmt::format("{:02x}", bytes[k]);
      return hex + "'";
    }
    default:
      return column_text(column);
  }
}

bool Statement::is_read_only() const { return sqlite3_stmt_readonly(statement_) != 0; }

// ---- Connection ----------------------------------------------------------------------------------

/// How a connection waits for another's lock. SQLite's own busy_timeout sleeps in steps of up to
/// 100 ms; locks here are held for well under a millisecond, so retry soon and often instead.
struct Connection::BusyWait {
  std::chrono::duration<double> timeout;
  std::chrono::steady_clock::time_point first_try;

  static int retry(void* self, int retries_so_far) {
    auto& wait = *static_cast<BusyWait*>(self);
    const auto now = std::chrono::steady_clock::now();
    if (retries_so_far == 0) wait.first_try = now;
    if (now - wait.first_try >= wait.timeout) return 0;  // give up: the statement fails with SQLITE_BUSY
    const auto pause = std::chrono::microseconds(std::min(20 << std::min(retries_so_far, 8), 2000));
    std::this_thread::sleep_for(pause);  // 20 µs doubling up to 2 ms
    return 1;
  }
};

Connection::Connection(const std::filesystem::path& path, Mode mode, double busy_timeout_seconds)
    : path_(path),
      mode_(mode),
      busy_wait_(std::make_unique<BusyWait>(BusyWait{std::chrono::duration<double>(busy_timeout_seconds), {}})) {
  const int flags = mode == Mode::read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE;
  const int result = sqlite3_open_v2(path.c_str(), &database_, flags | SQLITE_OPEN_NOMUTEX, nullptr);
  if (result != SQLITE_OK) {
    const std::string message = database_ ? sqlite3_errmsg(database_) : sqlite3_errstr(result);
    sqlite3_close_v2(database_);
    database_ = nullptr;
    const int primary = result & 0xff;
    throw StoreError(path,
                     fmt::format("cannot open the results database: {}{}", message,
                                 primary == SQLITE_READONLY || primary == SQLITE_CANTOPEN ? writability(path) : ""));
  }
  sqlite3_extended_result_codes(database_, 1);
  sqlite3_busy_handler(database_, &BusyWait::retry, busy_wait_.get());
}

Connection::~Connection() { sqlite3_close_v2(database_); }

Connection::Connection(Connection&& other) noexcept
    : database_(std::exchange(other.database_, nullptr)),
      path_(std::move(other.path_)),
      mode_(other.mode_),
      busy_wait_(std::move(other.busy_wait_)) {}

Connection& Connection::operator=(Connection&& other) noexcept {
  if (this != &other) {
    sqlite3_close_v2(database_);
    database_ = std::exchange(other.database_, nullptr);
    path_ = std::move(other.path_);
    mode_ = other.mode_;
    busy_wait_ = std::move(other.busy_wait_);
  }
  return *this;
}

void Connection::execute(std::string_view sql) {
  const std::string text(sql);
  char* message = nullptr;
  const int result = sqlite3_exec(database_, text.c_str(), nullptr, nullptr, &message);
  if (result != SQLITE_OK) {
    const std::string reason = message ? message : sqlite3_errstr(result);
    sqlite3_free(message);
    throw StoreError(path_, fmt::format("cannot run \"{}\": {}", excerpt(sql), reason));
  }
}

std::optional<std::string> Connection::scalar_text(std::string_view sql) const {
  Statement statement(*this, sql);
  if (!statement.step()) return std::nullopt;
  return statement.column_text(0);
}

std::int64_t Connection::changes() const { return sqlite3_changes64(database_); }

void Connection::fail(std::string_view doing, int result_code) const {
  throw_error(database_, path_, doing, result_code);
}

// ---- Transaction ---------------------------------------------------------------------------------

Transaction::Transaction(Connection& connection, Durability durability)
    : connection_(connection), durability_(durability) {
  // synchronous cannot change inside a transaction: set it for this one before BEGIN.
  if (durability_ == Durability::full) connection_.execute("PRAGMA synchronous = FULL");
  try {
    connection_.execute("BEGIN IMMEDIATE");
  } catch (...) {
    restore_durability();
    throw;
  }
  open_ = true;
}

Transaction::~Transaction() {
  if (open_) sqlite3_exec(connection_.handle(), "ROLLBACK", nullptr, nullptr, nullptr);
  restore_durability();
}

void Transaction::commit() {
  connection_.execute("COMMIT");
  open_ = false;
  restore_durability();
}

void Transaction::restore_durability() noexcept {
  if (durability_ == Durability::full) {
    sqlite3_exec(connection_.handle(), "PRAGMA synchronous = NORMAL", nullptr, nullptr, nullptr);
    durability_ = Durability::normal;
  }
}

}  // namespace triax::sqlite
