// The rule "the peak is passed and confirmed" (docs/early-stop.md) on synthetic q(εa) series whose
// answer is known by construction: a sharp peak stops at the row the rule's numbers name, a
// hardening curve and a noisy plateau run to the end, dips shorter than the window do not stop it.
#include "engine/protocol/peak_confirmation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

namespace triax {
namespace {

/// The rows of a shear sampled every `spacing` of axial strain from 0 to `final_strain`.
struct Series {
  std::vector<double> strain, q;
};

Series sample(const std::function<double(double)>& curve, double spacing, double final_strain) {
  Series s;
  for (int k = 0;; ++k) {
    const double strain = spacing * k;
    if (strain > final_strain + 1e-12) break;
    s.strain.push_back(strain);
    s.q.push_back(curve(strain));
  }
  return s;
}

/// Index of the row where the rule stops the shear, or nullopt when it runs to the end.
std::optional<std::size_t> stop_row(const Series& s, const PeakConfirmation& rule = kPeakConfirmation) {
  PeakWatch watch;
  for (std::size_t k = 0; k < s.q.size(); ++k)
    if (watch.add(s.strain[k], s.q[k], rule)) return k;
  return std::nullopt;
}

/// A deterministic noise in [−1, 1] (a 64-bit LCG), so the test does not depend on a library RNG.
class Noise {
 public:
  explicit Noise(std::uint64_t seed) : state_(seed) {}
  double next() {
    state_ = state_ * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(state_ >> 11) / static_cast<double>(1ull << 53) * 2.0 - 1.0;
  }

 private:
  std::uint64_t state_;
};

constexpr double kSpacing = 0.001;  // strain between rows (a paper-fidelity shear records every ~0.0016)

TEST(PeakConfirmation, SharpPeakStopsWhereTheWindowAfterTheDropEnds) {
  // q rises linearly to 1 MPa at εa = 0.02, then falls steeply, q = 1e6 (1 − 10 (εa − 0.02)): it
  // crosses 0.90 × 1e6 at εa = 0.03.
  const auto curve = [](double e) { return e <= 0.02 ? 5e7 * e : 1e6 * (1.0 - 10.0 * (e - 0.02)); };
  const Series s = sample(curve, kSpacing, 0.46);
  const std::optional<std::size_t> row = stop_row(s);
  ASSERT_TRUE(row.has_value());
  // The last row at or above the line is at εa = 0.029 or 0.030 (q = 0.9e6 up to rounding); the
  // window of 0.03 after it ends at 0.059–0.060 (one row more if the difference rounds down), and
  // that is past the minimum strain 0.05.
  EXPECT_GE(s.strain[*row], 0.059 - 1e-9);
  EXPECT_LE(s.strain[*row], 0.061 + 1e-9);
  // The peak row is before the stop.
  PeakWatch watch;
  for (std::size_t k = 0; k <= *row; ++k) watch.add(s.strain[k], s.q[k]);
  EXPECT_DOUBLE_EQ(watch.running_max(), 1e6);
  EXPECT_NEAR(watch.running_max_strain(), 0.02, 1e-12);
}

TEST(PeakConfirmation, NeverBeforeTheMinimumStrain) {
  // A brittle peak at 0.002 and a drop by half at once: confirmed by the window at 0.032, but the
  // rule waits for the first row at εa ≥ 0.05.
  const auto curve = [](double e) { return e <= 0.002 ? 5e8 * e : 5e5; };
  const Series s = sample(curve, kSpacing, 0.46);
  const std::optional<std::size_t> row = stop_row(s);
  ASSERT_TRUE(row.has_value());
  ASSERT_GT(*row, 0u);
  EXPECT_GE(s.strain[*row], kPeakConfirmation.minimum_strain);
  EXPECT_LT(s.strain[*row - 1], kPeakConfirmation.minimum_strain);
}

TEST(PeakConfirmation, AHardeningCurveRunsToTheEnd) {
  // A loose uncemented sample: q grows to the end, with ±8% noise on it.
  Noise noise(7);
  const auto curve = [&](double e) { return 3e5 * (1.0 - std::exp(-e / 0.1)) * (1.0 + 0.08 * noise.next()); };
  EXPECT_FALSE(stop_row(sample(curve, kSpacing, 0.46)).has_value());
}

TEST(PeakConfirmation, NoiseOnAPlateauDoesNotStopIt) {
  // A critical-state plateau with noise of ±4.9%: q never falls 10% below the running max.
  Noise noise(3);
  const auto curve = [&](double e) { return (e < 0.01 ? 1e8 * e : 1e6) * (1.0 + 0.049 * noise.next()); };
  EXPECT_FALSE(stop_row(sample(curve, kSpacing, 0.46)).has_value());
}

TEST(PeakConfirmation, ADipShorterThanTheWindowIsNotAPeak) {
  // Hardening to 1 MPa at εa = 0.1, a dip by 15% until `dip_end`, then harder than before.
  const auto curve = [](double dip_end) {
    return [dip_end](double e) {
      const double trend = e <= 0.1 ? 1e7 * e : 1e6 + 1e6 * (e - 0.1);
      return e > 0.1 && e < dip_end ? 0.85 * trend : trend;
    };
  };
  // Below the line for 0.024 of strain (< the 0.03 window): not a peak, and the curve hardens to
  // the end.
  EXPECT_FALSE(stop_row(sample(curve(0.125), kSpacing, 0.46)).has_value());
  // The same dip held longer than the window is a passed peak: stopped 0.03 after the last row
  // at the line (εa = 0.1).
  const Series s = sample(curve(0.14), kSpacing, 0.46);
  const std::optional<std::size_t> row = stop_row(s);
  ASSERT_TRUE(row.has_value());
  EXPECT_NEAR(s.strain[*row], 0.13, 1.5e-3);
}

TEST(PeakConfirmation, OnACoarseSeriesThreeRowsMustConfirmIt) {
  // Rows 0.024 apart (the quick study's): one row spans the strain window, but two rows below the
  // line are not enough; the third is.
  const Series s{{0.0, 0.024, 0.048, 0.072, 0.096, 0.120, 0.144}, {0.0, 1.0e6, 1.1e6, 0.9e6, 0.9e6, 0.9e6, 0.8e6}};
  const std::optional<std::size_t> row = stop_row(s);
  ASSERT_TRUE(row.has_value());
  EXPECT_EQ(*row, 5u);
  // A dip of two rows followed by a new max does not stop it.
  const Series dip{{0.0, 0.024, 0.048, 0.072, 0.096, 0.120, 0.144}, {0.0, 1.0e6, 1.1e6, 0.9e6, 0.9e6, 1.2e6, 1.2e6}};
  EXPECT_FALSE(stop_row(dip).has_value());
}

TEST(PeakConfirmation, TheNumbersAreTheStatedOnes) {
  // docs/early-stop.md states them; a change is a change of every after_peak key (the numbers
  // enter the canonical text) and must be justified there.
  EXPECT_EQ(kPeakConfirmation.drop, 0.10);
  EXPECT_EQ(kPeakConfirmation.strain_window, 0.03);
  EXPECT_EQ(kPeakConfirmation.rows, 3);
  EXPECT_EQ(kPeakConfirmation.minimum_strain, 0.05);
}

}  // namespace
}  // namespace triax
