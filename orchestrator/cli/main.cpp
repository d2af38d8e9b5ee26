// `triax`: one executable, one subcommand per job.
#include <cstdio>
#include <exception>
#include <string>

#include <fmt/format.h>

#include "orchestrator/cli/command.h"
#include "orchestrator/study/case_file.h"

namespace {

void print_help() {
  fmt::print("triax — DEM triaxial tests of cemented granular materials\n\nusage: triax COMMAND [ARGS]\n\n");
  for (const auto& c : triax::cli::commands()) fmt::print("  {:<16} {}\n", c.name, c.summary);
  fmt::print("\n`triax COMMAND --help` describes a command.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    print_help();
    return argc < 2 ? 2 : 0;
  }
  const std::string name = argv[1];
  triax::cli::Arguments args(argv + 2, argv + argc);
  for (const auto& c : triax::cli::commands()) {
    if (c.name != name) continue;
    try {
      return c.run(args);
    } catch (const triax::cli::UsageError& e) {
      fmt::print(stderr, "triax {}: {}\n", name, e.what());
      return 2;
    } catch (const triax::CaseFileError& e) {  // its message names the file, key, value and range
      fmt::print(stderr, "{}\n", e.what());
      return 2;
    } catch (const std::exception& e) {
      fmt::print(stderr, "triax {}: error: {}\n", name, e.what());
      return 1;
    }
  }
  fmt::print(stderr, "triax: unknown command '{}'\n\n", name);
  print_help();
  return 2;
}
