// The affine field of the deforming cell (docs/model.md#periodic-cell-and-stress): particles without forces follow the
// cell homogeneously, and a contact's relative velocity includes D·l.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kRadius = 1e-4;  // m

// Isolated spheres at rest: fluctuating velocity stays zero, positions scale with the edges,
// x(t) = x0 ⊙ exp(−ε̇ t).
TEST(AffineField, FreeParticlesFollowTheCell) {
  const Material material;
  Packing packing;
  packing.cell_edges = {2e-3, 2e-3, 2e-3};
  packing.radii = {kRadius, kRadius, kRadius};
  packing.positions = {{0.3e-3, 0.5e-3, 0.7e-3}, {1.1e-3, 1.3e-3, 0.2e-3}, {1.7e-3, 0.4e-3, 1.6e-3}};
  const double dt = 1e-3;
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)},
                               SimulationConfig{dt, 0.1 * kRadius, 1, false});
  const Vec3 rates{0.2, -0.1, 0.3};  // 1/s
  sim.set_true_strain_rates(rates);
  const int steps = 500;
  sim.run(steps);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(sim.velocity(i), Vec3{});
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(sim.position(i)[k] / (packing.positions[i][k] * std::exp(-rates[k] * steps * dt)), 1.0, 1e-12)
          << "particle " << i << " axis " << k;
  }
}

// Two touching spheres so heavy that they do not move: the cell compresses x, so the contact
// slides tangentially at (D·l)_t with D = −ε̇. One step's increment of the stored tangential force
// is kt (D·l − n (n·D·l)) Δt, l the branch at the start of that step (docs/model.md#tangential-force,
// #periodic-cell-and-stress).
TEST(AffineField, ContactRelativeVelocityIncludesDeformationRate) {
  Material heavy;
  heavy.density = 1e25;  // kg/m³: the contact force moves them by ~1e-20 m per step
  const double overlap = 1e-6, tilt = 0.6, dt = 1e-3, axial_rate = 1e-2;
  const Vec3 direction{std::sin(tilt), 0.0, std::cos(tilt)};
  const Vec3 branch0 = direction * (2 * kRadius - overlap);
  Packing packing;
  packing.cell_edges = {1e-3, 1e-3, 1e-3};
  packing.radii = {kRadius, kRadius};
  packing.positions = {{0.4e-3, 0.5e-3, 0.4e-3}, Vec3{0.4e-3, 0.5e-3, 0.4e-3} + branch0};
  Simulation<HertzMindlin> sim(packing, heavy, HertzMindlin{HertzMindlin::Params::from(heavy, 10.0, 0.0)},
                               SimulationConfig{dt, 0.1 * kRadius, 1, false});
  sim.set_true_strain_rates({axial_rate, 0.0, 0.0});
  sim.step();
  ASSERT_EQ(sim.neighbours().pair_count(), 1u);
  const Vec3 stored = sim.histories()[0].tangential_force;
  sim.step();
  const Vec3 after = sim.histories()[0].tangential_force;

  // Branch at the start of the second step: the cell has shrunk along x for one step.
  const Vec3 branch{branch0.x * std::exp(-axial_rate * dt), branch0.y, branch0.z};
  const Vec3 normal = branch * (1.0 / norm(branch));
  const Vec3 relative_velocity{-axial_rate * branch.x, 0.0, 0.0};  // D·l
  const Vec3 slip = (relative_velocity - normal * dot(relative_velocity, normal)) * dt;
  const double current_overlap = 2 * kRadius - norm(branch);
  const double kt = 8.0 * test::effective_shear_modulus_of(70e9, 0.3) * std::sqrt(0.5 * kRadius * current_overlap);
  Vec3 rotated = stored - normal * dot(stored, normal);
  if (norm(rotated) > 0.0) rotated = rotated * (norm(stored) / norm(rotated));
  const Vec3 expected = rotated + slip * kt;  // loading: α grows as x shrinks
  ASSERT_GT(norm(slip * kt), 0.0);
  EXPECT_LE(norm(after - expected), 1e-9 * norm(slip * kt));
}

}  // namespace
}  // namespace triax
