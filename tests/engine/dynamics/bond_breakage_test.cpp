// A small periodic packing bonded at a mean stress, then pulled apart isotropically (issue: the
// modified JKR bond): bonds break, the breaks recorded equal the drop in intact bonds, and the
// stress vanishes once every bond is broken.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/observables/observables.h"

namespace triax {
namespace {

Packing pressed_lattice(int per_side, double radius, double overlap_fraction, std::uint64_t seed) {
  // Simple cubic lattice whose spacing makes neighbours overlap; a small jitter breaks symmetry.
  const double spacing = 2.0 * radius * (1.0 - overlap_fraction);
  Packing p;
  p.cell_edges = {spacing * per_side, spacing * per_side, spacing * per_side};
  std::mt19937_64 rng(seed);
  for (int x = 0; x < per_side; ++x)
    for (int y = 0; y < per_side; ++y)
      for (int z = 0; z < per_side; ++z) {
        const auto jitter = [&] { return (static_cast<double>(rng() >> 11) * 0x1.0p-53 - 0.5) * 1e-3 * radius; };
        p.positions.push_back(
            {(x + 0.5) * spacing + jitter(), (y + 0.5) * spacing + jitter(), (z + 0.5) * spacing + jitter()});
        p.radii.push_back(radius);
      }
  return p;
}

std::int64_t intact(const Simulation<BondedHertzMindlin>& sim) {
  std::int64_t bonds = 0;
  for (const auto& h : sim.histories()) bonds += BondedHertzMindlin::is_bonded(h) ? 1 : 0;
  return bonds;
}

TEST(BondBreakage, PulledApartPackingBreaksEveryBondAndLosesItsStress) {
  const Material material;
  const double radius = 1e-4;
  const Packing packing = pressed_lattice(6, radius, 2e-4, 7);
  SimulationConfig config;
  config.time_step = 0.1 * material.rayleigh_time(radius);
  config.skin = 0.02 * radius;
  config.threads = 2;
  const double beta = 0.05 / (2.0 * 3.141592653589793 * 0.5);
  Simulation<HertzMindlin> hertz(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, beta)},
                                 config);
  hertz.run(50);
  ASSERT_GT(observe(hertz, material).mean_stress, 0.0);

  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(material, 0.3, beta, 20.0)};
  std::int64_t created = 0;
  Simulation<BondedHertzMindlin> bonded(hertz, law, [&](const HertzMindlin::History& h, double overlap, double r) {
    bool bonded_now = false;
    const auto out = BondedHertzMindlin::from_hertz(h, law, overlap, r, bonded_now);
    created += bonded_now ? 1 : 0;
    return out;
  });
  const std::int64_t touching = observe(hertz, material).contacts;
  EXPECT_EQ(created, touching);  // every touching pair, and only those, bonded
  EXPECT_EQ(intact(bonded), created);

  // Isotropic extension: true strain rate −ε̇ on every axis.
  bonded.set_true_strain_rates({-2e-3, -2e-3, -2e-3});
  std::int64_t recorded = 0;
  bool tension_seen = false;
  for (int chunk = 0; chunk < 400 && intact(bonded) > 0; ++chunk) {
    bonded.run(25);
    recorded += static_cast<std::int64_t>(bonded.take_breaks().size());
    EXPECT_EQ(recorded, created - intact(bonded));
    EXPECT_EQ(bonded.broken_bond_count(), recorded);
    if (observe(bonded, material).mean_stress < 0.0) tension_seen = true;
  }
  EXPECT_EQ(intact(bonded), 0) << "bonds survived the pull";
  EXPECT_TRUE(tension_seen) << "bonded pairs should carry tension while separated";
  EXPECT_EQ(recorded, created);
  bonded.run(20);
  const Observables end = observe(bonded, material);
  EXPECT_EQ(end.contacts, 0);
  EXPECT_EQ(end.stress.norm(), 0.0);
}

}  // namespace
}  // namespace triax
