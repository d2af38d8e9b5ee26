// A head-on collision of two spheres in a large periodic cell: energy and momentum without
// damping, and the coefficient of restitution with damping against an independent RK4 integration
// of the single-contact equation (docs/model.md#hertz-normal-force, #damping).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kRadius1 = 1e-4;    // m
constexpr double kRadius2 = 7.5e-5;  // m
constexpr double kSpeed1 = 1e-6;     // m/s, towards +x
constexpr double kSpeed2 = -0.5e-6;  // m/s
constexpr double kGap = 2e-8;        // initial surface gap, m

struct CollisionResult {
  double mass1, mass2;                        // kg
  double velocity1_before, velocity2_before;  // x components, m/s
  double velocity1_after, velocity2_after;    // m/s
  std::int64_t contact_steps = 0;
};

CollisionResult collide(double damping, double time_step) {
  const Material material;
  Packing packing;
  packing.cell_edges = {2e-3, 1e-3, 1e-3};  // much larger than the pair: no other image interacts
  packing.radii = {kRadius1, kRadius2};
  packing.positions = {{0.6e-3, 0.5e-3, 0.5e-3}, {0.6e-3 + kRadius1 + kRadius2 + kGap, 0.5e-3, 0.5e-3}};
  packing.velocities = {{kSpeed1, 0.0, 0.0}, {kSpeed2, 0.0, 0.0}};
  const SimulationConfig config{time_step, 0.1 * kRadius2, 1, false};
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.0, damping)},
                               config);
  CollisionResult out{sim.mass(0), sim.mass(1), sim.velocity(0).x, sim.velocity(1).x, 0.0, 0.0};
  bool touched = false;
  for (int s = 0; s < 10'000'000; ++s) {
    sim.step();
    const double gap =
        norm(test::nearest_image(sim.position(1) - sim.position(0), packing.cell_edges)) - kRadius1 - kRadius2;
    if (gap < 0.0) {
      touched = true;
      ++out.contact_steps;
    } else if (touched) {
      break;
    }
  }
  sim.run(3);  // the velocity of a leapfrog half step after the last contact force
  EXPECT_TRUE(touched);
  EXPECT_EQ(sim.velocity(0).y, 0.0);
  EXPECT_EQ(sim.velocity(1).z, 0.0);
  out.velocity1_after = sim.velocity(0).x;
  out.velocity2_after = sim.velocity(1).x;
  return out;
}

/// Restitution of m* α'' = −Fn(α) − 2β sqrt(m* kn(α)) α' (docs/model.md eqs. hertz-force, damping) by RK4 from
/// α = 0, α' = v0 until α is back to 0, with `steps` steps over the undamped Hertz contact time.
double restitution_by_rk4(double damping, double approach_speed, int steps) {
  const double estar = test::effective_modulus_of(70e9, 0.3);
  const double rstar = 1.0 / (1.0 / kRadius1 + 1.0 / kRadius2);
  const double m1 = test::sphere_mass_of(2.605e15, kRadius1), m2 = test::sphere_mass_of(2.605e15, kRadius2);
  const double mstar = m1 * m2 / (m1 + m2);
  auto acceleration = [&](double overlap, double rate) {
    if (overlap <= 0.0) return 0.0;
    return (-test::hertz_force(estar, rstar, overlap) -
            2.0 * damping * std::sqrt(mstar * test::hertz_stiffness(estar, rstar, overlap)) * rate) /
           mstar;
  };
  // Hertz: αmax = (15 m* v0² / (16 E* sqrt(R*)))^(2/5), contact time ≈ 2.94 αmax / v0.
  const double max_overlap =
      std::pow(15.0 * mstar * approach_speed * approach_speed / (16.0 * estar * std::sqrt(rstar)), 0.4);
  const double h = 2.94 * max_overlap / approach_speed / steps;
  double overlap = 0.0, rate = approach_speed;
  for (int s = 0; s < 100 * steps; ++s) {
    const double k1a = rate, k1r = acceleration(overlap, rate);
    const double k2a = rate + 0.5 * h * k1r, k2r = acceleration(overlap + 0.5 * h * k1a, k2a);
    const double k3a = rate + 0.5 * h * k2r, k3r = acceleration(overlap + 0.5 * h * k2a, k3a);
    const double k4a = rate + h * k3r, k4r = acceleration(overlap + h * k3a, k4a);
    const double next_overlap = overlap + h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a);
    const double next_rate = rate + h / 6.0 * (k1r + 2.0 * k2r + 2.0 * k3r + k4r);
    if (next_overlap <= 0.0 && s > 0) {
      const double fraction = overlap / (overlap - next_overlap);  // linear to the crossing
      return -(rate + fraction * (next_rate - rate)) / approach_speed;
    }
    overlap = next_overlap;
    rate = next_rate;
  }
  ADD_FAILURE() << "RK4 reference: the spheres never separated";
  return 0.0;
}

double kinetic_energy(double m1, double v1, double m2, double v2) { return 0.5 * (m1 * v1 * v1 + m2 * v2 * v2); }

/// Σ m v may move only by rounding: each step rounds m_i (v_i + F Δt/m_i) to a few ulps of
/// m_i |v_i|, so over `steps` steps |ΔP| ≤ 4 ε steps Σ m_i |v_i| (ε = 2^-52) bounds it rigorously;
/// any real imbalance between action and reaction is larger by many orders.
double momentum_tolerance(std::int64_t steps) { return 4.0 * 2.220446049250313e-16 * static_cast<double>(steps); }

