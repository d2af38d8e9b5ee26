// Every SQL query of docs/database.md against a real small study: a `quick` of 4 loose tests (160
// spheres, σc 100 / 500 kPa, Γ 10 / 20 J/m²: cemented, so that their peaks come early and are
// located) run by the study runner and fitted by the analysis. Each query answers, and each
// returns rows except those about running or failed nodes.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "orchestrator/fitting/study_analysis.h"
#include "orchestrator/scheduling/study_runner.h"
#include "orchestrator/store/results_store.h"
#include "tests/orchestrator/store/documented_queries.h"

namespace triax {
namespace {

namespace fs = std::filesystem;

TEST(DatabaseQueries, EveryDocumentedQueryReturnsRowsOnARealStudy) {
  const fs::path folder = fs::temp_directory_path() / fmt::format("triax-db-queries-{}", getpid());
  fs::remove_all(folder);
  fs::create_directories(folder);
  const fs::path study = folder / "quick.toml";
  std::ofstream(study) << R"(name = "quick"
[base]
seed = 3
[base.fidelity]
preset = "draft"
particle_count = 160
final_axial_strain = 0.08
first_compression_min_steps = 1000
first_compression_max_steps = 200000
equilibration_steps = 500
[base.protocol]
shear_record_strain = 0.0005
[matrix]
density = ["loose", "medium_dense"]
confining_pressure_kpa = [100, 500]
bond_strength = [10, 20]
)";
  StudyRunOptions run;
  run.study_path = study;
  run.results_dir = folder / "results";
  run.threads = 2;
  const StudyRunReport report = run_study(run);
  ASSERT_EQ(report.failed, 0);
  const fs::path database = folder / "results" / "quick.sqlite";
  {
    ResultsStore store = ResultsStore::open(database);
    fitting::store_analysis(store, "quick", fitting::analyse_cases(fitting::read_case_results(store, "quick")));
  }
  const ResultsStore store = ResultsStore::open_read_only(database);
  const std::vector<std::string> queries = documented_queries("database.md");
  ASSERT_GE(queries.size(), 10u);
  for (const std::string& query : queries) {
    QueryResult result;
    ASSERT_NO_THROW(result = store.query(query)) << query;
    const bool about_running_or_failed =
        query.find("status = 'running'") != std::string::npos || query.find("status = 'failed'") != std::string::npos;
    if (!about_running_or_failed) {
      EXPECT_FALSE(result.rows.empty()) << "no rows:\n" << query;
    }
  }
  fs::remove_all(folder);
}

}  // namespace
}  // namespace triax
