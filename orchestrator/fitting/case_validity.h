#pragma once
// Whether a case's peak and critical state may be used (docs/analysis.md, "Validity"): the rules
// that turn a recorded shear into a usable peak and critical state, or into NULL with the reason.
// Pure functions over what the database keeps of a case; the analysis stores every verdict in
// `case_warnings` and fits only what passed.
#include <string>
#include <vector>

namespace triax::fitting {

/// A row of the stored shear curve (case_curves), as the rules need it.
struct CurvePoint {
  double axial_strain = 0.0;  ///< εa, true strain
  double q_pa = 0.0;          ///< deviator stress q, Pa
};

/// What the rules read of one case.
struct CaseEvidence {
  bool critical_state_asked = true;  ///< the study's analysis.outputs has critical_state
  double final_axial_strain = 0.0;   ///< the case's fidelity.final_axial_strain
  double record_strain = 0.0;        ///< εa between recorded shear rows (0: unknown, taken from the curve)
  double peak_q_pa = 0.0;            ///< NaN when NULL
  double peak_axial_strain = 0.0;    ///< NaN when NULL
  double critical_q_pa = 0.0;        ///< NaN when NULL (shear stopped before final strain)
  double critical_q_slope_pa = 0.0;  ///< dq/dεa over the critical window, Pa; NaN when NULL
  double critical_e_slope = 0.0;     ///< de/dεa over the critical window; NaN when NULL
  std::vector<CurvePoint> curve;     ///< the shear, in strain order
};

/// One verdict (a row of case_warnings with source 'analysis').
struct CaseWarning {
  std::string affects;  ///< "peak" or "critical_state"
  std::string rule;     ///< short name of the rule, e.g. "not_stationary"
  bool invalidates = true;
  std::string message;  ///< for people: the rule, the measured value and the limit
};

// The rules' numbers (docs/analysis.md, "Validity").
/// A spike: q above this multiple of the median q over the preceding kSpikeLookback of strain.
/// Measured on 300 spheres sheared to 46%: at most 1.60 while the cell is taller than 3.2 largest
/// diameters, 2.3–5.6 once a column locks (cell height 2.7–2.9 largest diameters).
inline constexpr double kSpikeRatio = 2.0;
inline constexpr double kSpikeLookback = 0.05;  ///< εa window before a row, true strain
/// εa before which no spike is looked for: from 0.1 on, a curve rising from q = 0 as fast as εa²
/// stays below (0.1/0.075)² = 1.8 × the median of its preceding 0.05.
inline constexpr double kSpikeStart = 0.1;
inline constexpr int kSpikeMinimumRows = 5;  ///< rows the lookback must hold
/// Stationary critical state: over the window (the last 10% of the final strain), the change of
/// q the fitted slope predicts is at most this fraction of the window's mean q ...
inline constexpr double kStationaryQChange = 0.10;
/// ... and the change of e at most this much.
inline constexpr double kStationaryEChange = 0.01;
/// A peak is located when it is this row of the shear or a later one (rows counted from εa = 0).
inline constexpr double kPeakMinimumRows = 3.0;

/// The first εa at which q spikes (kSpikeRatio), NaN when it never does.
double first_spike_strain(const std::vector<CurvePoint>& curve);

/// Every rule's verdict on the case; empty when its peak and critical state are both usable.
std::vector<CaseWarning> judge_case(const CaseEvidence& evidence);

/// True when one of `warnings` invalidates `affects`.
bool invalidated(const std::vector<CaseWarning>& warnings, const std::string& affects);

}  // namespace triax::fitting
