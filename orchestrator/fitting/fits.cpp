#include "orchestrator/fitting/fits.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <set>

#include <fmt/format.h>
#include <Eigen/Dense>

namespace triax::fitting {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();
constexpr double infinity = std::numeric_limits<double>::infinity();
constexpr double degrees_per_radian = 180.0 / std::numbers::pi;

void require_finite(std::span<const double> values, const std::string& what) {
  for (const double v : values)
    if (!std::isfinite(v))
      throw FitError(fmt::format("{}: a value is NaN or infinite (a case without a result?)", what));
}

int distinct_count(std::span<const double> x) {
  std::set<double> distinct;
  for (const double v : x) distinct.insert(v);
  return static_cast<int>(distinct.size());
}

double total_sum_of_squares(std::span<const double> y) {
  double mean = 0.0;
  for (const double v : y) mean += v;
  mean /= static_cast<double>(y.size());
  double sst = 0.0;
  for (const double v : y) sst += (v - mean) * (v - mean);
  return sst;
}

/// Linear least squares y ≈ X β, with the covariance s²(XᵀX)⁻¹ (NaN when no degree of freedom is left).
struct LinearSolution {
  Eigen::VectorXd coefficients;
  Eigen::MatrixXd covariance;
  double sse = 0.0;
};

LinearSolution solve_least_squares(const Eigen::MatrixXd& design, const Eigen::VectorXd& y) {
  LinearSolution solution;
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  solution.coefficients = qr.solve(y);
  solution.sse = (design * solution.coefficients - y).squaredNorm();
  const auto n = design.rows(), p = design.cols();
  solution.covariance = Eigen::MatrixXd::Constant(p, p, nan);
  if (n > p && qr.rank() == p) {
    const double variance = solution.sse / static_cast<double>(n - p);
    solution.covariance = variance * (design.transpose() * design).inverse();
  }
  return solution;
}

}  // namespace

LineFit fit_line(std::span<const double> x, std::span<const double> y, const std::string& what) {
  if (x.size() != y.size()) throw FitError(fmt::format("{}: {} x values but {} y values", what, x.size(), y.size()));
  if (x.size() < 2) throw FitError(fmt::format("{}: a line needs at least 2 points, got {}", what, x.size()));
  require_finite(x, what);
  require_finite(y, what);
  if (distinct_count(x) < 2)
    throw FitError(fmt::format("{}: all {} points have the same x ({})", what, x.size(), x[0]));
  const auto n = static_cast<Eigen::Index>(x.size());
  Eigen::MatrixXd design(n, 2);
  Eigen::VectorXd values(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    design(i, 0) = 1.0;
    design(i, 1) = x[i];
    values(i) = y[i];
  }
  const LinearSolution solution = solve_least_squares(design, values);
  LineFit fit;
  fit.intercept = solution.coefficients(0);
  fit.slope = solution.coefficients(1);
  fit.intercept_standard_error = std::sqrt(solution.covariance(0, 0));
  fit.slope_standard_error = std::sqrt(solution.covariance(1, 1));
  fit.covariance = solution.covariance(0, 1);
  fit.sse = solution.sse;
  const double sst = total_sum_of_squares(y);
  fit.r_squared = sst > 0.0 ? 1.0 - solution.sse / sst : nan;
  fit.residual_standard_deviation = n > 2 ? std::sqrt(solution.sse / static_cast<double>(n - 2)) : nan;
  fit.n = static_cast<int>(n);
  return fit;
}

// ---- Mohr–Coulomb ------------------------------------------------------------------------------

