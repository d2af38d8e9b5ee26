// The results database: its schema is created once and guarded by its version, a node is claimed by
// exactly one of several racing connections (threads and processes), leases expire, a completion
// killed before its commit leaves no trace, a read-only connection cannot write, and the shear
// curve is down-sampled keeping its peak and its end. The database is checked through a separate,
// raw sqlite3 connection, not through the store under test.
#include "orchestrator/store/results_store.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <new>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "orchestrator/store/schema.h"
#include "tests/orchestrator/store/store_fixtures.h"

namespace triax {
namespace {

namespace fs = std::filesystem;
using namespace triax::test;  // NOLINT: the fixtures of these tests

/// A study of `count` independent case nodes named n000, n001, ...
std::vector<NodeSpec> independent_cases(int count) {
  std::vector<NodeSpec> nodes;
  for (int k = 0; k < count; ++k) nodes.push_back(case_node(fmt::format("n{:03}", k)));
  return nodes;
}

// ---- schema --------------------------------------------------------------------------------------

TEST(ResultsStore, CreatesTheSchemaOnceAndReopensIt) {
  const ScratchFolder folder;
  const fs::path database = folder.file("results/study.sqlite");  // the folder is created too
  { ResultsStore first = ResultsStore::open(database); }
  {
    ResultsStore again = ResultsStore::open(database);
    ResultsStore concurrently = ResultsStore::open(database);
  }
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM schema_version"), "1");
  EXPECT_EQ(raw_scalar(database, "SELECT version FROM schema_version"), std::to_string(kSchemaVersion));
  EXPECT_EQ(raw_scalar(database, "PRAGMA journal_mode"), "wal");
  EXPECT_EQ(raw_scalar(database, "PRAGMA integrity_check"), "ok");
  for (const char* table :
       {"nodes", "studies", "study_nodes", "cases", "case_summaries", "case_curves", "fits", "correlations"})
    EXPECT_EQ(raw_scalar(database, fmt::format("SELECT count(*) FROM sqlite_schema WHERE name = '{}'", table)), "1")
        << table;
}

// Version 2 added the preparation's columns to case_summaries: a version-1 file gets them on opening.
TEST(ResultsStore, UpgradesAVersionOneDatabaseWithThePreparationColumns) {
  const ScratchFolder folder;
  const fs::path database = folder.file("study.sqlite");
  { ResultsStore created = ResultsStore::open(database); }
  const std::vector<std::string> added{
      "prepared_void_ratio",       "prepared_contacts", "preparation_generation_friction", "preparation_gas_velocity",
      "preparation_trim_friction", "preparation_steps", "preparation_trim_steps"};
  for (const std::string& column : added) raw_execute(database, "ALTER TABLE case_summaries DROP COLUMN " + column);
  raw_execute(database, "DELETE FROM schema_version; INSERT INTO schema_version VALUES (1, 'before')");
  { ResultsStore upgraded = ResultsStore::open(database); }
  EXPECT_EQ(raw_scalar(database, "SELECT max(version) FROM schema_version"), std::to_string(kSchemaVersion));
  for (const std::string& column : added)
    EXPECT_EQ(
        raw_scalar(database,
                   fmt::format("SELECT count(*) FROM pragma_table_info('case_summaries') WHERE name = '{}'", column)),
        "1")
        << column;
}

TEST(ResultsStore, RefusesADatabaseOfANewerSchemaVersion) {
  const ScratchFolder folder;
  const fs::path database = folder.file("study.sqlite");
  { ResultsStore created = ResultsStore::open(database); }
  raw_execute(database, fmt::format("INSERT INTO schema_version VALUES ({}, 'later')", kSchemaVersion + 1));
  for (const std::string& error :
       {error_of([&] { ResultsStore::open(database); }), error_of([&] { ResultsStore::open_read_only(database); })}) {
    EXPECT_NE(error.find(database.string()), std::string::npos) << error;
    EXPECT_NE(error.find(fmt::format("schema version {}", kSchemaVersion + 1)), std::string::npos) << error;
    EXPECT_NE(error.find("newer"), std::string::npos) << error;
  }
}

TEST(ResultsStore, RefusesFilesThatAreNotResultsDatabases) {
  const ScratchFolder folder;
  const fs::path foreign = folder.file("foreign.sqlite");
  raw_execute(foreign, "CREATE TABLE measurements (x REAL)");
  EXPECT_NE(error_of([&] { ResultsStore::open(foreign); }).find("not a triax results database"), std::string::npos);
  const fs::path text = folder.file("notes.sqlite");
  std::ofstream(text) << "this is not a database, but it is long enough to look like a file header...\n";
  EXPECT_NE(error_of([&] { ResultsStore::open(text); }).find("not a database"), std::string::npos);
  const std::string missing = error_of([&] { ResultsStore::open_read_only(folder.file("absent.sqlite")); });
  EXPECT_NE(missing.find("no results database here"), std::string::npos) << missing;
}

// ---- the stage graph -----------------------------------------------------------------------------

TEST(ResultsStore, StudiesShareIdenticalNodes) {
  const ScratchFolder folder;
  ResultsStore store = ResultsStore::open(folder.file("shared.sqlite"));
  store.register_study("first", "studies/first.toml", "text of first",
                       {preparation_node("prep"), case_node("a", "prep"), case_node("b", "prep")});
  store.register_study("second", "studies/second.toml", "text of second",
                       {case_node("c", "prep"), case_node("a", "prep"), preparation_node("prep")});
  const fs::path database = store.path();
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM nodes"), "4");
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM study_nodes WHERE key = 'prep'"), "2");
  EXPECT_EQ(raw_scalar(database, "SELECT study FROM nodes WHERE key = 'a'"), "first");  // the first registrant

  std::vector<std::string> second;
  for (const NodeRecord& node : store.nodes("second")) second.push_back(node.key);
  EXPECT_EQ(second, (std::vector<std::string>{"c", "a", "prep"}));  // the definition's order

  // An edited definition replaces the membership and the text; the nodes stay for other studies.
  store.register_study("first", "studies/first.toml", "edited", {case_node("b", "prep")});
  ASSERT_EQ(store.nodes("first").size(), 1u);
  EXPECT_EQ(store.nodes("first")[0].key, "b");
  EXPECT_EQ(raw_scalar(database, "SELECT definition_text FROM studies WHERE name = 'first'"), "edited");
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM nodes"), "4");

  const std::string orphan =
      error_of([&] { store.register_study("third", "t.toml", "", {case_node("d", "nowhere")}); });
  EXPECT_NE(orphan.find("depends on node nowhere"), std::string::npos) << orphan;
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM studies WHERE name = 'third'"), "0");  // rolled back
}

TEST(ResultsStore, UpsertNeverClobbersADoneNode) {
  const ScratchFolder folder;
  ResultsStore store = ResultsStore::open(folder.file("upsert.sqlite"));
  NodeSpec prep = preparation_node("prep");
  prep.study = "s";
  store.upsert_node(prep);
  prep.label = "renamed while pending";
  EXPECT_EQ(store.upsert_node(prep).label, "renamed while pending");

  ASSERT_TRUE(store.claim_node("prep", "worker", 60.0));
  store.complete_node("prep", "worker", {.wall_seconds = 12.5, .output_path = folder.file("results/prep.h5").string()});
  prep.label = "renamed when done";
  prep.output_path = "elsewhere.h5";
  const NodeRecord stored = store.upsert_node(prep);
  EXPECT_EQ(stored.status, NodeStatus::done);
  EXPECT_EQ(stored.label, "renamed while pending");
  EXPECT_EQ(stored.output_path, "results/prep.h5");
  EXPECT_EQ(stored.wall_seconds, 12.5);

  prep.kind = NodeKind::analysis;
  EXPECT_NE(error_of([&] { store.upsert_node(prep); }).find("one key must always name the same work"),
            std::string::npos);
}

// ---- claims and leases ---------------------------------------------------------------------------

/// A barrier for two parties that works across fork() when placed in shared memory, and gives up
/// after a deadline so that a racer that died makes the test fail instead of hang.
struct RaceBarrier {
  std::atomic<int> arrived{0};
  std::atomic<int> round{0};

