// `triax study run` as a real process: killed with SIGKILL at random moments and resumed until
// done, it ends with the same results as an uninterrupted run; two runners on one database run
// every node once; a malformed study file touches no database.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <thread>

#include "orchestrator/store/results_store.h"
#include "tests/orchestrator/scheduling/tiny_study.h"

namespace triax {
namespace {

namespace fs = std::filesystem;

const std::string kStudy =
    test::tiny_study_toml("tiny", "confining_pressure_kpa = [100, 200]\nbond_strength = [0, 30]");

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("triax-study-test-" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

fs::path write_study(const fs::path& dir, const std::string& text) {
  const fs::path path = dir / "tiny.toml";
  std::ofstream(path) << text;
  return path;
}

/// Starts `triax study run` in the background; returns its pid.
pid_t start_runner(const fs::path& study, const fs::path& results, const std::string& threads = "2") {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string log = (results / ("runner-" + std::to_string(::getpid()) + ".log")).string();
    freopen(log.c_str(), "w", stderr);
    freopen("/dev/null", "w", stdout);
    execl(TRIAX_EXECUTABLE, TRIAX_EXECUTABLE, "study", "run", study.c_str(), "--results", results.c_str(), "--threads",
          threads.c_str(), "--lease", "1", "--checkpoint-interval", "2000", static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

int wait_exit(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

/// key → the numbers of its summary, as text (exact: reals in shortest round-trip form).
std::map<std::string, std::string> summaries(const fs::path& db) {
  const ResultsStore store = ResultsStore::open_read_only(db);
  const QueryResult r = store.query(
      "SELECT key, peak_q_pa, peak_axial_strain, critical_void_ratio, bonds_created, bonds_broken, total_steps, "
      "void_ratio_start_of_shear FROM case_summaries ORDER BY key");
  std::map<std::string, std::string> out;
  for (const auto& row : r.rows) {
    std::string all;
    for (std::size_t c = 1; c < row.size(); ++c) all += row[c] + " ";
    out[row[0]] = all;
  }
  return out;
}

/// Whether the study's database shows a node running (false while it does not exist yet).
bool node_running(const fs::path& db) {
  try {
    const ResultsStore store = ResultsStore::open_read_only(db);
    return store.query("SELECT count(*) FROM nodes WHERE status = 'running'").rows.at(0).at(0) != "0";
  } catch (const std::exception&) {
    return false;
  }
}

TEST(StudyRunner, KilledAtRandomMomentsAndResumedEqualsTheUninterruptedRun) {
  const fs::path reference_dir = scratch("reference");
  const fs::path study = write_study(reference_dir, kStudy);
  const auto started = std::chrono::steady_clock::now();
  ASSERT_EQ(wait_exit(start_runner(study, reference_dir)), 0);
  // The kills fall inside a run's own duration on this machine (a fixed delay can come after
  // the end on a fast one).
  const auto reference_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - started).count();
  const auto expected = summaries(reference_dir / "tiny.sqlite");
  ASSERT_EQ(expected.size(), 4u);

  const fs::path killed_dir = scratch("killed");
  const fs::path killed_study = write_study(killed_dir, kStudy);
  std::mt19937 rng(12345);
  int kills = 0, exit_code = -1;
  for (int attempt = 0; attempt < 12; ++attempt) {
    const pid_t pid = start_runner(killed_study, killed_dir);
    if (kills < 4) {
      // Once a node runs (past the runner's start-up), then up to a quarter of an uninterrupted
      // run's time later, so that the kill interrupts real work.
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(2 * reference_ms);
      while (std::chrono::steady_clock::now() < deadline && !node_running(killed_dir / "tiny.sqlite"))
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      std::this_thread::sleep_for(std::chrono::milliseconds(rng() % (reference_ms / 4 + 1)));
      if (kill(pid, SIGKILL) == 0) ++kills;
      const int code = wait_exit(pid);
      if (code == 0) {
        exit_code = 0;
        break;
      }
      continue;
    }
    exit_code = wait_exit(pid);
    break;
  }
  ASSERT_EQ(exit_code, 0) << "the study never finished after " << kills << " kills";
  EXPECT_GE(kills, 1);
  const ResultsStore store = ResultsStore::open_read_only(killed_dir / "tiny.sqlite");
  EXPECT_EQ(store.query("PRAGMA integrity_check").rows.at(0).at(0), "ok");
  // The kills interrupted real work: some node was claimed again after its runner died.
  EXPECT_GE(std::stoi(store.query("SELECT max(attempts) FROM nodes").rows.at(0).at(0)), 2);
  EXPECT_EQ(summaries(killed_dir / "tiny.sqlite"), expected);
}

TEST(StudyRunner, TwoRunnersOnOneDatabaseRunEveryNodeOnce) {
  const fs::path dir = scratch("concurrent");
  const fs::path study = write_study(dir, kStudy);
  const pid_t a = start_runner(study, dir, "1");
  const pid_t b = start_runner(study, dir, "1");
  EXPECT_EQ(wait_exit(a), 0);
  EXPECT_EQ(wait_exit(b), 0);
  const ResultsStore store = ResultsStore::open_read_only(dir / "tiny.sqlite");
  const QueryResult nodes = store.query("SELECT label, status, attempts FROM nodes ORDER BY label");
  ASSERT_EQ(nodes.rows.size(), 5u);  // one preparation (one density, one seed) and its 4 cases
  for (const auto& row : nodes.rows) {
    EXPECT_EQ(row[1], "done") << row[0];
    EXPECT_EQ(row[2], "1") << row[0] << " ran more than once";
  }
}

// docs/preparation.md: a preparation whose target is out of reach fails with what it reached; the
// cases of the other preparation run to the end.
TEST(StudyRunner, AnUnreachableTargetFailsItsPreparationAndItsCasesOnly) {
  const fs::path dir = scratch("unreachable");
  const fs::path study = write_study(
      dir, test::tiny_study_toml("tiny",
                                 "\"protocol.target_void_ratio\" = [0, 0.3]\n\"protocol.gas_velocity\" = [0]\n"
                                 "\"protocol.generation_friction\" = [0.3]\n"
                                 "confining_pressure_kpa = [100]\nbond_strength = [0, 30]"));
  const pid_t runner = start_runner(study, dir, "1");
  EXPECT_NE(wait_exit(runner), 0);  // some node failed
  const ResultsStore store = ResultsStore::open_read_only(dir / "tiny.sqlite");
  const QueryResult nodes = store.query("SELECT label, kind, status, coalesce(failure, '') FROM nodes ORDER BY label");
  ASSERT_EQ(nodes.rows.size(), 6u);  // two preparations (targets 0 and 0.3), two cases each
  int done = 0, failed = 0;
  for (const auto& row : nodes.rows) {
    const bool unreachable = row[0].find("target_void_ratio0.3") != std::string::npos;
    EXPECT_EQ(row[2], unreachable ? "failed" : "done") << row[0];
    (unreachable ? failed : done) += 1;
    if (unreachable && row[1] == "preparation") {
      EXPECT_NE(row[3].find("target void ratio 0.3000"), std::string::npos) << row[3];
      EXPECT_NE(row[3].find("e reached only"), std::string::npos) << row[3];
    }
  }
  EXPECT_EQ(done, 3);
  EXPECT_EQ(failed, 3);
}

TEST(StudyRunner, MalformedStudyIsRefusedBeforeAnyDatabaseExists) {
  const fs::path dir = scratch("malformed");
  std::string text = kStudy;
  text.replace(text.find("bond_strength = [0, 30]"), 23, "bond_strength = [0, -30]");
  const fs::path study = write_study(dir, text);
  const std::string command = std::string(TRIAX_EXECUTABLE) + " study run " + study.string() + " --results " +
                              dir.string() + " > " + (dir / "out.txt").string() + " 2>&1";
  const int status = std::system(command.c_str());
  EXPECT_EQ(WEXITSTATUS(status), 2);
  std::ifstream in(dir / "out.txt");
  const std::string message((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(message.find("bond_strength"), std::string::npos) << message;
  EXPECT_NE(message.find("-30"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir / "tiny.sqlite"));
}

}  // namespace
}  // namespace triax
