// The deforming periodic cell (docs/model.md#periodic-cell-and-stress) and its thickness guard.
#include "engine/cell/periodic_cell.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

// True strain rates are constant over a step: L(t) = L0 exp(−ε̇ t) (docs/model.md#units-and-signs), whatever the step
// count.
TEST(PeriodicCell, EdgesFollowExponentialOfTrueStrain) {
  PeriodicCell cell({1e-3, 2e-3, 3e-3});
  const Vec3 rates{-0.3, 0.7, 1.1};  // 1/s
  cell.set_true_strain_rates(rates);
  EXPECT_EQ(cell.deformation_rate(), -rates);
  const double dt = 1e-3;
  for (int s = 0; s < 1000; ++s) cell.advance(dt);
  const Vec3 initial{1e-3, 2e-3, 3e-3};
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(cell.edges()[k] / (initial[k] * std::exp(-rates[k] * 1.0)), 1.0, 1e-12) << "axis " << k;
}

TEST(PeriodicCell, RejectsNonPositiveEdges) {
  EXPECT_THROW(PeriodicCell({1e-3, 0.0, 1e-3}), std::invalid_argument);
  EXPECT_THROW(PeriodicCell({1e-3, 1e-3, -1e-3}), std::invalid_argument);
  EXPECT_THROW(PeriodicCell({1e-3, 1e-3, std::nan("")}), std::invalid_argument);
}

Packing two_spheres(const Vec3& edges) {
  Packing packing;
  packing.cell_edges = edges;
  packing.radii = {1e-4, 1e-4};
  packing.positions = {edges * 0.25, edges * 0.75};
  return packing;
}

// Edge ≥ 2 × (largest diameter + skin), or a sphere could meet two images of another.
TEST(PeriodicCell, TooThinCellIsRefusedAtConstruction) {
  const Material material;
  const HertzMindlin law{HertzMindlin::Params::from(material, 0.3, 0.0)};
  const double skin = 1e-6;                               // m
  const double minimum_edge = 2.0 * (2.0 * 1e-4 + skin);  // m
  const SimulationConfig config{1e-3, skin, 1, true};
  EXPECT_THROW(Simulation<HertzMindlin>(two_spheres({1e-3, 1e-3, 0.99 * minimum_edge}), material, law, config),
               CellTooThin);
  EXPECT_THROW(Simulation<HertzMindlin>(two_spheres({0.99 * minimum_edge, 1e-3, 1e-3}), material, law, config),
               CellTooThin);
  EXPECT_NO_THROW(Simulation<HertzMindlin>(two_spheres({1e-3, 1e-3, 1.01 * minimum_edge}), material, law, config));
  try {
    Simulation<HertzMindlin> sim(two_spheres({1e-3, 0.99 * minimum_edge, 1e-3}), material, law, config);
    ADD_FAILURE() << "no CellTooThin";
  } catch (const CellTooThin& e) {
    EXPECT_NE(std::string(e.what()).find("edge y"), std::string::npos) << e.what();
  }
}

// Compressing z (and extending x) until Lz < 2 × interaction range stops the run with CellTooThin.
// Until then Lz stays above twice the largest contact distance (2 × 2 Rmax): a sphere never meets
// two images of another, even between neighbour-list rebuilds.
TEST(PeriodicCell, CellBecomingTooThinDuringRunThrows) {
  Material soft;  // forces negligible: only the geometry matters here
  soft.young_modulus = 1e-3;
  const Packing packing = test::random_packing(test::psd_radii(60), 0.2, 7, false);
  const double largest_radius = max_radius(packing);
  const SimulationConfig config{1e-3, 0.05 * min_radius(packing), 1, true};
  Simulation<HertzMindlin> sim(packing, soft, HertzMindlin{HertzMindlin::Params::from(soft, 0.3, 0.0)}, config);
  sim.set_blow_up_bounds(BlowUpBounds::off());  // geometry only: overlaps of a soft material are arbitrary
  sim.set_true_strain_rates({-2.0, 0.0, 2.0});  // 1/s
  bool thrown = false;
  std::string message;
  for (int s = 0; s < 5000 && !thrown; ++s) {
    try {
      sim.step();
      EXPECT_GT(sim.cell().edges().z, 4.0 * largest_radius) << "step " << s;
    } catch (const CellTooThin& e) {
      thrown = true;
      message = e.what();
    }
  }
  ASSERT_TRUE(thrown) << "Lz = " << sim.cell().edges().z << " m";
  EXPECT_LT(sim.cell().edges().z, 2.0 * sim.interaction_range());
  EXPECT_NE(message.find("edge z"), std::string::npos) << message;
}

}  // namespace
}  // namespace triax