  /// False when the other party did not arrive within 10 s.
  bool arrive_and_wait() {
    const int this_round = round.load();
    if (arrived.fetch_add(1) == 1) {
      arrived.store(0);
      round.fetch_add(1);
      return true;
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (round.load() == this_round) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::yield();  // the other party may need this core
    }
    return true;
  }
};
static_assert(std::atomic<int>::is_always_lock_free, "the barrier is shared between processes");

/// A RaceBarrier in memory a forked child shares with its parent.
RaceBarrier* shared_race_barrier() {
  void* memory = mmap(nullptr, sizeof(RaceBarrier), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  EXPECT_NE(memory, MAP_FAILED);
  return new (memory) RaceBarrier;
}

TEST(ResultsStoreClaim, TwoThreadsClaimEachNodeExactlyOnce) {
  const ScratchFolder folder;
  const fs::path database = folder.file("race.sqlite");
  constexpr int kNodes = 100;
  ResultsStore::open(database).register_study("race", "race.toml", "", independent_cases(kNodes));

  // Both threads go for the same node at the same moment, node after node.
  RaceBarrier barrier;
  std::vector<std::string> claimed[2];
  std::atomic<bool> in_step{true};
  const auto race = [&](int worker) {
    ResultsStore store = ResultsStore::open(database);  // one connection per thread
    for (int k = 0; k < kNodes; ++k) {
      if (!barrier.arrive_and_wait()) {
        in_step = false;
        return;
      }
      const std::string key = fmt::format("n{:03}", k);
      if (store.claim_node(key, fmt::format("thread-{}", worker), 60.0)) claimed[worker].push_back(key);
    }
  };
  std::thread first(race, 0), second(race, 1);
  first.join();
  second.join();
  ASSERT_TRUE(in_step);

  std::multiset<std::string> all(claimed[0].begin(), claimed[0].end());
  all.insert(claimed[1].begin(), claimed[1].end());
  EXPECT_EQ(all.size(), static_cast<std::size_t>(kNodes));
  EXPECT_EQ(std::set<std::string>(all.begin(), all.end()).size(), static_cast<std::size_t>(kNodes));
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM nodes WHERE status = 'running' AND attempts = 1"),
            std::to_string(kNodes));
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM nodes WHERE lease_owner = 'thread-0'"),
            std::to_string(claimed[0].size()));
  RecordProperty("claims_of_thread_0", static_cast<int>(claimed[0].size()));
}

TEST(ResultsStoreClaim, TwoProcessesClaimEachNodeExactlyOnce) {
  const ScratchFolder folder;
  const fs::path database = folder.file("fork.sqlite");
  constexpr int kNodes = 100;
  ResultsStore::open(database).register_study("race", "race.toml", "", independent_cases(kNodes));

  // Round after round both processes ask for the next node at the same moment: each round gives
  // each of them a different node, so each ends with exactly half. Each opens its own connection
  // after the fork (a connection must never cross one).
  RaceBarrier* barrier = shared_race_barrier();
  const auto claim_in_rounds = [&](const std::string& owner) {
    ResultsStore store = ResultsStore::open(database);
    int count = 0;
    while (true) {
      if (!barrier->arrive_and_wait()) return -1;
      if (!store.claim_next("race", owner, 60.0)) return count;
      ++count;
    }
  };
  int report[2];
  ASSERT_EQ(pipe(report), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    int count = -1;
    try {
      count = claim_in_rounds("child");
    } catch (...) {
    }
    const bool sent = write(report[1], &count, sizeof count) == sizeof count;
    _exit(sent && count >= 0 ? 0 : 1);
  }
  const int parent_count = claim_in_rounds("parent");
  int child_count = -1;
  ASSERT_EQ(read(report[0], &child_count, sizeof child_count), static_cast<ssize_t>(sizeof child_count));
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  close(report[0]);
  close(report[1]);
  munmap(barrier, sizeof(RaceBarrier));

  EXPECT_EQ(parent_count, kNodes / 2);
  EXPECT_EQ(child_count, kNodes / 2);
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM nodes WHERE status = 'running' AND attempts = 1"),
            std::to_string(kNodes));
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM nodes WHERE lease_owner = 'child'"), std::to_string(kNodes / 2));
}

