#pragma once
// What this executable is: `triax --version`, and the provenance a run records.
#include <string>

namespace triax::cli {

struct BuildInfo {
  std::string version;           ///< the project's version (CMake's project(VERSION))
  std::string commit;            ///< git commit of the sources at build time ("<hash>[-dirty]"), or "unknown"
  std::string model_version;     ///< kModelVersion: the physics the results belong to
  std::string build_type;        ///< CMAKE_BUILD_TYPE
  std::string target;            ///< "native (-march=native)" or "portable (…)": which CPUs it runs on
  std::string instruction_sets;  ///< the extensions it needs, space-separated ("" for baseline x86-64)
};

BuildInfo build_info();

/// The text `triax --version` prints: one "name: value" line per field after the first line.
std::string version_text();

}  // namespace triax::cli
