// Determinism (docs/conventions.md): the same scene gives the same bits on repeated runs and on
// 1, 2 or 4 threads — positions, velocities, forces, tangential histories and the list itself;
// under the bonded law also the bond states and the order of the recorded breaks; also when the
// thread count changes between steps, and with rotating spheres.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

#include <tbb/global_control.h>

#include "engine/contact/bonded_hertz_mindlin.h"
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
  std::int64_t candidate_builds = 0;
};

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

/// Runs `steps` steps of `sim`.
void run_steps(Simulation<HertzMindlin>& sim, std::int64_t steps) { sim.run(steps); }

/// `candidate_skin` over the list's skin: 0 searches the bins at every rebuild; `drive(sim,
/// steps)` takes the steps.
template <class Drive = decltype(&run_steps)>
Snapshot compress(int threads, double candidate_skin = 0.0, Drive drive = &run_steps) {
  const Material material;
  Packing packing = test::random_packing(test::psd_radii(500), 0.45, 41, false);
  test::add_random_velocities(packing, material.density, 3e-5, 42);
  const double dt = 0.1 * material.rayleigh_time(min_radius(packing));
  Simulation<HertzMindlin> sim(
      packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0159)},
      SimulationConfig{dt, 0.1 * min_radius(packing), threads, true, candidate_skin * 0.1 * min_radius(packing)});
  sim.set_true_strain_rates({0.03, 0.03, 0.03});  // 1/s, compression
  drive(sim, 150);
  sim.set_true_strain_rates({0.05, 0.0, 0.02});
  drive(sim, 150);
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
  out.candidate_builds = sim.candidate_build_count();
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

// The candidate list only narrows where the rebuild searches: the same bits with it as without,
// on any thread count.
TEST(Determinism, CandidateListGivesTheSameBitsAsTheBinSearch) {
  const tbb::global_control allow_four(tbb::global_control::max_allowed_parallelism, 4);
  const Snapshot bins = compress(1);
  EXPECT_GT(bins.rebuilds, 1);
  const Snapshot candidates = compress(1, 4.0);
  EXPECT_LT(2 * candidates.candidate_builds, candidates.rebuilds) << "most rebuilds must use the candidates";
  EXPECT_GT(candidates.candidate_builds, 0);
  expect_same_bits(bins, candidates, "candidates on 1 thread vs bins");
  expect_same_bits(bins, compress(2, 4.0), "candidates on 2 threads vs bins");
  expect_same_bits(bins, compress(4, 4.0), "candidates on 4 threads vs bins");
}

/// One step() at a time (as the servo drives a scene), the thread count changed every few steps
/// through 1, 2, 3, 2, 1, ...: every change replaces the scene's thread team and its split of the
/// work, the steps between run on the team's threads waiting between steps.
void steps_changing_threads(Simulation<HertzMindlin>& sim, std::int64_t steps) {
  static constexpr int kCycle[] = {1, 2, 3, 2};
  for (std::int64_t s = 0; s < steps; ++s) {
    if (s % 7 == 0) sim.set_threads(kCycle[(s / 7) % 4]);
    sim.step();
  }
}

TEST(Determinism, SameBitsWhenTheThreadCountChangesBetweenSteps) {
  const Snapshot one = compress(1);
  expect_same_bits(one, compress(1, 0.0, &steps_changing_threads), "step() with 1, 2, 3 threads vs run() on 1");
  expect_same_bits(one, compress(2, 4.0, &steps_changing_threads), "the same with the candidate list");
}