TEST(ResultsStoreClaim, ExpiredLeasesCanBeReclaimedLiveOnesCannot) {
  const ScratchFolder folder;
  const ManualClock clock;
  ResultsStore first = ResultsStore::open(folder.file("lease.sqlite"), clock.options());
  ResultsStore second = ResultsStore::open(folder.file("lease.sqlite"), clock.options());
  first.register_study("s", "s.toml", "", {preparation_node("a")});

  clock.set(1000.0);
  const std::optional<NodeRecord> claimed = first.claim_node("a", "first", 10.0);
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->status, NodeStatus::running);
  EXPECT_EQ(claimed->lease_expires, 1010.0);
  EXPECT_EQ(claimed->attempts, 1);
  EXPECT_EQ(claimed->started_at, iso_utc(1000.0));

  clock.set(1005.0);
  EXPECT_FALSE(second.claim_node("a", "second", 10.0));   // live
  EXPECT_FALSE(second.renew_lease("a", "second", 10.0));  // not its lease
  EXPECT_TRUE(first.renew_lease("a", "first", 10.0));     // now until 1015
  clock.set(1012.0);
  EXPECT_FALSE(second.claim_node("a", "second", 10.0));  // still live thanks to the renewal

  clock.set(1015.0);
  const std::optional<NodeRecord> taken = second.claim_node("a", "second", 10.0);
  ASSERT_TRUE(taken);
  EXPECT_EQ(taken->lease_owner, "second");
  EXPECT_EQ(taken->attempts, 2);
  EXPECT_FALSE(first.renew_lease("a", "first", 10.0));
  std::string lost;
  try {
    first.complete_node("a", "first", {});
  } catch (const LeaseLost& error) {
    lost = error.what();
  }
  EXPECT_NE(lost.find("first no longer holds it"), std::string::npos) << lost;
  EXPECT_NE(lost.find("held by second"), std::string::npos) << lost;
}

