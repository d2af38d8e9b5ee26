// Periodic images (docs/model.md#periodic-cell-and-stress): a touching pair straddling each of the 26 faces, edges and
// corners of the cell acts exactly as the same pair in the interior.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/observables/observables.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kRadius1 = 1e-4;           // m
constexpr double kRadius2 = 8e-5;           // m
constexpr double kOverlap = 2e-6;           // m
const Vec3 kEdges{1.0e-3, 1.1e-3, 1.2e-3};  // m, a non-cubic cell

struct PairState {
  Vec3 force_on_first;     // N
  Vec3 force_on_second;    // N
  Eigen::Matrix3d stress;  // Pa
};

PairState evaluate_pair(const Vec3& first, const Vec3& branch) {
  const Material material;
  Packing packing;
  packing.cell_edges = kEdges;
  packing.radii = {kRadius1, kRadius2};
  packing.positions = {first, first + branch};  // the second may lie outside [0, L): wrapped on use
  const SimulationConfig config{1e-4, 0.05 * kRadius2, 1, false};
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)}, config);
  PairState out;
  out.stress = observe(sim, material).stress;  // before any motion
  sim.step();                                  // forces of the initial positions, at rest
  out.force_on_first = sim.force(0);
  out.force_on_second = sim.force(1);
  return out;
}

/// A generic (not axis-aligned) branch of length R1 + R2 − α pointing towards the boundary d.
Vec3 branch_towards(const std::array<int, 3>& d) {
  const Vec3 direction{d[0] + 0.13, d[1] - 0.07, d[2] + 0.11};
  return direction * ((kRadius1 + kRadius2 - kOverlap) / norm(direction));
}

TEST(PeriodicImages, PairAcrossEveryFaceEdgeAndCornerActsAsInInterior) {
  const double estar = test::effective_modulus_of(70e9, 0.3);
  const double fn = test::hertz_force(estar, kRadius1 * kRadius2 / (kRadius1 + kRadius2), kOverlap);
  int cases = 0;
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz) {
        if (dx == 0 && dy == 0 && dz == 0) continue;
        const std::array<int, 3> d{dx, dy, dz};
        const Vec3 branch = branch_towards(d);
        // First sphere near the boundaries named by d, so that the second is across them.
        Vec3 first;
        for (int k = 0; k < 3; ++k) {
          if (d[k] > 0)
            first[k] = kEdges[k] - 0.4 * std::abs(branch[k]);
          else if (d[k] < 0)
            first[k] = 0.4 * std::abs(branch[k]);
          else
            first[k] = 0.5 * kEdges[k];
        }
        for (int k = 0; k < 3; ++k) {
          if (d[k] != 0) {
            ASSERT_TRUE(first[k] + branch[k] < 0.0 || first[k] + branch[k] >= kEdges[k]);
          }
        }
        const PairState across = evaluate_pair(first, branch);
        const PairState interior = evaluate_pair(kEdges * 0.5, branch);

        const std::string where =
            "direction (" + std::to_string(dx) + "," + std::to_string(dy) + "," + std::to_string(dz) + ")";
        // Closed form for the interior pair: F on the first = −Fn l/|l|; σ = Fn (l ⊗ l)/(|l| V).
        EXPECT_LE(norm(interior.force_on_first + branch * (fn / norm(branch))), 1e-12 * fn) << where;
        EXPECT_NEAR(norm(across.force_on_first) / norm(interior.force_on_first), 1.0, 1e-12) << where;
        EXPECT_LE(norm(across.force_on_first - interior.force_on_first), 1e-12 * fn) << where;
        EXPECT_EQ(across.force_on_second, -across.force_on_first) << where;
        const double volume = kEdges.x * kEdges.y * kEdges.z;
        const double scale = interior.stress.cwiseAbs().maxCoeff();
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) {
            const double closed_form = fn * branch[a] * branch[b] / (norm(branch) * volume);
            EXPECT_NEAR(interior.stress(a, b), closed_form, 1e-12 * scale) << where << " σ" << a << b;
            EXPECT_NEAR(across.stress(a, b), interior.stress(a, b), 1e-12 * scale) << where << " σ" << a << b;
          }
        ++cases;
      }
  EXPECT_EQ(cases, 26);
}

// Image flags (H5MD image): two spheres in free flight, far apart and moving together (no contact,
// no force), cross the cell's faces several times; the unwrapped position position + image · L is
// the straight line x0 + v t, and the image is the number of edges crossed, floor((x0 + v t) / L),
// through a checkpoint-like copy of the state too.
TEST(PeriodicImages, ImageFlagsCountTheEdgesEachSphereCrosses) {
  const Material material;
  Packing packing;
  packing.cell_edges = kEdges;
  packing.radii = {kRadius1, kRadius2};
  const std::vector<Vec3> start{{0.9e-3, 0.05e-3, 0.6e-3}, {0.4e-3, 0.6e-3, 0.1e-3}};  // m
  packing.positions = start;
  const Vec3 velocity{2.31, -1.7, 3.1};  // m/s: a few edges in 2000 steps of 1e-6 s (never on a face at a check)
  packing.velocities = {velocity, velocity};
  const double dt = 1e-6;  // s
  const SimulationConfig config{dt, 0.05 * kRadius2, 1, false};
  const HertzMindlin law{HertzMindlin::Params::from(material, 0.3, 0.0)};
  Simulation<HertzMindlin> sim(packing, material, law, config);
  const auto check = [&](const Simulation<HertzMindlin>& scene, int steps) {
    const double t = steps * dt;
    for (std::size_t i = 0; i < 2; ++i) {
      const Packing now = scene.packing();
      ASSERT_EQ(now.images.size(), 2u);
      for (int k = 0; k < 3; ++k) {
        const double straight = start[i][k] + velocity[k] * t;
        EXPECT_NEAR(now.positions[i][k] + now.images[i][k] * kEdges[k], straight, 1e-12) << i << " " << k;
        EXPECT_EQ(now.images[i][k], static_cast<int>(std::floor(straight / kEdges[k]))) << i << " " << k;
      }
    }
  };
  for (int step = 1; step <= 1000; ++step) sim.step();
  check(sim, 1000);
  Simulation<HertzMindlin> continued(sim.state(), law, config);
  for (int step = 1001; step <= 2000; ++step) continued.step();
  check(continued, 2000);
  EXPECT_GT(continued.rebuild_count(), 10);
  const Packing end = continued.packing();
  EXPECT_NE(end.images[0][2], 0);  // it crossed the upper z face at least once
}

}  // namespace
}  // namespace triax
