// Scenes whose spheres rotate (Rotation::free, docs/model.md#rotation) against closed forms and
// invariants: a sphere driven between a fixed sphere and a moving one ends rolling without slip
// (v = ω r, kinetic energy split 5:2); a frictional cluster without damping keeps its angular
// momentum, orbital plus spin; without friction the free policy follows the locked one; the same
// bits on 1 and 2 threads and through a saved state, whose checkpoint keeps the spins.
#include <gtest/gtest.h>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/io/checkpoint_state.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kEpsilon = 2.220446049250313e-16;
constexpr double kDensity = 2.605e15;  ///< the reference material's scaled density, kg/m³

/// Rayleigh time of a sphere of radius `radius` (m) for the reference material, docs/model.md#time-step, s
double rayleigh_time(double radius) {
  const double shear_modulus = 70e9 / (2.0 * 1.3);
  return std::numbers::pi * radius * std::sqrt(kDensity / shear_modulus) / (0.1631 * 0.3 + 0.8766);
}

/// The index (in the scene's order) of particle `original` of the packing.
template <class Sim>
std::size_t index_of(const Sim& sim, std::uint32_t original) {
  for (std::size_t k = 0; k < sim.size(); ++k)
    if (sim.original_index(k) == original) return k;
  throw std::runtime_error("no such particle");
}

// ---- rolling without slip ---------------------------------------------------------------------

/// A small sphere B (radius r) pressed between a fixed heavy sphere A below and a heavy sphere C
/// above that moves at 2V along x. Once the contacts stick, B rolls on A without slip: its
/// centre moves at V = ω a and it turns at ω = V/a, a the distance from its centre to the contact
/// point. Its kinetic energy is then split m V²/2 : I ω²/2 = 5 : 2 (a = r) for a solid sphere.
TEST(Rotation, ASphereDrivenOverAFixedOneEndsRollingWithoutSlip) {
  const Material material;
  const double small = 1e-4, large = 1e-3;  // m
  const double overlap = 1e-8;              // α at both contacts, m: α/r = 1e-4
  const double speed = 1e-8;                // V, m/s
  const double edge = 6e-3;
  const double centre = 0.5 * edge, gap = small + large - overlap;
  Packing packing;
  packing.cell_edges = {edge, edge, edge};
  packing.positions = {{centre, centre, centre - gap}, {centre, centre, centre}, {centre, centre, centre + gap}};
  packing.radii = {large, small, large};
  packing.velocities = {{0, 0, 0}, {0, 0, 0}, {2.0 * speed, 0, 0}};
  const double dt = 0.1 * rayleigh_time(small);
  // Damping β = 0.3 lets the contacts' tangential springs settle within a few periods.
  const HertzMindlin law{HertzMindlin::Params::from(material, 0.3, 0.3)};
  const SimulationConfig config{dt, 0.05 * small, 1, true};
  auto state = Simulation<HertzMindlin, Rotation::free>(packing, material, law, config).state();
  // A and C: a billion times heavier, so that B cannot move them over the run.
  for (std::size_t k = 0; k < state.mass.size(); ++k)
    if (state.original_index[k] != 1) state.mass[k] *= 1e9;
  Simulation<HertzMindlin, Rotation::free> sim(state, law, config);
  const std::size_t b = index_of(sim, 1);
  const double arm = small - 0.5 * overlap;

  // The tangential period 2π sqrt(m/kt) of B on one contact is about 260 steps; 6000 steps are
  // 23 of them, and B moves 6e-7 m (6e-3 r) meanwhile.
  const int steps = 6000;
  sim.run(steps);
  const Vec3 v = sim.velocity(b), w = sim.angular_velocity(b);
  // Geometry over the run: B's centre turns about A's by θ = V t / (R + r) ≈ 5e-4 rad, and C
  // moves ahead of B by V t: the contact normals tilt by θ, which bends B's path and shifts the
  // two contacts' rolling conditions by O(θ). The tolerance is 2θ.
  const double theta = speed * steps * dt / (small + large);
  const double tolerance = 2.0 * theta;
  EXPECT_NEAR(v.x / speed, 1.0, tolerance);
  EXPECT_NEAR(w.y * arm / speed, 1.0, tolerance);  // v = ω a
  EXPECT_LT(std::abs(v.y) + std::abs(v.z), tolerance * speed);
  EXPECT_LT((std::abs(w.x) + std::abs(w.z)) * arm, tolerance * speed);
  // The contact point of B on A does not slip: v + ω × (−a ẑ) = 0.
  const Vec3 slip = v + cross(w, Vec3{0, 0, -arm});
  EXPECT_LT(norm(slip), tolerance * speed);
  // Kinetic energy: translation against rotation, 5 : 2 for a solid sphere rolling (a → r).
  const double translation = 0.5 * sim.mass(b) * norm2(v);
  const double rotation = 0.5 * sim.moment_of_inertia(b) * norm2(w);
  EXPECT_NEAR(sim.moment_of_inertia(b), 0.4 * test::sphere_mass_of(kDensity, small) * small * small,
              1e-12 * sim.moment_of_inertia(b));
  EXPECT_NEAR(translation / rotation, 2.5, 2.5 * (2.0 * tolerance + overlap / small));
}