TEST(ResultsStoreClaim, ResetInterruptedFreesOnlyExpiredLeases) {
  const ScratchFolder folder;
  const ManualClock clock;
  ResultsStore store = ResultsStore::open(folder.file("interrupted.sqlite"), clock.options());
  store.register_study("s", "s.toml", "", {case_node("short"), case_node("long"), case_node("idle")});
  clock.set(2000.0);
  ASSERT_TRUE(store.claim_node("short", "dead-worker", 5.0));
  ASSERT_TRUE(store.claim_node("long", "live-worker", 500.0));
  clock.set(2010.0);
  EXPECT_EQ(store.reset_interrupted(), 1);
  EXPECT_EQ(store.node("short")->status, NodeStatus::pending);
  EXPECT_EQ(store.node("short")->lease_owner, "");
  EXPECT_EQ(store.node("long")->status, NodeStatus::running);
  EXPECT_EQ(store.node("idle")->status, NodeStatus::pending);
}

TEST(ResultsStoreClaim, AReleasedNodeIsPendingAtOnceAndKeepsItsReason) {
  const ScratchFolder folder;
  ResultsStore store = ResultsStore::open(folder.file("released.sqlite"));
  store.register_study("s", "s.toml", "", {case_node("stopped"), case_node("full")});
  ASSERT_TRUE(store.claim_node("stopped", "worker", 600.0));
  ASSERT_TRUE(store.claim_node("full", "worker", 600.0));
  store.release_node("stopped", "worker");
  store.release_node("full", "worker", "no space left");
  EXPECT_THROW(store.release_node("full", "worker"), LeaseLost);  // it no longer holds it
  const std::string rows = raw_scalar(folder.file("released.sqlite"),
                                      "SELECT group_concat(key || ' ' || status || ' ' || attempts || ' ' || "
                                      "coalesce(failure, '-') || ' ' || coalesce(lease_owner, '-'), ', ') FROM "
                                      "(SELECT * FROM nodes ORDER BY key)");
  EXPECT_EQ(rows, "full pending 1 no space left -, stopped pending 1 - -");
  EXPECT_TRUE(store.claim_node("stopped", "next", 600.0));  // no lease to wait for
}

