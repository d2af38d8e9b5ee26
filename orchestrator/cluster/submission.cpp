#include "orchestrator/cluster/submission.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "orchestrator/scheduling/cost_estimate.h"

namespace triax::cluster {
namespace {

std::vector<std::string> fields_of(const std::string& line) {
  std::vector<std::string> fields;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, '\t')) fields.push_back(field);
  return fields;
}

std::string sbatch_header(const std::string& job_name, const std::filesystem::path& log,
                          const SlurmSettings& settings) {
  std::string text = fmt::format(
      "#SBATCH --job-name={}\n#SBATCH --cpus-per-task={}\n#SBATCH --output={}\n"
      "#SBATCH --chdir={}\n",
      job_name, settings.cpus_per_task, log.string(), settings.working_dir.string());
  if (!settings.partition.empty()) text += fmt::format("#SBATCH --partition={}\n", settings.partition);
  if (!settings.time_limit.empty()) text += fmt::format("#SBATCH --time={}\n", settings.time_limit);
  return text;
}

}  // namespace

const char* to_string(Part part) { return part == Part::prepare ? "prepare" : "cases"; }

SubmissionPlan plan_shares(const StageGraph& graph, const std::set<std::string>& to_run, int tasks) {
  const StudyEstimate estimate = estimate_study(graph, {}, 1);
  std::map<std::string, double> cost;
  for (const NodeEstimate& node : estimate.nodes) cost[node.key] = node.core_seconds.typical;
  std::map<std::string, std::size_t> position;  // in the graph: the study's order
  std::vector<std::string> preparations, cases;
  for (std::size_t k = 0; k < graph.nodes.size(); ++k) {
    const StageNode& node = graph.nodes[k];
    if (!to_run.count(node.key)) continue;
    position[node.key] = k;
    if (node.kind == NodeKind::preparation)
      preparations.push_back(node.key);
    else if (node.kind == NodeKind::triaxial_case)
      cases.push_back(node.key);
  }
  const auto deal = [&](std::vector<std::string> keys, std::vector<std::vector<std::string>>& shares,
                        std::vector<double>& work) {
    std::stable_sort(keys.begin(), keys.end(),
                     [&](const std::string& a, const std::string& b) { return cost[a] > cost[b]; });
    const auto count = static_cast<std::size_t>(std::max(0, std::min(tasks, static_cast<int>(keys.size()))));
    shares.assign(count, {});
    work.assign(count, 0.0);
    for (const std::string& key : keys) {
      const auto least = static_cast<std::size_t>(std::min_element(work.begin(), work.end()) - work.begin());
      shares[least].push_back(key);
      work[least] += cost[key];
    }
    for (std::vector<std::string>& share : shares)
      std::sort(share.begin(), share.end(),
                [&](const std::string& a, const std::string& b) { return position[a] < position[b]; });
  };
  SubmissionPlan plan;
  deal(preparations, plan.preparations, plan.preparation_core_seconds);
  deal(cases, plan.cases, plan.case_core_seconds);
  return plan;
}

void write_plan(const std::filesystem::path& path, const SubmissionPlan& plan) {
  std::ofstream out(path, std::ios::trunc);
  out << "# What each array task of this submission runs (docs/cluster.md). Written by `triax study submit`.\n"
      << "study\t" << plan.study << '\n'
      << "study_file\t" << plan.study_file.string() << '\n'
      << "database\t" << plan.database.string() << '\n'
      << "results_dir\t" << plan.results_dir.string() << '\n'
      << "threads\t" << plan.threads << '\n'
      << "checkpoint_interval\t" << plan.checkpoint_interval << '\n'
      << "prepare_tasks\t" << plan.preparations.size() << '\n'
      << "cases_tasks\t" << plan.cases.size() << '\n';
  for (std::size_t t = 0; t < plan.preparations.size(); ++t)
    out << fmt::format("prepare_core_seconds\t{}\t{}\n", t, plan.preparation_core_seconds[t]);
  for (std::size_t t = 0; t < plan.cases.size(); ++t)
    out << fmt::format("cases_core_seconds\t{}\t{}\n", t, plan.case_core_seconds[t]);
  for (std::size_t t = 0; t < plan.preparations.size(); ++t)
    for (const std::string& key : plan.preparations[t]) out << "prepare\t" << t << '\t' << key << '\n';
  for (std::size_t t = 0; t < plan.cases.size(); ++t)
    for (const std::string& key : plan.cases[t]) out << "cases\t" << t << '\t' << key << '\n';
  if (!out.flush()) throw std::runtime_error(fmt::format("{}: cannot write the plan", path.string()));
}

