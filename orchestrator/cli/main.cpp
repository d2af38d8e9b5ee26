// `triax`: one executable, one subcommand per job.
#include <cstdio>
#include <exception>
#include <string>

#include <fmt/format.h>

#include "orchestrator/cli/build_info.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/cli/instruction_sets.h"
#include "orchestrator/study/case_file.h"

namespace {

/// Every command of the table, "study" with each of its commands, as `triax --help` lists them.
void print_help(std::FILE* to) {
  fmt::print(to,
             "triax — DEM triaxial tests of cemented granular materials\n\n"
             "usage: triax COMMAND [ARGS]\n       triax --version | --help\n\ncommands:\n");
  for (const auto& c : triax::cli::commands()) {
    if (c.name != "study") {
      fmt::print(to, "  {:<16} {}\n", c.name, c.summary);
      continue;
    }
    for (const auto& s : triax::cli::study_commands())
      fmt::print(to, "  {:<16} {}\n", fmt::format("study {}", s.name), s.summary);
  }
  fmt::print(to, "\n`triax COMMAND --help` describes a command; the README and docs/ describe the rest.\n");
}

int run_command(const triax::cli::Command& c, const std::string& name, const triax::cli::Arguments& args) {
  try {
    return c.run(args);
  } catch (const triax::cli::UsageError& e) {
    fmt::print(stderr, "triax {}: {}\n", name, e.what());
    if (!e.usage().empty())
      fmt::print(stderr, "\n{}", e.usage());
    else
      fmt::print(stderr, "(`triax {} --help` describes the command)\n", name);
    return 2;
  } catch (const triax::CaseFileError& e) {  // its message names the file, key, value and range
    fmt::print(stderr, "{}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "triax {}: error: {}\n", name, e.what());
    return 1;
  }
}

}  // namespace

int main(int argc, char** argv) {
  triax::cli::require_compiled_instruction_sets();  // also an early constructor: before anything else runs
  if (argc < 2) {
    print_help(stderr);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h") {
    print_help(stdout);
    return 0;
  }
  if (name == "--version") {
    fmt::print("{}", triax::cli::version_text());
    return 0;
  }
  const triax::cli::Arguments args(argv + 2, argv + argc);
  for (const auto& c : triax::cli::commands())
    if (c.name == name) return run_command(c, name, args);
  fmt::print(stderr, "triax: unknown command '{}'\n\n", name);
  print_help(stderr);
  return 2;
}
