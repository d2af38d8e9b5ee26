#pragma once
// A small option reader for the subcommands: `--name value`, `--flag`, positionals.
#include <cstddef>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "orchestrator/cli/command.h"

namespace triax::cli {

class OptionReader {
 public:
  /// `with_value`: options taking a value; `flags`: options without.
  OptionReader(const Arguments& args, std::set<std::string> with_value, std::set<std::string> flags);

  [[nodiscard]] const std::vector<std::string>& positionals() const { return positionals_; }
  [[nodiscard]] bool flag(const std::string& name) const { return flags_seen_.count(name) > 0; }
  [[nodiscard]] std::optional<std::string> value(const std::string& name) const;
  [[nodiscard]] double number(const std::string& name, double fallback) const;
  [[nodiscard]] long long integer(const std::string& name, long long fallback) const;

 private:
  std::vector<std::string> positionals_;
  std::map<std::string, std::string> values_;
  std::set<std::string> flags_seen_;
};

/// A command's line, one value per command: its --help and its usage errors both come from it.
struct CommandLine {
  std::string usage;                      ///< "usage: triax NAME …\n" and what the command does
  std::set<std::string> with_value = {};  ///< options that take a value (--name V or --name=V)
  std::set<std::string> flags = {};       ///< options without a value (--help is always one)
  std::size_t min_positionals = 0;        ///< arguments that are not options: at least …
  std::size_t max_positionals = 0;        ///< … and at most
  std::string wrong_positionals = "";     ///< the error for another count, e.g. "expected one results database"
};

/// Reads `args` as `line` says. --help: prints the usage on standard output and returns nothing
/// (the command then returns 0). An unknown option, an option without its value or a wrong count
/// of positionals throws UsageError carrying the usage, which `triax` prints on standard error
/// (rc 2).
std::optional<OptionReader> read_command_line(const Arguments& args, const CommandLine& line);

/// The results database a `triax study` command means: --db, else FILE_OR_DB itself when it is a
/// database (.sqlite, .db), else <--results or "results">/<the study's name>.sqlite.
std::filesystem::path study_database(const std::string& file_or_db, const OptionReader& options);

}  // namespace triax::cli