/// Rolling is a state the contact does not resist: a sphere already rolling at v = ω a between
/// the two spheres keeps v and ω (no tangential force arises), while one moving at the same speed
/// without spin slips at both contacts, in opposite directions: the two frictions cancel in force
/// and add in torque, so it keeps v and is spun.
TEST(Rotation, ASphereAlreadyRollingFeelsNoTangentialForce) {
  const Material material;
  const double small = 1e-4, large = 1e-3, overlap = 1e-8, speed = 1e-8, edge = 6e-3;
  const double centre = 0.5 * edge, gap = small + large - overlap, arm = small - 0.5 * overlap;
  Packing packing;
  packing.cell_edges = {edge, edge, edge};
  packing.positions = {{centre, centre, centre - gap}, {centre, centre, centre}, {centre, centre, centre + gap}};
  packing.radii = {large, small, large};
  packing.velocities = {{0, 0, 0}, {speed, 0, 0}, {2.0 * speed, 0, 0}};
  const HertzMindlin law{HertzMindlin::Params::from(material, 0.3, 0.0)};
  const SimulationConfig config{0.1 * rayleigh_time(small), 0.05 * small, 1, true};
  for (const bool rolling : {true, false}) {
    auto state = Simulation<HertzMindlin, Rotation::free>(packing, material, law, config).state();
    for (std::size_t k = 0; k < state.mass.size(); ++k) {
      if (state.original_index[k] != 1) state.mass[k] *= 1e9;
      if (state.original_index[k] == 1 && rolling) state.angular_velocity[k] = {0, speed / arm, 0};
    }
    Simulation<HertzMindlin, Rotation::free> sim(state, law, config);
    const std::size_t b = index_of(sim, 1);
    sim.run(100);
    // Rolling: in 100 steps B's contacts tilt by 1e-8 rad; what is left is rounding.
    if (rolling) {
      EXPECT_NEAR(sim.velocity(b).x / speed, 1.0, 1e-6);
      EXPECT_NEAR(sim.angular_velocity(b).y * arm / speed, 1.0, 1e-6);
    } else {
      EXPECT_NEAR(sim.velocity(b).x / speed, 1.0, 1e-6);
      EXPECT_GT(sim.angular_velocity(b).y * arm / speed, 0.01);
    }
  }
}

// ---- angular momentum -------------------------------------------------------------------------

/// A cluster of spheres of the reference PSD in a cell large enough that no pair reaches across
/// it: random positions without overlap inside a ball, velocities towards the centre plus noise,
/// random spins.
Packing spinning_cluster(std::uint64_t seed, std::vector<Vec3>& spins) {
  std::vector<double> radii = test::psd_radii(60);
  std::sort(radii.begin(), radii.end(), [](double a, double b) { return a > b; });
  double solid = 0.0;
  for (double r : radii) solid += 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const double ball = std::cbrt(solid / 0.3 * 3.0 / (4.0 * std::numbers::pi));  // solid fraction 0.3 in the ball
  const double edge = 8.0 * ball;
  const Vec3 centre{0.5 * edge, 0.5 * edge, 0.5 * edge};
  Packing packing;
  packing.cell_edges = {edge, edge, edge};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (double r : radii) {
    for (int attempt = 0;; ++attempt) {
      const Vec3 offset{unit(rng) * ball, unit(rng) * ball, unit(rng) * ball};
      if (norm(offset) > ball - r) continue;
      const Vec3 x = centre + offset;
      bool free = true;
      for (std::size_t k = 0; k < packing.size() && free; ++k)
        free = norm(x - packing.positions[k]) > r + packing.radii[k];
      if (!free) continue;
      packing.positions.push_back(x);
      packing.radii.push_back(r);
      break;
    }
  }
  const double speed = 3e-5;  // m/s
  for (const Vec3& x : packing.positions) {
    packing.velocities.push_back((centre - x) * (speed / ball) + Vec3{unit(rng), unit(rng), unit(rng)} * speed);
    spins.push_back(Vec3{unit(rng), unit(rng), unit(rng)} * (speed / radii.back()));
  }
  return packing;
}

