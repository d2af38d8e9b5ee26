#include "orchestrator/cluster/slurm.h"

#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

extern char** environ;

namespace triax::cluster {
namespace {

/// The fields between separators, an empty last one included ("a|b|" has three).
std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts(1);
  for (char c : text) {
    if (c == separator)
      parts.emplace_back();
    else
      parts.back() += c;
  }
  return parts;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  for (std::string& line : split(text, '\n'))
    if (!line.empty()) lines.push_back(std::move(line));
  return lines;
}

std::string trimmed(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ' || text.back() == '\r')) text.pop_back();
  return text;
}

std::string joined(const std::vector<std::string>& parts, const char* separator) {
  std::string text;
  for (const std::string& part : parts) text += (text.empty() ? "" : separator) + part;
  return text;
}

}  // namespace

CommandOutput run_command(const std::vector<std::string>& argv) {
  CommandOutput output;
  if (argv.empty()) return output;
  // Close-on-exec: a command another thread starts meanwhile must not inherit these pipes.
  int out_pipe[2], err_pipe[2];
  if (pipe2(out_pipe, O_CLOEXEC) != 0) return output;
  if (pipe2(err_pipe, O_CLOEXEC) != 0) {
    close(out_pipe[0]);
    close(out_pipe[1]);
    return output;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out_pipe[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, err_pipe[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, out_pipe[0]);
  posix_spawn_file_actions_addclose(&actions, err_pipe[0]);
  std::vector<char*> args;
  for (const std::string& arg : argv) args.push_back(const_cast<char*>(arg.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close(out_pipe[1]);
  close(err_pipe[1]);
  if (spawned != 0) {
    close(out_pipe[0]);
    close(err_pipe[0]);
    output.err = fmt::format("cannot run {}: {}", argv[0], std::strerror(spawned));
    return output;
  }
  std::array<pollfd, 2> fds{pollfd{out_pipe[0], POLLIN, 0}, pollfd{err_pipe[0], POLLIN, 0}};
  std::array<std::string*, 2> sinks{&output.out, &output.err};
  int open_pipes = 2;
  char buffer[4096];
  while (open_pipes > 0) {
    if (poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (std::size_t k = 0; k < fds.size(); ++k) {
      if (fds[k].fd < 0 || !(fds[k].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const ssize_t n = read(fds[k].fd, buffer, sizeof buffer);
      if (n > 0) {
        sinks[k]->append(buffer, static_cast<std::size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        close(fds[k].fd);
        fds[k].fd = -1;
        --open_pipes;
      }
    }
  }
  for (const pollfd& fd : fds)
    if (fd.fd >= 0) close(fd.fd);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  output.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return output;
}

std::optional<std::filesystem::path> find_on_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  if (!path) return std::nullopt;
  for (const std::string& folder : split(path, ':')) {
    if (folder.empty()) continue;
    const std::filesystem::path candidate = std::filesystem::path(folder) / program;
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return std::nullopt;
}

std::string missing_slurm_commands() {
  std::vector<std::string> missing;
  for (const char* program : {"sbatch", "squeue", "scancel"})
    if (!find_on_path(program)) missing.emplace_back(program);
  if (missing.empty()) return {};
  return fmt::format(
      "Slurm's client commands are not on PATH ({} missing): run this on a cluster's login node, "
      "or install them (Debian: apt-get install slurm-client); `--dry-run` prints the job scripts "
      "without Slurm, and `triax study run` runs the study on this machine",
      joined(missing, ", "));
}

std::string sbatch(const std::filesystem::path& script, const std::vector<std::string>& options) {
  std::vector<std::string> argv{"sbatch", "--parsable"};
  argv.insert(argv.end(), options.begin(), options.end());
  argv.push_back(script.string());
  const CommandOutput output = run_command(argv);
  const std::string answer = trimmed(output.out);
  const std::string id = answer.substr(0, answer.find(';'));  // "id" or "id;cluster"
  if (output.exit_code != 0 || id.empty() || id.find_first_not_of("0123456789") != std::string::npos)
    throw std::runtime_error(fmt::format("sbatch {} failed (exit {}): {}", script.string(), output.exit_code,
                                         trimmed(output.err.empty() ? output.out : output.err)));
  return id;
}

void scancel(const std::vector<std::string>& job_ids) {
  if (job_ids.empty()) return;
  std::vector<std::string> argv{"scancel"};
  argv.insert(argv.end(), job_ids.begin(), job_ids.end());
  run_command(argv);
}

bool is_live(const std::string& state) {
  for (const char* ended : {"COMPLETED", "CANCELLED", "FAILED", "TIMEOUT", "NODE_FAIL", "PREEMPTED", "OUT_OF_MEMORY",
                            "BOOT_FAIL", "DEADLINE", "REVOKED"})
    if (state.rfind(ended, 0) == 0) return false;
  return !state.empty();
}

std::optional<std::map<std::string, JobState>> job_states(const std::vector<std::string>& job_ids) {
  std::map<std::string, JobState> states;
  // The queue: one line per array task (-r), "12_3|RUNNING|None|node1". squeue fails for a list of
  // ids none of which it knows any more, so whether the controller answers is asked apart.
  if (run_command({"squeue", "-h", "--me", "-o", "%i"}).exit_code != 0) return std::nullopt;
  if (job_ids.empty()) return states;
  const std::string ids = joined(job_ids, ",");
  const CommandOutput queue = run_command({"squeue", "-h", "-r", "-j", ids, "-o", "%i|%T|%r|%N"});
  if (queue.exit_code == 0)
    for (const std::string& line : lines_of(queue.out)) {
      const std::vector<std::string> f = split(line, '|');
      if (f.size() >= 4) states[f[0]] = {f[1], f[1] == "RUNNING" ? f[3] : f[2], "squeue"};
    }
  // Accounting, where it is on: "12_3|COMPLETED|node1".
  const CommandOutput accounting = run_command({"sacct", "-n", "-P", "-X", "-j", ids, "-o", "JobID,State,NodeList"});
  if (accounting.exit_code == 0)
    for (const std::string& line : lines_of(accounting.out)) {
      const std::vector<std::string> f = split(line, '|');
      if (f.size() >= 3 && !states.count(f[0])) states[f[0]] = {split(f[1], ' ').front(), f[2], "sacct"};
    }
  // The controller remembers ended jobs for a few minutes (MinJobAge); asked for every job but a
  // single one the queue or accounting already answered for (an array's ended tasks leave the queue
  // one by one).
  for (const std::string& id : job_ids) {
    if (states.count(id)) continue;
    const CommandOutput shown = run_command({"scontrol", "-o", "show", "job", id});
    if (shown.exit_code != 0) continue;
    for (const std::string& line : lines_of(shown.out)) {
      std::map<std::string, std::string> fields;
      for (const std::string& word : split(line, ' ')) {
        const auto equals = word.find('=');
        if (equals != std::string::npos) fields[word.substr(0, equals)] = word.substr(equals + 1);
      }
      if (!fields.count("JobState")) continue;
      const std::string key = fields.count("ArrayTaskId") && fields.count("ArrayJobId") &&
                                      fields["ArrayTaskId"].find_first_not_of("0123456789") == std::string::npos
                                  ? fields["ArrayJobId"] + "_" + fields["ArrayTaskId"]
                                  : fields["JobId"];
      if (!states.count(key))
        states[key] = {fields["JobState"], fields["Reason"] == "None" ? "" : fields["Reason"], "scontrol"};
    }
  }
  return states;
}

}  // namespace triax::cluster
