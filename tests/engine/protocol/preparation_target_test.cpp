// Preparing to a target void ratio and bond count (docs/preparation.md): the trim's rule against
// its closed form; the gas's velocities; small preparations that reach their targets on two
// seeds, reproduced by the knob values they record, with the same bits on 1 and 2 threads; an
// unreachable target (void ratio or bond count) fails with a message that says what was reached.
#include "engine/protocol/preparation_target.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>

#include <fmt/format.h>

#include "engine/protocol/generation.h"
#include "engine/protocol/triaxial_run.h"

namespace triax {
namespace {

TEST(FrictionTrim, EachStepCutsTenTimesTheExcessBetweenTwoTenthsOfAPercentAndFivePercent) {
  EXPECT_DOUBLE_EQ(next_trim_friction(0.2, 0.7100, 0.7000), 0.2 * (1.0 - 0.05));  // 10·0.01 = 10%: capped at 5%
  EXPECT_DOUBLE_EQ(next_trim_friction(0.2, 0.7020, 0.7000), 0.2 * (1.0 - 10.0 * (0.7020 - 0.7000)));  // 2%
  EXPECT_DOUBLE_EQ(next_trim_friction(0.2, 0.70001, 0.7000), 0.2 * (1.0 - 0.002));  // 0.01%: at least 0.2%
}

// The check's tolerances are the paper-sized sample's at 5206 spheres and above, and widen as
// 1/√N below: a quarter of the spheres doubles them.
TEST(PreparationCheck, TolerancesWidenAsOneOverRootNBelowThePapersSphereCount) {
  CaseDescription d;
  for (const std::int64_t spheres : {5206, 20000}) {
    d.fidelity.particle_count = spheres;
    EXPECT_DOUBLE_EQ(void_ratio_tolerance(d), 0.005) << spheres;
    EXPECT_DOUBLE_EQ(bond_tolerance(d), 0.03) << spheres;
  }
  d.fidelity.particle_count = 5206 / 2;  // 2603 = 5206 / 2
  EXPECT_NEAR(void_ratio_tolerance(d), 0.005 * std::sqrt(2.0), 1e-15);
  d.fidelity.particle_count = 1301;  // 5206 / 4 = 1301.5
  EXPECT_NEAR(bond_tolerance(d), 0.03 * std::sqrt(5206.0 / 1301.0), 1e-15);
  EXPECT_NEAR(bond_tolerance(d), 0.06, 1e-4);
}

TEST(GasVelocities, ZeroMomentumTheGivenSpreadAndPositionsOfTheGasAtRest) {
  CaseDescription d;
  d.fidelity.particle_count = 2000;
  d.seed = 5;
  const Packing at_rest = generate_gas(d);
  d.gas_velocity = 1e-6;
  const Packing agitated = generate_gas(d);
  ASSERT_EQ(agitated.velocities.size(), agitated.size());
  EXPECT_EQ(at_rest.velocities.size(), 0u);
  EXPECT_EQ(std::memcmp(at_rest.positions.data(), agitated.positions.data(), sizeof(Vec3) * at_rest.size()), 0);
  Vec3 momentum{};
  double mass = 0.0, square = 0.0, scale = 0.0;
  for (std::size_t i = 0; i < agitated.size(); ++i) {
    const double m = std::pow(agitated.radii[i], 3);
    momentum += agitated.velocities[i] * m;
    mass += m;
    scale += m * 1e-6;
    square += norm2(agitated.velocities[i]);
  }
  EXPECT_LT(norm(momentum), 1e-12 * scale);
  // Three components of standard deviation σ: <|v|²> = 3σ², within 5% for 2000 spheres.
  EXPECT_NEAR(square / static_cast<double>(agitated.size()), 3e-12, 0.05 * 3e-12);
}

/// A small preparation: 300 loose spheres, short stages.
CaseDescription small_preparation(std::uint64_t seed) {
  CaseDescription d;
  d.name = "small";
  d.density = DensityClass::loose;
  d.generation_friction = 0.3;
  d.bond_strength = 20.0;
  d.confining_pressure = 100e3;
  d.seed = seed;
  d.fidelity.preset = "test";
  d.fidelity.particle_count = 300;
  d.fidelity.time_step_factor = 0.3;
  d.fidelity.first_compression_min_steps = 1000;
  d.fidelity.first_compression_max_steps = 40000;
  d.fidelity.equilibration_steps = 1000;
  return d;
}

struct Prepared {
  PreparationResult result;
  std::vector<SeriesRow> rows;
};

Prepared prepare(const CaseDescription& d, int threads = 1) {
  RunOptions options;
  options.threads = threads;
  options.stop_after_preparation = true;
  Prepared out;
  out.result = run_triaxial_test(d, options, &out.rows).preparation;
  return out;
}

constexpr double kAim = 0.70;  // e*, below the untrimmed loose samples of 300 spheres at μ = 0.3

TEST(TargetedPreparation, ReachesTheVoidRatioOnTwoSeedsAndTheRecordedKnobsReproduceIt) {
  for (const std::uint64_t seed : {11u, 12u}) {
    CaseDescription untrimmed = small_preparation(seed);
    const Prepared plain = prepare(untrimmed);
    ASSERT_GT(plain.result.void_ratio, kAim + 0.02) << "the test needs a sample looser than its aim";
    EXPECT_EQ(plain.result.trim_steps, 0);

    CaseDescription d = untrimmed;
    d.target_void_ratio = kAim;
    d.target_void_ratio_offset = 0.0;
    const Prepared trimmed = prepare(d);
    EXPECT_LE(std::abs(trimmed.result.void_ratio - kAim), kVoidRatioTolerance) << "seed " << seed;
    EXPECT_GT(trimmed.result.trim_steps, 0);
    EXPECT_LT(trimmed.result.trim_friction, d.generation_friction);
    EXPECT_EQ(trimmed.result.generation_friction, d.generation_friction);
    EXPECT_EQ(trimmed.result.steps, trimmed.rows.back().step);

    // The knob values it records, given explicitly (and the same aim), make the same sample; a bond
    // target it meets changes nothing; one it misses fails, saying what was reached.
    CaseDescription explicit_knobs = d;
    explicit_knobs.generation_friction = trimmed.result.generation_friction;
    explicit_knobs.gas_velocity = trimmed.result.gas_velocity;
    explicit_knobs.target_bonds = trimmed.result.contacts;
    const Prepared replay = prepare(explicit_knobs);
    EXPECT_EQ(replay.result.void_ratio, trimmed.result.void_ratio);
    EXPECT_EQ(replay.result.contacts, trimmed.result.contacts);
    EXPECT_EQ(replay.result.trim_friction, trimmed.result.trim_friction);
    EXPECT_EQ(replay.result.trim_steps, trimmed.result.trim_steps);
    CaseDescription off = d;
    off.target_bonds = 2 * trimmed.result.contacts;
    try {
      prepare(off);
      ADD_FAILURE() << "a bond count of twice the sample's was accepted";
    } catch (const StageFailure& failure) {
      EXPECT_NE(std::string(failure.what()).find(fmt::format("{} touching pairs", trimmed.result.contacts)),
                std::string::npos)
          << failure.what();
    }
  }
}

TEST(TargetedPreparation, TheSameBitsOnOneAndTwoThreads) {
  CaseDescription d = small_preparation(11);
  d.target_void_ratio = kAim;
  d.target_void_ratio_offset = 0.0;
  d.gas_velocity = 1e-6;
  const Prepared one = prepare(d, 1);
  const Prepared two = prepare(d, 2);
  ASSERT_EQ(one.rows.size(), two.rows.size());
  for (std::size_t k = 0; k < one.rows.size(); ++k)
    EXPECT_EQ(std::memcmp(&one.rows[k], &two.rows[k], sizeof(SeriesRow)), 0) << "row " << k;
  EXPECT_EQ(one.result.void_ratio, two.result.void_ratio);
  EXPECT_EQ(one.result.contacts, two.result.contacts);
  EXPECT_EQ(one.result.trim_friction, two.result.trim_friction);
  EXPECT_EQ(one.result.steps, two.result.steps);
}

TEST(TargetedPreparation, AnUnreachableVoidRatioFailsSayingWhatWasReached) {
  CaseDescription d = small_preparation(11);
  d.target_void_ratio = 0.3;  // far below any random packing of spheres
  try {
    prepare(d);
    FAIL() << "e = 0.3 was reached";
  } catch (const StageFailure& failure) {
    const std::string message = failure.what();
    EXPECT_NE(message.find("target void ratio 0.3000"), std::string::npos) << message;
    EXPECT_NE(message.find("out of reach"), std::string::npos) << message;
    EXPECT_NE(message.find("e reached only"), std::string::npos) << message;
  }
}

TEST(TargetedPreparation, AnAimLooserThanTheUntrimmedSampleFailsNamingTheKnobs) {
  CaseDescription d = small_preparation(11);
  d.target_void_ratio = 2.5;
  try {
    prepare(d);
    FAIL() << "e = 2.5 was reached";
  } catch (const StageFailure& failure) {
    const std::string message = failure.what();
    EXPECT_NE(message.find("denser than the aim"), std::string::npos) << message;
    EXPECT_NE(message.find("protocol.generation_friction"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace triax
