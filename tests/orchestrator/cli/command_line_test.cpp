// `triax --help`, `triax --version`, every command's --help and usage errors, run as a user runs
// them. The help is compared with the command table, not with a printed copy of itself.
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "engine/protocol/case_description.h"
#include "orchestrator/cli/command.h"

namespace triax::cli {
namespace {

struct Outcome {
  int code = -1;
  std::string out;  // standard output
  std::string err;  // standard error
};

std::string slurp(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Runs `triax ARGUMENTS` (with `environment` assignments before it, for the shell).
Outcome run_triax(const std::string& arguments, const std::string& environment = "") {
  const std::filesystem::path base =
      std::filesystem::path(::testing::TempDir()) / ("command_line_test_" + std::to_string(::getpid()));
  const std::string out = base.string() + ".out", err = base.string() + ".err";
  const std::string command =
      environment + " '" + TRIAX_EXECUTABLE + "' " + arguments + " > '" + out + "' 2> '" + err + "'";
  const int status = std::system(command.c_str());
  Outcome o{WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return o;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream s(text);
  for (std::string line; std::getline(s, line);) lines.push_back(line);
  return lines;
}

/// The command names of the table as the help must list them: "study" as "study run", ….
std::vector<std::pair<std::string, std::string>> table_entries() {
  std::vector<std::pair<std::string, std::string>> entries;
  for (const Command& c : commands()) {
    if (c.name != "study") {
      entries.emplace_back(std::string(c.name), std::string(c.summary));
      continue;
    }
    for (const Command& s : study_commands())
      entries.emplace_back("study " + std::string(s.name), std::string(s.summary));
  }
  return entries;
}

TEST(CommandLine, HelpListsEveryCommandOfTheTableOnce) {
  const Outcome help = run_triax("--help");
  ASSERT_EQ(help.code, 0) << help.err;
  EXPECT_EQ(help.err, "");
  const std::vector<std::string> lines = lines_of(help.out);
  std::size_t listed = 0;  // lines of the form "  NAME  summary"
  for (const std::string& line : lines)
    if (line.rfind("  ", 0) == 0 && line.size() > 2 && line[2] != ' ') ++listed;
  const auto entries = table_entries();
  EXPECT_EQ(listed, entries.size()) << help.out;
  for (const auto& [name, summary] : entries) {
    std::size_t found = 0;
    for (const std::string& line : lines) {
      const std::string prefix = "  " + name + " ";
      if (line.rfind(prefix, 0) == 0 && line.find(summary) != std::string::npos &&
          line.substr(prefix.size(), line.find(summary) - prefix.size()).find_first_not_of(' ') == std::string::npos)
        ++found;
    }
    EXPECT_EQ(found, 1u) << "`triax --help` lists '" << name << "' " << found << " times:\n" << help.out;
  }
  for (const char* must : {"study submit", "study merge", "study estimate"})
    EXPECT_NE(help.out.find(std::string("  ") + must + " "), std::string::npos) << must;
}

TEST(CommandLine, EveryCommandHasItsOwnHelpOnStandardOutput) {
  for (const auto& [name, summary] : table_entries()) {
    const Outcome help = run_triax(name + " --help");
    EXPECT_EQ(help.code, 0) << name << ": " << help.err;
    EXPECT_EQ(help.err, "") << name;
    EXPECT_NE(help.out.find("usage: triax " + name), std::string::npos) << name << " --help printed:\n" << help.out;
  }
}

TEST(CommandLine, AUsageErrorPrintsTheUsageOnStandardErrorWithCode2) {
  for (const std::string arguments : {"fit", "query only-a-database.sqlite", "study run", "study", "inspect",
                                      "run a.toml b.toml", "study merge", "fit --no-such-option x.sqlite"}) {
    const Outcome wrong = run_triax(arguments);
    EXPECT_EQ(wrong.code, 2) << arguments;
    EXPECT_EQ(wrong.out, "") << arguments;
    const std::string command = arguments.substr(0, arguments.find(' ', arguments.rfind("study", 0) == 0 ? 6 : 0));
    EXPECT_NE(wrong.err.find("usage: triax " + command), std::string::npos)
        << "`triax " << arguments << "` wrote on stderr:\n"
        << wrong.err;
  }
  const Outcome nothing = run_triax("");
  EXPECT_EQ(nothing.code, 2);
  EXPECT_EQ(nothing.out, "");
  EXPECT_NE(nothing.err.find("usage: triax COMMAND"), std::string::npos);
  const Outcome unknown = run_triax("no-such-command");
  EXPECT_EQ(unknown.code, 2);
  EXPECT_NE(unknown.err.find("unknown command 'no-such-command'"), std::string::npos);
}

TEST(CommandLine, VersionNamesVersionCommitModelBuildTypeAndCpuTarget) {
  const Outcome version = run_triax("--version");
  ASSERT_EQ(version.code, 0) << version.err;
  const std::vector<std::string> lines = lines_of(version.out);
  ASSERT_GE(lines.size(), 6u) << version.out;
  EXPECT_EQ(lines[0], std::string("triax ") + TRIAX_TEST_PROJECT_VERSION);
  EXPECT_TRUE(std::regex_match(lines[1], std::regex("commit: ([0-9a-f]{7,40}(-dirty)?|unknown)"))) << lines[1];
  EXPECT_EQ(lines[2], std::string("model: ") + kModelVersion);
  EXPECT_EQ(lines[3], std::string("build type: ") + TRIAX_TEST_BUILD_TYPE);
  EXPECT_TRUE(lines[4].rfind("cpu target: native (", 0) == 0 || lines[4].rfind("cpu target: portable (", 0) == 0)
      << lines[4];
  EXPECT_EQ(lines[5].rfind("instruction sets: ", 0), 0u) << lines[5];
}

}  // namespace
}  // namespace triax::cli
