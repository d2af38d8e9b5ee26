// What counts as a contact (docs/model.md#periodic-cell-and-stress): every pair that carries a
// force — touching, or bonded and held in tension with its JKR contact area — so Z, Zm and the
// contact curves count a bonded pair until its bond breaks, and a broken pair only while it touches.
#include <gtest/gtest.h>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/observables/observables.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kRadius = 1e-4;  // m

TEST(ContactCount, ABondedPairInTensionIsAContactUntilItsBondBreaks) {
  const Material material;
  Packing packing;
  packing.cell_edges = {1e-3, 1e-3, 1e-3};
  const double overlap = 1e-8;  // m, at the bonding event
  packing.positions = {{5e-4 - kRadius + 0.5 * overlap, 5e-4, 5e-4}, {5e-4 + kRadius - 0.5 * overlap, 5e-4, 5e-4}};
  packing.velocities = {{-1e-5, 0.0, 0.0}, {1e-5, 0.0, 0.0}};  // apart
  packing.radii = {kRadius, kRadius};
  const SimulationConfig config{1e-5, 0.2 * kRadius, 1, false};
  Simulation<HertzMindlin> hertz(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)},
                                 config);
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(material, 0.3, 0.0, 20.0)};
  Simulation<BondedHertzMindlin> sim(hertz, law, [&](const HertzMindlin::History& h, double a, double r) {
    bool bonded = false;
    return BondedHertzMindlin::from_hertz(h, law, a, r, bonded);
  });
  // α_break < 0 of the pair; a bond pulled past it breaks at the next force evaluation.
  const double break_overlap =
      test::JkrReference::of(kRadius, kRadius, 20.0, material.young_modulus, material.poisson_ratio).break_overlap();
  int tension_seen = 0, broken_seen = 0;
  for (int step = 0; step < 4000 && broken_seen < 10; ++step) {
    sim.step();
    (void)sim.take_breaks();
    const double alpha =
        2.0 * kRadius - norm(test::nearest_image(sim.position(1) - sim.position(0), packing.cell_edges));
    const Observables o = observe(sim, material);
    if (o.bonds_intact == 1 && alpha <= break_overlap) {
      EXPECT_EQ(o.contacts, 0) << "past α_break the pair carries no force";
    } else if (o.bonds_intact == 1) {
      EXPECT_EQ(o.contacts, 1) << "step " << step << ", α = " << alpha;
      EXPECT_EQ(o.bonded_contacts, 1);
      EXPECT_EQ(o.tensile_bonded_contacts, alpha > 0.0 ? 0 : 1);
      EXPECT_DOUBLE_EQ(o.coordination, 1.0);  // Z = 2C/N
      tension_seen += alpha <= 0.0 ? 1 : 0;
    } else {
      EXPECT_EQ(o.contacts, alpha > 0.0 ? 1 : 0) << "step " << step;
      EXPECT_EQ(o.tensile_bonded_contacts, 0);
      ++broken_seen;
    }
  }
  EXPECT_GT(tension_seen, 0) << "the pair never went into tension";
  EXPECT_GT(broken_seen, 0) << "the bond never broke";
}

}  // namespace
}  // namespace triax
