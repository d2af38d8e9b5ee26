// The engine's blow-up watch (docs/stability.md): a step that leaves a sane state throws
// NumericalBlowUp naming the step, the quantity, the particles, the value and the bound — a
// non-finite state, an overlap α/(Ri+Rj) beyond BlowUpBounds::overlap_ratio, a particle moving
// more than BlowUpBounds::step_displacement_ratio of the smallest radius in one step. A scene
// is refused non-finite input at construction.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kRadius = 1e-4;    // m
constexpr double kTimeStep = 1e-2;  // s (Δt_R of these spheres ≈ 0.106 s)

/// Two spheres on the x axis of a large cell, centres `distance` apart (m), with velocities.
Packing pair(double distance, const Vec3& velocity0 = {}, const Vec3& velocity1 = {}) {
  Packing packing;
  packing.cell_edges = {2e-3, 2e-3, 2e-3};
  packing.radii = {kRadius, kRadius};
  packing.positions = {{0.8e-3, 1e-3, 1e-3}, {0.8e-3 + distance, 1e-3, 1e-3}};
  packing.velocities = {velocity0, velocity1};
  return packing;
}

Simulation<HertzMindlin> scene(const Packing& packing) {
  const Material material;
  return Simulation<HertzMindlin>(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0159)},
                                  SimulationConfig{kTimeStep, 0.1 * kRadius, 1, false});
}

/// The NumericalBlowUp message of the next step, or "" when it does not throw.
std::string blow_up_of_next_step(Simulation<HertzMindlin>& sim) {
  try {
    sim.step();
  } catch (const NumericalBlowUp& e) {
    return e.what();
  }
  return "";
}

void expect_contains(const std::string& message, const std::string& part) {
  EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
}

TEST(BlowUpDetection, OverlapBeyondTheBoundEndsTheStepWithADiagnostic) {
  // α/(Ri+Rj) = 0.15: the spheres overlap by 30% of a radius.
  auto sim = scene(pair(2.0 * kRadius * (1.0 - 0.15)));
  const std::string message = blow_up_of_next_step(sim);
  ASSERT_FALSE(message.empty());
  expect_contains(message, "numerical blow-up at step 1");
  expect_contains(message, "α/(Ri+Rj) = 0.15");
  EXPECT_TRUE(message.find("particles 0 and 1") != std::string::npos ||
              message.find("particles 1 and 0") != std::string::npos)
      << message;
  expect_contains(message, "bound 0.1");
  EXPECT_EQ(sim.step_count(), 0);
}

TEST(BlowUpDetection, OverlapJustInsideTheBoundSteps) {
  auto sim = scene(pair(2.0 * kRadius * (1.0 - 0.09)));
  EXPECT_EQ(blow_up_of_next_step(sim), "");
  EXPECT_EQ(sim.step_count(), 1);
}

TEST(BlowUpDetection, StepLongerThanTheBoundEndsTheStepWithADiagnostic) {
  // A free sphere moving 0.2 R per step; the other at rest, far away.
  const double speed = 0.2 * kRadius / kTimeStep;  // m/s
  auto sim = scene(pair(6.0 * kRadius, {0.0, speed, 0.0}));
  const std::string message = blow_up_of_next_step(sim);
  ASSERT_FALSE(message.empty());
  expect_contains(message, "numerical blow-up at step 1");
  expect_contains(message, "particle 0 moved 0.2 of its radius in one step");
  expect_contains(message, "bound 0.1");
  // Just inside the bound, the same sphere moves on.
  auto slower = scene(pair(6.0 * kRadius, {0.0, 0.09 * kRadius / kTimeStep, 0.0}));
  EXPECT_EQ(blow_up_of_next_step(slower), "");
}

TEST(BlowUpDetection, NonFiniteInputIsRefused) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  try {
    scene(pair(6.0 * kRadius, {}, {nan, 0.0, 0.0}));
    ADD_FAILURE() << "a NaN velocity was accepted";
  } catch (const std::invalid_argument& e) {
    expect_contains(e.what(), "particle 1 has a non-finite position or velocity");
  }
  auto state = scene(pair(6.0 * kRadius)).state();
  state.scaled_position[1].x = nan;
  const Material material;
  EXPECT_THROW(Simulation<HertzMindlin>(state, HertzMindlin{HertzMindlin::Params::from(material, 0.3, 0.0159)},
                                        SimulationConfig{kTimeStep, 0.1 * kRadius, 1, false}),
               std::invalid_argument);
}

TEST(BlowUpDetection, NonFiniteForceIsCaughtAtTheNextForceEvaluation) {
  // Two spheres at one point have no contact normal: the force is NaN, then the velocities and
  // positions. Even with the bounds off, the next step's overlap check reports it.
  auto sim = scene(pair(0.0));
  sim.set_blow_up_bounds(BlowUpBounds::off());
  sim.step();
  const std::string message = blow_up_of_next_step(sim);
  ASSERT_FALSE(message.empty());
  expect_contains(message, "numerical blow-up at step 2");
  expect_contains(message, "the overlap of particles");
  expect_contains(message, "no longer finite");
  // With the bounds on, the first step already refuses the overlap α/(Ri+Rj) = 1.
  auto bounded = scene(pair(0.0));
  expect_contains(blow_up_of_next_step(bounded), "α/(Ri+Rj) = 1 ");
}

TEST(BlowUpDetection, BoundsAreTheScenesChoice) {
  auto sim = scene(pair(2.0 * kRadius * (1.0 - 0.15)));
  BlowUpBounds looser;
  looser.overlap_ratio = 0.2;
  sim.set_blow_up_bounds(looser);
  EXPECT_EQ(sim.blow_up_bounds().overlap_ratio, 0.2);
  EXPECT_EQ(blow_up_of_next_step(sim), "");
  auto unbounded = scene(pair(2.0 * kRadius * (1.0 - 0.5)));
  unbounded.set_blow_up_bounds(BlowUpBounds::off());
  EXPECT_EQ(blow_up_of_next_step(unbounded), "");
}

}  // namespace
}  // namespace triax
