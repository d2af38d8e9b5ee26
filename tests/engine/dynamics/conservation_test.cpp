// Physical invariants of a periodic packing without cell deformation: momentum (always, damping
// and friction on) and energy (damping and friction off), the energy evaluated here from the
// positions with Hertz's potential (docs/model.md eq. hertz-force integrated).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kEpsilon = 2.220446049250313e-16;

/// Rayleigh time of a sphere of radius `radius` (m) for the reference material, docs/model.md#time-step, s
double rayleigh_time(double radius) {
  const double shear_modulus = 70e9 / (2.0 * 1.3);
  return std::numbers::pi * radius * std::sqrt(2.605e15 / shear_modulus) / (0.1631 * 0.3 + 0.8766);
}

/// A gas of ~200 spheres of the reference PSD at solid fraction 0.45, random velocities, no
/// initial overlap (so no stored energy at the start).
Packing colliding_gas(std::uint64_t seed) {
  Packing packing = test::random_packing(test::psd_radii(200), 0.45, seed, false);
  test::add_random_velocities(packing, 2.605e15, 3e-5, seed + 1);
  return packing;
}

Vec3 momentum(const Simulation<HertzMindlin>& sim) {
  Vec3 sum;
  for (std::size_t i = 0; i < sim.size(); ++i) sum += sim.velocity(i) * sim.mass(i);
  return sum;
}

double momentum_scale(const Simulation<HertzMindlin>& sim) {
  double sum = 0.0;
  for (std::size_t i = 0; i < sim.size(); ++i) sum += sim.mass(i) * norm(sim.velocity(i));
  return sum;
}

TEST(Conservation, MomentumStaysZeroWithDampingAndFriction) {
  const Material material;
  const Packing packing = colliding_gas(21);
  const double dt = 0.1 * rayleigh_time(min_radius(packing));
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0159)},
                               SimulationConfig{dt, 0.1 * min_radius(packing), 2, true});
  double scale = momentum_scale(sim);
  const double initial_kinetic = [&] {
    double e = 0.0;
    for (std::size_t i = 0; i < sim.size(); ++i) e += 0.5 * sim.mass(i) * norm2(sim.velocity(i));
    return e;
  }();
  std::int64_t most_contacts = 0;
  const int steps = 600;
  for (int s = 1; s <= steps; ++s) {
    sim.step();
    std::int64_t contacts = 0;
    for (const auto& h : sim.histories()) contacts += h.tangential_stiffness > 0.0;
    most_contacts = std::max(most_contacts, contacts);
    scale = std::max(scale, momentum_scale(sim));
    // Rounding bound: each step rounds every m_i v_i by a few ulps (see pair_collision_test).
    const double tolerance = 4.0 * kEpsilon * (s + 1) * scale;
    const Vec3 p = momentum(sim);
    ASSERT_LE(norm(p), tolerance) << "step " << s;
  }
  EXPECT_LE(norm(momentum(sim)), 1e-12 * scale);
  EXPECT_GT(most_contacts, 10);  // there were collisions, with friction at work
  double final_kinetic = 0.0;
  for (std::size_t i = 0; i < sim.size(); ++i) final_kinetic += 0.5 * sim.mass(i) * norm2(sim.velocity(i));
  EXPECT_LT(final_kinetic, 0.999 * initial_kinetic);  // and damping dissipated
}

/// Kinetic + elastic energy, J. Leapfrog velocities are half a step behind the positions: bring
/// them to the positions' time with the Hertz forces computed here, v_n = v_{n−½} + F(x_n) Δt/(2m).
double total_energy(const Simulation<HertzMindlin>& sim, double dt, int* contacts) {
  const std::size_t n = sim.size();
  std::vector<Vec3> positions(n), forces(n);
  std::vector<double> radii(n);
  for (std::size_t i = 0; i < n; ++i) {
    positions[i] = sim.position(i);
    radii[i] = sim.radius(i);
  }
  const double estar = test::effective_modulus_of(70e9, 0.3);
  double potential = 0.0;
  *contacts = 0;
  for (const test::BrutePair& p : test::brute_force_pairs(positions, radii, sim.cell().edges(), 0.0)) {
    const double rstar = radii[p.i] * radii[p.j] / (radii[p.i] + radii[p.j]);
    potential += test::hertz_energy(estar, rstar, p.overlap);
    const Vec3 on_j = p.branch * (test::hertz_force(estar, rstar, p.overlap) / norm(p.branch));
    forces[p.j] += on_j;
    forces[p.i] -= on_j;
    ++*contacts;
  }
  double kinetic = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 v = sim.velocity(i) + forces[i] * (0.5 * dt / sim.mass(i));
    kinetic += 0.5 * sim.mass(i) * norm2(v);
  }
  return kinetic + potential;
}

/// Largest |E(t)/E(0) − 1| over a fixed physical time, for Δt = factor × Rayleigh time.
double energy_drift(double factor, int* most_contacts) {
  const Material material;
  const Packing packing = colliding_gas(31);
  const double dt = factor * rayleigh_time(min_radius(packing));
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.0, 0.0)},
                               SimulationConfig{dt, 0.1 * min_radius(packing), 2, true});
  int contacts = 0;
  const double initial = total_energy(sim, dt, &contacts);
  EXPECT_EQ(contacts, 0);
  const int steps = static_cast<int>(std::lround(60.0 / factor));  // the same 60 Rayleigh times
  const int every = steps / 60;
  double worst = 0.0;
  *most_contacts = 0;
  for (int s = 0; s < steps; s += every) {
    sim.run(every);
    worst = std::max(worst, std::abs(total_energy(sim, dt, &contacts) / initial - 1.0));
    *most_contacts = std::max(*most_contacts, contacts);
  }
  return worst;
}

// Leapfrog is symplectic: its energy error stays bounded and is second order in Δt,
// |E/E0 − 1| ≲ K (Δt/Δt_R)² over the run. For this gas K ≈ 0.011 (measured: 1.1e-4 at
// Δt = 0.1 Δt_R, 2.5e-5 at 0.05 Δt_R); the bound takes K = 0.05. Halving Δt must cut the error
// by about 4.
TEST(Conservation, EnergyConservedWithoutDampingOrFriction) {
  int contacts_coarse = 0, contacts_fine = 0;
  const double coarse = energy_drift(0.1, &contacts_coarse);
  const double fine = energy_drift(0.05, &contacts_fine);
  EXPECT_GT(contacts_coarse, 10);  // the energy was exchanged through contacts
  EXPECT_GT(contacts_fine, 10);
  const double k = 0.05;
  EXPECT_LT(coarse, k * 0.1 * 0.1);
  EXPECT_LT(fine, k * 0.05 * 0.05);
  EXPECT_GT(coarse / fine, 2.5);
}

}  // namespace
}  // namespace triax