/// Σ m (x − c) × v + I ω about the cell's centre c, kg·m²/s; `scale` gets Σ m|x − c||v| + I|ω|.
template <class Sim>
Vec3 angular_momentum(const Sim& sim, double& scale) {
  const Vec3 c = sim.cell().edges() * 0.5;
  Vec3 sum;
  scale = 0.0;
  for (std::size_t i = 0; i < sim.size(); ++i) {
    const Vec3 arm = sim.position(i) - c;
    sum += cross(arm, sim.velocity(i)) * sim.mass(i) + sim.angular_velocity(i) * sim.moment_of_inertia(i);
    scale += sim.mass(i) * norm(arm) * norm(sim.velocity(i)) + sim.moment_of_inertia(i) * norm(sim.angular_velocity(i));
  }
  return sum;
}

// Leapfrog keeps this angular momentum exactly, not to O(Δt²): with positions xₙ and velocities
// v(n−½), Σ m xₙ₊₁ × v(n+½) = Σ m xₙ × v(n+½) (the drift is along v), and the kick changes
// Σ m xₙ × v + I ω by Δt Σ (xₙ × F + τ), which every pair cancels because both its torques act at
// one contact point (their arms add up to |l|). What is left is rounding: a few ulps of the scale
// per step.
TEST(Rotation, AFrictionalClusterWithoutDampingKeepsItsAngularMomentum) {
  const Material material;
  std::vector<Vec3> spins;
  const Packing packing = spinning_cluster(5, spins);
  const double dt = 0.1 * rayleigh_time(min_radius(packing));
  const HertzMindlin law{HertzMindlin::Params::from(material, 0.3, 0.0)};
  const SimulationConfig config{dt, 0.1 * min_radius(packing), 2, true};
  auto state = Simulation<HertzMindlin, Rotation::free>(packing, material, law, config).state();
  for (std::size_t k = 0; k < state.angular_velocity.size(); ++k)
    state.angular_velocity[k] = spins[state.original_index[k]];
  Simulation<HertzMindlin, Rotation::free> sim(state, law, config);
  double scale = 0.0;
  const Vec3 initial = angular_momentum(sim, scale);
  double largest_scale = scale, spin_change = 0.0;
  std::int64_t most_contacts = 0, sliding = 0;
  const int steps = 3000;
  for (int s = 1; s <= steps; ++s) {
    sim.step();
    std::int64_t contacts = 0;
    sim.for_each_pair([&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3& l, double overlap,
                          const HertzMindlin::History& h) {
      if (overlap <= 0.0) return;
      ++contacts;
      const double ri = sim.radius(i), rj = sim.radius(j);
      const double fn = law.normal_force(overlap, ri * rj / (ri + rj));
      sliding += norm(h.tangential_force) >= 0.999 * 0.3 * fn ? 1 : 0;
      (void)l;
    });
    most_contacts = std::max(most_contacts, contacts);
    const Vec3 now = angular_momentum(sim, scale);
    largest_scale = std::max(largest_scale, scale);
    ASSERT_LE(norm(now - initial), 16.0 * kEpsilon * (s + 1) * largest_scale) << "step " << s;
  }
  for (std::size_t i = 0; i < sim.size(); ++i)
    spin_change = std::max(
        spin_change, norm(sim.angular_velocity(i) - spins[sim.original_index(i)]) / norm(spins[sim.original_index(i)]));
  EXPECT_GE(most_contacts, 15);  // the cluster collapsed: contacts with friction at work
  EXPECT_GT(sliding, 0);         // some of them sliding at the Coulomb cap
  EXPECT_GT(spin_change, 0.1);   // and the torques changed the spins
}

// ---- the policies and the bits ----------------------------------------------------------------

/// A periodic gas of colliding spheres, rotating or not.
Packing dense_gas() {
  Packing packing = test::random_packing(test::psd_radii(200), 0.45, 41, false);
  test::add_random_velocities(packing, kDensity, 3e-5, 42);
  return packing;
}

template <Rotation R>
Simulation<HertzMindlin, R> gas_scene(double friction, int threads, double damping = 0.0159) {
  const Material material;
  const Packing packing = dense_gas();
  return Simulation<HertzMindlin, R>(
      packing, material, HertzMindlin{HertzMindlin::Params::from(material, friction, damping)},
      SimulationConfig{0.1 * rayleigh_time(min_radius(packing)), 0.1 * min_radius(packing), threads, true});
}

