// The fewest spheres a test can have (docs/stability.md): the periodic cell must stay at least
// twice the interaction range thick on every edge for the whole test (PeriodicCell::
// require_thickness). ~100 spheres of the reference PSD run while the cell allows it, are refused
// by the engine when the shear flattens the cell below that, and are refused by the case file
// before anything runs, with the minimum stated.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <regex>
#include <string>

#include "engine/cell/periodic_cell.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/protocol/generation.h"
#include "orchestrator/study/case_file.h"
#include "tests/engine/scenes.h"
#include "tests/engine/stability/stability_scenes.h"

namespace triax {
namespace {

/// The fewest spheres of the reference PSD whose densest cube (solid fraction 0.64, the case
/// file's assumption), shortened by a shear to `strain`, is still 2 (largest diameter + skin)
/// thick and 3 largest diameters tall (below that a column locks, docs/case-file.md); from
/// docs/model.md#particles-and-material and the runner's skin of 5% of the smallest diameter.
long long fewest_spheres(double strain) {
  double solid_per_sphere = 0.0;  // m³, the PSD's mean sphere volume
  for (const auto& [diameter, count] : test::kReferencePsd)
    solid_per_sphere += std::numbers::pi / 6.0 * diameter * diameter * diameter * count / 5206.0;
  const double minimum_edge = std::max(2.0 * (0.355e-3 + 0.05 * 0.15e-3), 3.0 * 0.355e-3);  // m
  const double solid = 0.64 * std::pow(minimum_edge * std::exp(strain), 3);
  return static_cast<long long>(std::ceil(solid / solid_per_sphere));
}

TEST(ParticleCount, HundredSpheresRunWhileTheCellIsThickEnough) {
  CaseDescription d = test::extreme_case(20.0, 100e3, 0.15);
  d.fidelity.particle_count = 100;
  // 100 spheres settle slowly and unevenly at 10 kPa: give the first compression the budget the
  // small studies give it (a step of 100 spheres costs microseconds).
  d.fidelity.first_compression_max_steps = 400000;
  test::FinishedCase run;
  test::run_case(d, "hundred", run);
  const auto shear = test::shear_rows(run.rows);
  ASSERT_FALSE(shear.empty());
  EXPECT_NEAR(shear.back().axial_strain, 0.15, 1e-3);
  EXPECT_GT(run.summary.bonds_created, 50);
}

TEST(ParticleCount, HundredSpheresShearedFlatAreRefusedByTheEngine) {
  // 100 spheres of the PSD on one 10 × 10 layer, 0.4 mm apart (no contacts, so nothing but the
  // cell decides), follow the cell as its z edge shortens: the engine refuses at the first rebuild
  // where the edge is below twice the interaction range, whatever a sheared sample would have done
  // first (a small sample locks a column and blows up before, docs/stability.md).
  CaseDescription d = test::extreme_case(0.0, 100e3, 0.46);
  d.fidelity.particle_count = 100;
  Packing gas = generate_gas(d);
  constexpr double kSpacing = 0.4e-3;  // m, above the largest diameter
  gas.cell_edges = {10 * kSpacing, 10 * kSpacing, 1.5e-3};
  for (std::size_t k = 0; k < gas.size(); ++k)
    gas.positions[k] = {kSpacing * (static_cast<double>(k % 10) + 0.5), kSpacing * (static_cast<double>(k / 10) + 0.5),
                        0.75e-3};
  gas.velocities.clear();
  SimulationConfig config;
  config.time_step = d.time_step();
  config.skin = d.neighbour_skin();
  Simulation<HertzMindlin> sim(gas, d.material, HertzMindlin{HertzMindlin::Params::from(d.material, 0.3, 0.0)}, config);
  const double range = sim.interaction_range();
  ASSERT_GT(sim.cell().edges().z, 2.0 * range);
  sim.set_true_strain_rates({0.0, 0.0, 0.02});
  try {
    sim.run(20000);
    ADD_FAILURE() << "the cell shortened to " << sim.cell().edges().z << " m without a refusal";
  } catch (const CellTooThin& e) {
    EXPECT_NE(std::string(e.what()).find("periodic cell too thin: edge z"), std::string::npos) << e.what();
    EXPECT_LT(sim.cell().edges().z, 2.0 * range);
    // Refused within a few steps of crossing: the shrink of one step is ε̇ Δt of the edge.
    EXPECT_GT(sim.cell().edges().z, 2.0 * range * (1.0 - 200 * 0.02 * config.time_step));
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