MohrCoulombFit fit_mohr_coulomb(std::span<const PeakState> peaks) {
  std::vector<double> sigma3, s, t;
  for (const PeakState& peak : peaks) {
    sigma3.push_back(peak.sigma3_pa);
    s.push_back((peak.sigma1_pa + peak.sigma3_pa) / 2.0);
    t.push_back((peak.sigma1_pa - peak.sigma3_pa) / 2.0);
  }
  require_finite(sigma3, "Mohr–Coulomb fit");
  if (distinct_count(sigma3) < 2)
    throw FitError(
        fmt::format("Mohr–Coulomb fit: needs peaks at 2 or more confining pressures, got {} distinct of {} peaks",
                    distinct_count(sigma3), peaks.size()));
  const LineFit line = fit_line(s, t, "Mohr–Coulomb fit of t on s");
  if (std::abs(line.slope) >= 1.0)
    throw FitError(fmt::format(
        "Mohr–Coulomb fit: slope sin φ = {:.4g} is not below 1: the peaks do not form an envelope", line.slope));
  // φ = asin(b), c = a / cos φ = a / √(1 − b²); delta method with the covariance of (a, b).
  const double cos_phi = std::sqrt(1.0 - line.slope * line.slope);
  const double dphi_db = 1.0 / cos_phi;
  const double dc_da = 1.0 / cos_phi;
  const double dc_db = line.intercept * line.slope / (cos_phi * cos_phi * cos_phi);
  const double var_a = line.intercept_standard_error * line.intercept_standard_error;
  const double var_b = line.slope_standard_error * line.slope_standard_error;
  MohrCoulombFit fit;
  fit.phi_deg = std::asin(line.slope) * degrees_per_radian;
  fit.phi_standard_error_deg = dphi_db * line.slope_standard_error * degrees_per_radian;
  fit.c_pa = line.intercept / cos_phi;
  fit.c_standard_error_pa =
      std::sqrt(dc_da * dc_da * var_a + dc_db * dc_db * var_b + 2.0 * dc_da * dc_db * line.covariance);
  fit.r_squared = line.r_squared;
  fit.n = line.n;
  return fit;
}

namespace {

/// The mean of finite, non-empty `values` and its standard error std/√n (NaN for one value).
Average mean_with_standard_error(const std::vector<double>& values) {
  Average average;
  average.n = static_cast<int>(values.size());
  for (const double v : values) average.value += v;
  average.value /= average.n;
  average.standard_error = average.n > 1 ? std::sqrt(total_sum_of_squares(values) / (average.n - 1) / average.n) : nan;
  return average;
}

}  // namespace

Average average_friction_angle(std::span<const MohrCoulombFit> fits) {
  std::vector<double> phi;
  for (const MohrCoulombFit& fit : fits) phi.push_back(fit.phi_deg);
  if (phi.empty()) throw FitError("average friction angle: no Mohr–Coulomb fit to average");
  require_finite(phi, "average friction angle");
  return mean_with_standard_error(phi);
}

double cohesion_with_fixed_friction(const PeakState& peak, double phi_deg) {
  const double phi = phi_deg / degrees_per_radian;
  return (peak.sigma1_pa - peak.sigma3_pa) / (2.0 * std::cos(phi)) -
         (peak.sigma1_pa + peak.sigma3_pa) * std::tan(phi) / 2.0;
}

double cohesion_of_lab_peak(double sigma3_pa, double q_pa, double phi_deg) {
  return cohesion_with_fixed_friction({sigma3_pa + q_pa, sigma3_pa}, phi_deg);
}

Average mean_cohesion_with_fixed_friction(std::span<const PeakState> peaks, double phi_deg) {
  if (peaks.empty()) throw FitError("c' with φ fixed: no peak");
  if (!std::isfinite(phi_deg)) throw FitError("c' with φ fixed: the friction angle is NaN");
  std::vector<double> cohesion;
  for (const PeakState& peak : peaks) cohesion.push_back(cohesion_with_fixed_friction(peak, phi_deg));
  require_finite(cohesion, "c' with φ fixed");
  return mean_with_standard_error(cohesion);
}

// ---- correlations ------------------------------------------------------------------------------

const char* to_string(CorrelationForm form) {
  switch (form) {
    case CorrelationForm::linear:
      return "linear";
    case CorrelationForm::quadratic:
      return "quadratic";
    case CorrelationForm::power:
      return "power";
    case CorrelationForm::exponential_saturation:
      return "exponential_saturation";
  }
  return "?";
}

namespace {

int coefficient_count(CorrelationForm form) { return form == CorrelationForm::linear ? 2 : 3; }

/// Γ^k with 0^k = 0 (k > 0).
double power_of(double gamma, double k) { return gamma > 0.0 ? std::pow(gamma, k) : 0.0; }

/// The basis value multiplying b in the forms with one nonlinear parameter (k or Γ0).
double shape(CorrelationForm form, double gamma, double nonlinear) {
  return form == CorrelationForm::power ? power_of(gamma, nonlinear) : 1.0 - std::exp(-gamma / nonlinear);
}

/// a, b by linear least squares for a fixed nonlinear parameter, with its SSE.
LinearSolution fit_with_shape(CorrelationForm form, double nonlinear, std::span<const double> gamma,
                              std::span<const double> value) {
  const auto n = static_cast<Eigen::Index>(gamma.size());
  Eigen::MatrixXd design(n, 2);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    design(i, 0) = 1.0;
    design(i, 1) = shape(form, gamma[i], nonlinear);
    y(i) = value[i];
  }
  return solve_least_squares(design, y);
}

