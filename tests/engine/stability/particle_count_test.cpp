// The fewest spheres a test can have (docs/stability.md): the periodic cell must stay at least
// twice the interaction range thick on every edge for the whole test (PeriodicCell::
// require_thickness). ~100 spheres of the reference PSD run while the cell allows it, are refused
// by the engine when the shear flattens the cell below that, and are refused by the case file
// before anything runs, with the minimum stated.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <regex>
#include <string>

#include "engine/cell/periodic_cell.h"
#include "orchestrator/study/case_file.h"
#include "tests/engine/scenes.h"
#include "tests/engine/stability/stability_scenes.h"

namespace triax {
namespace {

/// The fewest spheres of the reference PSD whose densest cube (solid fraction 0.64, the case
/// file's assumption), shortened by a shear to `strain`, is still 2 (largest diameter + skin)
/// thick; from docs/model.md#particles-and-material and the runner's skin of 5% of the smallest diameter.
long long fewest_spheres(double strain) {
  double solid_per_sphere = 0.0;  // m³, the PSD's mean sphere volume
  for (const auto& [diameter, count] : test::kReferencePsd)
    solid_per_sphere += std::numbers::pi / 6.0 * diameter * diameter * diameter * count / 5206.0;
  const double minimum_edge = 2.0 * (0.355e-3 + 0.05 * 0.15e-3);  // m
  const double solid = 0.64 * std::pow(minimum_edge * std::exp(strain), 3);
  return static_cast<long long>(std::ceil(solid / solid_per_sphere));
}

TEST(ParticleCount, HundredSpheresRunWhileTheCellIsThickEnough) {
  CaseDescription d = test::extreme_case(20.0, 100e3, 0.15);
  d.fidelity.particle_count = 100;
  test::FinishedCase run;
  test::run_case(d, "hundred", run);
  const auto shear = test::shear_rows(run.rows);
  ASSERT_FALSE(shear.empty());
  EXPECT_NEAR(shear.back().axial_strain, 0.15, 1e-3);
  EXPECT_GT(run.summary.bonds_created, 50);
}

TEST(ParticleCount, HundredSpheresShearedFlatAreRefusedByTheEngine) {
  CaseDescription d = test::extreme_case(0.0, 100e3, 0.46);
  d.fidelity.particle_count = 100;
  try {
    run_triaxial_test(d, RunOptions{});
    ADD_FAILURE() << "100 spheres sheared to 46% ran";
  } catch (const CellTooThin& e) {
    EXPECT_NE(std::string(e.what()).find("periodic cell too thin: edge z"), std::string::npos) << e.what();
  }
}

TEST(ParticleCount, CaseFileRefusesTooFewSpheresAndStatesTheMinimum) {
  const std::string text =
      "density = \"loose\"\nbond_strength = 20.0\nconfining_pressure_kpa = 300\n"
      "[fidelity]\nparticle_count = 100\nfinal_axial_strain = 0.46\n";
  try {
    parse_case_toml(text, "hundred.toml");
    ADD_FAILURE() << "100 spheres to 46% accepted";
  } catch (const CaseFileError& e) {
    const std::string message = e.what();
    std::smatch minimum;
    ASSERT_TRUE(std::regex_search(message, minimum, std::regex("particle_count ≥ ([0-9]+)"))) << message;
    EXPECT_NEAR(std::stoll(minimum[1]), fewest_spheres(0.46), 2) << message;
  }
  // At the minimum the same file is accepted.
  const std::string at_minimum = std::regex_replace(text, std::regex("particle_count = 100"),
                                                    "particle_count = " + std::to_string(fewest_spheres(0.46) + 2));
  EXPECT_NO_THROW(parse_case_toml(at_minimum, "enough.toml"));
}

}  // namespace
}  // namespace triax
