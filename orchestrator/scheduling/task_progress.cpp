#include "orchestrator/scheduling/task_progress.h"

#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <stdexcept>

#include <fmt/format.h>

namespace triax {
namespace {

/// One line per value: a newline in a value would start a new entry.
std::string one_line(std::string text) {
  for (char& c : text)
    if (c == '\n' || c == '\r') c = ' ';
  return text;
}

}  // namespace

double unix_now() { return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count(); }

void write_task_progress(const std::filesystem::path& path, const TaskProgress& progress) {
  const std::filesystem::path temporary = path.string() + fmt::format(".{}.tmp", ::getpid());
  {
    std::ofstream out(temporary, std::ios::trunc);
    if (!out) throw std::runtime_error(fmt::format("{}: cannot write the progress file", temporary.string()));
    out << "task=" << one_line(progress.task) << '\n'
        << "state=" << one_line(progress.state) << '\n'
        << "host=" << one_line(progress.host) << '\n'
        << "pid=" << progress.pid << '\n'
        << "job_id=" << one_line(progress.job_id) << '\n'
        << "nodes=" << progress.nodes << '\n'
        << "done=" << progress.done << '\n'
        << "failed=" << progress.failed << '\n'
        << "running=" << one_line(progress.running) << '\n'
        << "message=" << one_line(progress.message) << '\n'
        << fmt::format("started_unix={:.3f}\nupdated_unix={:.3f}\n", progress.started_unix, progress.updated_unix);
    if (!out.flush()) throw std::runtime_error(fmt::format("{}: cannot write the progress file", temporary.string()));
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error)
    throw std::runtime_error(
        fmt::format("{}: cannot move the progress file into place: {}", path.string(), error.message()));
}

std::optional<TaskProgress> read_task_progress(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::map<std::string, std::string> values;
  std::string line;
  while (std::getline(in, line)) {
    const auto equals = line.find('=');
    if (equals != std::string::npos) values[line.substr(0, equals)] = line.substr(equals + 1);
  }
  const auto number = [&](const char* name) {
    try {
      return values.count(name) ? std::stod(values[name]) : 0.0;
    } catch (const std::exception&) {
      return 0.0;
    }
  };
  TaskProgress progress;
  progress.task = values["task"];
  progress.state = values["state"];
  progress.host = values["host"];
  progress.pid = static_cast<std::int64_t>(number("pid"));
  progress.job_id = values["job_id"];
  progress.nodes = static_cast<std::int64_t>(number("nodes"));
  progress.done = static_cast<std::int64_t>(number("done"));
  progress.failed = static_cast<std::int64_t>(number("failed"));
  progress.running = values["running"];
  progress.message = values["message"];
  progress.started_unix = number("started_unix");
  progress.updated_unix = number("updated_unix");
  return progress;
}

}  // namespace triax
