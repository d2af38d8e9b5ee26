// The Verlet list kept by the simulation: checked against a brute-force all-pairs nearest-image
// search while the cell deforms to large strain and the particles move.
#include "engine/neighbour/verlet_list.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

using PairKey = std::pair<std::size_t, std::size_t>;

struct ListedPair {
  Vec3 branch;     // m
  double overlap;  // m
};

std::map<PairKey, ListedPair> listed_pairs(const Simulation<HertzMindlin>& sim) {
  std::map<PairKey, ListedPair> out;
  std::size_t entries = 0;
  sim.for_each_pair(
      [&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3& l, double overlap, const HertzMindlin::History&) {
        EXPECT_TRUE(row_lists(i, j, sim.size())) << "pair (" << i << ", " << j << ") is in the other row";
        const bool forward = i < j;
        out[{forward ? i : j, forward ? j : i}] = {forward ? l : -l, overlap};
        ++entries;
      });
  EXPECT_EQ(out.size(), entries) << "a pair is listed twice";
  return out;
}

std::vector<test::BrutePair> brute_force_pairs(const Simulation<HertzMindlin>& sim, double padding) {
  std::vector<Vec3> positions(sim.size());
  std::vector<double> radii(sim.size());
  for (std::size_t i = 0; i < sim.size(); ++i) {
    positions[i] = sim.position(i);
    radii[i] = sim.radius(i);
  }
  return test::brute_force_pairs(positions, radii, sim.cell().edges(), padding);
}

/// Every touching pair of the brute-force search is listed, with the nearest image.
/// Returns the number of touching pairs.
std::size_t expect_every_contact_listed(const Simulation<HertzMindlin>& sim, const std::string& when) {
  const auto listed = listed_pairs(sim);
  std::size_t touching = 0;
  for (const test::BrutePair& p : brute_force_pairs(sim, 0.0)) {
    ++touching;
    const auto it = listed.find({p.i, p.j});
    if (it == listed.end()) {
      ADD_FAILURE() << when << ": touching pair (" << p.i << ", " << p.j << ") with overlap " << p.overlap
                    << " m is not in the neighbour list";
      continue;
    }
    EXPECT_NEAR(it->second.overlap, p.overlap, 1e-15) << when << ": pair (" << p.i << ", " << p.j << ")";
  }
  return touching;
}

// Forces are negligible with this modulus: the scene shows the list against pure geometry.
Material soft_material() {
  Material m;
  m.young_modulus = 1e-3;  // Pa
  return m;
}

// docs/model.md#protocol takes the shear to 46% axial true strain: compress z, extend x and y at constant
// volume, in 400 steps, checking after every step (the list must be complete whenever the next
// force evaluation uses it).
// Run without and with the candidate list (the bins searched at every rebuild, or only when the
// candidates no longer cover the list): the parameter is the candidate skin over the list's skin.
class NeighbourListSearch : public ::testing::TestWithParam<double> {};
INSTANTIATE_TEST_SUITE_P(BinsOrCandidates, NeighbourListSearch, ::testing::Values(0.0, 4.0));

TEST_P(NeighbourListSearch, NoContactMissedUpTo46PercentAxialStrain) {
  const Packing packing = test::random_packing(test::psd_radii(300), 0.5, 11, true);
  const Material material = soft_material();
  const double skin = 0.05 * min_radius(packing);
  const SimulationConfig config{1e-3, skin, 2, true, GetParam() * skin};
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)}, config);
  sim.set_blow_up_bounds(BlowUpBounds::off());  // geometry only: overlaps of a soft material are arbitrary
  const int steps = 400;
  const double axial_rate = 0.46 / (steps * config.time_step);  // 1/s
  sim.set_true_strain_rates({-0.5 * axial_rate, -0.5 * axial_rate, axial_rate});
  std::size_t fewest_contacts = SIZE_MAX;
  for (int s = 1; s <= steps; ++s) {
    sim.step();
    fewest_contacts = std::min(fewest_contacts, expect_every_contact_listed(sim, "step " + std::to_string(s)));
    if (HasFailure()) break;
  }
  EXPECT_NEAR(-std::log(sim.cell().edges().z / packing.cell_edges.z), 0.46, 1e-12);
  EXPECT_GT(fewest_contacts, 100u);    // the check had contacts to find
  EXPECT_GT(sim.rebuild_count(), 20);  // and the list was rebuilt many times on the way
}

