// A cluster submission's plan and scripts (docs/cluster.md): every node to run lands in exactly
// one share, the shares are balanced as greedy list scheduling guarantees, the plan survives its
// file, the scripts ask Slurm for what was given, and the command refuses clearly without Slurm.
#include "orchestrator/cluster/submission.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>

#include <fmt/format.h>

#include "orchestrator/scheduling/cost_estimate.h"
#include "orchestrator/study/study_file.h"
#include "tests/orchestrator/store/store_fixtures.h"

namespace triax {
namespace {

using namespace triax::test;  // NOLINT: the scratch folder

StageGraph paper_graph() { return expand(read_study_file(fs::path(TRIAX_SOURCE_DIR) / "studies" / "paper.toml")); }

std::set<std::string> all_nodes(const StageGraph& graph) {
  std::set<std::string> keys;
  for (const StageNode& node : graph.nodes)
    if (node.kind != NodeKind::analysis) keys.insert(node.key);
  return keys;
}

TEST(PlanShares, EveryNodeLandsInExactlyOneShareOfItsKind) {
  const StageGraph graph = paper_graph();
  const cluster::SubmissionPlan plan = cluster::plan_shares(graph, all_nodes(graph), 7);
  std::map<std::string, int> seen;
  for (const auto& share : plan.preparations)
    for (const std::string& key : share) {
      ++seen[key];
      EXPECT_EQ(graph.find(key)->kind, NodeKind::preparation);
    }
  for (const auto& share : plan.cases)
    for (const std::string& key : share) {
      ++seen[key];
      EXPECT_EQ(graph.find(key)->kind, NodeKind::triaxial_case);
    }
  EXPECT_EQ(seen.size(), all_nodes(graph).size());
  for (const auto& [key, count] : seen) EXPECT_EQ(count, 1) << key;
  EXPECT_EQ(plan.cases.size(), 7u);
  EXPECT_EQ(plan.preparations.size(), graph.of_kind(NodeKind::preparation).size());  // fewer than 7
}

TEST(PlanShares, LoadsDifferByNoMoreThanTheLargestNode) {
  // Greedy list scheduling, largest first: when the busiest task got its last node, it was the
  // least loaded, so max − min ≤ that node's cost ≤ the largest cost.
  const StageGraph graph = paper_graph();
  std::map<std::string, double> cost;
  double largest = 0.0;
  for (const NodeEstimate& node : estimate_study(graph, {}, 1).nodes) {
    cost[node.key] = node.core_seconds.typical;
    if (node.kind == NodeKind::triaxial_case) largest = std::max(largest, node.core_seconds.typical);
  }
  for (int tasks : {2, 3, 6, 13}) {
    const cluster::SubmissionPlan plan = cluster::plan_shares(graph, all_nodes(graph), tasks);
    std::vector<double> load;
    for (std::size_t t = 0; t < plan.cases.size(); ++t) {
      double sum = 0.0;
      for (const std::string& key : plan.cases[t]) sum += cost[key];
      EXPECT_DOUBLE_EQ(sum, plan.case_core_seconds[t]);
      load.push_back(sum);
    }
    const auto [low, high] = std::minmax_element(load.begin(), load.end());
    EXPECT_LE(*high - *low, largest * (1 + 1e-12)) << tasks << " tasks";
  }
}

TEST(PlanShares, TheLargestNodesGoToDistinctTasksFirst) {
  // Largest first: the m most expensive cases start the m tasks, one each (any other order could
  // put two of them together while a task stays empty of them).
  const StageGraph graph = paper_graph();
  std::vector<std::pair<double, std::string>> by_cost;
  for (const NodeEstimate& node : estimate_study(graph, {}, 1).nodes)
    if (node.kind == NodeKind::triaxial_case) by_cost.emplace_back(node.core_seconds.typical, node.key);
  std::stable_sort(by_cost.begin(), by_cost.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (int tasks : {2, 5, 9}) {
    const cluster::SubmissionPlan plan = cluster::plan_shares(graph, all_nodes(graph), tasks);
    std::map<std::string, std::size_t> task_of;
    for (std::size_t t = 0; t < plan.cases.size(); ++t)
      for (const std::string& key : plan.cases[t]) task_of[key] = t;
    std::set<std::size_t> first_tasks;
    for (int k = 0; k < tasks; ++k) first_tasks.insert(task_of.at(by_cost[static_cast<std::size_t>(k)].second));
    EXPECT_EQ(first_tasks.size(), static_cast<std::size_t>(tasks)) << tasks << " tasks";
  }
}

TEST(PlanShares, NeverMoreTasksThanNodesAndKeepsTheStudysOrderWithinATask) {
  const StageGraph graph = paper_graph();
  std::set<std::string> three;
  for (const StageNode* node : graph.of_kind(NodeKind::triaxial_case))
    if (three.size() < 3) three.insert(node->key);
  const cluster::SubmissionPlan plan = cluster::plan_shares(graph, three, 64);
  EXPECT_EQ(plan.cases.size(), 3u);
  EXPECT_TRUE(plan.preparations.empty());  // only what was asked for
  const cluster::SubmissionPlan one = cluster::plan_shares(graph, all_nodes(graph), 1);
  ASSERT_EQ(one.cases.size(), 1u);
  std::vector<std::string> in_study_order;
  for (const StageNode* node : graph.of_kind(NodeKind::triaxial_case)) in_study_order.push_back(node->key);
  EXPECT_EQ(one.cases[0], in_study_order);
  EXPECT_EQ(cluster::plan_shares(graph, all_nodes(graph), 5).cases,
            cluster::plan_shares(graph, all_nodes(graph), 5).cases);
}

TEST(Plan, SurvivesItsFileAndAMalformedLineIsNamed) {
  const ScratchFolder folder;
  const StageGraph graph = paper_graph();
  cluster::SubmissionPlan plan = cluster::plan_shares(graph, all_nodes(graph), 4);
  plan.study = "paper";
  plan.study_file = "/data/r/paper.cluster/001/study.toml";
  plan.database = "/data/r/paper.sqlite";
  plan.results_dir = "/data/r";
  plan.threads = 4;
  plan.checkpoint_interval = 1234;
  cluster::write_plan(folder.file("plan.tsv"), plan);
  const cluster::SubmissionPlan read = cluster::read_plan(folder.file("plan.tsv"));
  EXPECT_EQ(read.study, plan.study);
  EXPECT_EQ(read.study_file, plan.study_file);
  EXPECT_EQ(read.database, plan.database);
  EXPECT_EQ(read.results_dir, plan.results_dir);
  EXPECT_EQ(read.threads, 4);
  EXPECT_EQ(read.checkpoint_interval, 1234);
  EXPECT_EQ(read.preparations, plan.preparations);
  EXPECT_EQ(read.cases, plan.cases);
  for (std::size_t t = 0; t < plan.cases.size(); ++t)
    EXPECT_DOUBLE_EQ(read.case_core_seconds[t], plan.case_core_seconds[t]);

  std::ofstream(folder.file("plan.tsv"), std::ios::app) << "cases\t9\tabc\n";
  try {
    cluster::read_plan(folder.file("plan.tsv"));
    FAIL() << "a case of task 9 of 4 was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("plan.tsv:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("outside 0..3"), std::string::npos) << e.what();
  }
}

TEST(JobScripts, AskForWhatWasGiven) {
  cluster::SubmissionPlan plan;
  plan.study = "quick";
  plan.database = "/data/it's here/quick.sqlite";
  plan.study_file = "/data/it's here/quick.cluster/002/study.toml";
  plan.preparations = {{"p1"}, {"p2"}};
  plan.cases = {{"a"}, {"b"}, {"c"}};
  cluster::SlurmSettings settings;
  settings.triax = "/opt/triax/bin/triax";
  settings.folder = "/data/it's here/quick.cluster/002";
  settings.working_dir = "/home/me";
  settings.cpus_per_task = 4;
  const cluster::JobScripts plain = cluster::job_scripts(plan, settings);
  EXPECT_NE(plain.prepare.find("#SBATCH --array=0-1\n"), std::string::npos);
  EXPECT_NE(plain.cases.find("#SBATCH --array=0-2\n"), std::string::npos);
  EXPECT_NE(plain.cases.find("#SBATCH --cpus-per-task=4\n"), std::string::npos);
  EXPECT_NE(plain.cases.find("--part cases --index \"$SLURM_ARRAY_TASK_ID\" --threads 4"), std::string::npos);
  EXPECT_NE(plain.cases.find("'/data/it'\\''s here/quick.cluster/002'"), std::string::npos) << plain.cases;
  EXPECT_NE(plain.merge.find("study merge '/data/it'\\''s here/quick.cluster/002/study.toml' --db "
                             "'/data/it'\\''s here/quick.sqlite' --fit"),
            std::string::npos)
      << plain.merge;
  EXPECT_NE(plain.merge.find("#SBATCH --cpus-per-task=1\n"), std::string::npos);
  EXPECT_EQ(plain.cases.find("--partition"), std::string::npos);
  EXPECT_EQ(plain.cases.find("--time"), std::string::npos);
  settings.partition = "long";
  settings.time_limit = "2:00:00";
  const cluster::JobScripts asked = cluster::job_scripts(plan, settings);
  for (const std::string* script : {&asked.prepare, &asked.cases, &asked.merge}) {
    EXPECT_NE(script->find("#SBATCH --partition=long\n"), std::string::npos);
    EXPECT_NE(script->find("#SBATCH --time=2:00:00\n"), std::string::npos);
  }
}

TEST(Submission, SharesNameTheirArrayTasks) {
  const std::vector<cluster::SubmittedJob> jobs{
      {"prepare", "40", 0.0, 2}, {"cases", "41", 0.0, 9}, {"merge", "42", 0.0, 0}};
  EXPECT_EQ(cluster::job_of_share(jobs, "prepare-001"), "40_1");
  EXPECT_EQ(cluster::job_of_share(jobs, "cases-007"), "41_7");
  EXPECT_EQ(cluster::job_of_share(jobs, "cases-x"), "");
  EXPECT_EQ(cluster::share_name(cluster::Part::cases, 7), "cases-007");
  EXPECT_EQ(cluster::cluster_folder("results/quick.sqlite"), fs::path("results/quick.cluster"));
}

TEST(Submission, FoldersAreNumberedInOrder) {
  const ScratchFolder folder;
  const fs::path cluster = folder.file("quick.cluster");
  EXPECT_EQ(cluster::next_submission_folder(cluster).filename(), "001");
  for (const char* name : {"002", "010", "001", "notes"}) fs::create_directories(cluster / name);
  const std::vector<fs::path> folders = cluster::submission_folders(cluster);
  ASSERT_EQ(folders.size(), 3u);
  EXPECT_EQ(folders[0].filename(), "001");
  EXPECT_EQ(folders[2].filename(), "010");
  EXPECT_EQ(cluster::next_submission_folder(cluster).filename(), "011");
}

/// Runs triax with `arguments` and PATH set to `path`; returns its exit code and its output.
std::pair<int, std::string> run_triax(const std::string& arguments, const std::string& path, const fs::path& output) {
  const std::string command =
      fmt::format("PATH='{}' '{}' {} >'{}' 2>&1", path, TRIAX_EXECUTABLE, arguments, output.string());
  const int status = std::system(command.c_str());
  std::ifstream in(output);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, std::string(std::istreambuf_iterator<char>(in), {})};
}

TEST(SubmitCommand, WithoutSlurmSaysWhatIsMissingAndWritesNothing) {
  const ScratchFolder folder;
  const std::string study = (fs::path(TRIAX_SOURCE_DIR) / "studies" / "quick.toml").string();
  const fs::path results = folder.file("results");
  const auto [code, said] = run_triax(fmt::format("study submit '{}' --slurm --results '{}'", study, results.string()),
                                      folder.file("empty-path").string(), folder.file("out.txt"));
  EXPECT_EQ(code, 2) << said;
  EXPECT_NE(said.find("sbatch"), std::string::npos) << said;
  EXPECT_NE(said.find("apt-get install slurm-client"), std::string::npos) << said;
  EXPECT_NE(said.find("--dry-run"), std::string::npos) << said;
  EXPECT_FALSE(fs::exists(results));

  const auto [dry_code, printed] =
      run_triax(fmt::format("study submit '{}' --slurm --dry-run --tasks 3 --results '{}'", study, results.string()),
                folder.file("empty-path").string(), folder.file("dry.txt"));
  EXPECT_EQ(dry_code, 0) << printed;
  EXPECT_NE(printed.find("#SBATCH --array=0-2"), std::string::npos) << printed;
  EXPECT_NE(printed.find("--dependency=afterok:"), std::string::npos) << printed;
  EXPECT_NE(printed.find("study merge"), std::string::npos) << printed;
  EXPECT_FALSE(fs::exists(results));

  const auto [no_scheduler, told] =
      run_triax(fmt::format("study submit '{}'", study), "/usr/bin:/bin", folder.file("u.txt"));
  EXPECT_NE(no_scheduler, 0);
  EXPECT_NE(told.find("--slurm"), std::string::npos) << told;
  const auto [bad_tasks, named] = run_triax(fmt::format("study submit '{}' --slurm --dry-run --tasks -2", study),
                                            "/usr/bin:/bin", folder.file("t.txt"));
  EXPECT_NE(bad_tasks, 0);
  EXPECT_NE(named.find("--tasks = -2"), std::string::npos) << named;
}

}  // namespace
}  // namespace triax