SubmissionPlan read_plan(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: no plan here (is this a submission folder?)", path.string()));
  SubmissionPlan plan;
  std::string line;
  int number = 0;
  const auto bad = [&](const std::string& why) {
    return std::runtime_error(fmt::format("{}:{}: {}: '{}'", path.string(), number, why, line));
  };
  const auto task_index = [&](const std::string& text, std::size_t tasks) {
    std::size_t end = 0;
    const long value = std::stol(text, &end);
    if (end != text.size() || value < 0 || static_cast<std::size_t>(value) >= tasks)
      throw bad(fmt::format("task number outside 0..{}", static_cast<long>(tasks) - 1));
    return static_cast<std::size_t>(value);
  };
  try {
    while (std::getline(in, line)) {
      ++number;
      if (line.empty() || line[0] == '#') continue;
      const std::vector<std::string> f = fields_of(line);
      if (f.size() < 2) throw bad("expected name<TAB>value");
      const std::string& name = f[0];
      if (name == "study")
        plan.study = f[1];
      else if (name == "study_file")
        plan.study_file = f[1];
      else if (name == "database")
        plan.database = f[1];
      else if (name == "results_dir")
        plan.results_dir = f[1];
      else if (name == "threads")
        plan.threads = std::stoi(f[1]);
      else if (name == "checkpoint_interval")
        plan.checkpoint_interval = std::stoll(f[1]);
      else if (name == "prepare_tasks") {
        plan.preparations.assign(static_cast<std::size_t>(std::stoul(f[1])), {});
        plan.preparation_core_seconds.assign(plan.preparations.size(), 0.0);
      } else if (name == "cases_tasks") {
        plan.cases.assign(static_cast<std::size_t>(std::stoul(f[1])), {});
        plan.case_core_seconds.assign(plan.cases.size(), 0.0);
      } else if (name == "prepare_core_seconds" && f.size() == 3) {
        plan.preparation_core_seconds[task_index(f[1], plan.preparations.size())] = std::stod(f[2]);
      } else if (name == "cases_core_seconds" && f.size() == 3) {
        plan.case_core_seconds[task_index(f[1], plan.cases.size())] = std::stod(f[2]);
      } else if (name == "prepare" && f.size() == 3) {
        plan.preparations[task_index(f[1], plan.preparations.size())].push_back(f[2]);
      } else if (name == "cases" && f.size() == 3) {
        plan.cases[task_index(f[1], plan.cases.size())].push_back(f[2]);
      } else {
        throw bad("unknown line");
      }
    }
  } catch (const std::invalid_argument&) {
    throw bad("not a number");
  } catch (const std::out_of_range&) {
    throw bad("number out of range");
  }
  if (plan.study.empty() || plan.study_file.empty() || plan.database.empty() || plan.results_dir.empty())
    throw std::runtime_error(
        fmt::format("{}: incomplete plan (study, study_file, database and results_dir are needed)", path.string()));
  return plan;
}