TEST(ResultsStoreClaim, ResetAbandonedFreesTheNodesOfOwnersThatAreGone) {
  const ScratchFolder folder;
  ResultsStore store = ResultsStore::open(folder.file("abandoned.sqlite"));
  store.register_study("s", "s.toml", "", {case_node("a"), case_node("b"), case_node("c")});
  ASSERT_TRUE(store.claim_node("a", "gone", 600.0));
  ASSERT_TRUE(store.claim_node("b", "alive", 600.0));
  ASSERT_TRUE(store.claim_node("c", "gone", 600.0));
  const std::vector<NodeRecord> freed = store.reset_abandoned([](const std::string& owner) { return owner == "gone"; });
  ASSERT_EQ(freed.size(), 2u);
  EXPECT_EQ(freed[0].key, "a");
  EXPECT_EQ(freed[0].lease_owner, "gone");
  EXPECT_EQ(raw_scalar(folder.file("abandoned.sqlite"),
                       "SELECT group_concat(key || ' ' || status, ', ') FROM (SELECT * FROM nodes ORDER BY key)"),
            "a pending, b running, c pending");
}

TEST(ResultsStore, FitsAndReportsRefuseFilesThatAreNotResultsDatabases) {
  const ScratchFolder folder;
  std::ofstream(folder.file("empty.sqlite")).flush();  // 0 bytes
  StoreOptions existing_only;
  existing_only.create_schema = false;
  EXPECT_THROW(ResultsStore::open(folder.file("empty.sqlite"), existing_only), StoreError);
  EXPECT_EQ(fs::file_size(folder.file("empty.sqlite")), 0u);  // no schema given to it
  ResultsStore::open(folder.file("good.sqlite")).register_study("s", "s.toml", "", {case_node("a")});
  EXPECT_NO_THROW(ResultsStore::open_read_only(folder.file("good.sqlite")).verify());
}

TEST(ResultsStoreClaim, ClaimNextWaitsForTheDependency) {
  const ScratchFolder folder;
  ResultsStore store = ResultsStore::open(folder.file("next.sqlite"));
  store.register_study("s", "s.toml", "", {case_node("case", "prep"), preparation_node("prep")});
  const std::optional<NodeRecord> first = store.claim_next("s", "w", 60.0);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->key, "prep");  // the case is listed first but starts from the preparation
  EXPECT_FALSE(store.claim_next("s", "w", 60.0));
  store.complete_node("prep", "w", {.wall_seconds = 1.0, .output_path = {}});
  const std::optional<NodeRecord> second = store.claim_next("s", "w", 60.0);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->key, "case");
}

TEST(ResultsStore, StoresPathsRelativeToItsFolderSoThatTheyOpenAfterTheFolderMoves) {
  const ScratchFolder folder;
  const fs::path results = folder.file("results");
  fs::create_directories(results / "cases");
  { std::ofstream(results / "cases" / "a.h5") << "case a"; }
  {
    ResultsStore store = ResultsStore::open(results / "s.sqlite");
    NodeSpec a = case_node("a");
    a.output_path = (results / "cases" / "a.h5").string();  // absolute
    NodeSpec b = case_node("b");
    // Relative to the working directory, as `--results` gives it.
    b.output_path = (fs::relative(results, fs::current_path()) / "cases" / "b.h5").string();
    store.register_study("s", "s.toml", "", {a, b});
    EXPECT_EQ(store.node("a")->output_path, "cases/a.h5");
    EXPECT_EQ(store.node("b")->output_path, "cases/b.h5");
    ASSERT_TRUE(store.claim_node("a", "w", 60.0));
    store.complete_case("a", "w", example_case_record(), SummaryRecord{}, {},
                        {.wall_seconds = 1.0, .output_path = (results / "cases" / "a.h5").string()});
  }
  // The results folder moved, with its database.
  const fs::path moved = folder.file("elsewhere/moved");
  fs::create_directories(moved.parent_path());
  fs::rename(results, moved);
  const fs::path database = moved / "s.sqlite";
  const std::string stored = raw_scalar(database, "SELECT output_path FROM case_overview WHERE key = 'a'");
  EXPECT_EQ(stored, "cases/a.h5");
  std::string text;
  std::getline(std::ifstream(database.parent_path() / stored), text);  // os.path.join(dirname(db), output_path)
  EXPECT_EQ(text, "case a");
  EXPECT_EQ(ResultsStore::open_read_only(database).located(stored), moved / "cases" / "a.h5");
}

// ---- completions ---------------------------------------------------------------------------------