template <class Sim>
bool same_bits(const Sim& a, const Sim& b) {
  for (std::size_t i = 0; i < a.size(); ++i) {
    const Vec3 xa = a.scaled(i), xb = b.scaled(i), va = a.velocity(i), vb = b.velocity(i);
    const Vec3 wa = a.angular_velocity(i), wb = b.angular_velocity(i);
    if (std::memcmp(&xa, &xb, sizeof(Vec3)) || std::memcmp(&va, &vb, sizeof(Vec3)) ||
        std::memcmp(&wa, &wb, sizeof(Vec3)))
      return false;
  }
  return true;
}

// Without friction and damping no contact has a tangential force (the tangential damping acts
// whatever μ), so no torque but the rounding of n × (a force along n): the free policy must follow
// the locked one, its spins at the rounding level (|ω| r of a few ulps of the speeds) and its
// positions and velocities equal to a few ulps of their scales.
TEST(Rotation, WithoutFrictionOrDampingTheFreePolicyFollowsTheLockedOne) {
  auto locked = gas_scene<Rotation::locked>(0.0, 1, 0.0);
  auto free = gas_scene<Rotation::free>(0.0, 1, 0.0);
  std::int64_t contacts = 0;
  for (int s = 0; s < 600; ++s) {
    locked.step();
    free.step();
    for (const auto& h : locked.histories()) contacts += h.tangential_stiffness > 0.0;
  }
  EXPECT_GT(contacts, 100);  // pair-steps in contact: collisions happened
  double speed = 0.0;
  for (std::size_t i = 0; i < locked.size(); ++i) speed = std::max(speed, norm(locked.velocity(i)));
  const double edge = locked.cell().edges().x;
  for (std::size_t i = 0; i < locked.size(); ++i) {
    EXPECT_LT(norm(free.angular_velocity(i)) * free.radius(i), 1e-12 * speed) << i;
    EXPECT_LT(norm(hadamard(free.scaled(i) - locked.scaled(i), locked.cell().edges())), 1e-12 * edge) << i;
    EXPECT_LT(norm(free.velocity(i) - locked.velocity(i)), 1e-10 * speed) << i;
  }
}

TEST(Rotation, SameBitsOnOneAndTwoThreadsAndThroughASavedState) {
  auto one = gas_scene<Rotation::free>(0.3, 1);
  auto two = gas_scene<Rotation::free>(0.3, 2);
  one.run(600);
  two.run(600);
  ASSERT_TRUE(same_bits(one, two));
  double spin = 0.0;
  for (std::size_t i = 0; i < one.size(); ++i) spin = std::max(spin, norm(one.angular_velocity(i)));
  EXPECT_GT(spin, 0.0);
  // Continued from its state (what a checkpoint saves), the scene takes the same steps.
  Simulation<HertzMindlin, Rotation::free> continued(
      one.state(), one.law(), SimulationConfig{one.time_step(), 0.1 * min_radius(dense_gas()), 2, true, 0.0});
  one.run(600);
  continued.run(600);
  EXPECT_TRUE(same_bits(one, continued));
  // A locked scene keeps no angular state.
  EXPECT_TRUE(gas_scene<Rotation::locked>(0.3, 1).state().angular_velocity.empty());
}

TEST(Rotation, ACheckpointKeepsTheSpinsAndALockedOneLoadsAsAtRest) {
  auto free = gas_scene<Rotation::free>(0.3, 1);
  free.run(200);
  auto locked = gas_scene<Rotation::locked>(0.3, 1);
  locked.run(200);
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("triax-test-" + std::to_string(::getpid()) + "-spins.ckp");
  CheckpointWriter writer;
  put_state(writer, "free", free.state());
  put_state(writer, "locked", locked.state());
  writer.commit(path);
  const CheckpointReader reader(path);
  std::filesystem::remove(path);
  const auto saved = free.state();
  const auto loaded = get_state<HertzMindlin::History>(reader, "free");
  ASSERT_EQ(loaded.angular_velocity.size(), saved.angular_velocity.size());
  EXPECT_EQ(std::memcmp(loaded.angular_velocity.data(), saved.angular_velocity.data(),
                        saved.angular_velocity.size() * sizeof(Vec3)),
            0);
  // A locked scene's state (as every checkpoint before rotation existed) continues as a free scene
  // whose spheres start without spin.
  Simulation<HertzMindlin, Rotation::free> from_locked(
      get_state<HertzMindlin::History>(reader, "locked"), locked.law(),
      SimulationConfig{locked.time_step(), 0.1 * min_radius(dense_gas()), 1, true, 0.0});
  for (std::size_t i = 0; i < from_locked.size(); ++i) ASSERT_EQ(norm(from_locked.angular_velocity(i)), 0.0);
}

}  // namespace
}  // namespace triax