/// The nonlinear parameter minimising the SSE: a grid in log space, then golden-section search.
double best_nonlinear_parameter(CorrelationForm form, double low, double high, std::span<const double> gamma,
                                std::span<const double> value) {
  const auto sse_at = [&](double log_parameter) {
    const double sse = fit_with_shape(form, std::exp(log_parameter), gamma, value).sse;
    return std::isfinite(sse) ? sse : infinity;
  };
  constexpr int grid_points = 200;
  const double log_low = std::log(low), log_high = std::log(high);
  const double step = (log_high - log_low) / (grid_points - 1);
  int best = 0;
  double best_sse = infinity;
  for (int i = 0; i < grid_points; ++i) {
    const double sse = sse_at(log_low + i * step);
    if (sse < best_sse) best_sse = sse, best = i;
  }
  double left = log_low + std::max(0, best - 1) * step, right = log_low + std::min(grid_points - 1, best + 1) * step;
  const double golden = (std::sqrt(5.0) - 1.0) / 2.0;
  double x1 = right - golden * (right - left), x2 = left + golden * (right - left);
  double f1 = sse_at(x1), f2 = sse_at(x2);
  for (int iteration = 0; iteration < 100; ++iteration) {
    if (f1 < f2)
      right = x2, x2 = x1, f2 = f1, x1 = right - golden * (right - left), f1 = sse_at(x1);
    else
      left = x1, x1 = x2, f1 = f2, x2 = left + golden * (right - left), f2 = sse_at(x2);
  }
  const double refined = (left + right) / 2.0;
  return sse_at(refined) <= best_sse ? std::exp(refined) : std::exp(log_low + best * step);
}

}  // namespace

double CorrelationFit::evaluate(double gamma) const {
  const auto& p = coefficients;
  switch (form) {
    case CorrelationForm::linear:
      return p[0] + p[1] * gamma;
    case CorrelationForm::quadratic:
      return p[0] + p[1] * gamma + p[2] * gamma * gamma;
    case CorrelationForm::power:
      return p[0] + p[1] * power_of(gamma, p[2]);
    case CorrelationForm::exponential_saturation:
      return p[0] + p[1] * (1.0 - std::exp(-gamma / p[2]));
  }
  return nan;
}

double CorrelationFit::derivative(double gamma) const {
  const auto& p = coefficients;
  switch (form) {
    case CorrelationForm::linear:
      return p[1];
    case CorrelationForm::quadratic:
      return p[1] + 2.0 * p[2] * gamma;
    case CorrelationForm::power:
      return gamma > 0.0 ? p[1] * p[2] * std::pow(gamma, p[2] - 1.0) : (p[2] == 1.0 ? p[1] : nan);
    case CorrelationForm::exponential_saturation:
      return p[1] / p[2] * std::exp(-gamma / p[2]);
  }
  return nan;
}