TEST(ResultsStoreCompletion, CompleteCaseStoresTheWholeResult) {
  const ScratchFolder folder;
  ResultsStore store = ResultsStore::open(folder.file("complete.sqlite"));
  store.register_study("s", "s.toml", "", {case_node("a")});
  const std::optional<NodeRecord> claimed = store.claim_node("a", "w", 60.0);
  ASSERT_TRUE(claimed);
  const std::vector<SeriesRow> curve = downsample_shear_curve(synthetic_shear(1000, 300), 50);
  SummaryRecord summary;
  summary.peak_q_pa = 2e6;
  summary.peak_sigma3_pa = 300e3;
  summary.peak_sigma1_pa = 2.3e6;
  summary.bonds_created = 1000;
  summary.critical_e_slope = std::nan("");  // stored as NULL, without losing the case
  summary.stage_seconds = {1.5, 2.0, 3.0, 4.0, 5.0, 6.25};
  store.complete_case("a", "w", example_case_record(), summary, curve,
                      {.wall_seconds = 21.75, .output_path = folder.file("results/s/a.h5").string()});

  const fs::path database = store.path();
  const NodeRecord done = *store.node("a");
  EXPECT_EQ(done.status, NodeStatus::done);
  EXPECT_EQ(done.lease_owner, "");
  EXPECT_EQ(done.wall_seconds, 21.75);
  EXPECT_EQ(done.output_path, "results/s/a.h5");
  EXPECT_EQ(raw_scalar(database, "SELECT started_at FROM cases WHERE key = 'a'"), claimed->started_at);
  EXPECT_EQ(raw_scalar(database, "SELECT confining_pressure_pa FROM cases WHERE key = 'a'"), "300000.0");
  EXPECT_EQ(raw_scalar(database, "SELECT peak_sigma1_pa - peak_sigma3_pa FROM case_summaries"), "2000000.0");
  EXPECT_EQ(raw_scalar(database, "SELECT critical_e_slope IS NULL FROM case_summaries"), "1");
  EXPECT_EQ(raw_scalar(database, "SELECT stage_seconds_json FROM case_summaries"), "[1.5, 2, 3, 4, 5, 6.25]");
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM case_curves WHERE key = 'a'"), std::to_string(curve.size()));
  EXPECT_EQ(raw_scalar(database, "SELECT max(q_pa) FROM case_curves"), "2000000.0");

  // A case goes through complete_case only, and a done node cannot be completed again.
  EXPECT_NE(error_of([&] { store.complete_node("a", "w", {}); }).find("complete_case"), std::string::npos);
  EXPECT_NE(error_of([&] {
              store.complete_case("a", "w", example_case_record(), summary, curve, {});
            }).find("no longer holds it; it is done"),
            std::string::npos);
}

TEST(ResultsStoreCompletion, AProcessKilledBeforeTheCommitLeavesNoTrace) {
  const ScratchFolder folder;
  const fs::path database = folder.file("killed.sqlite");
  const ManualClock clock;
  ResultsStore::open(database).register_study("s", "s.toml", "", {case_node("a")});
  const std::vector<SeriesRow> curve = downsample_shear_curve(synthetic_shear(1000, 300), 40);

  int report[2];
  ASSERT_EQ(pipe(report), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // The hook sees the uncommitted rows through the same connection, says how many, and dies.
    ResultsStore* self = nullptr;
    StoreOptions options = clock.options();
    options.before_completion_commit = [&] {
      const QueryResult rows = self->query("SELECT count(*) FROM case_curves WHERE key = 'a'");
      const int written = std::stoi(rows.rows.at(0).at(0));
      if (write(report[1], &written, sizeof written) != sizeof written) _exit(3);
      raise(SIGKILL);
    };
    try {
      ResultsStore store = ResultsStore::open(database, options);
      self = &store;
      if (store.claim_node("a", "doomed", 60.0))
        store.complete_case("a", "doomed", example_case_record(), SummaryRecord{}, curve,
                            {.wall_seconds = 1.0, .output_path = {}});
    } catch (...) {
    }
    _exit(2);  // not reached when the hook ran
  }
  close(report[1]);
  int written_before_kill = -1;
  EXPECT_EQ(read(report[0], &written_before_kill, sizeof written_before_kill),
            static_cast<ssize_t>(sizeof written_before_kill));
  close(report[0]);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "the child did not die in the hook";
  EXPECT_EQ(written_before_kill, static_cast<int>(curve.size()));  // the rows were in, uncommitted

  EXPECT_EQ(raw_scalar(database, "PRAGMA integrity_check"), "ok");
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM pragma_foreign_key_check"), "0");
  EXPECT_EQ(raw_scalar(database, "SELECT status || ' ' || lease_owner FROM nodes WHERE key = 'a'"), "running doomed");
  for (const char* table : {"cases", "case_summaries", "case_curves"})
    EXPECT_EQ(raw_scalar(database, fmt::format("SELECT count(*) FROM {}", table)), "0") << table;

  // The lease runs out, the node is reset and completes normally.
  ResultsStore store = ResultsStore::open(database, clock.options());
  clock.set(clock.seconds->load() + 61.0);
  EXPECT_EQ(store.reset_interrupted(), 1);
  ASSERT_TRUE(store.claim_node("a", "survivor", 60.0));
  store.complete_case("a", "survivor", example_case_record(), SummaryRecord{}, curve,
                      {.wall_seconds = 1.0, .output_path = {}});
  EXPECT_EQ(raw_scalar(database, "SELECT status || ' ' || attempts FROM nodes WHERE key = 'a'"), "done 2");
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM case_curves"), std::to_string(curve.size()));
}

