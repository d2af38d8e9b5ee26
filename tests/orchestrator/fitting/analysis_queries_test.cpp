// The analysis stage on a small synthetic database built through the store API: a reference-like
// study (2 densities × 4 pressures × 5 Γ) whose peaks follow a known Mohr–Coulomb law and whose
// critical states follow one known line. `triax fit` recovers them, is idempotent, and every SQL
// query documented in docs/analysis.md runs and answers.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "orchestrator/fitting/study_analysis.h"
#include "orchestrator/store/results_store.h"
#include "tests/orchestrator/store/documented_queries.h"

namespace triax::fitting {
namespace {

namespace fs = std::filesystem;

constexpr double true_phi_deg = 30.0;
double true_cohesion_pa(double gamma) { return 4e3 + 1500.0 * std::pow(gamma, 0.8); }
double true_critical_void_ratio(double gamma, double p_pa) {
  return 0.85 + 0.002 * gamma - (0.03 + 0.0002 * gamma) * std::log(p_pa / 1e3);
}

/// A deterministic, zero-mean wobble so that the fits are not exact (relative amplitude `size`).
double wobble(int index, double size) { return size * std::sin(1.7 * index + 0.3); }

class AnalysisDatabase : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
    folder_ = fs::temp_directory_path() / fmt::format("triax-analysis-{}-{}", getpid(), test->name());
    fs::remove_all(folder_);
    fs::create_directories(folder_);
    database_ = folder_ / "reference.sqlite";
    ResultsStore store = ResultsStore::open(database_);
    struct Case {
      std::string key;
      CaseRecord record;
    };
    std::vector<Case> cases;
    std::vector<NodeSpec> nodes;
    for (const std::string density : {"loose", "medium_dense"})
      for (const double gamma : {0.0, 10.0, 20.0, 30.0, 40.0})
        for (const double pressure : {100e3, 300e3, 500e3, 1000e3}) {
          Case c;
          c.key = fmt::format("{}-G{:g}-p{:g}", density, gamma, pressure / 1e3);
          c.record.density = density;
          c.record.bond_strength_j_m2 = gamma;
          c.record.confining_pressure_pa = pressure;
          c.record.fidelity = "synthetic";
          c.record.code_version = "test";
          cases.push_back(c);
          NodeSpec spec;
          spec.key = c.key;
          spec.kind = NodeKind::triaxial_case;
          spec.study = "reference";
          spec.label = c.key;
          nodes.push_back(spec);
        }
    store.register_study("reference", "studies/reference.toml", "synthetic", nodes);
    const double sin_phi = std::sin(true_phi_deg * std::numbers::pi / 180.0);
    const double cos_phi = std::cos(true_phi_deg * std::numbers::pi / 180.0);
    int index = 0;
    for (const Case& c : cases) {
      ASSERT_TRUE(store.claim_node(c.key, "test", 60.0));
      const double sigma3 = c.record.confining_pressure_pa, gamma = c.record.bond_strength_j_m2;
      SummaryRecord summary;
      summary.peak_sigma3_pa = sigma3;
      summary.peak_sigma1_pa = (sigma3 * (1.0 + sin_phi) + 2.0 * true_cohesion_pa(gamma) * cos_phi) / (1.0 - sin_phi) *
                               (1.0 + wobble(index, 0.01));
      summary.peak_q_pa = summary.peak_sigma1_pa - sigma3;
      summary.critical_p_pa = 2.0 * sigma3;
      summary.critical_void_ratio = true_critical_void_ratio(gamma, summary.critical_p_pa) + wobble(index, 0.002);
      // A shear recorded every 0.01 of strain: q rises to its peak at εa = 0.05, then holds 0.8 of it.
      summary.peak_axial_strain = 0.05;
      std::vector<SeriesRow> curve(21);
      for (int row = 0; row < 21; ++row) {
        curve[row].stage = static_cast<int>(StageId::shear);
        curve[row].axial_strain = 0.01 * row;
        curve[row].deviator_stress = summary.peak_q_pa * (row <= 5 ? row / 5.0 : 0.8);
      }
      NodeOutcome outcome;
      outcome.wall_seconds = 1.0;
      store.complete_case(c.key, "test", c.record, summary, curve, outcome);
      ++index;
    }
  }
  void TearDown() override { fs::remove_all(folder_); }

  fs::path folder_;
  fs::path database_;
};

StudyAnalysis fit_study(const fs::path& database) {
  ResultsStore store = ResultsStore::open(database);
  const StudyAnalysis analysis = analyse_cases(read_case_results(store, "reference"));
  store_analysis(store, "reference", analysis);
  return analysis;
}

