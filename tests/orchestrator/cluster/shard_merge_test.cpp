// Folding cluster shards into a study database (docs/cluster.md): only nodes a shard ran itself
// are folded, a done node is never replaced, a failure yields to a later success and never
// returns after a retry, folding again changes no byte, a task killed inside a completion leaves
// nothing to fold, and the shard itself is never written by the merge. The databases are read
// through raw sqlite3 connections, not through the store under test.
#include "orchestrator/cluster/shard_merge.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <iterator>
#include <sstream>

#include "orchestrator/cluster/submission.h"
#include "tests/orchestrator/store/store_fixtures.h"

namespace triax {
namespace {

using namespace triax::test;  // NOLINT: the store fixtures

std::string bytes_of(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// How a cluster task opens its shard: with a rollback journal.
StoreOptions shard_options(StoreOptions options = {}) {
  options.journal = Journal::rollback;
  return options;
}

/// A shard whose task claimed case c and failed it ("servo diverged") at the clock's time.
fs::path failed_shard(const fs::path& path, const ManualClock& clock) {
  ResultsStore shard = ResultsStore::open(path, shard_options(clock.options()));
  shard.register_study("s", "s.toml", "", {case_node("c")});
  EXPECT_TRUE(shard.claim_node("c", "task", 60.0));
  shard.release_failed("c", "task", "servo diverged", 2.0);
  return path;
}

/// A shard as a cluster task leaves it: the preparation p made elsewhere, case a done, case b
/// claimed and left running (its task was killed), written with a rollback journal.
fs::path typical_shard(const fs::path& path, double q_peak = 1.5e6, fs::path case_file = {}) {
  if (case_file.empty()) case_file = path.parent_path() / "results/cases/a.h5";
  ResultsStore shard = ResultsStore::open(path, shard_options());
  shard.register_study("s", "s.toml", "", {preparation_node("p"), case_node("a", "p"), case_node("b", "p")});
  shard.mark_done_elsewhere("p", "results/preparations/p.prepared");
  EXPECT_TRUE(shard.claim_node("a", "task", 60.0));
  SummaryRecord summary;
  summary.peak_q_pa = q_peak;
  shard.complete_case("a", "task", example_case_record(), summary,
                      downsample_shear_curve(synthetic_shear(400, 100), 30),
                      {.wall_seconds = 3.0, .output_path = case_file.string()});
  shard.replace_run_warnings("a", {{.key = "a",
                                    .stage = "shear",
                                    .affects = "shear",
                                    .rule = "quasi_static",
                                    .invalidates = false,
                                    .message = "inertial number 2e-3 above 1e-3"},
                                   {.key = "a",
                                    .stage = "shear",
                                    .affects = "critical_state",
                                    .rule = "stage_budget",
                                    .invalidates = true,
                                    .message = "stage budget reached"}});
  EXPECT_TRUE(shard.claim_node("b", "task", 60.0));
  return path;
}

ResultsStore study_database(const fs::path& path) {
  ResultsStore study = ResultsStore::open(path);
  study.register_study("s", "s.toml", "", {preparation_node("p"), case_node("a", "p"), case_node("b", "p")});
  return study;
}

TEST(ShardFold, CopiesOnlyTheNodesTheShardRanAndTheirCaseRows) {
  const ScratchFolder folder;
  const fs::path shard = typical_shard(folder.file("shard.sqlite"));
  EXPECT_EQ(raw_scalar(shard, "PRAGMA journal_mode"), "delete");
  const fs::path database = folder.file("study.sqlite");
  ResultsStore study = study_database(database);

  const ShardFold fold = study.fold_shard(shard);
  EXPECT_EQ(fold.done, 1);
  EXPECT_EQ(fold.failed, 0);
  EXPECT_EQ(raw_scalar(database,
                       "SELECT group_concat(key || ' ' || status || ' ' || attempts, ', ') FROM "
                       "(SELECT * FROM nodes ORDER BY key)"),
            "a done 1, b pending 0, p pending 0");  // p was made elsewhere, b never finished
  // The shard stored it relative to its own folder; this database relative to its own.
  EXPECT_EQ(raw_scalar(database, "SELECT output_path || ' ' || wall_seconds FROM nodes WHERE key = 'a'"),
            "results/cases/a.h5 3.0");
  EXPECT_EQ(raw_scalar(database, "SELECT peak_q_pa FROM case_summaries WHERE key = 'a'"), "1500000.0");
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM case_curves WHERE key = 'a'"), "30");
  EXPECT_EQ(raw_scalar(database, "SELECT density FROM cases WHERE key = 'a'"), "loose");
  EXPECT_EQ(raw_scalar(database, "PRAGMA foreign_key_check"), "");
}

TEST(ShardFold, CopiesTheWarningsOfTheNodesItFolds) {
  const ScratchFolder folder;
  const fs::path shard = typical_shard(folder.file("shard.sqlite"));
  const fs::path database = folder.file("study.sqlite");
  ResultsStore study = study_database(database);
  EXPECT_EQ(study.fold_shard(shard).done, 1);
  const std::string warnings =
      "SELECT group_concat(key || ' ' || coalesce(study, '-') || ' ' || source || ' ' || stage || ' ' || affects || "
      "' ' || rule || ' ' || invalidates || ' ' || message, '; ') FROM (SELECT * FROM case_warnings ORDER BY rowid)";
  EXPECT_EQ(raw_scalar(database, warnings), raw_scalar(shard, warnings));
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM case_warnings WHERE key = 'a' AND source = 'run'"), "2");
  EXPECT_FALSE(study.fold_shard(shard).changed());  // folding again does not repeat them
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM case_warnings"), "2");
}

TEST(ShardFold, FoldingAgainChangesNoByte) {
  const ScratchFolder folder;
  const fs::path shard = typical_shard(folder.file("shard.sqlite"));
  const fs::path database = folder.file("study.sqlite");
  EXPECT_TRUE(study_database(database).fold_shard(shard).changed());
  const std::string after_first = bytes_of(database);  // the store is closed: the WAL is checkpointed
  EXPECT_FALSE(ResultsStore::open(database).fold_shard(shard).changed());
  EXPECT_EQ(bytes_of(database), after_first);
}

TEST(ShardFold, NeverReplacesADoneNode) {
  const ScratchFolder folder;
  const fs::path first = typical_shard(folder.file("first.sqlite"), 1.5e6);
  const fs::path second = typical_shard(folder.file("second.sqlite"), 9.9e6);  // the same key, other numbers
  ResultsStore study = study_database(folder.file("study.sqlite"));
  EXPECT_EQ(study.fold_shard(first).done, 1);
  EXPECT_EQ(study.fold_shard(second).done, 0);
  EXPECT_EQ(raw_scalar(study.path(), "SELECT peak_q_pa FROM case_summaries WHERE key = 'a'"), "1500000.0");
}

TEST(ShardFold, AFailureYieldsToALaterSuccessAndNeverReturnsAfterARetry) {
  const ScratchFolder folder;
  const ManualClock clock;
  const fs::path failed = failed_shard(folder.file("failed.sqlite"), clock);
  ResultsStore study = ResultsStore::open(folder.file("study.sqlite"), clock.options());
  study.register_study("s", "s.toml", "", {case_node("c")});
  EXPECT_EQ(study.fold_shard(failed).failed, 1);
  EXPECT_EQ(raw_scalar(study.path(), "SELECT status || ': ' || failure FROM nodes WHERE key = 'c'"),
            "failed: servo diverged");
  EXPECT_FALSE(study.fold_shard(failed).changed());

  // --retry-failed makes it pending; the old failure must not come back with the next merge.
  EXPECT_EQ(study.reset_failed("s"), 1);
  EXPECT_FALSE(study.fold_shard(failed).changed());
  EXPECT_EQ(raw_scalar(study.path(), "SELECT status FROM nodes WHERE key = 'c'"), "pending");

  // A later shard that finished it wins.
  clock.set(clock.seconds->load() + 100.0);
  const fs::path done_shard = folder.file("done.sqlite");
  {
    ResultsStore shard = ResultsStore::open(done_shard, shard_options(clock.options()));
    shard.register_study("s", "s.toml", "", {case_node("c")});
    ASSERT_TRUE(shard.claim_node("c", "task", 60.0));
    shard.complete_case("c", "task", example_case_record(), SummaryRecord{}, {},
                        {.wall_seconds = 1.0, .output_path = {}});
  }
  EXPECT_EQ(study.fold_shard(done_shard).done, 1);
  EXPECT_FALSE(study.fold_shard(failed).changed());  // done stays done
  EXPECT_EQ(raw_scalar(study.path(), "SELECT status || ' ' || attempts FROM nodes WHERE key = 'c'"), "done 2");
}

TEST(ShardFold, AddsNodesTheStudyDatabaseDoesNotKnow) {
  const ScratchFolder folder;
  const fs::path shard = typical_shard(folder.file("shard.sqlite"));
  ResultsStore study = ResultsStore::open(folder.file("empty.sqlite"));
  EXPECT_EQ(study.fold_shard(shard).done, 1);
  EXPECT_EQ(raw_scalar(study.path(), "SELECT status || ' ' || label FROM nodes WHERE key = 'a'"), "done case a");
  EXPECT_EQ(raw_scalar(study.path(), "SELECT count(*) FROM nodes"), "1");
}

TEST(ShardFold, RefusesAFileThatIsNotAShard) {
  const ScratchFolder folder;
  ResultsStore study = ResultsStore::open(folder.file("study.sqlite"));
  EXPECT_NE(error_of([&] { study.fold_shard(folder.file("absent.sqlite")); }).find("no such file"), std::string::npos);
  raw_execute(folder.file("other.sqlite"), "CREATE TABLE t (x); INSERT INTO t VALUES (1)");
  EXPECT_NE(error_of([&] { study.fold_shard(folder.file("other.sqlite")); }).find("not a triax results database"),
            std::string::npos);
}

/// A submission folder of the cluster layout with one shard, `cases-000`.
fs::path submission_with_shard(const fs::path& cluster) {
  const fs::path submission = cluster / "001";
  fs::create_directories(submission / "shards");
  return cluster::shard_path(submission, cluster::share_name(cluster::Part::cases, 0));
}

TEST(ShardMerge, ATaskKilledInsideACompletionLeavesNothingToFoldAndItsShardUntouched) {
  const ScratchFolder folder;
  const fs::path cluster = folder.file("s.cluster");
  const fs::path shard = submission_with_shard(cluster);
  {
    ResultsStore store = ResultsStore::open(shard, shard_options());
    store.register_study("s", "s.toml", "", {case_node("a")});
    ASSERT_TRUE(store.claim_node("a", "doomed", 60.0));
  }
  const std::string before_completion = bytes_of(shard);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // A completion as the task writes it, with a page cache so small that SQLite must write the
    // changed pages into the file itself before COMMIT; killed just before the COMMIT.
    sqlite3* db = nullptr;
    if (sqlite3_open(shard.c_str(), &db) != SQLITE_OK) _exit(2);
    const std::string rows = [] {
      std::string sql;
      for (int k = 0; k < 3000; ++k)
        sql += fmt::format("INSERT INTO case_curves (key, row, bonds_intact, contacts) VALUES ('a', {}, 0, 0);", k);
      return sql;
    }();
    const std::string completion =
        "PRAGMA cache_size = 1; BEGIN IMMEDIATE;"
        "UPDATE nodes SET status = 'done', lease_owner = NULL, lease_expires = NULL WHERE key = 'a';"
        "INSERT INTO cases (key, density, confining_pressure_pa, bond_strength_j_m2, seed, particle_count, fidelity,"
        " shear_strain_rate, code_version, build_type, host) VALUES ('a', 'loose', 1, 1, 1, 1, 'x', 1, 'x', 'x', "
        "'x');" +
        rows;
    if (sqlite3_exec(db, completion.c_str(), nullptr, nullptr, nullptr) != SQLITE_OK) _exit(3);
    raise(SIGKILL);
    _exit(4);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "exit " << WEXITSTATUS(status);
  // The file holds half a transaction; only its hot journal beside it can undo that.
  ASSERT_TRUE(fs::exists(shard.string() + "-journal"));
  ASSERT_NE(bytes_of(shard), before_completion) << "the test must kill a completion that already wrote the file";
  const std::string shard_bytes = bytes_of(shard), journal_bytes = bytes_of(shard.string() + "-journal");

  ResultsStore study = ResultsStore::open(folder.file("s.sqlite"));
  study.register_study("s", "s.toml", "", {case_node("a")});
  const cluster::MergeReport report = cluster::merge_shards(study, cluster, {});
  ASSERT_EQ(report.shards.size(), 1u);
  EXPECT_TRUE(report.shards[0].folded) << report.shards[0].why;
  EXPECT_FALSE(report.total.changed());
  EXPECT_EQ(raw_scalar(study.path(), "SELECT status FROM nodes WHERE key = 'a'"), "pending");
  EXPECT_EQ(raw_scalar(study.path(), "SELECT count(*) FROM case_curves"), "0");
  EXPECT_EQ(bytes_of(shard), shard_bytes);  // the merge worked on a copy
  EXPECT_EQ(bytes_of(shard.string() + "-journal"), journal_bytes);
}

TEST(ShardFold, AnOldFailureDoesNotReturnOverALaterAttemptThatWasInterrupted) {
  const ScratchFolder folder;
  const ManualClock clock;
  const fs::path failed = failed_shard(folder.file("failed.sqlite"), clock);
  ResultsStore study = ResultsStore::open(folder.file("study.sqlite"), clock.options());
  study.register_study("s", "s.toml", "", {case_node("c")});
  EXPECT_EQ(study.fold_shard(failed).failed, 1);
  // Retried here later, and the retry killed: pending again, its claim newer than the failure.
  EXPECT_EQ(study.reset_failed("s"), 1);
  clock.set(clock.seconds->load() + 100.0);
  ASSERT_TRUE(study.claim_node("c", "local run", 10.0));
  clock.set(clock.seconds->load() + 100.0);
  EXPECT_EQ(study.reset_interrupted(), 1);
  EXPECT_FALSE(study.fold_shard(failed).changed());
  EXPECT_EQ(raw_scalar(study.path(), "SELECT status || ' ' || attempts FROM nodes WHERE key = 'c'"), "pending 2");
}

TEST(ShardMerge, TheFoldedPathsAreRelativeToTheStudyDatabasesFolder) {
  const ScratchFolder folder;
  const fs::path results = folder.file("results");
  const fs::path cluster = results / "s.cluster";
  const fs::path shard = typical_shard(submission_with_shard(cluster), 1.5e6, results / "cases" / "a.h5");
  EXPECT_EQ(raw_scalar(shard, "SELECT output_path FROM nodes WHERE key = 'a'"), "../../../cases/a.h5");
  ResultsStore study = study_database(results / "s.sqlite");
  EXPECT_EQ(cluster::merge_shards(study, cluster, {}).total.done, 1);  // folded from a private copy
  EXPECT_EQ(raw_scalar(study.path(), "SELECT output_path FROM nodes WHERE key = 'a'"), "cases/a.h5");
}

TEST(ShardMerge, LeavesTheShardsOfLiveTasksForLater) {
  const ScratchFolder folder;
  const fs::path cluster = folder.file("s.cluster");
  typical_shard(submission_with_shard(cluster));
  ResultsStore study = study_database(folder.file("s.sqlite"));
  const cluster::MergeReport left =
      cluster::merge_shards(study, cluster, [](const fs::path&, const std::string&) { return true; });
  ASSERT_EQ(left.shards.size(), 1u);
  EXPECT_FALSE(left.shards[0].folded);
  EXPECT_NE(left.shards[0].why.find("still running"), std::string::npos);
  EXPECT_EQ(raw_scalar(study.path(), "SELECT status FROM nodes WHERE key = 'a'"), "pending");
  EXPECT_EQ(cluster::merge_shards(study, cluster, {}).total.done, 1);
}

}  // namespace
}  // namespace triax
