// The servo of the cell (docs/servo.md) against closed forms: a linear plant, a simple cubic
// Hertz lattice under mixed stress/strain-rate control, and a small random packing.
#include "engine/protocol/servo.h"

#include <gtest/gtest.h>

#include <cmath>

#include "engine/contact/hertz_mindlin.h"
#include "engine/observables/observables.h"
#include "engine/protocol/generation.h"
#include "engine/protocol/stage_loop.h"

namespace triax {
namespace {

TEST(CellServo, ProportionalLawOnALinearPlantDecaysGeometrically) {
  // σ = M ε with the stiffness the servo is told: each step removes the fraction `gain` of the
  // error, so e_n = e_0 (1 − gain)^n exactly (no overshoot, no oscillation).
  const double stiffness = 2e8, target = 1e5, dt = 0.01, gain = 0.05;
  ServoSettings settings;
  settings.gain = gain;
  settings.max_strain_rate = 1e3;
  CellServo servo({AxisControl::stress(target), AxisControl::stress(target), AxisControl::strain_rate(0.0)}, settings);
  Vec3 strain{};
  const double e0 = target;
  for (int n = 1; n <= 200; ++n) {
    const Vec3 stress{stiffness * strain.x, stiffness * strain.y, 0.0};
    const Vec3 rates = servo.update(stress, {stiffness, stiffness, stiffness}, dt);
    strain.x += rates.x * dt;
    strain.y += rates.y * dt;
    const double expected_error = e0 * std::pow(1.0 - gain, n);
    EXPECT_NEAR(target - stiffness * strain.x, expected_error, 1e-9 * target) << "step " << n;
    EXPECT_GE(target - stiffness * strain.x, 0.0);  // approaches from one side
    EXPECT_EQ(rates.z, 0.0);
  }
}

TEST(CellServo, RateIsCappedAndAxesWithoutContactsMoveAtTheCap) {
  ServoSettings settings;
  settings.max_strain_rate = 1e-4;
  CellServo servo({AxisControl::stress(1e5), AxisControl::stress(1e5), AxisControl::stress(0.0)}, settings);
  const Vec3 rates = servo.update({0.0, 1e9, 0.0}, {0.0, 1e6, 1e6}, 0.01);
  EXPECT_EQ(rates.x, 1e-4);   // no stiffness yet (a gas): compress at the cap
  EXPECT_EQ(rates.y, -1e-4);  // far above target: extend, capped
  EXPECT_EQ(rates.z, 0.0);    // at target
  EXPECT_NEAR(strain_rate_for_inertial_number(1e-3, 1e5, 2.605e15, 2e-4), 1e-3 * std::sqrt(1e5 / 2.605e15) / 2e-4,
              1e-20);
}

TEST(CellServo, MixedControlOfACubicLatticeFollowsTheClosedForm) {
  // A simple cubic lattice of equal spheres, frictionless: each axis carries its own contacts,
  // σkk = Fn(αk)/(Li Lj / n²) with αk = 2R − Lk/n. z is strain-rate controlled, x and y are
  // held at σc by the servo: σz must follow the closed form at the current edges and σx, σy
  // must stay at σc.
  const Material material;
  const int per_side = 4;
  const double radius = 1e-4, spacing = 2.0 * radius * (1.0 - 3e-4);
  Packing packing;
  packing.cell_edges = {spacing * per_side, spacing * per_side, spacing * per_side};
  for (int x = 0; x < per_side; ++x)
    for (int y = 0; y < per_side; ++y)
      for (int z = 0; z < per_side; ++z) {
        packing.positions.push_back({(x + 0.5) * spacing, (y + 0.5) * spacing, (z + 0.5) * spacing});
        packing.radii.push_back(radius);
      }
  SimulationConfig config;
  config.time_step = 0.05 * material.rayleigh_time(radius);
  config.skin = 0.05 * radius;
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.0, 0.3)}, config);
  const auto closed_form = [&](double edge_k, double edge_i, double edge_j) {
    const double overlap = 2.0 * radius - edge_k / per_side;
    const double rstar = radius / 2.0, estar = material.effective_modulus();
    const double force = overlap > 0 ? 4.0 / 3.0 * estar * std::sqrt(rstar) * std::pow(overlap, 1.5) : 0.0;
    return force / (edge_i * edge_j / (per_side * per_side));
  };
  const Vec3 e0 = sim.cell().edges();
  const double sigma_c = closed_form(e0.x, e0.y, e0.z);  // hold the lateral stress where it starts
  ServoSettings settings;
  settings.max_strain_rate = 1e-2;
  settings.integral_time = 200 * config.time_step;
  const double axial_rate = 2e-4;
  CellServo servo({AxisControl::stress(sigma_c), AxisControl::stress(sigma_c), AxisControl::strain_rate(axial_rate)},
                  settings);
  sim.set_true_strain_rates({0.0, 0.0, axial_rate});
  double worst_lateral = 0.0;
  for (int step = 1; step <= 20000; ++step) {
    sim.step();
    sim.set_true_strain_rates(servo.update(sim.contact_stress(), sim.affine_stiffness(), config.time_step));
    if (step % 1000 == 0) {
      const Observables o = observe(sim, material);
      const Vec3& l = sim.cell().edges();
      EXPECT_NEAR(o.stress(2, 2), closed_form(l.z, l.x, l.y), 1e-9 * o.stress(2, 2)) << "step " << step;
      if (step > 4000) worst_lateral = std::max(worst_lateral, std::abs(o.stress(0, 0) - sigma_c) / sigma_c);
    }
  }
  const double axial_strain = -std::log(sim.cell().edges().z / e0.z);
  // 20000 roundings of L ← L exp(−ε̇Δt): a few 1e-12 of accumulated error at most.
  EXPECT_NEAR(axial_strain, axial_rate * 20000 * config.time_step, 20000 * 4 * 1.1e-16);
  EXPECT_LT(worst_lateral, 0.01) << "lateral stress drifted from σc";
}