/// A scene whose spheres rotate, large enough that two and three threads split its pairs: the
/// torques that cross between the threads' chunks go through the same copies as the forces.
TEST(Determinism, RotatingSceneSameBitsOnOneTwoThreeThreads) {
  const Material material;
  Packing packing = test::random_packing(test::psd_radii(1200), 0.45, 44, false);
  test::add_random_velocities(packing, material.density, 3e-5, 45);
  const double dt = 0.1 * material.rayleigh_time(min_radius(packing));
  const auto run = [&](int threads) {
    Simulation<HertzMindlin, Rotation::free> sim(
        packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0159)},
        SimulationConfig{dt, 0.1 * min_radius(packing), threads, true, 0.4 * min_radius(packing)});
    sim.set_true_strain_rates({0.03, 0.03, 0.03});  // 1/s, compression
    for (int s = 0; s < 300; ++s) {
      if (threads > 1 && s % 50 == 0) sim.set_threads(s % 100 == 0 ? threads : 2);
      sim.step();
    }
    std::vector<Vec3> state;  // positions, velocities and angular velocities
    for (std::size_t i = 0; i < sim.size(); ++i)
      state.insert(state.end(), {sim.position(i), sim.velocity(i), sim.angular_velocity(i)});
    return std::pair{state, sim.rebuild_count()};
  };
  const auto [one, rebuilds] = run(1);
  EXPECT_GT(rebuilds, 1);
  double spin = 0.0;
  for (std::size_t k = 2; k < one.size(); k += 3) spin = std::max(spin, norm(one[k]));
  EXPECT_GT(spin, 0.0);
  for (int threads : {2, 3}) {
    const auto [other, other_rebuilds] = run(threads);
    EXPECT_TRUE(same_bits(one, other)) << threads << " threads";
    EXPECT_EQ(rebuilds, other_rebuilds) << threads << " threads";
  }
}

/// A bonded scene: compressed under Hertz, bonded (Γ = 20 J/m²), then compressed axially
/// faster than laterally, which breaks part of the bonds (~290 of ~480). Histories compared field by field (the struct
/// has padding).
struct BondedSnapshot {
  std::vector<Vec3> positions, forces;  // m, N
  std::vector<double> history_values;   // Ft, kt, α_break per pair
  std::vector<int> states;              // BondState and just_broke per pair
  std::vector<std::int64_t> break_pairs;
};

BondedSnapshot shear_bonded(int threads) {
  const Material material;
  Packing packing = test::random_packing(test::psd_radii(400), 0.45, 43, false);
  const double dt = 0.1 * material.rayleigh_time(min_radius(packing));
  Simulation<HertzMindlin> hertz(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0159)},
                                 SimulationConfig{dt, 0.1 * min_radius(packing), threads, true});
  hertz.set_true_strain_rates({0.04, 0.04, 0.04});
  hertz.run(200);
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(material, 0.3, 0.0159, 20.0)};
  Simulation<BondedHertzMindlin> sim(hertz, law, [&](const HertzMindlin::History& h, double overlap, double r) {
    bool bonded = false;
    return BondedHertzMindlin::from_hertz(h, law, overlap, r, bonded);
  });
  sim.set_true_strain_rates({0.06, 0.01, 0.01});
  BondedSnapshot out;
  for (int chunk = 0; chunk < 6; ++chunk) {
    sim.run(50);
    for (const BondBreak& e : sim.take_breaks())
      out.break_pairs.insert(out.break_pairs.end(), {e.particle_i, e.particle_j});
  }
  for (std::size_t i = 0; i < sim.size(); ++i) {
    out.positions.push_back(sim.position(i));
    out.forces.push_back(sim.force(i));
  }
  for (const auto& h : sim.histories()) {
    out.history_values.insert(
        out.history_values.end(),
        {h.tangential_force.x, h.tangential_force.y, h.tangential_force.z, h.tangential_stiffness, h.break_overlap});
    out.states.insert(out.states.end(), {static_cast<int>(h.state), h.just_broke ? 1 : 0});
  }
  return out;
}

TEST(Determinism, BondedSceneSameBitsOnOneTwoFourThreads) {
  const tbb::global_control allow_four(tbb::global_control::max_allowed_parallelism, 4);
  const BondedSnapshot one = shear_bonded(1);
  EXPECT_GT(one.break_pairs.size(), 20u) << "the comparison must cover breaks";
  int intact = 0;
  for (std::size_t k = 0; k < one.states.size(); k += 2) intact += one.states[k] == static_cast<int>(BondState::bonded);
  EXPECT_GT(intact, 20) << "and intact bonds (" << one.break_pairs.size() / 2 << " broke)";
  for (int threads : {1, 2, 4}) {
    const BondedSnapshot other = shear_bonded(threads);
    EXPECT_TRUE(same_bits(one.positions, other.positions)) << threads << " threads: positions";
    EXPECT_TRUE(same_bits(one.forces, other.forces)) << threads << " threads: forces";
    EXPECT_TRUE(same_bits(one.history_values, other.history_values)) << threads << " threads: histories";
    EXPECT_EQ(one.states, other.states) << threads << " threads: bond states";
    EXPECT_EQ(one.break_pairs, other.break_pairs) << threads << " threads: breaks";
  }
}

}  // namespace
}  // namespace triax
