// The start-up refusal on a CPU that lacks what the build was compiled for (orchestrator/cli/
// cpu_guard.cpp): its logic on a pretended CPU, and the real executable told that its CPU lacks
// an extension it needs.
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "orchestrator/cli/instruction_sets.h"

namespace triax::cli {
namespace {

bool lacks_avx2_and_fma(const char* name) { return std::strcmp(name, "avx2") != 0 && std::strcmp(name, "fma") != 0; }
bool has_everything(const char*) { return true; }

TEST(CpuGuard, NamesExactlyTheMissingExtensions) {
  const char* const required[] = {"sse4.2", "avx", "avx2", "fma", "bmi2"};
  char message[1024];
  EXPECT_EQ(describe_missing_instruction_sets(required, 5, lacks_avx2_and_fma, message, sizeof message), 2u);
  const std::string text = message;
  EXPECT_NE(text.find("lacks the instruction-set extensions avx2, fma that this build"), std::string::npos) << text;
  EXPECT_EQ(text.find("bmi2"), std::string::npos) << text;
  EXPECT_NE(text.find("--preset portable"), std::string::npos) << text;

  EXPECT_EQ(describe_missing_instruction_sets(required, 5, has_everything, message, sizeof message), 0u);
  EXPECT_STREQ(message, "");
  const char* const only_avx2[] = {"avx2"};
  EXPECT_EQ(describe_missing_instruction_sets(only_avx2, 1, lacks_avx2_and_fma, message, sizeof message), 1u);
  EXPECT_NE(std::string(message).find("extension avx2 that"), std::string::npos) << message;
}

TEST(CpuGuard, AShortBufferIsCutAndTerminated) {
  const char* const required[] = {"avx2", "fma"};
  char message[16];
  std::memset(message, 'x', sizeof message);
  EXPECT_EQ(describe_missing_instruction_sets(required, 2, lacks_avx2_and_fma, message, sizeof message), 2u);
  EXPECT_EQ(std::strlen(message), sizeof message - 1);
}

TEST(CpuGuard, KnowsEveryExtensionTheBuildNeedsAndThisCpuHasThem) {
  for (std::size_t k = 0; k < kCompiledInstructionSetCount; ++k) {
    EXPECT_TRUE(instruction_set_known(kCompiledInstructionSets[k])) << kCompiledInstructionSets[k];
    EXPECT_TRUE(cpu_has_instruction_set(kCompiledInstructionSets[k])) << kCompiledInstructionSets[k];
  }
  EXPECT_FALSE(instruction_set_known("no-such-extension"));
  EXPECT_FALSE(cpu_has_instruction_set("no-such-extension"));
}

std::string slurp(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(CpuGuard, TriaxRefusesToStartWhenItsCpuLacksAnExtensionItNeeds) {
  if (kCompiledInstructionSetCount == 0) GTEST_SKIP() << "a baseline x86-64 build needs no extension";
  const std::string lacking = kCompiledInstructionSets[kCompiledInstructionSetCount - 1];
  const std::string base =
      (std::filesystem::path(::testing::TempDir()) / ("cpu_guard_test_" + std::to_string(::getpid()))).string();
  const std::string command = "TRIAX_ASSUME_CPU_LACKS=" + lacking + " '" + TRIAX_EXECUTABLE + "' --version > '" + base +
                              ".out' 2> '" + base + ".err'";
  const int status = std::system(command.c_str());
  const std::string out = slurp(base + ".out"), err = slurp(base + ".err");
  std::filesystem::remove(base + ".out");
  std::filesystem::remove(base + ".err");
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  EXPECT_EQ(out, "") << "it ran although its CPU lacks " << lacking;
  EXPECT_NE(err.find("lacks the instruction-set extension " + lacking + " that"), std::string::npos) << err;
}

}  // namespace
}  // namespace triax::cli