JobScripts job_scripts(const SubmissionPlan& plan, const SlurmSettings& settings) {
  const std::filesystem::path logs = settings.folder / "logs";
  const std::string triax = shell_quoted(settings.triax.string());
  const std::string folder = shell_quoted(settings.folder.string());
  const std::string preface = fmt::format("#!/bin/bash\n# triax study {}, submission {} (docs/cluster.md).\n",
                                          plan.study, settings.folder.filename().string());
  JobScripts scripts;
  scripts.prepare =
      preface + "# Array task i makes preparation share i of plan.tsv on its own TBB pool, into its own shard.\n" +
      sbatch_header(fmt::format("triax-{}-prepare", plan.study), logs / "prepare-%A_%a.log", settings) +
      fmt::format("#SBATCH --array=0-{}\n", plan.preparations.empty() ? 0 : plan.preparations.size() - 1) +
      fmt::format("exec {} study task {} --part prepare --index \"$SLURM_ARRAY_TASK_ID\" --threads {}\n", triax, folder,
                  settings.cpus_per_task);
  scripts.cases = preface + "# Array task i runs case share i of plan.tsv on its own TBB pool, into its own shard.\n" +
                  sbatch_header(fmt::format("triax-{}-cases", plan.study), logs / "cases-%A_%a.log", settings) +
                  fmt::format("#SBATCH --array=0-{}\n", plan.cases.empty() ? 0 : plan.cases.size() - 1) +
                  fmt::format("exec {} study task {} --part cases --index \"$SLURM_ARRAY_TASK_ID\" --threads {}\n",
                              triax, folder, settings.cpus_per_task);
  SlurmSettings one_core = settings;
  one_core.cpus_per_task = 1;
  scripts.merge = preface + "# Folds the shards into the study database, then fits once every case is done.\n" +
                  sbatch_header(fmt::format("triax-{}-merge", plan.study), logs / "merge-%j.log", one_core) +
                  fmt::format("exec {} study merge {} --db {} --fit\n", triax, shell_quoted(plan.study_file.string()),
                              shell_quoted(plan.database.string()));
  return scripts;
}

void append_job(const std::filesystem::path& folder, const SubmittedJob& job) {
  std::ofstream out(folder / "jobs.tsv", std::ios::app);
  out << fmt::format("{}\t{}\t{:.3f}\t{}\n", job.part, job.job_id, job.submitted_unix, job.array_size);
  if (!out.flush()) throw std::runtime_error(fmt::format("{}: cannot record the job", (folder / "jobs.tsv").string()));
}

std::vector<SubmittedJob> read_jobs(const std::filesystem::path& folder) {
  std::vector<SubmittedJob> jobs;
  std::ifstream in(folder / "jobs.tsv");
  std::string line;
  while (std::getline(in, line)) {
    const std::vector<std::string> f = fields_of(line);
    if (f.size() != 4) continue;
    try {
      jobs.push_back({f[0], f[1], std::stod(f[2]), std::stoi(f[3])});
    } catch (const std::exception&) {
    }
  }
  return jobs;
}

std::filesystem::path cluster_folder(const std::filesystem::path& database) {
  std::filesystem::path folder = database;
  return folder.replace_extension(".cluster");
}

std::vector<std::filesystem::path> submission_folders(const std::filesystem::path& cluster) {
  std::vector<std::filesystem::path> folders;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(cluster, error)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_directory() && !name.empty() && name.find_first_not_of("0123456789") == std::string::npos)
      folders.push_back(entry.path());
  }
  std::sort(folders.begin(), folders.end(), [](const auto& a, const auto& b) {
    return std::stol(a.filename().string()) < std::stol(b.filename().string());
  });
  return folders;
}

std::filesystem::path next_submission_folder(const std::filesystem::path& cluster) {
  const std::vector<std::filesystem::path> folders = submission_folders(cluster);
  const long next = folders.empty() ? 1 : std::stol(folders.back().filename().string()) + 1;
  return cluster / fmt::format("{:03}", next);
}

std::string share_name(Part part, int task) { return fmt::format("{}-{:03}", to_string(part), task); }

std::string job_of_share(const std::vector<SubmittedJob>& jobs, const std::string& share) {
  const auto dash = share.rfind('-');
  if (dash == std::string::npos) return {};
  const std::string part = share.substr(0, dash), task = share.substr(dash + 1);
  if (task.empty() || task.find_first_not_of("0123456789") != std::string::npos) return {};
  for (const SubmittedJob& job : jobs)
    if (job.part == part) return fmt::format("{}_{}", job.job_id, std::stoi(task));
  return {};
}

std::filesystem::path shard_path(const std::filesystem::path& folder, const std::string& share) {
  return folder / "shards" / (share + ".sqlite");
}

std::filesystem::path progress_path(const std::filesystem::path& folder, const std::string& share) {
  return folder / "shards" / (share + ".progress");
}

std::string shell_quoted(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

}  // namespace triax::cluster
