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
