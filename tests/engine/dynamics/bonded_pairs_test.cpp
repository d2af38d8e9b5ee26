// The force loop under the bonded law (docs/model.md#cement-bond), pair by pair against the JKR relations
// evaluated in the test: eleven isolated pairs in one periodic cell (a full SIMD batch and a
// partial one, one pair across the periodic boundary), bonded ones pulled apart until they break,
// one resting bond, and an unbonded pair that closes and touches with Hertz's force. At every step
// the force the loop applies equals the reference state machine's force at the overlap it saw.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kRadius = 1e-4;        // m
constexpr double kBondStrength = 20.0;  // Γ, J/m²
constexpr double kPairSpacing = 5e-4;   // m between pairs along y
constexpr int kPairs = 11;

struct PairStart {
  double overlap;        // α at the bonding event, m (negative: a gap, not bonded)
  double closing_speed;  // relative speed along x, m/s (negative: apart)
};

TEST(BondedPairs, LoopForceFollowsTheJkrBranchUntilEachBondBreaks) {
  const Material material;
  const test::JkrReference reference =
      test::JkrReference::of(kRadius, kRadius, kBondStrength, material.young_modulus, material.poisson_ratio);
  const double break_overlap = reference.break_overlap();  // < 0
  std::vector<PairStart> starts;
  for (int k = 0; k < kPairs; ++k) starts.push_back({1e-8 * (1.0 + 0.2 * k), -2e-5 * (1.0 + 0.1 * k)});
  starts[3] = {5e-9, 0.0};    // a bond at rest: stays bonded
  starts[7] = {-3e-9, 2e-5};  // apart at the bonding event: closes as a Hertz pair

  Packing packing;
  packing.cell_edges = {1e-3, kPairSpacing * kPairs, 6e-4};
  for (int k = 0; k < kPairs; ++k) {
    const double centre_x = k == 5 ? 0.0 : 5e-4;  // pair 5 straddles the x boundary
    const double half_distance = kRadius - 0.5 * starts[k].overlap;
    const double y = kPairSpacing * (k + 0.5);
    packing.positions.push_back({centre_x - half_distance + (centre_x == 0.0 ? 1e-3 : 0.0), y, 3e-4});
    packing.positions.push_back({centre_x + half_distance, y, 3e-4});
    packing.velocities.push_back({0.5 * starts[k].closing_speed, 0.0, 0.0});
    packing.velocities.push_back({-0.5 * starts[k].closing_speed, 0.0, 0.0});
    packing.radii.insert(packing.radii.end(), {kRadius, kRadius});
  }
  const SimulationConfig config{1e-5, 0.2 * kRadius, 2, false};
  Simulation<HertzMindlin> hertz(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)},
                                 config);
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(material, 0.3, 0.0, kBondStrength)};
  Simulation<BondedHertzMindlin> sim(hertz, law, [&](const HertzMindlin::History& h, double overlap, double r) {
    bool bonded = false;
    return BondedHertzMindlin::from_hertz(h, law, overlap, r, bonded);
  });

  std::vector<bool> bonded(kPairs), broke(kPairs, false);
  for (int k = 0; k < kPairs; ++k) bonded[k] = starts[k].overlap > 0.0;
  int breaks_expected = 0, hertz_contacts_seen = 0, tension_steps = 0;
  for (int step = 0; step < 400; ++step) {
    std::vector<double> overlaps(kPairs);
    std::vector<Vec3> normals(kPairs);
    for (int k = 0; k < kPairs; ++k) {
      const Vec3 l = test::nearest_image(sim.position(2 * k + 1) - sim.position(2 * k), packing.cell_edges);
      overlaps[k] = 2.0 * kRadius - norm(l);
      normals[k] = l * (1.0 / norm(l));
    }
    sim.step();
    const auto events = sim.take_breaks();
    int breaks_now = 0;
    for (int k = 0; k < kPairs; ++k) {
      double expected_force = 0.0;  // Fn, N, positive repulsive
      if (bonded[k] && overlaps[k] > break_overlap) {
        expected_force = reference.force_at_overlap(overlaps[k]);
        tension_steps += expected_force < 0.0;
      } else {
        if (bonded[k]) {
          bonded[k] = false;
          broke[k] = true;
          ++breaks_now;
        }
        expected_force = reference.hertz_force(overlaps[k]);
        hertz_contacts_seen += k == 7 && expected_force > 0.0;
      }
      const Vec3 expected_on_first = normals[k] * -expected_force;
      EXPECT_LE(norm(sim.force(2 * k) - expected_on_first), 1e-9 * reference.critical_force())
          << "pair " << k << " step " << step << " overlap " << overlaps[k];
      EXPECT_EQ(sim.force(2 * k + 1), -sim.force(2 * k)) << "pair " << k;
    }
    ASSERT_EQ(static_cast<int>(events.size()), breaks_now) << "step " << step;
    for (const BondBreak& event : events) {
      EXPECT_EQ(event.particle_j, event.particle_i + 1);
      EXPECT_NEAR(event.overlap, break_overlap, 1e-12 * reference.failure_overlap());
      EXPECT_NEAR(event.normal_force, -reference.critical_force(), 1e-12 * reference.critical_force());
    }
    breaks_expected += breaks_now;
  }
  for (int k = 0; k < kPairs; ++k) {
    if (k == 3 || k == 7) {
      EXPECT_FALSE(broke[k]) << "pair " << k;
    } else {
      EXPECT_TRUE(broke[k]) << "pair " << k << " never broke: lengthen the pull";
    }
  }
  EXPECT_EQ(sim.broken_bond_count(), breaks_expected);
  EXPECT_GT(tension_steps, 100);       // the comparison covers the tensile branch
  EXPECT_GT(hertz_contacts_seen, 10);  // and Hertz contact beside bonded lanes
}

}  // namespace
}  // namespace triax