// Fluctuating motion as well: each sphere moves ~1/5 of the skin per step, while the cell is
// compressed along x.
TEST_P(NeighbourListSearch, NoContactMissedWithMovingParticles) {
  Packing packing = test::random_packing(test::psd_radii(300), 0.45, 12, true);
  const Material material = soft_material();
  const double dt = 1e-3, skin = 0.05 * min_radius(packing);
  test::add_random_velocities(packing, material.density, 0.2 * skin / dt, 13);
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)},
                               SimulationConfig{dt, skin, 1, true, GetParam() * skin});
  sim.set_blow_up_bounds(BlowUpBounds::off());  // geometry only: overlaps of a soft material are arbitrary
  sim.set_true_strain_rates({0.5, -0.25, -0.25});
  std::size_t fewest_contacts = SIZE_MAX;
  for (int s = 1; s <= 300; ++s) {
    sim.step();
    fewest_contacts = std::min(fewest_contacts, expect_every_contact_listed(sim, "step " + std::to_string(s)));
    if (HasFailure()) break;
  }
  EXPECT_GT(fewest_contacts, 100u);
  EXPECT_GT(sim.rebuild_count(), 30);
}

// Right after a build the list is exactly the pairs closer than Ri + Rj + skin, each with the
// branch vector of the nearest image.
TEST_P(NeighbourListSearch, FreshListHoldsExactlyThePairsWithinSkin) {
  Packing packing = test::random_packing(test::psd_radii(300), 0.4, 14, true);
  packing.cell_edges.z *= 1.3;  // non-cubic
  for (Vec3& x : packing.positions) x.z *= 1.3;
  const Material material = soft_material();
  const double skin = 0.2 * min_radius(packing);
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)},
                               SimulationConfig{1e-3, skin, 2, true, GetParam() * skin});
  sim.set_blow_up_bounds(BlowUpBounds::off());  // geometry only: overlaps of a soft material are arbitrary
  sim.set_true_strain_rates({-0.2, 0.4, 0.3});
  for (int round = 0; round < 3; ++round) {
    const auto listed = listed_pairs(sim);
    const auto expected = brute_force_pairs(sim, skin);
    const double edge = std::max({sim.cell().edges().x, sim.cell().edges().y, sim.cell().edges().z});
    std::size_t found = 0;
    for (const test::BrutePair& p : expected) {
      const auto it = listed.find({p.i, p.j});
      const bool borderline = std::abs(p.overlap + skin) < 1e-12 * skin;
      if (it == listed.end()) {
        if (!borderline) ADD_FAILURE() << "round " << round << ": pair (" << p.i << ", " << p.j << ") missing";
        continue;
      }
      ++found;
      EXPECT_LE(norm(it->second.branch - p.branch), 1e-15 * edge) << "round " << round;
    }
    EXPECT_EQ(found, listed.size()) << "round " << round << ": the list holds pairs farther than the skin";
    EXPECT_GT(found, 300u);
    sim.run(50);
    sim.rebuild();
  }
}