TEST_F(AnalysisDatabase, FitRecoversTheLawsAndIsIdempotent) {
  const StudyAnalysis analysis = fit_study(database_);
  const ResultsStore store = ResultsStore::open_read_only(database_);
  const QueryResult phi = store.query(
      "SELECT value, standard_error FROM fits WHERE fit_kind = 'mohr_coulomb_fixed_phi' AND parameter = 'phi_deg' "
      "AND density = 'loose'");
  ASSERT_EQ(phi.rows.size(), 1u);
  EXPECT_NEAR(std::stod(phi.rows[0][0]), true_phi_deg, 1.0);
  const std::string all_rows =
      "SELECT fit_kind, density, bond_strength, parameter, value, standard_error, r_squared, "
      "n, details_json FROM fits ORDER BY 1, 2, 3, 4";
  const std::string all_correlations =
      "SELECT kind, density, form, coefficients_json, quality_json, chosen FROM correlations ORDER BY 1, 2, 3";
  const QueryResult first_fits = store.query(all_rows), first_correlations = store.query(all_correlations);
  EXPECT_EQ(first_fits.rows.size(), 2u * 5u * 2u + 2u * (1u + 5u) + 3u * 5u * 2u);
  fit_study(database_);
  EXPECT_EQ(store.query(all_rows).rows, first_fits.rows);
  EXPECT_EQ(store.query(all_correlations).rows, first_correlations.rows);

  // One line serves both densities here: the F-test must not reject it.
  const QueryResult p_values = store.query(
      "SELECT json_extract(details_json, '$.one_line_test.p_value') FROM fits WHERE fit_kind = 'critical_state_line' "
      "AND density = 'pooled' AND parameter = 'lambda'");
  ASSERT_EQ(p_values.rows.size(), 5u);
  for (const auto& row : p_values.rows) EXPECT_GT(std::stod(row[0]), 0.001);
}

TEST_F(AnalysisDatabase, CalibrationFindsTheGammaOfAPeakOfTheLaw) {
  fit_study(database_);
  const ResultsStore store = ResultsStore::open_read_only(database_);
  const CohesionModel model = read_cohesion_model(store, "loose");
  const double sin_phi = std::sin(model.phi_deg * std::numbers::pi / 180.0);
  const double cos_phi = std::cos(model.phi_deg * std::numbers::pi / 180.0);
  const double sigma3 = 250e3, gamma = 25.0;
  const double sigma1 = (sigma3 * (1.0 + sin_phi) + 2.0 * model.cohesion.evaluate(gamma) * cos_phi) / (1.0 - sin_phi);
  const Calibration calibration =
      invert_correlation(model.cohesion, cohesion_of_lab_peak(sigma3, sigma1 - sigma3, model.phi_deg));
  EXPECT_NEAR(calibration.gamma, gamma, 1e-6);
  EXPECT_THROW(read_cohesion_model(store, "very_dense"), FitError);
}

TEST_F(AnalysisDatabase, EveryDocumentedQueryAnswers) {
  fit_study(database_);
  const ResultsStore store = ResultsStore::open_read_only(database_);
  const std::vector<std::string> queries = documented_queries("analysis.md");
  ASSERT_GE(queries.size(), 5u);
  for (const std::string& sql : queries) {
    QueryResult result;
    ASSERT_NO_THROW(result = store.query(sql)) << sql;
    EXPECT_FALSE(result.rows.empty()) << sql;
  }
}

TEST_F(AnalysisDatabase, TheCommandsRun) {
  const std::string triax = std::string("'") + TRIAX_EXECUTABLE + "'";
  const std::string quiet = " > '" + (folder_ / "out.txt").string() + "' 2>&1";
  EXPECT_EQ(std::system((triax + " fit '" + database_.string() + "'" + quiet).c_str()), 0);
  // A peak of the synthetic law at Γ ≈ 20 J/m²: σ3 = 250 kPa, q ≈ 571 kPa.
  EXPECT_EQ(
      std::system((triax + " calibrate '" + database_.string() + "' --density loose --sigma3 250000 --q 571000" + quiet)
                      .c_str()),
      0);
  // The example file reads (its invented peaks may fall outside this law: exit code 1, not a usage error 2).
  const int example = std::system((triax + " calibrate '" + database_.string() + "' --csv '" + TRIAX_SOURCE_DIR +
                                   "/studies/example-lab-peaks.csv'" + quiet)
                                      .c_str());
  EXPECT_TRUE(WIFEXITED(example) && WEXITSTATUS(example) <= 1);
  EXPECT_NE(std::system((triax + " calibrate '" + database_.string() + "' --density loose" + quiet).c_str()), 0);
}

