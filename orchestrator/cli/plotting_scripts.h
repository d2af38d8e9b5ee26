#pragma once
// The matplotlib scripts of orchestrator/plotting/, run with Debian's /usr/bin/python3 (which sees
// the python3-matplotlib, -h5py and -numpy packages), and the small file helpers the commands
// that call them share.
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace triax::cli {

/// orchestrator/plotting/`name` of this source tree; throws UsageError naming it when missing.
std::filesystem::path plotting_script(std::string_view name);

/// Runs `python3 script arguments...` (no shell: paths pass as they are) and waits; throws when
/// it cannot start or exits with a failure, naming `what` it was drawing.
void run_plotting_script(std::string_view name, const std::vector<std::string>& arguments, std::string_view what);

/// This process's executable (for scripts that call back into `triax`).
std::filesystem::path own_executable();

/// Writes `text` to `file` through a temporary sibling renamed at the end: nothing half-written.
void write_file_atomically(const std::filesystem::path& file, std::string_view text);

/// One CSV field: quoted (with doubled quotes) when it holds a comma, a quote or a line break.
std::string csv_field(std::string_view text);

}  // namespace triax::cli
