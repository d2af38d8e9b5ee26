#pragma once
// The analysis of a study (docs/model.md#analysis), as pure functions over plain values: Mohr–Coulomb
// envelopes from peak states, the apparent cohesion c' with the friction angle fixed, the
// correlations c'(Γ), λ(Γ), e1(Γ) with a choice among candidate forms by AICc, the inversion of
// c'(Γ) for calibrating a laboratory sample, and critical state lines with the F-test of one line
// for both densities. No database here: orchestrator/cli/fit_command.cpp reads and stores.
//
// Every fit reports its values with standard errors, R² and n. A standard error is NaN when the
// fit has no degree of freedom left (a line through two points): the value is exact, its
// uncertainty unknown. Degenerate input throws FitError saying what is missing.
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace triax::fitting {

class FitError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// y = intercept + slope·x by ordinary least squares.
struct LineFit {
  double intercept = 0.0;
  double slope = 0.0;
  double intercept_standard_error = 0.0;  ///< NaN when n = 2
  double slope_standard_error = 0.0;      ///< NaN when n = 2
  double covariance = 0.0;                ///< cov(intercept, slope); NaN when n = 2
  double r_squared = 0.0;
  double sse = 0.0;                          ///< sum of squared residuals
  double residual_standard_deviation = 0.0;  ///< √(SSE/(n − 2)); NaN when n = 2
  int n = 0;
};

/// Throws FitError (naming `what`) for fewer than 2 points, a NaN, or all x equal.
LineFit fit_line(std::span<const double> x, std::span<const double> y, const std::string& what);

// ---- Mohr–Coulomb (docs/model.md#analysis) ----------------------------------------------------------------

/// The principal stresses of a test at its peak.
struct PeakState {
  double sigma1_pa = 0.0;  ///< σ1 = σ3 + q, Pa
  double sigma3_pa = 0.0;  ///< σ3, Pa
};

struct MohrCoulombFit {
  double phi_deg = 0.0;                 ///< friction angle φ, degrees
  double phi_standard_error_deg = 0.0;  ///< degrees; NaN when n = 2
  double c_pa = 0.0;                    ///< cohesion c, Pa
  double c_standard_error_pa = 0.0;     ///< Pa; NaN when n = 2
  double r_squared = 0.0;               ///< of t on s
  int n = 0;
};

/// t = (σ1 − σ3)/2 on s = (σ1 + σ3)/2 by least squares: slope sin φ, intercept c cos φ; standard
/// errors by the delta method. Needs at least 2 distinct σ3 and a slope below 1.
MohrCoulombFit fit_mohr_coulomb(std::span<const PeakState> peaks);

/// A mean with its standard error std/√n (NaN when n = 1).
struct Average {
  double value = 0.0;
  double standard_error = 0.0;
  int n = 0;
};

/// The density's friction angle: the mean of φ over the bond strengths, degrees.
Average average_friction_angle(std::span<const MohrCoulombFit> fits);

/// c' = (σ1 − σ3)/(2 cos φ) − (σ1 + σ3) tan φ / 2 of one peak, Pa (docs/model.md#analysis).
double cohesion_with_fixed_friction(const PeakState& peak, double phi_deg);
/// The same for a laboratory peak given as σ3 and q = σ1 − σ3: q/(2 cos φ) − (2σ3 + q) tan φ / 2, Pa.
double cohesion_of_lab_peak(double sigma3_pa, double q_pa, double phi_deg);
/// c' averaged over the pressures, Pa, with std/√n.
Average mean_cohesion_with_fixed_friction(std::span<const PeakState> peaks, double phi_deg);

// ---- correlations of a parameter with Γ --------------------------------------------------------

enum class CorrelationForm {
  linear,                  ///< a + b·Γ
  quadratic,               ///< a + b·Γ + c·Γ²
  power,                   ///< a + b·Γ^k
  exponential_saturation,  ///< a + b·(1 − exp(−Γ/Γ0))
};

/// "linear", "quadratic", "power", "exponential_saturation".
const char* to_string(CorrelationForm form);

struct CorrelationFit {
  CorrelationForm form = CorrelationForm::linear;
  std::vector<std::string> coefficient_names;  ///< "a", "b", "c", "k", "gamma0_j_m2"
  std::vector<double> coefficients;            ///< in the fitted quantity's unit (k dimensionless, Γ0 J/m²)
  std::vector<double> standard_errors;         ///< NaN where no degree of freedom is left
  double sse = 0.0;
  double r_squared = 0.0;
  double residual_standard_deviation = 0.0;  ///< √(SSE/(n − K)); NaN when n = K
  double aicc = 0.0;  ///< corrected Akaike criterion; +∞ when n ≤ K + 1 (see docs/analysis.md)
  int n = 0;
  double gamma_min = 0.0, gamma_max = 0.0;  ///< range of Γ fitted, J/m²

  [[nodiscard]] double evaluate(double gamma) const;
  [[nodiscard]] double derivative(double gamma) const;  ///< d/dΓ
};

/// Fits one form. Throws FitError when there are fewer distinct Γ than coefficients.
CorrelationFit fit_correlation(CorrelationForm form, std::span<const double> gamma, std::span<const double> value);

/// Every form `forms` that the points allow (fewer distinct Γ than coefficients: skipped), best by
/// AICc first. Throws FitError when not even the first form can be fitted.
std::vector<CorrelationFit> fit_correlation_candidates(std::span<const double> gamma, std::span<const double> value,
                                                       std::span<const CorrelationForm> forms);

/// The forms tried for c'(Γ), and for λ(Γ), e1(Γ).
std::vector<CorrelationForm> cohesion_forms();
std::vector<CorrelationForm> critical_state_forms();

// ---- calibration -------------------------------------------------------------------------------

struct Calibration {
  double gamma = 0.0;                 ///< Γ, J/m², solving c'(Γ) = c'
  double gamma_standard_error = 0.0;  ///< J/m²: the fit's residual s.d. through dΓ/dc'; NaN if unknown
  double c_prime_pa = 0.0;            ///< the target c', Pa
  bool extrapolated = false;          ///< Γ lies beyond the range the correlation was fitted on
};

/// Solves fit(Γ) = c_prime_pa for Γ ≥ 0 by bisection on the first monotone bracket in
/// [0, 2·gamma_max]. Throws FitError when no Γ there gives that c'.
Calibration invert_correlation(const CorrelationFit& fit, double c_prime_pa);

// ---- critical state lines ----------------------------------------------------------------------

struct CriticalState {
  double p_pa = 0.0;        ///< p' at the critical state, Pa
  double void_ratio = 0.0;  ///< e
};

/// e = e1 − λ ln(p'/1 kPa).
struct CriticalStateLine {
  double e1 = 0.0;  ///< e at p' = 1 kPa
  double e1_standard_error = 0.0;
  double lambda = 0.0;
  double lambda_standard_error = 0.0;
  double r_squared = 0.0;
  double sse = 0.0;
  int n = 0;
};

CriticalStateLine fit_critical_state_line(std::span<const CriticalState> states);

/// One line for every density against one line per density.
struct PooledLineTest {
  double f_statistic = 0.0;
  int numerator_dof = 0;    ///< 2 (groups − 1) extra coefficients
  int denominator_dof = 0;  ///< n − 2·groups
  double p_value = 0.0;     ///< small: the densities need separate lines
};

/// The F-test of the pooled fit against separate fits per group. Throws FitError when it has no
/// denominator degree of freedom or the separate fits are exact.
PooledLineTest test_pooled_line(const CriticalStateLine& pooled, std::span<const CriticalStateLine> separate);

/// I_x(a, b), the regularized incomplete beta function (continued fraction).
double regularized_incomplete_beta(double a, double b, double x);
/// P(F > f) for an F distribution with d1, d2 degrees of freedom.
double f_distribution_survival(double f, double d1, double d2);

}  // namespace triax::fitting
