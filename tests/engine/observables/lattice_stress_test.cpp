// Observables of a simple cubic (or orthorhombic) lattice of equal spheres with prescribed overlaps,
// against closed forms (docs/model.md#periodic-cell-and-stress).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/observables/observables.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kRadius = 1e-4;  // m
constexpr int kPerSide = 4;       // spheres along each axis; 4 × spacing ≥ 2 × interaction range

struct LatticeCase {
  Vec3 overlaps;  // α along x, y, z, m
  bool spatial_sort;
};

class LatticeStress : public ::testing::TestWithParam<LatticeCase> {};

// Spacing d_k = 2R − α_k. Per lattice cell (volume dx dy dz, one sphere) there is one contact along
// each axis, with branch l = d_k e_k and force Fn(α_k) along e_k, so Love–Weber gives
//   σ_kk = Fn(α_k) d_k / (dx dy dz),  σ_kl = 0 (k ≠ l);
// for the cubic lattice σ = Fn/d² on the diagonal. Contacts C = 3N, Z = Zm = 6,
// e = dx dy dz / ((4/3)πR³) − 1.
TEST_P(LatticeStress, MatchesClosedForm) {
  const LatticeCase c = GetParam();
  const Vec3 spacing{2 * kRadius - c.overlaps.x, 2 * kRadius - c.overlaps.y, 2 * kRadius - c.overlaps.z};
  Packing packing;
  packing.cell_edges = spacing * kPerSide;
  for (int i = 0; i < kPerSide; ++i)
    for (int j = 0; j < kPerSide; ++j)
      for (int k = 0; k < kPerSide; ++k) {
        packing.positions.push_back({(i + 0.5) * spacing.x, (j + 0.5) * spacing.y, (k + 0.5) * spacing.z});
        packing.radii.push_back(kRadius);
      }
  const Material material;
  const SimulationConfig config{1e-3, 0.01 * kRadius, 2, c.spatial_sort};
  const Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)},
                                     config);
  const Observables o = observe(sim, material);

  const double estar = test::effective_modulus_of(70e9, 0.3);
  const double rstar = 0.5 * kRadius;
  const double cell_volume = spacing.x * spacing.y * spacing.z;
  Vec3 expected;
  for (int k = 0; k < 3; ++k) expected[k] = test::hertz_force(estar, rstar, c.overlaps[k]) * spacing[k] / cell_volume;
  const double scale = std::max({expected.x, expected.y, expected.z});
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(o.stress(k, k) / expected[k], 1.0, 1e-12) << "axis " << k;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      if (a != b) {
        EXPECT_NEAR(o.stress(a, b), 0.0, 1e-14 * scale) << "σ" << a << b;
      }
  EXPECT_NEAR(o.mean_stress / ((expected.x + expected.y + expected.z) / 3.0), 1.0, 1e-12);
  EXPECT_NEAR(o.deviator_stress, expected.z - 0.5 * (expected.x + expected.y), 1e-11 * scale);

  const std::int64_t n = kPerSide * kPerSide * kPerSide;
  const double sphere_volume = 4.0 / 3.0 * std::numbers::pi * kRadius * kRadius * kRadius;
  EXPECT_NEAR(o.void_ratio, cell_volume / sphere_volume - 1.0, 1e-13);
  EXPECT_NEAR(o.volume / (cell_volume * n), 1.0, 1e-14);
  EXPECT_EQ(o.contacts, 3 * n);
  EXPECT_EQ(o.particles_without_contact, 0);
  EXPECT_EQ(o.particles_with_one_contact, 0);
  EXPECT_DOUBLE_EQ(o.coordination, 6.0);
  EXPECT_DOUBLE_EQ(o.mechanical_coordination, 6.0);
  EXPECT_EQ(o.kinetic_energy, 0.0);
  // Every sphere is pushed equally from both sides along each axis: in equilibrium.
  EXPECT_LT(o.unbalanced_force_ratio, 1e-10);
  EXPECT_NEAR(o.mean_contact_force,
              (test::hertz_force(estar, rstar, c.overlaps.x) + test::hertz_force(estar, rstar, c.overlaps.y) +
               test::hertz_force(estar, rstar, c.overlaps.z)) /
                  3.0,
              1e-12 * test::hertz_force(estar, rstar, c.overlaps.z));
}

INSTANTIATE_TEST_SUITE_P(Lattices, LatticeStress,
                         ::testing::Values(LatticeCase{{1e-6, 1e-6, 1e-6}, false},
                                           LatticeCase{{1e-6, 1e-6, 1e-6}, true},
                                           LatticeCase{{0.5e-6, 1e-6, 2e-6}, true}));

// Zm discounts rattlers and one-contact particles: a chain of three spheres and a free one.
TEST(LatticeCoordination, MechanicalCoordinationDiscountsRattlersAndSingleContacts) {
  // A chain of 3 touching spheres along x, plus a free sphere: C = 2, N = 4, N0 = 1, N1 = 2.
  Packing packing;
  packing.cell_edges = {2e-3, 2e-3, 2e-3};
  const double spacing = 2 * kRadius - 1e-6;
  packing.positions = {
      {5e-4, 5e-4, 5e-4}, {5e-4 + spacing, 5e-4, 5e-4}, {5e-4 + 2 * spacing, 5e-4, 5e-4}, {1.5e-3, 1.5e-3, 1.5e-3}};
  packing.radii.assign(4, kRadius);
  const Material material;
  const Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)},
                                     SimulationConfig{1e-3, 0.01 * kRadius, 1, true});
  const Observables o = observe(sim, material);
  EXPECT_EQ(o.contacts, 2);
  EXPECT_EQ(o.particles_without_contact, 1);
  EXPECT_EQ(o.particles_with_one_contact, 2);
  EXPECT_DOUBLE_EQ(o.coordination, 2.0 * 2 / 4);
  EXPECT_DOUBLE_EQ(o.mechanical_coordination, (2.0 * 2 - 2) / (4 - 1 - 2));  // docs/model.md#periodic-cell-and-stress
}

}  // namespace
}  // namespace triax
