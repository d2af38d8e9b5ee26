// The analysis on a study that sweeps an axis the fits do not know (shear_friction 0.1 / 0.5):
// each friction is fitted on its own with its own φ (never pooled), a case whose curve spikes has
// its peak refused with its reason stored in case_warnings, and a study asking only for peaks has
// no critical states.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "orchestrator/fitting/study_analysis.h"
#include "orchestrator/store/results_store.h"

namespace triax::fitting {
namespace {

namespace fs = std::filesystem;

/// σ1 of a cohesionless Mohr–Coulomb material of friction angle φ at σ3.
double sigma1_of(double sigma3, double phi_deg) {
  const double s = std::sin(phi_deg * std::numbers::pi / 180.0);
  return sigma3 * (1.0 + s) / (1.0 - s);
}

TEST(StudyGroups, SweptUnknownAxisIsFittedPerGroupAndSpikesAreRefused) {
  const fs::path folder = fs::temp_directory_path() / fmt::format("triax-groups-{}", getpid());
  fs::remove_all(folder);
  fs::create_directories(folder);
  const fs::path database = folder / "sweep.sqlite";
  struct Case {
    std::string key;
    double friction, pressure, phi_deg;
    bool spikes;
  };
  std::vector<Case> cases;
  for (const double pressure : {100e3, 300e3, 500e3}) {
    cases.push_back({fmt::format("f0.1-p{:g}", pressure / 1e3), 0.1, pressure, 25.0, false});
    cases.push_back({fmt::format("f0.5-p{:g}", pressure / 1e3), 0.5, pressure, 35.0, false});
  }
  cases.push_back({"f0.5-p1000-locked", 0.5, 1000e3, 35.0, true});
  {
    ResultsStore store = ResultsStore::open(database);
    std::vector<NodeSpec> nodes;
    for (const Case& c : cases) {
      NodeSpec spec;
      spec.key = c.key;
      spec.kind = NodeKind::triaxial_case;
      spec.study = "sweep";
      spec.label = c.key;
      spec.parameters_json = fmt::format(
          "{{\"canonical\": \"density=loose\\nshear_friction={:g}\\nseed=1\\nbond_strength=0\\n"
          "confining_pressure={:g}\\nfinal_axial_strain=0.3\\nshear_record_strain=0.01\\n\"}}",
          c.friction, c.pressure);
      nodes.push_back(spec);
    }
    store.register_study("sweep", "sweep.toml",
                         "name = \"sweep\"\n[matrix]\n\"protocol.shear_friction\" = [0.1, 0.5]\n"
                         "[analysis]\noutputs = [\"peak\"]\n",
                         nodes);
    for (const Case& c : cases) {
      ASSERT_TRUE(store.claim_node(c.key, "test", 60.0));
      CaseRecord record;
      record.density = "loose";
      record.confining_pressure_pa = c.pressure;
      record.fidelity = "synthetic";
      SummaryRecord summary;
      const double peak_q = sigma1_of(c.pressure, c.phi_deg) - c.pressure;
      // Rows every 0.01 to 0.3: q peaks at 0.05 and holds 0.8 of it; a locked case climbs to 5 ×
      // its plateau from 0.2 on, and that climb is its largest q.
      std::vector<SeriesRow> curve(31);
      for (int row = 0; row <= 30; ++row) {
        curve[row].stage = static_cast<int>(StageId::shear);
        curve[row].axial_strain = 0.01 * row;
        double q = peak_q * (row <= 5 ? row / 5.0 : 0.8);
        if (c.spikes && row >= 20) q = 0.8 * peak_q * (1.0 + 0.4 * (row - 19));
        curve[row].deviator_stress = q;
      }
      summary.peak_sigma3_pa = c.pressure;
      summary.peak_q_pa = c.spikes ? curve[30].deviator_stress : peak_q;
      summary.peak_sigma1_pa = c.pressure + summary.peak_q_pa;
      summary.peak_axial_strain = c.spikes ? 0.3 : 0.05;
      summary.critical_p_pa = c.pressure + 0.8 * peak_q / 3.0;
      summary.critical_q_pa = 0.8 * peak_q;
      summary.critical_void_ratio = 0.8;
      store.complete_case(c.key, "test", record, summary, curve, NodeOutcome{1.0, ""});
    }
  }
  ResultsStore store = ResultsStore::open(database);
  const StudyAnalysis analysis = analyse_cases(read_case_results(store, "sweep"));
  store_analysis(store, "sweep", analysis);

  // One envelope per friction, each through its own (exact) φ, never one over both.
  const QueryResult phi = store.query(
      "SELECT json_extract(details_json, '$.group'), value, n FROM fits WHERE study = 'sweep' "
      "AND fit_kind = 'mohr_coulomb' AND parameter = 'phi_deg' ORDER BY 1");
  ASSERT_EQ(phi.rows.size(), 2u);
  EXPECT_EQ(phi.rows[0][0], "shear_friction=0.1");
  EXPECT_NEAR(std::stod(phi.rows[0][1]), 25.0, 1e-6);
  EXPECT_EQ(phi.rows[0][2], "3");
  EXPECT_EQ(phi.rows[1][0], "shear_friction=0.5");
  EXPECT_NEAR(std::stod(phi.rows[1][1]), 35.0, 1e-6);
  EXPECT_EQ(phi.rows[1][2], "3");  // the locked case's peak is refused

  // The climb passes 2 × the plateau (the median of the preceding 0.05) at row 22, 1 + 0.4·3 = 2.2:
  // a spike before the peak at 0.3 refuses it. Peaks only: no critical states.
  const QueryResult spike = store.query(
      "SELECT rule, invalidates FROM case_warnings WHERE study = 'sweep' AND key = 'f0.5-p1000-locked' "
      "AND affects = 'peak'");
  ASSERT_EQ(spike.rows.size(), 1u);
  EXPECT_EQ(spike.rows[0][0], "q_spike");
  EXPECT_EQ(spike.rows[0][1], "1");
  EXPECT_EQ(store.query("SELECT count(*) FROM case_warnings WHERE study = 'sweep' AND rule = 'not_asked'").rows[0][0],
            "7");
  EXPECT_TRUE(analysis.fits.at(kCriticalStateLine).empty());
  // Running it again gives the same verdicts, not twice as many.
  store_analysis(store, "sweep", analyse_cases(read_case_results(store, "sweep")));
  EXPECT_EQ(store.query("SELECT count(*) FROM case_warnings WHERE study = 'sweep'").rows[0][0], "8");
  fs::remove_all(folder);
}

}  // namespace
}  // namespace triax::fitting
