// Determinism (STYLE.md principle 6): the same scene gives the same bits on repeated runs and on
// 1, 2 or 4 threads — positions, velocities, forces, tangential histories and the list itself.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <vector>

#include <tbb/global_control.h>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

struct Snapshot {
  std::vector<Vec3> positions, velocities, forces;  // m, m/s, N
  std::vector<HertzMindlin::History> histories;
  std::vector<std::uint32_t> seconds;
  std::vector<ImageShift> shifts;
  Vec3 edges;
  std::int64_t rebuilds = 0;
};

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

Snapshot compress(int threads) {
  const Material material;
  Packing packing = test::random_packing(test::psd_radii(500), 0.45, 41, false);
  test::add_random_velocities(packing, material.density, 3e-5, 42);
  const double dt = 0.1 * material.rayleigh_time(min_radius(packing));
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0159)},
                               SimulationConfig{dt, 0.1 * min_radius(packing), threads, true});
  sim.set_true_strain_rates({0.03, 0.03, 0.03});  // 1/s, compression
  sim.run(150);
  sim.set_true_strain_rates({0.05, 0.0, 0.02});
  sim.run(150);
  Snapshot out;
  for (std::size_t i = 0; i < sim.size(); ++i) {
    out.positions.push_back(sim.position(i));
    out.velocities.push_back(sim.velocity(i));
    out.forces.push_back(sim.force(i));
  }
  out.histories = sim.histories();
  out.seconds = sim.neighbours().seconds();
  out.shifts = sim.neighbours().shifts();
  out.edges = sim.cell().edges();
  out.rebuilds = sim.rebuild_count();
  return out;
}

void expect_same_bits(const Snapshot& a, const Snapshot& b, const char* what) {
  EXPECT_TRUE(same_bits(a.positions, b.positions)) << what << ": positions";
  EXPECT_TRUE(same_bits(a.velocities, b.velocities)) << what << ": velocities";
  EXPECT_TRUE(same_bits(a.forces, b.forces)) << what << ": forces";
  EXPECT_TRUE(same_bits(a.histories, b.histories)) << what << ": tangential histories";
  EXPECT_TRUE(same_bits(a.seconds, b.seconds)) << what << ": neighbour list";
  EXPECT_TRUE(same_bits(a.shifts, b.shifts)) << what << ": image shifts";
  EXPECT_EQ(std::memcmp(&a.edges, &b.edges, sizeof(Vec3)), 0) << what << ": cell";
  EXPECT_EQ(a.rebuilds, b.rebuilds) << what << ": rebuilds";
}

TEST(Determinism, SameBitsOnRepeatAndOnOneTwoFourThreads) {
  // Let the 4-thread arena really have 4 threads, even on a 2-core machine.
  const tbb::global_control allow_four(tbb::global_control::max_allowed_parallelism, 4);
  const Snapshot one = compress(1);
  // The comparison must cover list rebuilds and a real tangential history.
  EXPECT_GT(one.rebuilds, 1);
  int sticking_or_sliding = 0;
  for (const auto& h : one.histories) sticking_or_sliding += norm2(h.tangential_force) > 0.0;
  EXPECT_GT(sticking_or_sliding, 50);

  expect_same_bits(one, compress(1), "repeat on 1 thread");
  expect_same_bits(one, compress(2), "2 threads vs 1");
  expect_same_bits(one, compress(4), "4 threads vs 1");
}

}  // namespace
}  // namespace triax
