#include "orchestrator/cli/plotting_scripts.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

#include "orchestrator/cli/command.h"

extern char** environ;

namespace triax::cli {

std::filesystem::path plotting_script(std::string_view name) {
  const std::filesystem::path script = std::filesystem::path(TRIAX_SOURCE_DIR) / "orchestrator" / "plotting" / name;
  if (!std::filesystem::exists(script))
    throw UsageError(fmt::format("the plotting script {} is missing", script.string()));
  return script;
}

void run_plotting_script(std::string_view name, const std::vector<std::string>& arguments, std::string_view what) {
  const std::string python = "/usr/bin/python3";
  if (!std::filesystem::exists(python))
    throw UsageError(
        fmt::format("{} is missing: install python3-matplotlib, python3-h5py and python3-numpy "
                    "(scripts/install-deps.sh)",
                    python));
  std::vector<std::string> argv_strings = {python, plotting_script(name).string()};
  argv_strings.insert(argv_strings.end(), arguments.begin(), arguments.end());
  std::vector<char*> argv;
  for (std::string& s : argv_strings) argv.push_back(s.data());
  argv.push_back(nullptr);
  std::fflush(stdout);
  std::fflush(stderr);
  pid_t child = 0;
  if (const int error = posix_spawn(&child, python.c_str(), nullptr, nullptr, argv.data(), environ); error != 0)
    throw std::runtime_error(fmt::format("cannot run {}: {}", python, std::strerror(error)));
  int status = 0;
  while (waitpid(child, &status, 0) < 0) {
    if (errno != EINTR) throw std::runtime_error(fmt::format("waiting for {} failed", name));
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error(fmt::format("{} failed to draw {}", name, what));
}

std::filesystem::path own_executable() { return std::filesystem::read_symlink("/proc/self/exe"); }

void write_file_atomically(const std::filesystem::path& file, std::string_view text) {
  const std::filesystem::path partial = file.string() + fmt::format(".partial-{}", ::getpid());
  {
    std::ofstream out(partial, std::ios::binary);
    if (!out) throw UsageError(fmt::format("cannot write {}: {}", file.string(), std::strerror(errno)));
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    if (!out) {
      std::filesystem::remove(partial);
      throw std::runtime_error(fmt::format("writing {} failed", file.string()));
    }
  }
  std::filesystem::rename(partial, file);
}

std::string csv_field(std::string_view text) {
  if (text.find_first_of(",\"\n\r") == std::string_view::npos) return std::string(text);
  std::string quoted = "\"";
  for (char c : text) {
    if (c == '"') quoted += '"';
    quoted += c;
  }
  return quoted + "\"";
}

}  // namespace triax::cli
