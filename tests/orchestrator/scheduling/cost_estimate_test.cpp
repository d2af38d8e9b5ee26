// The cost estimate of a study before it runs (docs/cost-estimate.md): the shear's steps equal
// εa_final / (ε̇ Δt) with Δt = c Δt_R from docs/model.md#time-step evaluated here, core time adds up over the
// nodes, cached nodes cost nothing, and the wall time is bounded below by the longest chain and by
// the core time shared over the threads.
#include "orchestrator/scheduling/cost_estimate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <set>

#include "engine/protocol/fidelity_presets.h"
#include "orchestrator/study/study_file.h"

namespace triax {
namespace {

const std::filesystem::path kStudies = std::filesystem::path(TRIAX_SOURCE_DIR) / "studies";

/// docs/model.md#time-step: Δt_R = π R sqrt(ρ/G) / (0.1631 ν + 0.8766) of the smallest sphere.
double rayleigh_time(double radius, double young, double poisson, double density) {
  const double shear_modulus = young / (2.0 * (1.0 + poisson));
  return std::numbers::pi * radius * std::sqrt(density / shear_modulus) / (0.1631 * poisson + 0.8766);
}

TEST(CostEstimate, ShearStepsAreTheStrainOverRateTimesStep) {
  const StageGraph graph = expand(read_study_file(kStudies / "paper.toml"));
  const CaseDescription& d = *graph.of_kind(NodeKind::triaxial_case).front()->description;
  // The reference PSD's smallest diameter is 0.15 mm; paper fidelity: the shear at c = 0.5,
  // ε̇ = 1e-4 1/s, εa = 0.46.
  const double dt = 0.5 * rayleigh_time(0.075e-3, 70e9, 0.3, 2.605e15);
  const double shear = 0.46 / (1e-4 * dt);
  const StepRange steps = case_steps(d);
  EXPECT_GT(steps.low, shear);
  EXPECT_LT(steps.high, shear * 1.6);  // the other stages of a case are shorter than the shear
  EXPECT_NEAR(steps.low - shear, 2.0 * 5000.0, 1e-6 * shear);
}

TEST(CostEstimate, CachedNodesCostNothingAndWallTimeHasItsLowerBounds) {
  const StageGraph graph = expand(read_study_file(kStudies / "paper.toml"));
  const EngineCost cost;
  const StudyEstimate all = estimate_study(graph, {}, 2, cost);
  ASSERT_EQ(all.nodes.size(), 42u);  // 2 preparations + 40 cases (the fit is not costed)
  double sum = 0.0, longest_preparation = 0.0;
  for (const NodeEstimate& node : all.nodes) {
    sum += node.core_seconds.typical;
    const double per_step =
        node.kind == NodeKind::preparation || node.label.ends_with("-G0") ? cost.hertz_seconds : cost.bonded_seconds;
    EXPECT_NEAR(node.core_seconds.typical, node.steps.typical * 5206 * per_step, 1e-9 * node.core_seconds.typical)
        << node.label;
    if (node.kind == NodeKind::preparation)
      longest_preparation = std::max(longest_preparation, node.core_seconds.typical);
    EXPECT_LE(node.core_seconds.low, node.core_seconds.typical);
    EXPECT_LE(node.core_seconds.typical, node.core_seconds.high);
  }
  EXPECT_NEAR(all.core_seconds.typical, sum, 1e-9 * sum);
  EXPECT_GE(all.wall_seconds.typical, all.core_seconds.typical / 2.0);
  EXPECT_GT(all.wall_seconds.typical, longest_preparation);
  const StudyEstimate one_thread = estimate_study(graph, {}, 1, cost);
  EXPECT_NEAR(one_thread.wall_seconds.typical, one_thread.core_seconds.typical, 1e-9 * sum);

  std::set<std::string> done;
  for (const StageNode& node : graph.nodes) done.insert(node.key);
  const StudyEstimate finished = estimate_study(graph, done, 2, cost);
  EXPECT_EQ(finished.cached, 42);
  EXPECT_EQ(finished.core_seconds.high, 0.0);
  EXPECT_EQ(finished.wall_seconds.high, 0.0);
}

}  // namespace
}  // namespace triax

namespace triax {
namespace {

// What the estimate says of accuracy: paper's seed scatter for paper itself, the measured band of a
// reduced preset or of a paper case with one knob at a measured value, and "not measured" for any
// other departure (two knobs, another value, another knob).
TEST(AccuracyBand, NamesTheVariantAndGivesOnlyWhatWasMeasured) {
  const Fidelity paper;
  const AccuracyBand own = accuracy_band(paper);
  EXPECT_EQ(own.label, "paper");
  EXPECT_EQ(own.kind, AccuracyBand::Kind::paper);
  EXPECT_EQ(own.band, paper_seed_scatter());

  const AccuracyBand standard = accuracy_band(fidelity_preset("standard"));
  EXPECT_EQ(standard.label, "standard");
  EXPECT_EQ(standard.kind, AccuracyBand::Kind::measured);
  EXPECT_EQ(standard.band, measured_error_band("standard"));

  Fidelity spheres = paper;
  spheres.particle_count = 2000;
  const AccuracyBand fewer = accuracy_band(spheres);
  EXPECT_EQ(fewer.label, "paper, 2000 spheres");
  ASSERT_EQ(fewer.kind, AccuracyBand::Kind::measured);
  EXPECT_GT(fewer.band->peak_q_relative, paper_seed_scatter()->peak_q_relative);  // beyond the scatter
  EXPECT_FALSE(fewer.against_c02);

  Fidelity rate = paper;
  rate.shear_strain_rate = 5e-4;
  EXPECT_EQ(accuracy_band(rate).label, "paper, strain rate 0.0005/s");
  EXPECT_EQ(accuracy_band(rate).kind, AccuracyBand::Kind::measured);
  rate.shear_strain_rate = 3e-4;
  EXPECT_EQ(accuracy_band(rate).kind, AccuracyBand::Kind::unmeasured);

  Fidelity step = paper;
  step.shear_time_step_factor = 0.3;
  const AccuracyBand c03 = accuracy_band(step);
  EXPECT_EQ(c03.label, "paper, shear c = 0.3");
  ASSERT_EQ(c03.kind, AccuracyBand::Kind::measured);
  EXPECT_TRUE(c03.against_c02);
  step.shear_time_step_factor = 0.0;  // the preparation's c = 0.2 for the shear too
  const AccuracyBand c02 = accuracy_band(step);
  EXPECT_EQ(c02.label, "paper, shear c = 0.2");
  ASSERT_EQ(c02.kind, AccuracyBand::Kind::measured);
  EXPECT_EQ(c02.band->peak_q_relative, paper_shear_step_error().peak_q_relative);

  Fidelity two = spheres;
  two.shear_strain_rate = 2e-4;
  EXPECT_EQ(accuracy_band(two).label, "paper, strain rate 0.0002/s, 2000 spheres");
  EXPECT_EQ(accuracy_band(two).kind, AccuracyBand::Kind::unmeasured);

  Fidelity other = paper;
  other.final_axial_strain = 0.2;
  EXPECT_EQ(accuracy_band(other).label, "paper, other knobs");
  EXPECT_EQ(accuracy_band(other).kind, AccuracyBand::Kind::unmeasured);
  EXPECT_EQ(accuracy_band(other).band, nullptr);
}

}  // namespace
}  // namespace triax
