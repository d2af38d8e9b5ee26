#include "orchestrator/fitting/case_validity.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

namespace triax::fitting {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

double median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

/// εa between rows: the recording step when known, else the median step of the stored curve.
double row_strain(const CaseEvidence& e) {
  if (e.record_strain > 0.0) return e.record_strain;
  std::vector<double> steps;
  for (std::size_t k = 1; k < e.curve.size(); ++k)
    steps.push_back(e.curve[k].axial_strain - e.curve[k - 1].axial_strain);
  return steps.empty() ? nan : median(steps);
}

void judge_peak(const CaseEvidence& e, double spike_at, std::vector<CaseWarning>& out) {
  if (!std::isfinite(e.peak_q_pa) || !std::isfinite(e.peak_axial_strain)) return;
  if (std::isfinite(spike_at) && e.peak_axial_strain >= spike_at) {
    out.push_back({"peak", "q_spike", true,
                   fmt::format("peak q = {:.0f} kPa at εa = {:.3f} is on or after a spike of q at εa = {:.3f} (q above "
                               "{:g} × the median of the preceding {:g} of strain: a locked column, not a peak)",
                               e.peak_q_pa / 1e3, e.peak_axial_strain, spike_at, kSpikeRatio, kSpikeLookback)});
    return;
  }
  const double step = row_strain(e);
  if (std::isfinite(step) && e.peak_axial_strain < (kPeakMinimumRows - 0.5) * step) {
    out.push_back({"peak", "peak_unresolved", true,
                   fmt::format("peak at εa = {:.4f}, before the {:g}rd recorded row ({:.4g} of strain each): the "
                               "curve is too coarse to locate it",
                               e.peak_axial_strain, kPeakMinimumRows, step)});
    return;
  }
  if (!e.curve.empty() && e.curve.back().axial_strain >= e.final_axial_strain - 1e-12 &&
      e.peak_axial_strain > e.curve.back().axial_strain - (kPeakMinimumRows - 0.5) * step) {
    out.push_back({"peak", "peak_at_end", true,
                   fmt::format("q is largest at εa = {:.4f}, within the last {:g} recorded rows of a shear that ran to "
                               "its final strain {:g}: q was still rising when it ended, so no peak is located",
                               e.peak_axial_strain, kPeakMinimumRows - 1.0, e.final_axial_strain)});
  }
}

void judge_critical_state(const CaseEvidence& e, double spike_at, std::vector<CaseWarning>& out) {
  if (!e.critical_state_asked) {
    out.push_back({"critical_state", "not_asked", true,
                   "the study asks for peaks only (analysis.outputs): no critical state is taken from its shears"});
    return;
  }
  // Without a stored curve or a known final strain (a database made by hand), the summary's own
  // NULL is all there is to go by.
  const double end = e.curve.empty() ? nan : e.curve.back().axial_strain;
  const bool known_end = std::isfinite(end) && std::isfinite(e.final_axial_strain) && e.final_axial_strain > 0.0;
  if (!std::isfinite(e.critical_q_pa) || (known_end && end < e.final_axial_strain - 1e-12)) {
    out.push_back({"critical_state", "stopped_early", true,
                   known_end
                       ? fmt::format("the shear ended at εa = {:.3f}, before its final strain {:g}: no end window", end,
                                     e.final_axial_strain)
                       : std::string("no critical state recorded (the shear stopped before its final strain)")});
    return;
  }
  if (std::isfinite(spike_at)) {
    out.push_back({"critical_state", "q_spike", true,
                   fmt::format("q spikes at εa = {:.3f} (above {:g} × the median of the preceding {:g} of strain: a "
                               "locked column); the end window is not a critical state",
                               spike_at, kSpikeRatio, kSpikeLookback)});
    return;
  }
  if (!(e.final_axial_strain > 0.0)) return;
  const double window = 0.1 * e.final_axial_strain;
  const double q_change = std::abs(e.critical_q_slope_pa) * window;
  const double e_change = std::abs(e.critical_e_slope) * window;
  if (!std::isfinite(q_change) || !std::isfinite(e_change)) {
    out.push_back({"critical_state", "not_stationary", true,
                   "the end window has no slopes (too few rows): stationarity cannot be checked"});
    return;
  }
  if (q_change > kStationaryQChange * std::abs(e.critical_q_pa) || e_change > kStationaryEChange) {
    out.push_back({"critical_state", "not_stationary", true,
                   fmt::format("not stationary over the last {:.3g} of strain: dq/dεa = {:.0f} kPa changes q by {:.0f} "
                               "kPa ({:.0f}% of q = {:.0f} kPa; limit {:g}%), de/dεa = {:.3g} changes e by {:.4f} "
                               "(limit {:g})",
                               window, e.critical_q_slope_pa / 1e3, q_change / 1e3,
                               100.0 * q_change / std::abs(e.critical_q_pa), e.critical_q_pa / 1e3,
                               100.0 * kStationaryQChange, e.critical_e_slope, e_change, kStationaryEChange)});
  }
}

}  // namespace

double first_spike_strain(const std::vector<CurvePoint>& curve) {
  std::size_t from = 0;  // first row of the lookback window; rows only grow in strain
  for (std::size_t k = 0; k < curve.size(); ++k) {
    const double strain = curve[k].axial_strain;
    while (from < k && curve[from].axial_strain < strain - kSpikeLookback) ++from;
    if (strain < kSpikeStart || k - from < static_cast<std::size_t>(kSpikeMinimumRows)) continue;
    std::vector<double> before;
    for (std::size_t j = from; j < k; ++j) before.push_back(curve[j].q_pa);
    const double reference = median(before);
    if (reference > 0.0 && curve[k].q_pa > kSpikeRatio * reference) return strain;
  }
  return nan;
}

std::vector<CaseWarning> judge_case(const CaseEvidence& evidence) {
  std::vector<CaseWarning> out;
  const double spike_at = first_spike_strain(evidence.curve);
  judge_peak(evidence, spike_at, out);
  judge_critical_state(evidence, spike_at, out);
  return out;
}

bool invalidated(const std::vector<CaseWarning>& warnings, const std::string& affects) {
  return std::any_of(warnings.begin(), warnings.end(),
                     [&](const CaseWarning& w) { return w.invalidates && w.affects == affects; });
}

}  // namespace triax::fitting
