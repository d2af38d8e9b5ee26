// The speed-against-accuracy trade (docs/fidelity.md) on synthetic tests with known differences:
// a "fast" preset whose peaks are 5% higher, whose peak strains are 0.01 later and whose critical
// void ratios are 0.02 higher than paper fidelity's on the same seed, and three paper seeds that
// scatter by a known amount.
#include "orchestrator/fitting/fidelity_trade.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace triax::fitting {
namespace {

std::vector<TradeCase> synthetic_cases() {
  std::vector<TradeCase> cases;
  const double seed_offset[] = {-0.01, 0.0, 0.01};
  const double phi = 30.0 * std::numbers::pi / 180.0;
  for (const std::string preset : {"paper", "fast"})
    for (int seed = 1; seed <= 3; ++seed)
      for (const std::string density : {"loose", "medium_dense"})
        for (const double gamma : {0.0, 40.0})
          for (const double sigma3 : {100e3, 1000e3}) {
            const double cohesion = 5e3 + 1e3 * gamma;
            const double sigma1 =
                (sigma3 * (1.0 + std::sin(phi)) + 2.0 * cohesion * std::cos(phi)) / (1.0 - std::sin(phi));
            double q = (sigma1 - sigma3) * (1.0 + seed_offset[seed - 1]);
            double strain = 0.02 + seed_offset[seed - 1];
            double e = 0.8 - 0.02 * std::log(sigma3 / 1e3) + seed_offset[seed - 1];
            if (preset == "fast") q *= 1.05, strain += 0.01, e += 0.02;
            TradeCase c;
            c.result = {preset + density, density, gamma, sigma3, sigma3 + q, sigma3, 1.2 * sigma3, e};
            c.preset = preset;
            c.seed = seed;
            c.particles = preset == "paper" ? 5206 : 1000;
            c.peak_q_pa = q;
            c.peak_axial_strain = strain;
            c.core_seconds = preset == "paper" ? 100.0 : 5.0;
            // Cemented: a bond curve e^(−εa/0.1) on a coarse grid the comparison interpolates
            // (exactly, as the offsets are constant), shifted by the seed and by +0.03 for "fast".
            if (gamma > 0.0)
              for (int k = 0; k <= 50; ++k) {
                const double ea = 0.0093 * k;
                c.intact_bonds.emplace_back(
                    ea, std::exp(-ea / 0.1) + seed_offset[seed - 1] + (preset == "fast" ? 0.03 : 0.0));
              }
            cases.push_back(c);
          }
  return cases;
}

const TradeRow& row(const std::vector<TradeRow>& rows, const std::string& preset, const std::string& quantity) {
  for (const TradeRow& r : rows)
    if (r.preset == preset && r.quantity == quantity) return r;
  throw std::runtime_error("no row " + preset + " " + quantity);
}

TEST(FidelityTrade, RecoversKnownErrorsAndSeedScatter) {
  const std::vector<TradeCase> cases = synthetic_cases();
  ASSERT_TRUE(has_fidelity_trade(cases));
  const std::vector<TradeRow> rows = fidelity_trade(cases);
  ASSERT_EQ(rows.size(), 14u);              // 2 presets × 7 quantities
  EXPECT_EQ(rows.front().preset, "paper");  // most faithful first
  EXPECT_NEAR(row(rows, "fast", "peak_q_relative").error_rms, 0.05, 1e-12);
  EXPECT_EQ(row(rows, "fast", "peak_q_relative").matched, 24);
  EXPECT_NEAR(row(rows, "fast", "peak_axial_strain").error_rms, 0.01, 1e-12);
  EXPECT_NEAR(row(rows, "fast", "critical_void_ratio").error_rms, 0.02, 1e-12);
  // Seed scatter at paper: the sample standard deviation of {−1%, 0, +1%} is 1%.
  EXPECT_NEAR(row(rows, "paper", "peak_q_relative").seed_scatter_rms, 0.01, 1e-12);
  EXPECT_NEAR(row(rows, "paper", "peak_axial_strain").seed_scatter_rms, 0.01, 1e-12);
  EXPECT_NEAR(row(rows, "paper", "critical_void_ratio").seed_scatter_rms, 0.01, 1e-12);
  EXPECT_EQ(row(rows, "paper", "phi_deg").error_rms, 0.0);
  // Higher peaks at the same σ3 raise the fitted φ' and c': finite, positive errors.
  EXPECT_GT(row(rows, "fast", "phi_deg").error_rms, 0.1);
  EXPECT_GT(row(rows, "fast", "c_prime_pa").error_rms, 0.0);
  EXPECT_EQ(row(rows, "fast", "phi_deg").matched, 6);      // 2 densities × 3 seeds
  EXPECT_EQ(row(rows, "fast", "c_prime_pa").matched, 12);  // × 2 Γ
  EXPECT_EQ(row(rows, "fast", "lambda").matched, 6);       // 2 Γ × 3 seeds, pooled densities
  EXPECT_DOUBLE_EQ(row(rows, "fast", "lambda").core_seconds_per_case, 5.0);
  EXPECT_DOUBLE_EQ(row(rows, "paper", "lambda").particles, 5206.0);
  // The bond curves: +0.03 along the whole shear, the seeds 0.01 apart at every strain; only the
  // cemented tests have one (2 densities × 2 σc × 3 seeds).
  EXPECT_NEAR(row(rows, "fast", "intact_bonds_fraction").error_rms, 0.03, 1e-9);
  EXPECT_EQ(row(rows, "fast", "intact_bonds_fraction").matched, 12);
  EXPECT_NEAR(row(rows, "paper", "intact_bonds_fraction").seed_scatter_rms, 0.01, 1e-9);
}

// A shear at a time-step factor of its own is a variant of the paper preset, compared with paper's
// own c on the same seed, and listed right after it (not after the reduced presets).
TEST(FidelityTrade, AShearTimeStepVariantIsComparedWithItsPreset) {
  std::vector<TradeCase> cases = synthetic_cases();
  for (TradeCase& c : std::vector<TradeCase>(cases)) {
    if (c.preset != "paper") continue;
    TradeCase variant = c;
    variant.preset = "paper, shear c = 0.3";
    variant.peak_q_pa *= 1.02;
    variant.core_seconds = 70.0;
    cases.push_back(variant);
  }
  const std::vector<TradeRow> rows = fidelity_trade(cases);
  ASSERT_EQ(rows.size(), 21u);
  EXPECT_EQ(rows[0].preset, "paper");
  EXPECT_EQ(rows[7].preset, "paper, shear c = 0.3");
  EXPECT_EQ(rows[14].preset, "fast");
  EXPECT_NEAR(row(rows, "paper, shear c = 0.3", "peak_q_relative").error_rms, 0.02, 1e-12);
  EXPECT_NEAR(row(rows, "paper, shear c = 0.3", "critical_void_ratio").error_rms, 0.0, 1e-15);
  EXPECT_DOUBLE_EQ(row(rows, "paper, shear c = 0.3", "lambda").core_seconds_per_case, 70.0);
}

// Each knob a study varies on the paper preset: its most accurate value is the reference, and a
// case names every knob that departs from it; the reduced presets are left as they are.
TEST(FidelityTrade, PaperVariantsAreNamedByTheKnobsThatDepartFromTheMostAccurate) {
  auto paper = [](double c, double rate, std::int64_t spheres) {
    TradeCase k;
    k.preset = "paper";
    k.shear_time_step_factor = c;
    k.shear_strain_rate = rate;
    k.particles = spheres;
    return k;
  };
  std::vector<TradeCase> cases = {paper(0.5, 1e-4, 5206), paper(0.2, 1e-4, 5206), paper(0.5, 5e-4, 5206),
                                  paper(0.5, 1e-4, 1000), paper(0.2, 2e-4, 2000)};
  TradeCase fast = paper(0.25, 5e-4, 1000);
  fast.preset = "fast";
  cases.push_back(fast);
  name_paper_variants(cases);
  EXPECT_EQ(cases[0].preset, "paper, shear c = 0.5");
  EXPECT_EQ(cases[1].preset, "paper");
  EXPECT_EQ(cases[2].preset, "paper, shear c = 0.5, strain rate 0.0005/s");
  EXPECT_EQ(cases[3].preset, "paper, shear c = 0.5, 1000 spheres");
  EXPECT_EQ(cases[4].preset, "paper, strain rate 0.0002/s, 2000 spheres");
  EXPECT_EQ(cases[5].preset, "fast");

  std::vector<TradeCase> one_knob = {paper(0.5, 1e-4, 5206), paper(0.5, 1e-4, 5206)};
  name_paper_variants(one_knob);
  EXPECT_EQ(one_knob[0].preset, "paper");
  EXPECT_EQ(one_knob[1].preset, "paper");
}

TEST(FidelityTrade, OnePresetIsNoTrade) {
  std::vector<TradeCase> cases = synthetic_cases();
  std::erase_if(cases, [](const TradeCase& c) { return c.preset != "paper"; });
  EXPECT_FALSE(has_fidelity_trade(cases));
}

TEST(FidelityTrade, StoredRowsCarryPresetScatterAndCost) {
  const std::vector<FitRecord> records = trade_fit_records(fidelity_trade(synthetic_cases()));
  ASSERT_EQ(records.size(), 14u);
  EXPECT_EQ(records[7].density, "pooled");
  EXPECT_NE(records[7].details_json.find("\"preset\": \"fast\""), std::string::npos) << records[7].details_json;
  EXPECT_NEAR(json_number(records[0].details_json, "seed_scatter_at_paper"), 0.01, 1e-12);
  EXPECT_NEAR(json_number(records[7].details_json, "core_seconds_per_case"), 5.0, 1e-12);
}

}  // namespace
}  // namespace triax::fitting