CorrelationFit fit_correlation(CorrelationForm form, std::span<const double> gamma, std::span<const double> value) {
  const std::string what = fmt::format("{} fit over Γ", to_string(form));
  if (gamma.size() != value.size())
    throw FitError(fmt::format("{}: {} values of Γ but {} values", what, gamma.size(), value.size()));
  require_finite(gamma, what);
  require_finite(value, what);
  const int coefficients = coefficient_count(form);
  const int distinct = distinct_count(gamma);
  if (distinct < coefficients)
    throw FitError(fmt::format("{}: needs {} distinct bond strengths Γ, got {}", what, coefficients, distinct));
  if (*std::min_element(gamma.begin(), gamma.end()) < 0.0) throw FitError(fmt::format("{}: a Γ is negative", what));

  CorrelationFit fit;
  fit.form = form;
  fit.n = static_cast<int>(gamma.size());
  fit.gamma_min = *std::min_element(gamma.begin(), gamma.end());
  fit.gamma_max = *std::max_element(gamma.begin(), gamma.end());
  const auto n = static_cast<Eigen::Index>(gamma.size());
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) y(i) = value[i];

  // The Jacobian of the model in its coefficients at the optimum gives their covariance s²(JᵀJ)⁻¹.
  Eigen::MatrixXd jacobian(n, coefficients);
  if (form == CorrelationForm::linear || form == CorrelationForm::quadratic) {
    for (Eigen::Index i = 0; i < n; ++i)
      for (int j = 0; j < coefficients; ++j) jacobian(i, j) = std::pow(gamma[i], j);
    const LinearSolution solution = solve_least_squares(jacobian, y);
    fit.coefficients.assign(solution.coefficients.data(), solution.coefficients.data() + coefficients);
    fit.coefficient_names = {"a", "b", "c"};
    fit.coefficient_names.resize(coefficients);
    fit.sse = solution.sse;
  } else {
    const double range = fit.gamma_max;  // > 0: at least 3 distinct Γ ≥ 0
    const bool power = form == CorrelationForm::power;
    const double nonlinear = power ? best_nonlinear_parameter(form, 0.05, 10.0, gamma, value)
                                   : best_nonlinear_parameter(form, 0.01 * range, 100.0 * range, gamma, value);
    const LinearSolution solution = fit_with_shape(form, nonlinear, gamma, value);
    const double b = solution.coefficients(1);
    fit.coefficients = {solution.coefficients(0), b, nonlinear};
    fit.coefficient_names = {"a", "b", power ? "k" : "gamma0_j_m2"};
    fit.sse = solution.sse;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double g = gamma[i];
      jacobian(i, 0) = 1.0;
      jacobian(i, 1) = shape(form, g, nonlinear);
      jacobian(i, 2) = power ? (g > 0.0 ? b * std::pow(g, nonlinear) * std::log(g) : 0.0)
                             : -b * std::exp(-g / nonlinear) * g / (nonlinear * nonlinear);
    }
  }
  const double sst = total_sum_of_squares(value);
  fit.r_squared = sst > 0.0 ? 1.0 - fit.sse / sst : nan;
  fit.standard_errors.assign(coefficients, nan);
  fit.residual_standard_deviation = nan;
  if (fit.n > coefficients) {
    const double variance = fit.sse / (fit.n - coefficients);
    fit.residual_standard_deviation = std::sqrt(variance);
    const Eigen::MatrixXd normal = jacobian.transpose() * jacobian;
    const Eigen::FullPivLU<Eigen::MatrixXd> lu(normal);
    if (lu.isInvertible()) {
      const Eigen::MatrixXd covariance = variance * lu.inverse();
      for (int j = 0; j < coefficients; ++j) fit.standard_errors[j] = std::sqrt(std::max(0.0, covariance(j, j)));
    }
  }
  // AICc with K = the number of coefficients (docs/analysis.md); an exact fit's SSE is floored so
  // that ln SSE stays finite.
  const double scale = std::max(1.0, std::sqrt(sst / fit.n));
  const double sse = std::max(fit.sse, fit.n * std::pow(1e-9 * scale, 2));
  const int k = coefficients;
  fit.aicc = fit.n > k + 1 ? fit.n * std::log(sse / fit.n) + 2.0 * k + 2.0 * k * (k + 1) / (fit.n - k - 1) : infinity;
  return fit;
}

std::vector<CorrelationFit> fit_correlation_candidates(std::span<const double> gamma, std::span<const double> value,
                                                       std::span<const CorrelationForm> forms) {
  std::vector<CorrelationFit> fits;
  for (std::size_t i = 0; i < forms.size(); ++i) {
    try {
      fits.push_back(fit_correlation(forms[i], gamma, value));
    } catch (const FitError&) {
      if (i == 0) throw;  // the simplest form failing means the data are degenerate
    }
  }
  std::stable_sort(fits.begin(), fits.end(),
                   [](const CorrelationFit& a, const CorrelationFit& b) { return a.aicc < b.aicc; });
  return fits;
}

std::vector<CorrelationForm> cohesion_forms() {
  return {CorrelationForm::linear, CorrelationForm::quadratic, CorrelationForm::power,
          CorrelationForm::exponential_saturation};
}

std::vector<CorrelationForm> critical_state_forms() { return {CorrelationForm::linear, CorrelationForm::quadratic}; }

// ---- calibration -------------------------------------------------------------------------------

