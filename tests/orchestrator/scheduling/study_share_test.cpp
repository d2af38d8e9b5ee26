// A cluster task's part of the study runner (docs/cluster.md): a share runs only its nodes into its
// own rollback-journal database, takes the preparations it starts from as made elsewhere when their
// prepared samples exist (and names them when not, in its error and its progress file), and a stop request leaves its
// case checkpointed and running, to be continued by the next run. Checked through the database's rows.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "orchestrator/scheduling/study_runner.h"
#include "orchestrator/scheduling/task_progress.h"
#include "orchestrator/store/results_store.h"
#include "orchestrator/study/stage_graph.h"
#include "orchestrator/study/study_file.h"
#include "tests/orchestrator/scheduling/tiny_study.h"
#include "tests/orchestrator/store/store_fixtures.h"

namespace triax {
namespace {

using namespace triax::test;  // NOLINT: the scratch folder and raw reads

/// One preparation and two cases.
const std::string kTwoCases = tiny_study_toml("share", "confining_pressure_kpa = [120]\nbond_strength = [0, 30]");

struct ShareStudy {
  explicit ShareStudy(const ScratchFolder& folder) : path(folder.file("share.toml")), results(folder.file("results")) {
    std::ofstream(path) << kTwoCases;
    graph = expand(read_study_file(path));
  }
  [[nodiscard]] std::string key_of(NodeKind kind, std::size_t index = 0) const {
    return graph.of_kind(kind).at(index)->key;
  }
  [[nodiscard]] StudyRunOptions share_run(const fs::path& shard, std::vector<std::string> share) const {
    StudyRunOptions run;
    run.study_path = path;
    run.results_dir = results;
    run.database_path = shard;
    run.journal = Journal::rollback;
    run.threads = 1;
    run.share = std::move(share);
    run.prepared_sample_wait_seconds = 0.0;
    run.checkpoint_interval = 400;
    return run;
  }
  fs::path path, results;
  StageGraph graph;
};

TEST(StudyShare, ACaseShareNamesTheMissingPreparationAndRunsNothing) {
  const ScratchFolder folder;
  const ShareStudy study(folder);
  const fs::path shard = folder.file("cases-000.sqlite");
  StudyRunOptions run = study.share_run(shard, {study.key_of(NodeKind::triaxial_case)});
  run.progress_path = folder.file("cases-000.progress");
  try {
    run_study(run);
    FAIL() << "a share without its prepared sample ran";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("are not there"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(study.graph.of_kind(NodeKind::preparation).front()->label), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(raw_scalar(shard, "SELECT count(*) FROM nodes WHERE status <> 'pending'"), "0");
  const std::optional<TaskProgress> progress = read_task_progress(run.progress_path);  // for `triax study status`
  ASSERT_TRUE(progress);
  EXPECT_EQ(progress->state, "failed");
  EXPECT_NE(progress->message.find("are not there"), std::string::npos) << progress->message;
  EXPECT_EQ(progress->nodes, 1);
}

TEST(StudyShare, SharesRunOnlyTheirNodesAndTakeThePreparationAsMadeElsewhere) {
  const ScratchFolder folder;
  const ShareStudy study(folder);
  const fs::path prepare = folder.file("prepare-000.sqlite"), cases = folder.file("cases-000.sqlite");
  run_study(study.share_run(prepare, {study.key_of(NodeKind::preparation)}));
  EXPECT_EQ(raw_scalar(prepare, "PRAGMA journal_mode"), "delete");
  EXPECT_EQ(raw_scalar(prepare, "SELECT group_concat(kind || ' ' || status || ' ' || attempts) FROM nodes"),
            "preparation done 1");

  const StudyRunReport report = run_study(study.share_run(cases, {study.key_of(NodeKind::triaxial_case, 1)}));
  EXPECT_EQ(report.nodes, 1);
  EXPECT_EQ(report.completed, 1);
  EXPECT_EQ(raw_scalar(cases,
                       "SELECT group_concat(kind || ' ' || status || ' ' || attempts, ', ') FROM "
                       "(SELECT * FROM nodes ORDER BY kind DESC)"),
            "preparation done 0, case done 1");  // the other case is not in the share
  EXPECT_EQ(raw_scalar(cases, "SELECT count(*) FROM case_summaries"), "1");
}

TEST(StudyShare, AStopRequestLeavesTheCaseCheckpointedAndTheNextRunContinuesIt) {
  const ScratchFolder folder;
  const ShareStudy study(folder);
  run_study(study.share_run(folder.file("prepare-000.sqlite"), {study.key_of(NodeKind::preparation)}));
  const fs::path shard = folder.file("cases-000.sqlite");
  StudyRunOptions stopping = study.share_run(shard, {study.key_of(NodeKind::triaxial_case)});
  stopping.lease_seconds = 1.0;
  int polls = 0;
  stopping.stop_requested = [&] { return ++polls > 3; };  // a few records into the case
  const StudyRunReport stopped = run_study(stopping);
  EXPECT_TRUE(stopped.stopped);
  EXPECT_EQ(stopped.completed, 0);
  EXPECT_EQ(raw_scalar(shard, "SELECT status FROM nodes WHERE kind = 'case'"), "pending");  // given back
  int checkpoints = 0;
  for (const auto& entry : fs::directory_iterator(study.results / "cases"))
    checkpoints += entry.path().extension() == ".checkpoint" ? 1 : 0;
  EXPECT_EQ(checkpoints, 1);

  StudyRunOptions continuing = study.share_run(shard, {study.key_of(NodeKind::triaxial_case)});
  continuing.lease_seconds = 1.0;
  std::string said;
  continuing.report = [&](const std::string& line, bool) { said += line + "\n"; };
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // the stopped run's lease runs out
  const StudyRunReport finished = run_study(continuing);
  EXPECT_FALSE(finished.stopped);
  EXPECT_EQ(finished.completed, 1);
  EXPECT_NE(said.find("continuing from its checkpoint at step"), std::string::npos) << said;
  EXPECT_EQ(raw_scalar(shard, "SELECT status || ' ' || attempts FROM nodes WHERE kind = 'case'"), "done 2");
}

}  // namespace
}  // namespace triax
