// The analysis fits (docs/model.md#analysis) recover the parameters that generated synthetic data: exactly
// without noise, within three of their own standard errors with seeded noise; the calibration
// inverts the c'(Γ) it is given; degenerate input is refused with a message naming the problem.
// The F distribution is checked against closed forms and tabulated critical values.
#include "orchestrator/fitting/fits.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <string>
#include <vector>

namespace triax::fitting {
namespace {

constexpr double radians_per_degree = std::numbers::pi / 180.0;

/// The peak of a Mohr–Coulomb material at σ3: σ1 = σ3 (1 + sin φ)/(1 − sin φ) + 2c cos φ/(1 − sin φ).
PeakState peak_of(double sigma3_pa, double phi_deg, double c_pa) {
  const double sin_phi = std::sin(phi_deg * radians_per_degree), cos_phi = std::cos(phi_deg * radians_per_degree);
  return {sigma3_pa * (1.0 + sin_phi) / (1.0 - sin_phi) + 2.0 * c_pa * cos_phi / (1.0 - sin_phi), sigma3_pa};
}

std::string message_of(const std::function<void()>& action) {
  try {
    action();
  } catch (const FitError& e) {
    return e.what();
  }
  return "(no FitError)";
}

const std::vector<double> pressures_pa = {100e3, 300e3, 500e3, 1000e3};

TEST(FitMohrCoulomb, RecoversAnExactEnvelope) {
  std::vector<PeakState> peaks;
  for (const double sigma3 : pressures_pa) peaks.push_back(peak_of(sigma3, 32.0, 45e3));
  const MohrCoulombFit fit = fit_mohr_coulomb(peaks);
  EXPECT_NEAR(fit.phi_deg, 32.0, 1e-9);
  EXPECT_NEAR(fit.c_pa, 45e3, 1e-5);
  EXPECT_NEAR(fit.r_squared, 1.0, 1e-12);
  EXPECT_EQ(fit.n, 4);
}

TEST(FitMohrCoulomb, RecoversANoisyEnvelopeWithinItsUncertainty) {
  std::mt19937 generator(20240501);
  std::normal_distribution<double> noise(0.0, 8e3);  // Pa on σ1
  std::vector<PeakState> peaks;
  for (int repeat = 0; repeat < 3; ++repeat)
    for (const double sigma3 : pressures_pa) {
      PeakState peak = peak_of(sigma3, 28.0, 60e3);
      peak.sigma1_pa += noise(generator);
      peaks.push_back(peak);
    }
  const MohrCoulombFit fit = fit_mohr_coulomb(peaks);
  EXPECT_GT(fit.phi_standard_error_deg, 0.0);
  EXPECT_GT(fit.c_standard_error_pa, 0.0);
  EXPECT_LT(std::abs(fit.phi_deg - 28.0), 3.0 * fit.phi_standard_error_deg);
  EXPECT_LT(std::abs(fit.c_pa - 60e3), 3.0 * fit.c_standard_error_pa);
}

TEST(FitMohrCoulomb, TwoPressuresAreExactWithoutUncertainty) {
  const std::vector<PeakState> peaks = {peak_of(100e3, 30.0, 10e3), peak_of(500e3, 30.0, 10e3)};
  const MohrCoulombFit fit = fit_mohr_coulomb(peaks);
  EXPECT_NEAR(fit.phi_deg, 30.0, 1e-9);
  EXPECT_TRUE(std::isnan(fit.phi_standard_error_deg));
}

TEST(FitMohrCoulomb, RefusesOnePressureAndNaN) {
  const std::vector<PeakState> one_pressure = {peak_of(300e3, 30.0, 0.0), peak_of(300e3, 31.0, 0.0)};
  EXPECT_NE(message_of([&] { fit_mohr_coulomb(one_pressure); }).find("2 or more confining pressures"),
            std::string::npos);
  const std::vector<PeakState> with_nan = {peak_of(100e3, 30.0, 0.0), {std::nan(""), 300e3}};
  EXPECT_NE(message_of([&] { fit_mohr_coulomb(with_nan); }).find("NaN"), std::string::npos);
}

TEST(FitMohrCoulomb, CohesionWithFixedFrictionInvertsThePeak) {
  std::vector<PeakState> peaks;
  for (const double sigma3 : pressures_pa) peaks.push_back(peak_of(sigma3, 30.0, 25e3));
  const Average cohesion = mean_cohesion_with_fixed_friction(peaks, 30.0);
  EXPECT_NEAR(cohesion.value, 25e3, 1e-6);
  EXPECT_NEAR(cohesion.standard_error, 0.0, 1e-6);
  const PeakState peak = peak_of(200e3, 30.0, 25e3);
  EXPECT_NEAR(cohesion_of_lab_peak(200e3, peak.sigma1_pa - peak.sigma3_pa, 30.0), 25e3, 1e-6);
  const std::vector<MohrCoulombFit> fits = {{30.0, 0, 0, 0, 1, 4}, {32.0, 0, 0, 0, 1, 4}};
  const Average phi = average_friction_angle(fits);
  EXPECT_DOUBLE_EQ(phi.value, 31.0);
  EXPECT_DOUBLE_EQ(phi.standard_error, 1.0);  // s = √2, /√2
}

const std::vector<double> gammas = {0.0, 10.0, 20.0, 30.0, 40.0};

std::vector<double> values_of(const std::function<double(double)>& law, const std::vector<double>& x) {
  std::vector<double> y;
  for (const double g : x) y.push_back(law(g));
  return y;
}

TEST(FitCorrelation, RecoversEachFormExactly) {
  const auto quadratic = values_of([](double g) { return 5e3 + 800.0 * g + 30.0 * g * g; }, gammas);
  const CorrelationFit q = fit_correlation(CorrelationForm::quadratic, gammas, quadratic);
  EXPECT_NEAR(q.coefficients[0], 5e3, 1e-6);
  EXPECT_NEAR(q.coefficients[1], 800.0, 1e-8);
  EXPECT_NEAR(q.coefficients[2], 30.0, 1e-9);

  const auto power = values_of([](double g) { return 2e3 + 1500.0 * std::pow(g, 0.7); }, gammas);
  const CorrelationFit p = fit_correlation(CorrelationForm::power, gammas, power);
  EXPECT_NEAR(p.coefficients[2], 0.7, 1e-5);
  EXPECT_NEAR(p.coefficients[1], 1500.0, 0.1);
  EXPECT_NEAR(p.coefficients[0], 2e3, 0.5);

  const auto saturation = values_of([](double g) { return 1e3 + 9e4 * (1.0 - std::exp(-g / 15.0)); }, gammas);
  const CorrelationFit s = fit_correlation(CorrelationForm::exponential_saturation, gammas, saturation);
  EXPECT_NEAR(s.coefficients[2], 15.0, 1e-4);
  EXPECT_NEAR(s.coefficients[1], 9e4, 1.0);
}

TEST(FitCorrelation, ChoosesTheGeneratingFormByAICc) {
  std::mt19937 generator(7);
  std::normal_distribution<double> noise(0.0, 200.0);  // Pa
  std::vector<double> x, y;
  for (int repeat = 0; repeat < 3; ++repeat)
    for (const double g : gammas) x.push_back(g), y.push_back(5e3 + 50.0 * g * g + noise(generator));
  const std::vector<CorrelationForm> forms = {CorrelationForm::linear, CorrelationForm::quadratic};
  const std::vector<CorrelationFit> fits = fit_correlation_candidates(x, y, forms);
  ASSERT_EQ(fits.size(), 2u);
  EXPECT_EQ(fits[0].form, CorrelationForm::quadratic);
  EXPECT_LT(fits[0].aicc, fits[1].aicc);
  EXPECT_LT(std::abs(fits[0].coefficients[2] - 50.0), 3.0 * fits[0].standard_errors[2]);
}

TEST(FitCorrelation, RefusesAllGammaEqual) {
  const std::vector<double> x = {20.0, 20.0, 20.0}, y = {1.0, 2.0, 3.0};
  EXPECT_NE(message_of([&] { fit_correlation(CorrelationForm::linear, x, y); }).find("distinct bond strengths"),
            std::string::npos);
  EXPECT_NE(message_of([&] { fit_correlation_candidates(x, y, cohesion_forms()); }).find("got 1"), std::string::npos);
}

TEST(Calibration, InvertsTheCorrelationItIsGiven) {
  const auto power = values_of([](double g) { return 2e3 + 1500.0 * std::pow(g, 0.7); }, gammas);
  const CorrelationFit fit = fit_correlation(CorrelationForm::power, gammas, power);
  const double target = 2e3 + 1500.0 * std::pow(17.5, 0.7);
  const Calibration calibration = invert_correlation(fit, target);
  EXPECT_NEAR(calibration.gamma, 17.5, 1e-4);
  EXPECT_FALSE(calibration.extrapolated);

  std::vector<double> noisy = {1.0e3, 9.8e3, 21.0e3, 29.0e3, 41.0e3};  // ≈ 1000 Γ, Pa
  const CorrelationFit line = fit_correlation(CorrelationForm::linear, gammas, noisy);
  const Calibration with_error = invert_correlation(line, 25e3);
  EXPECT_NEAR(line.evaluate(with_error.gamma), 25e3, 1e-6);
  EXPECT_NEAR(with_error.gamma_standard_error, line.residual_standard_deviation / line.coefficients[1], 1e-9);
  EXPECT_NE(message_of([&] { invert_correlation(line, -5e4); }).find("outside"), std::string::npos);
}

TEST(CriticalStateLine, RecoversTheLineAndTestsPooling) {
  std::mt19937 generator(11);
  std::normal_distribution<double> noise(0.0, 0.003);
  std::vector<CriticalState> loose, dense, both;
  for (const double p : pressures_pa)
    for (int repeat = 0; repeat < 2; ++repeat) {
      loose.push_back({p, 0.90 - 0.03 * std::log(p / 1e3) + noise(generator)});
      dense.push_back({p, 0.90 - 0.03 * std::log(p / 1e3) + noise(generator)});
    }
  both = loose;
  both.insert(both.end(), dense.begin(), dense.end());
  const CriticalStateLine pooled = fit_critical_state_line(both);
  EXPECT_LT(std::abs(pooled.lambda - 0.03), 3.0 * pooled.lambda_standard_error);
  EXPECT_LT(std::abs(pooled.e1 - 0.90), 3.0 * pooled.e1_standard_error);
  const std::vector<CriticalStateLine> separate = {fit_critical_state_line(loose), fit_critical_state_line(dense)};
  const PooledLineTest same = test_pooled_line(pooled, separate);
  EXPECT_EQ(same.numerator_dof, 2);
  EXPECT_EQ(same.denominator_dof, 12);
  EXPECT_GT(same.p_value, 0.01);  // one line: accepted

  for (CriticalState& state : dense) state.void_ratio -= 0.05;
  both = loose;
  both.insert(both.end(), dense.begin(), dense.end());
  const std::vector<CriticalStateLine> apart = {fit_critical_state_line(loose), fit_critical_state_line(dense)};
  EXPECT_LT(test_pooled_line(fit_critical_state_line(both), apart).p_value, 1e-6);

  const std::vector<CriticalState> exact = {{100e3, 0.9 - 0.03 * std::log(100.0)},
                                            {1000e3, 0.9 - 0.03 * std::log(1000.0)}};
  const CriticalStateLine line = fit_critical_state_line(exact);
  EXPECT_NEAR(line.lambda, 0.03, 1e-12);
  EXPECT_NEAR(line.e1, 0.9, 1e-12);
}

TEST(CriticalStateLine, FDistributionMatchesClosedFormsAndTables) {
  EXPECT_NEAR(regularized_incomplete_beta(1.0, 1.0, 0.3), 0.3, 1e-12);
  EXPECT_NEAR(regularized_incomplete_beta(2.5, 1.0, 0.4), std::pow(0.4, 2.5), 1e-12);
  EXPECT_NEAR(regularized_incomplete_beta(1.0, 3.0, 0.2), 1.0 - std::pow(0.8, 3.0), 1e-12);
  // F(2, d2) has the survival function (1 + 2f/d2)^(−d2/2).
  EXPECT_NEAR(f_distribution_survival(3.0, 2.0, 10.0), std::pow(1.0 + 0.6, -5.0), 1e-12);
  // Tabulated 5% critical values: F(2, 10) = 4.103, F(3, 20) = 3.098.
  EXPECT_NEAR(f_distribution_survival(4.103, 2.0, 10.0), 0.05, 2e-4);
  EXPECT_NEAR(f_distribution_survival(3.098, 3.0, 20.0), 0.05, 2e-4);
}

}  // namespace
}  // namespace triax::fitting