// A rebuild keeps every listed pair's tangential history, whatever its index in the new list.
TEST(NeighbourList, RebuildKeepsTangentialHistoryOfEveryPair) {
  Packing packing = test::random_packing(test::psd_radii(300), 0.4, 15, false);
  const Material material;
  test::add_random_velocities(packing, material.density, 2e-5, 16);
  const double dt = 0.1 * material.rayleigh_time(min_radius(packing));
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0159)},
                               SimulationConfig{dt, 0.1 * min_radius(packing), 2, true});
  sim.set_true_strain_rates({0.05, 0.05, 0.05});
  sim.run(300);
  auto histories_by_particles = [&] {
    std::map<PairKey, HertzMindlin::History> out;
    sim.for_each_pair(
        [&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3&, double, const HertzMindlin::History& h) {
          if (h.tangential_stiffness == 0.0) return;
          const std::size_t a = sim.original_index(i), b = sim.original_index(j);
          out[{std::min(a, b), std::max(a, b)}] = h;
        });
    return out;
  };
  const auto before = histories_by_particles();
  const std::int64_t rebuilds = sim.rebuild_count();
  sim.rebuild();
  EXPECT_EQ(sim.rebuild_count(), rebuilds + 1);
  const auto after = histories_by_particles();
  ASSERT_GT(before.size(), 10u) << "too few contacts with history to test";
  ASSERT_EQ(after.size(), before.size());
  for (const auto& [key, h] : before) {
    const auto it = after.find(key);
    ASSERT_NE(it, after.end());
    EXPECT_EQ(it->second.tangential_force, h.tangential_force);
    EXPECT_EQ(it->second.tangential_stiffness, h.tangential_stiffness);
  }
}

// Every pair has exactly one row: the particle from which the other lies less than half the
// order ahead, cyclically (the lower index when both are exactly half the order apart).
TEST(NeighbourList, RowListsNamesOneRowOfEveryPair) {
  for (std::size_t n = 2; n <= 13; ++n)
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n; ++j)
        if (i != j) {
          EXPECT_NE(row_lists(i, j, n), row_lists(j, i, n)) << "n " << n << ", pair (" << i << ", " << j << ")";
        }
  EXPECT_TRUE(row_lists(0, 4, 10));   // 4 ahead of 0
  EXPECT_FALSE(row_lists(0, 6, 10));  // 0 is 4 ahead of 6, across the end of the order
  EXPECT_TRUE(row_lists(6, 0, 10));
  EXPECT_TRUE(row_lists(0, 5, 10));  // half the order apart: the lower index
  EXPECT_FALSE(row_lists(5, 0, 10));
  EXPECT_TRUE(row_lists(5205, 3, 5206));
}

// In the spatial order, the two halves of the rows hold about the same number of the pairs that
// reach into the other half: one slab face each (the middle one and the cell's periodic one).
TEST(NeighbourList, TwoHalvesOfTheRowsShareThePairsBetweenThem) {
  const Packing packing = test::random_packing(test::psd_radii(2000), 0.5, 18, true);
  const Material material = soft_material();
  const double skin = 0.1 * min_radius(packing);
  const Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0)},
                                     SimulationConfig{1e-3, skin, 1, true});
  const VerletList& list = sim.neighbours();
  const std::size_t half = sim.size() / 2;
  std::size_t from_first = 0, from_second = 0;
  for (std::size_t i = 0; i < sim.size(); ++i)
    for (std::uint32_t p = list.row_begin(i); p < list.row_begin(i + 1); ++p) {
      const bool i_first = i < half, j_first = list.second(p) < half;
      if (i_first != j_first) ++(i_first ? from_first : from_second);
    }
  const double across = static_cast<double>(from_first + from_second);
  ASSERT_GT(across, 200.0);
  EXPECT_GT(from_first / across, 0.35) << from_first << " of " << across;
  EXPECT_GT(from_second / across, 0.35) << from_second << " of " << across;
}

// The spatial order is a permutation: every particle appears once.
TEST(NeighbourList, SpatialOrderIsAPermutation) {
  const Packing packing = test::random_packing(test::psd_radii(300), 0.4, 17, true);
  const std::vector<Vec3> scaled = test::scaled_positions(packing);
  std::vector<std::uint32_t> order = spatial_order(scaled, packing.cell_edges, 4.0 * max_radius(packing));
  ASSERT_EQ(order.size(), packing.size());
  std::sort(order.begin(), order.end());
  for (std::uint32_t k = 0; k < order.size(); ++k) EXPECT_EQ(order[k], k);
}

}  // namespace
}  // namespace triax