TEST(ResultsStoreCompletion, FailedNodesAreRetriedOnRequest) {
  const ScratchFolder folder;
  ResultsStore store = ResultsStore::open(folder.file("failed.sqlite"));
  store.register_study("s", "s.toml", "", {case_node("a"), case_node("b")});
  store.register_study("other", "o.toml", "", {case_node("c")});
  for (const char* key : {"a", "c"}) {
    ASSERT_TRUE(store.claim_node(key, "w", 60.0));
    store.release_failed(key, "w", "servo did not reach 300 kPa", 3.5);
  }
  EXPECT_EQ(store.node("a")->status, NodeStatus::failed);
  EXPECT_EQ(store.node("a")->failure, "servo did not reach 300 kPa");
  EXPECT_FALSE(store.claim_node("a", "w", 60.0));  // failed nodes wait for --retry-failed

  EXPECT_EQ(store.reset_failed("s"), 1);
  EXPECT_EQ(store.node("a")->status, NodeStatus::pending);
  EXPECT_EQ(store.node("a")->failure, "servo did not reach 300 kPa");  // readable until the next claim
  EXPECT_EQ(store.node("c")->status, NodeStatus::failed);              // another study's
  const std::optional<NodeRecord> retried = store.claim_node("a", "w", 60.0);
  ASSERT_TRUE(retried);
  EXPECT_EQ(retried->attempts, 2);
  EXPECT_EQ(retried->failure, "");

  const std::string unknown = error_of([&] { store.reset_failed("typo"); });
  EXPECT_NE(unknown.find("no study 'typo' in this database (studies: other, s)"), std::string::npos) << unknown;
}

// ---- reading -------------------------------------------------------------------------------------

TEST(ResultsStore, AReadOnlyConnectionCannotWrite) {
  const ScratchFolder folder;
  const fs::path database = folder.file("readonly.sqlite");
  ResultsStore::open(database).register_study("s", "s.toml", "", {case_node("a")});
  const ResultsStore reader = ResultsStore::open_read_only(database);
  EXPECT_TRUE(reader.read_only());

  const std::string insert = error_of([&] { (void)reader.query("INSERT INTO studies VALUES ('x', 'p', 't', 'now')"); });
  EXPECT_NE(insert.find(database.string()), std::string::npos) << insert;
  EXPECT_NE(insert.find("open read-only"), std::string::npos) << insert;
  ResultsStore also_read_only = ResultsStore::open_read_only(database);
  const std::string claim = error_of([&] { also_read_only.claim_node("a", "w", 60.0); });
  EXPECT_NE(claim.find("cannot claim node a: the database is open read-only"), std::string::npos) << claim;
  EXPECT_EQ(raw_scalar(database, "SELECT count(*) FROM studies"), "1");
  EXPECT_EQ(raw_scalar(database, "SELECT status FROM nodes"), "pending");
}

