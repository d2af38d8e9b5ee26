#include "engine/contact/hertz_mindlin.h"

#include <gtest/gtest.h>
#include <cmath>

namespace triax {
namespace {

TEST(HertzMindlin, NormalForceMatchesHertz) {
  const Material m;
  const HertzMindlin law{HertzMindlin::Params::from(m, 0.3, 0.0)};
  const double r1 = 1e-4, r2 = 7.5e-5;
  const double rstar = 1.0 / (1.0 / r1 + 1.0 / r2);
  const double estar = 1.0 / (2.0 * (1.0 - 0.09) / 70e9);
  for (double overlap : {1e-12, 1e-10, 1e-8, 1e-6}) {
    const double expected = 4.0 / 3.0 * estar * std::sqrt(rstar) * std::pow(overlap, 1.5);
    EXPECT_NEAR(law.normal_force(overlap, effective_radius(r1, r2)) / expected, 1.0, 1e-12);
  }
}

}  // namespace
}  // namespace triax