namespace triax {
namespace {

void expect_same_list(const VerletList& a, const VerletList& b, const std::string& when) {
  EXPECT_EQ(a.row_begins(), b.row_begins()) << when;
  EXPECT_EQ(a.seconds(), b.seconds()) << when;
  EXPECT_TRUE(a.shifts() == b.shifts()) << when;
  for (std::size_t j = 0; j + 1 < a.row_begins().size(); ++j) {
    ASSERT_EQ(a.column_begin(j), b.column_begin(j)) << when;
    for (std::uint32_t k = a.column_begin(j); k < a.column_begin(j + 1); ++k)
      ASSERT_EQ(a.column_pair(k), b.column_pair(k)) << when;
  }
}

// A list searched among a wider list's pairs is the list the bins give: the same pairs, image
// shifts and order, after the particles moved (some across the faces of the cell) and the cell
// was strained, as long as the motion stays inside the wider list's extra padding.
TEST(NeighbourList, BuildFromCandidatesEqualsTheBinSearch) {
  const Packing packing = test::random_packing(test::psd_radii(400), 0.45, 21, true);
  const double padding = 0.1 * min_radius(packing), candidate_padding = 0.5 * min_radius(packing);
  std::vector<Vec3> scaled = test::scaled_positions(packing);
  std::vector<double> radii = packing.radii;
  Vec3 edges = packing.cell_edges;
  VerletList candidates;
  candidates.build(scaled, radii, edges, candidate_padding);

  std::mt19937_64 random(22);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  int wrapped = 0;
  for (int round = 0; round < 4; ++round) {
    // Each round: every sphere moves up to 0.04 Rmin on its own and the whole packing by 3% of
    // the cell (which changes image shifts, not distances); the cell is strained by 0.5% per axis.
    edges = hadamard(edges, Vec3{1.0 - 0.005, 1.0 + 0.005, 1.0 - 0.005});
    for (Vec3& s : scaled) {
      const Vec3 move{unit(random), unit(random), unit(random)};
      s += hadamard(move * (0.04 / std::sqrt(3.0) * min_radius(packing)),
                    Vec3{1.0 / edges.x, 1.0 / edges.y, 1.0 / edges.z});
      s += Vec3{0.03, 0.03, 0.03};
      const Vec3 before = s;
      s -= Vec3{std::floor(s.x), std::floor(s.y), std::floor(s.z)};
      wrapped += !(s == before);
    }
    VerletList from_bins, from_candidates;
    from_bins.build(scaled, radii, edges, padding);
    from_candidates.build_from(candidates, scaled, radii, edges, padding);
    EXPECT_GT(from_bins.pair_count(), 500u);
    EXPECT_LT(from_bins.pair_count(), candidates.pair_count());
    expect_same_list(from_bins, from_candidates, "round " + std::to_string(round));
  }
  EXPECT_GT(wrapped, 10) << "the comparison must cover particles crossing a face";
}

TEST(NeighbourList, BuildFromACandidateListOfAnotherSceneIsRefused) {
  const Packing packing = test::random_packing(test::psd_radii(100), 0.4, 23, true);
  const std::vector<Vec3> scaled = test::scaled_positions(packing);
  VerletList candidates, list;
  candidates.build(scaled, packing.radii, packing.cell_edges, 0.0);
  std::vector<Vec3> fewer(scaled.begin(), scaled.end() - 1);
  std::vector<double> fewer_radii(packing.radii.begin(), packing.radii.end() - 1);
  EXPECT_THROW(list.build_from(candidates, fewer, fewer_radii, packing.cell_edges, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace triax