TEST(CellServo, RandomPackingReachesAndHoldsATargetPressure) {
  CaseDescription d;
  d.fidelity.particle_count = 200;
  d.fidelity.time_step_factor = 0.3;
  d.seed = 5;
  const Packing gas = generate_gas(d);
  SimulationConfig config;
  config.time_step = d.time_step();
  config.skin = 0.05 * d.psd.min_diameter();
  Simulation<HertzMindlin> sim(gas, d.material,
                               HertzMindlin{HertzMindlin::Params::from(d.material, 0.3, d.damping_beta())}, config);
  const double target = 20e3;
  ServoSettings settings;
  settings.max_strain_rate = strain_rate_for_inertial_number(1e-2, target, d.material.density, d.psd.mean_diameter());
  settings.integral_time = 200 * config.time_step;
  CellServo servo({AxisControl::stress(target), AxisControl::stress(target), AxisControl::stress(target)}, settings);
  StopRule rule;
  rule.target_pressure = target;
  rule.window_steps = 1000;
  rule.max_steps = 60000;
  StageHooks hooks;
  std::vector<std::string> warnings;
  hooks.warning = [&](const std::string& w) { warnings.push_back(w); };
  StageCursor cursor;
  run_stage(sim, servo, d.material, StageId::first_compression, rule, {}, hooks, cursor);
  const Observables o = observe(sim, d.material);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(o.stress(k, k), target, 0.01 * target);
  // Held: 2000 more steps stay within the tolerance.
  for (int n = 0; n < 20; ++n) {
    for (int s = 0; s < 100; ++s) {
      sim.step();
      sim.set_true_strain_rates(servo.update(sim.contact_stress(), sim.affine_stiffness(), config.time_step));
    }
    EXPECT_NEAR(observe(sim, d.material).mean_stress, target, 0.02 * target);
  }
}

}  // namespace
}  // namespace triax