// A case whose shear stopped after its peak (docs/early-stop.md) has a NaN critical state: the
// store keeps it as NULL, and the fit leaves it out of the critical state lines with a note —
// no crash, no line through made-up points — while its peak still enters Mohr–Coulomb.
TEST(EarlyStoppedCases, FitsSkipTheirCriticalStatesWithANote) {
  const fs::path folder = fs::temp_directory_path() / fmt::format("triax-analysis-{}-early", getpid());
  fs::remove_all(folder);
  fs::create_directories(folder);
  const fs::path database = folder / "early.sqlite";
  {
    ResultsStore store = ResultsStore::open(database);
    std::vector<NodeSpec> nodes;
    std::vector<CaseRecord> records;
    for (const std::string density : {"loose", "medium_dense"})
      for (const double pressure : {100e3, 300e3, 500e3}) {
        NodeSpec spec;
        spec.key = fmt::format("{}-p{:g}", density, pressure / 1e3);
        spec.kind = NodeKind::triaxial_case;
        spec.study = "early";
        spec.label = spec.key;
        nodes.push_back(spec);
        CaseRecord record;
        record.density = density;
        record.confining_pressure_pa = pressure;
        record.bond_strength_j_m2 = 20.0;
        record.fidelity = "synthetic";
        record.code_version = "test";
        records.push_back(record);
      }
    store.register_study("early", "studies/early.toml", "synthetic", nodes);
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    for (std::size_t k = 0; k < nodes.size(); ++k) {
      ASSERT_TRUE(store.claim_node(nodes[k].key, "test", 60.0));
      const double sigma3 = records[k].confining_pressure_pa;
      SummaryRecord summary;
      summary.peak_sigma3_pa = sigma3;
      summary.peak_sigma1_pa = 3.0 * sigma3 + 50e3 * (1.0 + wobble(static_cast<int>(k), 0.01));
      summary.peak_q_pa = summary.peak_sigma1_pa - sigma3;
      const bool stopped_after_peak = records[k].density == "loose";
      summary.critical_p_pa = stopped_after_peak ? nan : 2.0 * sigma3;
      summary.critical_q_pa = stopped_after_peak ? nan : 2.0 * sigma3;
      summary.critical_void_ratio = stopped_after_peak ? nan : true_critical_void_ratio(20.0, 2.0 * sigma3);
      summary.critical_q_slope_pa = summary.critical_e_slope = stopped_after_peak ? nan : 0.0;
      summary.peak_axial_strain = 0.05;  // rows every 0.01; q peaks at 0.05, then holds 0.8 of it
      std::vector<SeriesRow> curve(21);
      for (int row = 0; row < 21; ++row) {
        curve[row].stage = static_cast<int>(StageId::shear);
        curve[row].axial_strain = 0.01 * row;
        curve[row].deviator_stress = summary.peak_q_pa * (row <= 5 ? row / 5.0 : 0.8);
      }
      NodeOutcome outcome;
      outcome.wall_seconds = 1.0;
      store.complete_case(nodes[k].key, "test", records[k], summary, curve, outcome);
    }
  }
  ResultsStore store = ResultsStore::open(database);
  EXPECT_EQ(store
                .query("SELECT count(*) FROM case_summaries WHERE critical_p_pa IS NULL AND critical_void_ratio IS "
                       "NULL AND critical_q_slope_pa IS NULL AND peak_q_pa IS NOT NULL")
                .rows.at(0)
                .at(0),
            "3");
  StudyAnalysis analysis;
  ASSERT_NO_THROW(analysis = analyse_cases(read_case_results(store, "early")));
  store_analysis(store, "early", analysis);
  // Mohr–Coulomb from the peaks of both densities; a critical state line for medium_dense only.
  std::set<std::string> envelope_densities, line_densities;
  for (const FitRecord& fit : analysis.fits.at(kMohrCoulomb)) envelope_densities.insert(fit.density);
  for (const FitRecord& fit : analysis.fits.at(kCriticalStateLine)) line_densities.insert(fit.density);
  EXPECT_EQ(envelope_densities, (std::set<std::string>{"loose", "medium_dense"}));
  EXPECT_EQ(line_densities, std::set<std::string>{"medium_dense"});  // no "pooled" over one density either
  bool noted = false;
  for (const std::string& note : analysis.notes)
    if (note.find("critical_state_line loose") != std::string::npos &&
        note.find("3 of 3 cases have no valid critical state") != std::string::npos)
      noted = true;
  EXPECT_TRUE(noted) << "no note on the skipped critical states";
  fs::remove_all(folder);
}

}  // namespace
}  // namespace triax::fitting
