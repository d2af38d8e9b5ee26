#include "orchestrator/cli/arguments.h"

#include <fmt/format.h>

namespace triax::cli {

OptionReader::OptionReader(const Arguments& args, std::set<std::string> with_value, std::set<std::string> flags) {
  for (std::size_t k = 0; k < args.size(); ++k) {
    const std::string& a = args[k];
    if (a.rfind("--", 0) != 0) {
      positionals_.push_back(a);
      continue;
    }
    std::string name = a.substr(2), inline_value;
    const auto eq = name.find('=');
    const bool has_inline = eq != std::string::npos;
    if (has_inline) {
      inline_value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (with_value.count(name)) {
      if (has_inline) {
        values_[name] = inline_value;
      } else {
        if (k + 1 >= args.size()) throw UsageError(fmt::format("option --{} needs a value", name));
        values_[name] = args[++k];
      }
    } else if (flags.count(name) && !has_inline) {
      flags_seen_.insert(name);
    } else {
      throw UsageError(fmt::format("unknown option --{}", name));
    }
  }
}

std::optional<OptionReader> read_command_line(const Arguments& args, const CommandLine& line) {
  std::set<std::string> flags = line.flags;
  flags.insert("help");
  std::optional<OptionReader> options;
  try {
    options.emplace(args, line.with_value, flags);
  } catch (const UsageError& e) {
    throw UsageError(e.what(), line.usage);
  }
  if (options->flag("help")) {
    fmt::print("{}", line.usage);
    return std::nullopt;
  }
  const std::size_t count = options->positionals().size();
  if (count < line.min_positionals || count > line.max_positionals)
    throw UsageError(!line.wrong_positionals.empty() ? line.wrong_positionals
                     : count > 0 ? fmt::format("unexpected argument '{}'", options->positionals().back())
                                 : std::string("missing arguments"),
                     line.usage);
  return options;
}

std::optional<std::string> OptionReader::value(const std::string& name) const {
  const auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

double OptionReader::number(const std::string& name, double fallback) const {
  const auto v = value(name);
  if (!v) return fallback;
  try {
    std::size_t used = 0;
    const double x = std::stod(*v, &used);
    if (used == v->size()) return x;
  } catch (const std::exception&) {
  }
  throw UsageError(fmt::format("--{} expects a number, got '{}'", name, *v));
}

long long OptionReader::integer(const std::string& name, long long fallback) const {
  const auto v = value(name);
  if (!v) return fallback;
  try {
    std::size_t used = 0;
    const long long x = std::stoll(*v, &used);
    if (used == v->size()) return x;
  } catch (const std::exception&) {
  }
  throw UsageError(fmt::format("--{} expects an integer, got '{}'", name, *v));
}

}  // namespace triax::cli