Calibration invert_correlation(const CorrelationFit& fit, double c_prime_pa) {
  if (!std::isfinite(c_prime_pa)) throw FitError("calibration: the target c' is NaN");
  // The monotone range from Γ = 0: up to where the slope first changes sign (or 2× the fitted range).
  const double upper = 2.0 * fit.gamma_max;
  constexpr int samples = 2000;
  const double step = upper / samples;
  const double first_slope = fit.evaluate(step) - fit.evaluate(0.0);
  double end = upper;
  for (int i = 1; i < samples; ++i) {
    const double slope = fit.evaluate((i + 1) * step) - fit.evaluate(i * step);
    if (slope * first_slope < 0.0) {
      end = i * step;
      break;
    }
  }
  const double at_zero = fit.evaluate(0.0), at_end = fit.evaluate(end);
  const double low_value = std::min(at_zero, at_end), high_value = std::max(at_zero, at_end);
  if (c_prime_pa < low_value || c_prime_pa > high_value)
    throw FitError(
        fmt::format("calibration: c' = {:.4g} Pa is outside what the {} c'(Γ) gives on its monotone range "
                    "Γ = 0 … {:.3g} J/m² ({:.4g} … {:.4g} Pa)",
                    c_prime_pa, to_string(fit.form), end, low_value, high_value));
  double left = 0.0, right = end;
  const double sign = at_end >= at_zero ? 1.0 : -1.0;
  for (int iteration = 0; iteration < 200 && right - left > 1e-12 * std::max(1.0, end); ++iteration) {
    const double middle = (left + right) / 2.0;
    if (sign * (fit.evaluate(middle) - c_prime_pa) < 0.0)
      left = middle;
    else
      right = middle;
  }
  Calibration calibration;
  calibration.gamma = (left + right) / 2.0;
  calibration.c_prime_pa = c_prime_pa;
  calibration.extrapolated = calibration.gamma > fit.gamma_max || calibration.gamma < fit.gamma_min;
  const double slope = fit.derivative(calibration.gamma);
  calibration.gamma_standard_error =
      std::isfinite(slope) && slope != 0.0 ? fit.residual_standard_deviation / std::abs(slope) : nan;
  return calibration;
}

// ---- critical state lines ----------------------------------------------------------------------

CriticalStateLine fit_critical_state_line(std::span<const CriticalState> states) {
  std::vector<double> log_p, e;
  for (const CriticalState& state : states) {
    if (!(state.p_pa > 0.0)) throw FitError(fmt::format("critical state line: p' = {} Pa is not positive", state.p_pa));
    log_p.push_back(std::log(state.p_pa / 1e3));  // p' in kPa: e1 is e at 1 kPa
    e.push_back(state.void_ratio);
  }
  const LineFit line = fit_line(log_p, e, "critical state line e on ln p'");
  CriticalStateLine csl;
  csl.e1 = line.intercept;
  csl.e1_standard_error = line.intercept_standard_error;
  csl.lambda = -line.slope;
  csl.lambda_standard_error = line.slope_standard_error;
  csl.r_squared = line.r_squared;
  csl.sse = line.sse;
  csl.n = line.n;
  return csl;
}

PooledLineTest test_pooled_line(const CriticalStateLine& pooled, std::span<const CriticalStateLine> separate) {
  double separate_sse = 0.0;
  int separate_n = 0;
  for (const CriticalStateLine& line : separate) separate_sse += line.sse, separate_n += line.n;
  if (separate_n != pooled.n)
    throw FitError(
        fmt::format("pooled line test: the pooled fit has {} points, the separate ones {}", pooled.n, separate_n));
  PooledLineTest test;
  const int groups = static_cast<int>(separate.size());
  test.numerator_dof = 2 * (groups - 1);
  test.denominator_dof = pooled.n - 2 * groups;
  if (groups < 2 || test.denominator_dof < 1)
    throw FitError(
        fmt::format("pooled line test: {} points in {} groups leave no degree of freedom "
                    "(needs more than {} points)",
                    pooled.n, groups, 2 * groups));
  if (!(separate_sse > 0.0)) throw FitError("pooled line test: the separate lines are exact, F is undefined");
  test.f_statistic = ((pooled.sse - separate_sse) / test.numerator_dof) / (separate_sse / test.denominator_dof);
  test.p_value = f_distribution_survival(std::max(0.0, test.f_statistic), test.numerator_dof, test.denominator_dof);
  return test;
}

namespace {

/// The continued fraction of the incomplete beta function (modified Lentz).
double incomplete_beta_fraction(double a, double b, double x) {
  constexpr double tiny = 1e-300, tolerance = 1e-15;
  const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
  double c = 1.0, d = 1.0 - qab * x / qap;
  if (std::abs(d) < tiny) d = tiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= 1000; ++m) {
    const int m2 = 2 * m;
    double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
    d = 1.0 + aa * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1.0 + aa / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
    d = 1.0 + aa * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1.0 + aa / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < tolerance) break;
  }
  return h;
}

}  // namespace

double regularized_incomplete_beta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double front =
      std::exp(std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x));
  if (x < (a + 1.0) / (a + b + 2.0)) return front * incomplete_beta_fraction(a, b, x) / a;
  return 1.0 - front * incomplete_beta_fraction(b, a, 1.0 - x) / b;
}

double f_distribution_survival(double f, double d1, double d2) {
  if (f <= 0.0) return 1.0;
  return regularized_incomplete_beta(d2 / 2.0, d1 / 2.0, d2 / (d2 + d1 * f));
}

}  // namespace triax::fitting
