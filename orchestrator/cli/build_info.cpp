#include "orchestrator/cli/build_info.h"

#include <fmt/format.h>

#include "engine/protocol/case_description.h"
#include "orchestrator/cli/instruction_sets.h"
#include "triax_git_commit.h"  // generated at every build (cmake/write_git_commit.cmake)

#ifndef TRIAX_VERSION
#define TRIAX_VERSION "unknown"
#endif
#ifndef TRIAX_BUILD_TYPE
#define TRIAX_BUILD_TYPE "unknown"
#endif

namespace triax::cli {

BuildInfo build_info() {
  BuildInfo info{TRIAX_VERSION, TRIAX_GIT_COMMIT, kModelVersion, TRIAX_BUILD_TYPE, kCompiledTarget, ""};
  for (std::size_t k = 0; k < kCompiledInstructionSetCount; ++k) {
    if (k > 0) info.instruction_sets += ' ';
    info.instruction_sets += kCompiledInstructionSets[k];
  }
  return info;
}

std::string version_text() {
  const BuildInfo info = build_info();
  return fmt::format("triax {}\ncommit: {}\nmodel: {}\nbuild type: {}\ncpu target: {}\ninstruction sets: {}\n",
                     info.version, info.commit, info.model_version, info.build_type, info.target,
                     info.instruction_sets.empty() ? "baseline x86-64 only" : info.instruction_sets);
}

}  // namespace triax::cli