// Without damping the collision is elastic. Leapfrog's energy error over a Hertz contact of
// N = t_contact/Δt steps is bounded by ~0.1/N² (measured: 0.02/N² at N ≈ 460, 0.09/N² at N ≈ 115);
// with N ≈ 4600 the tolerance 0.5/N² ≈ 2e-8 is well under the 1e-6 asked for. Smaller Δt does not
// help: position increments then lose bits against the coordinates (cell units, ulp ≈ 1e-19 m).
TEST(PairCollision, ElasticCollisionConservesEnergyAndMomentum) {
  const double dt = 1e-4;  // s; Rayleigh time of these spheres ≈ 0.08 s, contact time ≈ 0.46 s
  const CollisionResult r = collide(0.0, dt);
  ASSERT_GT(r.contact_steps, 4000);
  const double steps = static_cast<double>(r.contact_steps);
  const double before = kinetic_energy(r.mass1, r.velocity1_before, r.mass2, r.velocity2_before);
  const double after = kinetic_energy(r.mass1, r.velocity1_after, r.mass2, r.velocity2_after);
  EXPECT_NEAR(after / before, 1.0, 0.5 / (steps * steps));
  const double momentum_scale = r.mass1 * std::abs(r.velocity1_before) + r.mass2 * std::abs(r.velocity2_before);
  const double momentum_before = r.mass1 * r.velocity1_before + r.mass2 * r.velocity2_before;
  const double momentum_after = r.mass1 * r.velocity1_after + r.mass2 * r.velocity2_after;
  EXPECT_NEAR((momentum_after - momentum_before) / momentum_scale, 0.0, momentum_tolerance(r.contact_steps + 2));
  // Elastic head-on collision: the relative velocity reverses.
  EXPECT_NEAR((r.velocity2_after - r.velocity1_after) / (r.velocity1_before - r.velocity2_before), 1.0, 1e-7);
}

// Equal spheres with opposite velocities: the one pair force is applied with opposite signs to
// equal masses, so the velocities stay exact negatives and Σ m v is exactly zero.
TEST(PairCollision, SymmetricCollisionKeepsMomentumExactlyZero) {
  const Material material;
  Packing packing;
  packing.cell_edges = {2e-3, 1e-3, 1e-3};
  packing.radii = {kRadius1, kRadius1};
  packing.positions = {{0.6e-3, 0.5e-3, 0.5e-3}, {0.6e-3 + 2 * kRadius1 + kGap, 0.5e-3, 0.5e-3}};
  packing.velocities = {{kSpeed1, 0.0, 0.0}, {-kSpeed1, 0.0, 0.0}};
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.1)},
                               SimulationConfig{1e-3, 0.1 * kRadius1, 1, false});
  int touching_steps = 0;
  for (int s = 0; s < 2000; ++s) {
    sim.step();
    if (norm(sim.force(0)) > 0.0) ++touching_steps;
    ASSERT_EQ(sim.velocity(0).x, -sim.velocity(1).x) << "step " << s;
    // Compared as two products: a fused multiply-add in a sum would keep the rounding of one.
    const double momentum0 = sim.mass(0) * sim.velocity(0).x, momentum1 = sim.mass(1) * sim.velocity(1).x;
    ASSERT_EQ(momentum0, -momentum1) << "step " << s;
  }
  EXPECT_GT(touching_steps, 100);
  EXPECT_LT(sim.velocity(0).x, 0.0);  // bounced back
}

TEST(PairCollision, EnergyErrorShrinksWithTimeStep) {
  auto energy_error = [](double dt) {
    const CollisionResult r = collide(0.0, dt);
    const double before = kinetic_energy(r.mass1, r.velocity1_before, r.mass2, r.velocity2_before);
    return std::abs(kinetic_energy(r.mass1, r.velocity1_after, r.mass2, r.velocity2_after) / before - 1.0);
  };
  // ~115 and ~460 steps per contact: second order would give 16×; ask for 4×.
  const double coarse = energy_error(4e-3), fine = energy_error(1e-3);
  EXPECT_LT(coarse, 0.5 / (115.0 * 115.0));
  EXPECT_LT(fine, coarse / 4.0);
}

class DampedCollision : public ::testing::TestWithParam<double> {};

TEST_P(DampedCollision, RestitutionMatchesIndependentIntegration) {
  const double damping = GetParam();
  const CollisionResult r = collide(damping, 1e-4);
  const double approach = r.velocity1_before - r.velocity2_before;
  const double simulated = (r.velocity2_after - r.velocity1_after) / approach;
  const double reference = restitution_by_rk4(damping, approach, 200'000);
  // The reference itself is converged far below the tolerance.
  EXPECT_NEAR(restitution_by_rk4(damping, approach, 100'000), reference, 1e-6);
  EXPECT_LT(reference, 1.0);  // damping does dissipate (sanity of the reference)
  // The damping force uses the relative velocity of the last half step: an O(β Δt/t_contact)
  // error, ≈ 0.2 × 2e-4 = 4e-5 for the strong case (measured 1.6e-5).
  EXPECT_NEAR(simulated, reference, 1e-4);
  // Momentum is kept with damping too.
  const double momentum_scale = r.mass1 * std::abs(r.velocity1_before) + r.mass2 * std::abs(r.velocity2_before);
  EXPECT_NEAR(
      (r.mass1 * (r.velocity1_after - r.velocity1_before) + r.mass2 * (r.velocity2_after - r.velocity2_before)) /
          momentum_scale,
      0.0, momentum_tolerance(r.contact_steps + 2));
}

// β of docs/model.md#damping (0.05 / (2π · 0.5) ≈ 0.0159) and a strongly damped case.
INSTANTIATE_TEST_SUITE_P(ModelAndStrong, DampedCollision,
                         ::testing::Values(0.05 / (2.0 * std::numbers::pi * 0.5), 0.2));

}  // namespace
}  // namespace triax