TEST(ResultsStore, QueryReturnsColumnNamesAndRows) {
  const ScratchFolder folder;
  ResultsStore store = ResultsStore::open(folder.file("query.sqlite"));
  store.register_study("s", "s.toml", "", {case_node("b"), case_node("a")});
  ASSERT_TRUE(store.claim_node("b", "w", 0.1));
  const ResultsStore reader = ResultsStore::open_read_only(store.path());
  const QueryResult result =
      reader.query("SELECT key, attempts, lease_owner, 0.1 AS tenth, 3e5 AS pressure FROM nodes ORDER BY key;");
  EXPECT_EQ(result.columns, (std::vector<std::string>{"key", "attempts", "lease_owner", "tenth", "pressure"}));
  ASSERT_EQ(result.rows.size(), 2u);
  EXPECT_EQ(result.rows[0], (std::vector<std::string>{"a", "0", "", "0.1", "300000"}));  // NULL reads as ''
  EXPECT_EQ(result.rows[1], (std::vector<std::string>{"b", "1", "w", "0.1", "300000"}));
  EXPECT_NE(error_of([&] { (void)reader.query("SELECT 1; SELECT 2"); }).find("one SQL statement at a time"),
            std::string::npos);
  EXPECT_NE(error_of([&] { (void)reader.query("SELECT nonsense FROM nowhere"); }).find("no such table: nowhere"),
            std::string::npos);
}

// ---- what a finished case stores -----------------------------------------------------------------

TEST(StoreCurve, DownsamplingKeepsTheFirstThePeakAndTheLastRow) {
  std::vector<SeriesRow> rows(30);  // stage 5 rows before the shear are ignored
  for (SeriesRow& row : rows) row.stage = static_cast<int>(StageId::compression_to_confinement);
  const std::vector<SeriesRow> shear = synthetic_shear(5000, 1234);
  rows.insert(rows.end(), shear.begin(), shear.end());

  constexpr std::size_t kMaxRows = 200;
  const std::vector<SeriesRow> kept = downsample_shear_curve(rows, kMaxRows);
  EXPECT_LE(kept.size(), kMaxRows);
  EXPECT_GE(kept.size(), kMaxRows - 20);  // nearest rows rarely coincide where rows are denser than the grid
  EXPECT_EQ(kept.front().step, shear.front().step);
  EXPECT_EQ(kept.back().step, shear.back().step);
  EXPECT_TRUE(
      std::any_of(kept.begin(), kept.end(), [&](const SeriesRow& row) { return row.step == shear[1234].step; }));
  const double grid_spacing = 0.46 / static_cast<double>(kMaxRows - 2);
  const double widest_row_spacing = shear.back().axial_strain - shear[shear.size() - 2].axial_strain;
  for (std::size_t k = 1; k < kept.size(); ++k) {
    EXPECT_EQ(kept[k].stage, static_cast<int>(StageId::shear));
    EXPECT_GT(kept[k].step, kept[k - 1].step);
    // Uniform in strain: no gap wider than a grid cell plus the rows' own spacing.
    EXPECT_LE(kept[k].axial_strain - kept[k - 1].axial_strain, grid_spacing + widest_row_spacing) << "row " << k;
  }
  EXPECT_EQ(downsample_shear_curve(shear, 6000).size(), shear.size());  // short curves are kept whole
  EXPECT_THROW(downsample_shear_curve(shear, 2), std::invalid_argument);
}

TEST(StoreCurve, SummaryRecordTakesPeakStressesAndBondBreaksFromTheShear) {
  std::vector<SeriesRow> rows = synthetic_shear(100, 40);
  rows[40].sigma_x = 290e3;
  rows[40].sigma_y = 310e3;
  rows[0].bonds_intact = 1000;
  rows[40].bonds_intact = 700;
  rows[99].bonds_intact = 650;
  CaseSummary summary;
  summary.peak_deviator_stress = rows[40].deviator_stress;
  summary.bonds_broken = 400;  // 50 broke before the shear
  const SummaryRecord record = make_summary_record(summary, rows);
  EXPECT_EQ(record.peak_sigma3_pa, 300e3);
  EXPECT_EQ(record.peak_sigma1_pa, 300e3 + 2e6);  // σ1 = σ3 + q, docs/model.md#analysis
  EXPECT_EQ(record.bonds_broken_before_peak, 300);
  EXPECT_EQ(record.bonds_broken_after_peak, 50);
  EXPECT_EQ(record.bonds_broken, 400);
}

}  // namespace
}  // namespace triax
